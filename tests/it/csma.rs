//! The embedded csma contention channel (docs/reference/csma.md): bit-identical
//! runs at any thread count, contention collapse with the fleet's size,
//! and agreement with ns-3 on the same scenario (that part needs ns-3).

use crate::common::*;
use crate::montecarlo::assert_same_results;
use crate::ns3::{run, totals};
use std::path::Path;

/// csma-density-sweep: on one channel, more senders per round crowd the
/// jitter window and collide (broadcasts are not retried): the delivered
/// fraction falls at every step from 10 to 200 agents (measured, 200
/// runs: delivered 0.997, 0.974, 0.872, 0.678, 0.390, 0.235, 0.115,
/// 0.073; success 1.000, 0.985, 0.925, 0.835, 0.600, 0.435, 0.220,
/// 0.095). One and two threads give the same bytes.
#[test]
fn contention_collapses_as_the_fleet_grows() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/csma-density-sweep.json";
    run(
        &tmp.path().join("1"),
        exp,
        &["--runs", "60", "--threads", "1"],
    );
    run(
        &tmp.path().join("2"),
        exp,
        &["--runs", "60", "--threads", "2"],
    );
    assert_same_results(&tmp.path().join("1"), &tmp.path().join("2"));
    let t = totals(&tmp.path().join("1"));
    assert_eq!(t.len(), 8);
    let delivered: Vec<f64> = t.iter().map(|t| t[3] / t[2]).collect();
    for w in delivered.windows(2) {
        assert!(w[1] < w[0], "{delivered:?}");
    }
    assert!(
        delivered[0] > 0.98 && delivered[5] < 0.35 && delivered[7] < 0.12,
        "{delivered:?}"
    );
    assert!(
        t[0][1] >= 58.0 && t[5][1] <= 36.0 && t[7][1] <= 18.0,
        "{t:?}"
    );
}

/// A sweep's traced runs give `sweep-delays.svg`, the ECDF of their
/// messages' ages per point: the same bytes at one and two threads (the
/// runs reach it in any order), a line for each point with traced runs
/// (0–5 here; 6 and 7 have 150 and 200 agents, more than a trace holds,
/// so only their legend entries), and no figure when every message is
/// lost.
#[test]
fn traced_message_ages_make_the_delay_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/csma-density-sweep.json";
    let traced: Vec<String> = (0..6)
        .flat_map(|p| (0..3).map(move |r| format!("{p}:{r}")))
        .collect();
    let mut args = vec!["--runs", "4"];
    for t in &traced {
        args.extend(["--trace-run", t]);
    }
    for threads in ["1", "2"] {
        let mut a = args.clone();
        a.extend(["--threads", threads]);
        run(&tmp.path().join(threads), exp, &a);
    }
    let svg = |d: &str| std::fs::read_to_string(tmp.path().join(d).join("plots/sweep-delays.svg"));
    let one = svg("1").unwrap();
    assert_eq!(one, svg("2").unwrap());
    assert!(one.contains("message age at arrival"));
    // Each point's colour: its line and its legend sample, or the sample alone.
    let mut strokes = std::collections::BTreeMap::<&str, usize>::new();
    for line in one.split("<polyline").skip(1) {
        let colour = line
            .split("stroke=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap();
        if colour != "#000000" {
            *strokes.entry(colour).or_default() += 1;
        }
    }
    let drawn = strokes.values().filter(|&&n| n >= 2).count();
    assert_eq!((drawn, strokes.len()), (6, 8), "{strokes:?}");
    run(
        &tmp.path().join("lost"),
        exp,
        &[
            "--runs",
            "2",
            "--set",
            "network.transport.lifetime=1e-6",
            "--trace-run",
            "0:0",
        ],
    );
    assert!(svg("lost").is_err());
}

/// csma-vs-ns3: the embedded channel and ns-3 on the same 802.11a channel
/// give the same success rate within 0.03 at 0, 1 and 10 ms of jitter
/// (measured, 2 000 runs a point: 0.000/0.000, 0.7935/0.7940,
/// 0.995/0.990), and both lose (nearly) every synchronous broadcast.
#[test]
fn the_embedded_channel_agrees_with_ns3() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    run(tmp.path(), "experiments/csma-vs-ns3.json", &[]);
    let t = totals(tmp.path());
    assert_eq!(t.len(), 6);
    for pair in t.chunks(2) {
        let (csma, ns3) = (pair[0][1] / pair[0][0], pair[1][1] / pair[1][0]);
        assert!((csma - ns3).abs() <= 0.03, "{t:?}");
    }
    assert!(
        t[0][3] < 0.01 * t[0][2] && t[1][3] < 0.01 * t[1][2],
        "{t:?}"
    );
}

/// The ages (arrival − send) of every message in the traces of point `p`.
fn ages(dir: &Path, p: usize) -> Vec<f64> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir.join("traces")).unwrap() {
        let path = e.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !(name.starts_with(&format!("point{p}-run")) && name.ends_with("-messages.csv")) {
            continue;
        }
        let mut r = csv::Reader::from_path(&path).unwrap();
        let age = r
            .headers()
            .unwrap()
            .iter()
            .position(|c| c == "age")
            .unwrap();
        v.extend(
            r.records()
                .map(|rec| rec.unwrap()[age].parse::<f64>().unwrap()),
        );
    }
    v.sort_by(f64::total_cmp);
    v
}

/// The two-sample Kolmogorov–Smirnov statistic of sorted samples and its
/// asymptotic p-value (Numerical Recipes' effective-size correction).
fn ks(x: &[f64], y: &[f64]) -> (f64, f64) {
    let (n, m) = (x.len() as f64, y.len() as f64);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < x.len() && j < y.len() {
        if x[i] <= y[j] {
            i += 1;
        } else {
            j += 1;
        }
        d = d.max((i as f64 / n - j as f64 / m).abs());
    }
    let ne = (n * m / (n + m)).sqrt();
    let lambda = (ne + 0.12 + 0.11 / ne) * d;
    let p: f64 = (1..=100)
        .map(|k| {
            let k = f64::from(k);
            2.0 * (-1f64).powf(k - 1.0) * (-2.0 * k * k * lambda * lambda).exp()
        })
        .sum();
    (d, p.clamp(0.0, 1.0))
}

#[test]
fn the_ks_statistic_tells_equal_from_shifted_samples() {
    let a: Vec<f64> = (0..2000).map(|i| f64::from(i) / 2000.0).collect();
    let b: Vec<f64> = (0..2000).map(|i| (f64::from(i) + 0.5) / 2000.0).collect();
    let c: Vec<f64> = a.iter().map(|x| x + 0.1).collect();
    assert!(ks(&a, &b).1 > 0.99);
    let (d, p) = ks(&a, &c);
    assert!((d - 0.1).abs() < 1e-3 && p < 1e-6, "{d} {p}");
}

/// Per-message delivery delays (traces' messages files, 20 runs a point):
/// with 10 ms of jitter the embedded channel's and ns-3's distributions
/// agree (two-sample KS over more than 2 000 messages each, p > 0.01;
/// measured p = 0.9999 on 3 675 and 3 664 messages; at 1 ms p = 0.027 on
/// 3 241 and 2 952, not asserted this close to the threshold).
#[test]
fn the_embedded_channel_delays_messages_as_ns3_does() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/csma-vs-ns3.json";
    run(tmp.path(), exp, &["--runs", "20", "--trace", "20"]);
    let (csma, ns3) = (ages(tmp.path(), 4), ages(tmp.path(), 5));
    assert!(csma.len() > 2000 && ns3.len() > 2000);
    let (d, p) = ks(&csma, &ns3);
    assert!(p > 0.01, "D = {d}, p = {p}");
    // Every delay is at least DIFS and the frame's airtime (230 µs).
    assert!(
        csma[0] >= 230e-6 && ns3[0] >= 230e-6,
        "{} {}",
        csma[0],
        ns3[0]
    );
}
