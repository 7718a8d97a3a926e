//! The ns-3 transport (docs/reference/ns3.md): bit-identical runs at any
//! thread count and sharding, what the radio network does to the
//! messages, and the inputs it refuses. The tests that simulate need ns-3
//! (see `common::ns3`).

use crate::common::*;
use crate::montecarlo::{assert_same_results, bin};
use std::path::Path;

const EXP: &str = "experiments/ns3-all-to-all-10.json";

/// Per point of metrics.csv: (runs, successes, sent, delivered, lost).
pub fn totals(dir: &Path) -> Vec<[f64; 5]> {
    let mut r = csv::Reader::from_path(dir.join("metrics.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (point, success) = (col("point"), col("success"));
    let counts = [
        col("messages_sent"),
        col("messages_delivered"),
        col("messages_lost"),
    ];
    let mut out: Vec<[f64; 5]> = Vec::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        let p: usize = rec[point].parse().unwrap();
        if out.len() <= p {
            out.resize(p + 1, [0.0; 5]);
        }
        out[p][0] += 1.0;
        out[p][1] += f64::from(u8::from(&rec[success] == "true"));
        for (k, c) in counts.iter().enumerate() {
            out[p][2 + k] += rec[*c].parse::<f64>().unwrap();
        }
    }
    out
}

/// `rendezvous run exp --out dir args…`, which must succeed.
pub fn run(dir: &Path, exp: &str, args: &[&str]) {
    bin()
        .args(["run", exp, "--out"])
        .arg(dir)
        .args(args)
        .assert()
        .success();
}

/// One ns-3 simulation per run, seeded from the run's own stream, every
/// random variable on a fixed stream and the address allocators restarted:
/// runs.csv, metrics.csv and summary.csv are byte-identical whichever bridge
/// process (of one or two workers, after whichever runs) simulated a run,
/// and merged shards equal the whole. Also for a relaying graph, where the
/// bridge stops at every reception.
#[test]
fn ns3_runs_are_identical_at_any_thread_count_and_sharding() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let t = |s: &str| tmp.path().join(s);
    run(&t("1"), EXP, &["--runs", "24", "--threads", "1"]);
    run(&t("2"), EXP, &["--runs", "24", "--threads", "2"]);
    assert_same_results(&t("1"), &t("2"));
    for s in ["1/2", "2/2"] {
        run(
            &t(&s.replace('/', "of")),
            EXP,
            &["--runs", "24", "--shard", s],
        );
    }
    bin()
        .arg("merge")
        .arg(t("2of2"))
        .arg(t("1of2"))
        .arg("--out")
        .arg(t("merged"))
        .assert()
        .success();
    assert_same_results(&t("1"), &t("merged"));
    let graph = [
        "--set",
        r#"network.topology="graph""#,
        "--set",
        r#"network.graph={"kind": "k-nearest", "k": 3}"#,
        "--set",
        r#"network.relay={"hops": 2}"#,
        "--runs",
        "12",
    ];
    run(&t("g1"), EXP, &[&graph[..], &["--threads", "1"]].concat());
    run(&t("g2"), EXP, &[&graph[..], &["--threads", "2"]].concat());
    assert_same_results(&t("g1"), &t("g2"));
    let [runs, _, sent, delivered, _] = totals(&t("g1"))[0];
    assert_eq!(runs, 12.0);
    assert!(delivered > 0.5 * sent, "{delivered} of {sent}");
}

/// Synchronous rounds: every agent broadcasts at t_k, 802.11 starts the
/// idle-channel transmissions at once and they collide — almost every
/// message is lost and the fleet never agrees. A 10 ms jitter spreads the
/// broadcasts over the channel: nearly all arrive and the fleet meets
/// (measured: 99.3 % delivered, 20 of 20 runs successful).
#[test]
fn synchronous_broadcasts_collide_and_jitter_spreads_them() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let at_once = tmp.path().join("0");
    run(
        &at_once,
        EXP,
        &["--runs", "20", "--set", "network.transport.jitter=0"],
    );
    let [runs, ok, sent, delivered, lost] = totals(&at_once)[0];
    assert_eq!(runs, 20.0);
    assert!(lost > 0.9 * sent, "{lost} of {sent} lost");
    assert!(delivered + lost <= sent);
    assert_eq!(ok, 0.0);
    let jittered = tmp.path().join("j");
    run(&jittered, EXP, &["--runs", "20"]);
    let [_, ok, sent, delivered, lost] = totals(&jittered)[0];
    assert!(delivered > 0.95 * sent, "{delivered} of {sent} delivered");
    assert!(lost < 0.05 * sent);
    assert!(ok >= 18.0, "{ok} of 20 met");
}

/// ns3-range-sweep's points: the transmit power decides who hears whom. At −40 dBm
/// (a range under a metre) nothing arrives; at −30 dBm (about 1.5 m,
/// while no two agents start closer than 9 m) messages arrive only because
/// the nodes move with the converging agents; the delivered fraction rises
/// with the power, and the fleet meets only once the network connects it.
#[test]
fn the_transmit_power_decides_who_hears_whom() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let points: Vec<_> = [-40, -30, -10, 16]
        .iter()
        .map(|p| {
            let dir = tmp.path().join(p.to_string());
            let set = format!("network.transport.tx_power={p}");
            run(&dir, EXP, &["--runs", "20", "--set", &set]);
            totals(&dir)[0]
        })
        .collect();
    let fraction = |t: &[f64; 5]| t[3] / t[2];
    assert_eq!(points[0][3], 0.0, "{:?}", points[0]);
    assert!(points[1][3] > 0.0, "{:?}", points[1]);
    for w in points.windows(2) {
        assert!(fraction(&w[1]) > fraction(&w[0]), "{points:?}");
    }
    assert_eq!(points[0][1], 0.0);
    assert!(points[3][1] >= 18.0, "{points:?}");
}

/// A central unit hears the agents' unicasts (acknowledged and retried)
/// at its position: at the fleet's centre nearly every uplink arrives and
/// the fleet meets; 10 km away none does (and each agent keeps t_f0).
#[test]
fn the_central_unit_hears_unicasts_at_its_position() {
    if !ns3() {
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let unit = |at: &str| {
        let dir = tmp.path().join(at.replace([',', '[', ']'], "_"));
        run(
            &dir,
            EXP,
            &[
                "--runs",
                "10",
                "--set",
                r#"network.topology="central-unit""#,
                "--set",
                &format!("network.transport.unit_position={at}"),
            ],
        );
        totals(&dir)[0]
    };
    let [_, ok, sent, delivered, _] = unit("[0,0]");
    assert!(
        sent > 0.0 && delivered > 0.95 * sent,
        "{delivered} of {sent}"
    );
    assert!(ok >= 9.0);
    let [_, _, sent, delivered, lost] = unit("[10000,0]");
    assert_eq!(delivered, 0.0);
    assert_eq!(lost, sent);
}

/// Refused before anything runs (exit 2, no output folder): a data rate the
/// standard does not have, a bridge program that is not there, and a
/// machine without ns-3 (no pkg-config on the PATH), whose message names
/// the install command. None of these needs ns-3.
#[test]
fn ns3_inputs_without_an_answer_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let refused = |envs: &[(&str, &str)], args: &[&str]| {
        let mut c = bin();
        c.env_remove("RENDEZVOUS_NS3_BRIDGE");
        for (k, v) in envs {
            c.env(k, v);
        }
        let a = c
            .args(["run", EXP, "--runs", "2", "--out"])
            .arg(&out)
            .args(args)
            .assert()
            .code(2);
        assert!(!out.exists());
        String::from_utf8(a.get_output().stderr.clone()).unwrap()
    };
    let e = refused(&[], &["--set", "network.transport.data_rate=7"]);
    assert!(
        e.contains("network.transport.data_rate") && e.contains("54"),
        "{e}"
    );
    let e = refused(&[("RENDEZVOUS_NS3_BRIDGE", "/no/such/bridge")], &[]);
    assert!(
        e.contains("RENDEZVOUS_NS3_BRIDGE") && e.contains("/no/such/bridge"),
        "{e}"
    );
    let e = refused(&[("PATH", "")], &[]);
    assert!(
        e.contains("network.transport") && e.contains("apt-get install -y libns3-dev"),
        "{e}"
    );
}
