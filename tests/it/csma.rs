//! The embedded csma contention channel (docs/reference/csma.md): bit-identical
//! runs at any thread count, contention collapse with the fleet's size,
//! and agreement with ns-3 on the same scenario (that part needs ns-3).

use crate::common::*;
use crate::montecarlo::assert_same_results;
use crate::ns3::{run, totals};

/// csma-density-sweep: on one channel, more senders per round crowd the
/// jitter window and collide (broadcasts are not retried): the delivered
/// fraction falls at every step from 10 to 100 agents (measured, 200
/// runs: delivered 0.996, 0.976, 0.884, 0.686, 0.395, 0.242; success
/// 0.995, 0.990, 0.910, 0.825, 0.660, 0.455). One and two threads give the
/// same bytes.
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
    assert_eq!(t.len(), 6);
    let delivered: Vec<f64> = t.iter().map(|t| t[3] / t[2]).collect();
    for w in delivered.windows(2) {
        assert!(w[1] < w[0], "{delivered:?}");
    }
    assert!(delivered[0] > 0.98 && delivered[5] < 0.35, "{delivered:?}");
    assert!(t[0][1] >= 58.0 && t[5][1] <= 36.0, "{t:?}");
}

/// csma-vs-ns3: the embedded channel and ns-3 on the same 802.11a channel
/// give the same success rate within 0.03 at 0, 1 and 10 ms of jitter
/// (measured, 500 runs: 0.000/0.000, 0.818/0.806, 0.994/0.990), and both
/// lose every synchronous broadcast.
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
    assert!(t[0][3] == 0.0 && t[1][3] < 0.01 * t[1][2], "{t:?}");
}
