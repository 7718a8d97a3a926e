//! Monte Carlo: sweeps, common random numbers, threads, shards and merge.

use crate::common::*;
use assert_cmd::Command;
use serde_json::Value;
use std::path::Path;

pub fn bin() -> Command {
    let mut c = Command::cargo_bin("rendezvous").unwrap();
    c.current_dir(root());
    c
}

fn summary_without_perf(dir: &Path) -> Value {
    let mut v: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("perf");
    o.remove("command");
    v
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap()
}

/// Two output folders hold the same results: runs.csv, metrics.csv and
/// summary.csv byte for byte, summary.json apart from its perf block and the
/// command line that produced it.
pub fn assert_same_results(a: &Path, b: &Path) {
    for f in ["runs.csv", "metrics.csv", "summary.csv"] {
        assert_eq!(read(a, f), read(b, f), "{f} differs");
    }
    assert_eq!(summary_without_perf(a), summary_without_perf(b));
}

/// `--threads 1` and `--threads 2` give byte-identical runs.csv and
/// summary.json (perf aside). 5 000 runs are three chunks of
/// `batch::CHUNK`: with two threads the outputs of one chunk are written
/// while the next is computed.
#[test]
fn thread_count_does_not_change_results() {
    const { assert!(5000 > 2 * rendezvous::batch::CHUNK) };
    assert_same_at_one_and_two_threads("experiments/thesis-3.1.2-all-to-all.json", "5000");
}

/// `runs` runs of `exp` at one and at two threads give the same bytes.
pub fn assert_same_at_one_and_two_threads(exp: &str, runs: &str) {
    let tmp = tempfile::tempdir().unwrap();
    for t in ["1", "2"] {
        bin()
            .args(["run", exp, "--runs", runs, "--threads", t, "--out"])
            .arg(tmp.path().join(t))
            .assert()
            .success();
    }
    assert_same_results(&tmp.path().join("1"), &tmp.path().join("2"));
}

/// Adaptive runs (the README's "Runs until the answer is known"): thesis-3.3.2-adaptive stops
/// each point at the first block boundary where the success rate's 95 %
/// Wilson half-width is ≤ 0.01 — checked here from metrics.csv at the stop
/// and at the boundary before — whatever the thread count, with fewer runs
/// in total than a fixed 10 000 a point; summary.json says why each point
/// stopped, and shards are refused.
#[test]
fn adaptive_runs_stop_where_the_success_rate_is_known() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.3.2-adaptive.json";
    for t in ["1", "2"] {
        bin()
            .args(["run", exp, "--threads", t, "--out"])
            .arg(tmp.path().join(t))
            .assert()
            .success();
    }
    assert_same_results(&tmp.path().join("1"), &tmp.path().join("2"));
    let summary: Value =
        serde_json::from_str(&read(&tmp.path().join("1"), "summary.json")).unwrap();
    assert_eq!(summary["until"]["block"], 500);
    let mut successes: Vec<Vec<bool>> = vec![Vec::new(); 8];
    let metrics = read(&tmp.path().join("1"), "metrics.csv");
    let mut lines = metrics.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (pc, sc) = (col("point"), col("success"));
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let p: usize = f[pc].parse().unwrap();
        successes[p].push(f[sc] == "1" || f[sc] == "true");
    }
    let halfwidth = |s: &[bool]| {
        let k = s.iter().filter(|x| **x).count() as u64;
        let [lo, hi] = rendezvous::stats::wilson(k, s.len() as u64).unwrap();
        0.5 * (hi - lo)
    };
    let mut total = 0;
    for (p, s) in successes.iter().enumerate() {
        let n = s.len();
        total += n;
        assert_eq!(summary["points"][p]["runs"], n as u64);
        assert_eq!(n % 500, 0, "point {p}: {n} runs");
        assert!(n < 20_000, "point {p} ran to the most runs");
        assert_eq!(summary["points"][p]["stopped_by"], "until");
        assert!(halfwidth(s) <= 0.01, "point {p}");
        if n > 500 {
            assert!(
                halfwidth(&s[..n - 500]) > 0.01,
                "point {p} ran a block too many"
            );
        }
    }
    assert!(total < 80_000, "{total} runs");
    // The median criterion: rendezvous_time's median known to ±1 %,
    // checked every 200 runs; the interval recomputed here from the order
    // statistics j, k = ⌊n/2 − 0.98√n⌋, ⌈n/2 + 0.98√n⌉ (1-based).
    bin()
        .args(["run", exp, "--set"])
        .arg(r#"runs={"until": {"median_ci95_rel": {"rendezvous_time": 0.01}}, "max": 20000, "block": 200}"#)
        .arg("--out")
        .arg(tmp.path().join("median"))
        .assert()
        .success();
    let metrics = read(&tmp.path().join("median"), "metrics.csv");
    let mut lines = metrics.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (pc, tc) = (col("point"), col("rendezvous_time"));
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); 8];
    let mut counts = [0usize; 8];
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let p: usize = f[pc].parse().unwrap();
        counts[p] += 1;
        if let Ok(t) = f[tc].parse::<f64>() {
            times[p].push(t);
        }
    }
    let precise = |v: &[f64]| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        let n = s.len() as f64;
        let j = ((n / 2.0 - 0.98 * n.sqrt()).floor().max(1.0) as usize).min(s.len()) - 1;
        let k = ((n / 2.0 + 0.98 * n.sqrt()).ceil().max(1.0) as usize).min(s.len()) - 1;
        let m = if s.len() % 2 == 1 {
            s[s.len() / 2]
        } else {
            0.5 * (s[s.len() / 2 - 1] + s[s.len() / 2])
        };
        0.5 * (s[k] - s[j]) <= 0.01 * m.abs()
    };
    for (p, n) in counts.iter().enumerate() {
        assert!(n % 200 == 0 && *n < 20_000, "point {p}: {n} runs");
        // Every run meets here (a rendezvous time is defined when any
        // agent arrives), so the values are the first n runs'.
        assert_eq!(times[p].len(), *n);
        assert!(precise(&times[p]), "point {p}");
        if *n > 200 {
            assert!(
                !precise(&times[p][..n - 200]),
                "point {p} ran a block too many"
            );
        }
    }
    // A rule no point can meet in 1 000 runs: every point runs them all.
    bin()
        .args(["run", exp, "--set", "runs.max=1000", "--out"])
        .arg(tmp.path().join("max"))
        .assert()
        .success();
    let capped: Value =
        serde_json::from_str(&read(&tmp.path().join("max"), "summary.json")).unwrap();
    for p in capped["points"].as_array().unwrap() {
        assert_eq!(p["runs"], 1000);
        assert_eq!(p["stopped_by"], "max");
    }
    // Shards would each see part of a point.
    let out = bin()
        .args(["run", exp, "--shard", "1/2", "--out"])
        .arg(tmp.path().join("shard"))
        .assert()
        .code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(
        stderr.contains("`runs`") && stderr.contains("--shard"),
        "{stderr}"
    );
    assert!(!tmp.path().join("shard").exists());
}

/// Two shards merged equal the unsharded run (a sweep, so points interleave).
#[test]
fn merged_shards_equal_the_unsharded_run() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.3.2-delay-sweep.json";
    bin()
        .args(["run", exp, "--runs", "50", "--out"])
        .arg(tmp.path().join("full"))
        .assert()
        .success();
    for s in ["1/2", "2/2"] {
        bin()
            .args(["run", exp, "--runs", "50", "--shard", s, "--out"])
            .arg(tmp.path().join(s.replace('/', "of")))
            .assert()
            .success();
    }
    bin()
        .args(["merge"])
        .arg(tmp.path().join("2of2"))
        .arg(tmp.path().join("1of2"))
        .arg("--out")
        .arg(tmp.path().join("merged"))
        .assert()
        .success();
    assert_same_results(&tmp.path().join("full"), &tmp.path().join("merged"));
    // A shard alone does not merge into a full result.
    bin()
        .args(["merge"])
        .arg(tmp.path().join("1of2"))
        .arg("--out")
        .arg(tmp.path().join("partial"))
        .assert()
        .code(2);
}

/// Thesis §3.3.2: success falls as the delay offset passes h_max = 0.5.
#[test]
fn delay_offset_sweep_loses_the_rendezvous_past_the_timeout() {
    let p = points("experiments/thesis-3.3.2-delay-sweep.json", &[]);
    let rate = |mu: f64| {
        let point = p
            .iter()
            .find(|q| q.params[0].1.as_f64() == Some(mu))
            .unwrap();
        let runs = run(point, 300);
        runs.iter().filter(|m| m.success).count() as f64 / runs.len() as f64
    };
    let (early, late) = (rate(0.1), rate(1.1));
    assert!(
        early > late + 0.2,
        "success {early} at μ = 0.1 vs {late} at μ = 1.1"
    );
    // Past the timeout nothing is delivered at all.
    let far = p
        .iter()
        .find(|q| q.params[0].1.as_f64() == Some(1.1))
        .unwrap();
    let delivered: f64 = run(far, 50)
        .iter()
        .map(|m| m.get("messages_delivered").unwrap())
        .sum();
    assert!(
        delivered
            < 0.05
                * run(far, 50)
                    .iter()
                    .map(|m| m.get("messages_sent").unwrap())
                    .sum::<f64>()
    );
}

/// The undisturbed control sweep cannot fail (the README's "Reproducing the thesis").
#[test]
fn undisturbed_delay_sweep_always_meets() {
    for point in points("experiments/thesis-3.3.2-delay-sweep-undisturbed.json", &[]) {
        assert!(
            run(&point, 20).iter().all(|m| m.success),
            "{:?}",
            point.params
        );
    }
}

/// summary.json, summary.csv and runs.csv have the the README's "Outputs" shapes.
#[test]
fn outputs_have_the_contract_shapes() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    bin()
        .args([
            "run",
            "experiments/thesis-3.3.1-disturbance-sweep.json",
            "--runs",
            "20",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let runs = read(&out, "runs.csv");
    assert_eq!(
        runs.lines().next().unwrap(),
        "point,run,seed,success,rendezvous_time,arrival_spread,max_miss,energy_total,peak_input,messages_sent,messages_delivered,messages_late,messages_lost,tf_updates,events,disturbance.sigma"
    );
    assert_eq!(runs.lines().count(), 1 + 6 * 20);
    assert!(!runs.contains("NaN") && !runs.contains("inf"));
    let s: Value = serde_json::from_str(&read(&out, "summary.json")).unwrap();
    for key in [
        "experiment",
        "seed",
        "runs",
        "points",
        "perf",
        "rng",
        "complete",
    ] {
        assert!(s.get(key).is_some(), "summary.json lacks {key}");
    }
    // the README's "Outputs": who made it and how.
    assert_eq!(s["tool"]["name"], "rendezvous");
    assert_eq!(s["tool"]["version"], env!("CARGO_PKG_VERSION"));
    let cmd: Vec<&str> = s["command"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(
        cmd[1..4],
        [
            "run",
            "experiments/thesis-3.3.1-disturbance-sweep.json",
            "--runs"
        ]
    );
    assert_eq!(s["complete"], true);
    // Each runs.csv row carries its point's swept value.
    for line in runs.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let point: usize = cells[0].parse().unwrap();
        let sigma = [0.0, 0.02, 0.025, 1.0 / 30.0, 0.05, 0.1][point];
        assert_eq!(
            cells.last().unwrap().parse::<f64>().unwrap(),
            sigma,
            "{line}"
        );
    }
    let pts = s["points"].as_array().unwrap();
    assert_eq!(pts.len(), 6);
    assert_eq!(
        pts[3]["params"]["disturbance.sigma"].as_f64(),
        Some(1.0 / 30.0)
    );
    for p in pts {
        let ci = p["success_ci95"].as_array().unwrap();
        assert!(ci[0].as_f64().unwrap() <= p["success_rate"].as_f64().unwrap());
        for stat in ["n", "mean", "std", "min", "p05", "p50", "p95", "max"] {
            assert!(p["metrics"]["energy_total"].get(stat).is_some());
        }
    }
    for key in ["events", "wall_s", "events_per_s", "runs_per_s", "threads"] {
        assert!(s["perf"].get(key).is_some());
    }
    assert!(s["perf"]["events"].as_u64().unwrap() > 0);
    let csv = read(&out, "summary.csv");
    assert_eq!(csv.lines().count(), 7);
    assert!(
        csv.lines()
            .next()
            .unwrap()
            .starts_with("point,disturbance.sigma,runs,success_rate,success_ci95_lo")
    );
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in [
        "energy_total_mean",
        "energy_total_p05",
        "energy_total_p50",
        "energy_total_p95",
        "energy_total_std",
        "complete",
    ] {
        assert!(header.contains(&col), "summary.csv lacks {col}: {header:?}");
    }
    // Columns empty at every point are left out (issue 34 item 13): this
    // all-to-all sweep has no central unit, no relaying, no formation.
    for col in ["downlinks_stale_mean", "max_hops_p50", "min_separation_std"] {
        assert!(!header.contains(&col), "summary.csv has the empty {col}");
    }
    for line in csv.lines().skip(1) {
        assert_eq!(line.split(',').count(), header.len());
    }
    // Sweep figures.
    for f in [
        "sweep-success.svg",
        "sweep-spread.svg",
        "sweep-rendezvous.svg",
        "sweep-overlay.svg",
    ] {
        let svg = read(&out.join("plots"), f);
        assert!(svg.contains("<svg") && svg.len() > 2000, "{f}");
    }
}
