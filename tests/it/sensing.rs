//! What agents know of the target (docs/reference/sensing.md): exact by
//! default and bit-identical when said so, noisy measurements through a
//! tracker otherwise, and the refusals of settings that mean nothing.

use crate::common::*;
use crate::montecarlo::{assert_same_at_one_and_two_threads, assert_same_results, bin};
use serde_json::json;

/// `"sensing": {"target_knowledge": "exact"}` is the default: the same
/// runs as without a sensing block, byte for byte (a constant-velocity
/// target and the manoeuvring one).
#[test]
fn exact_knowledge_is_the_default_bit_for_bit() {
    let tmp = tempfile::tempdir().unwrap();
    for exp in ["thesis-3.2.2", "target-manoeuvring"] {
        let file = format!("experiments/{exp}.json");
        let out = |k: &str| tmp.path().join(format!("{exp}-{k}"));
        for (k, set) in [
            ("none", None),
            ("exact", Some(r#"sensing={"target_knowledge":"exact"}"#)),
        ] {
            let mut c = bin();
            c.args(["run", &file, "--runs", "200", "--out"]).arg(out(k));
            if let Some(s) = set {
                c.args(["--set", s]);
            }
            c.assert().success();
        }
        assert_same_results(&out("none"), &out("exact"));
    }
}

/// Success of `n` runs of target-tracking's point at position noise σ with
/// `tracker`.
fn tracking_success(sigma: f64, tracker: serde_json::Value, n: u64) -> f64 {
    let mut d = relocatable("experiments/target-tracking.json");
    d.as_object_mut().unwrap().remove("sweep");
    d["sensing"]["position_noise"] = json!(sigma);
    d["sensing"]["tracker"] = tracker;
    let p = inline_points(d);
    let m = run(&p[0], n);
    m.iter().filter(|m| m.success).count() as f64 / n as f64
}

/// Issue 31's target: on the target turning at 0.1 rad/s, with position
/// noise σ = 0.1 (velocity 0.02), a Kalman tracker succeeds in ≥ 95 % of
/// the runs where aiming at the latest measurement extrapolated at its
/// velocity succeeds in ≤ 60 % (measured, 2 000 runs: 0.9995 and 0.9985
/// for the constant-velocity and constant-acceleration filters, 0.0665 for
/// the latest measurement).
#[test]
fn a_kalman_tracker_meets_a_target_the_latest_measurement_misses() {
    let latest = tracking_success(0.1, json!({"model": "latest"}), 400);
    let cv = tracking_success(0.1, json!({"model": "kalman", "process_noise": 1e-4}), 400);
    let ca = tracking_success(
        0.1,
        json!({"model": "kalman", "motion": "constant-acceleration", "process_noise": 1e-5}),
        400,
    );
    assert!(latest <= 0.6, "{latest}");
    assert!(cv >= 0.95 && ca >= 0.95, "{cv} {ca}");
}

/// Noise drawn from each agent's own stream: the same bytes at one and two
/// threads.
#[test]
fn measured_runs_are_the_same_at_any_thread_count() {
    assert_same_at_one_and_two_threads("experiments/target-tracking.json", "300");
}

/// Settings that mean nothing are refused at their path.
#[test]
fn sensing_settings_that_mean_nothing_are_refused() {
    let base = || {
        let mut d = relocatable("experiments/target-tracking.json");
        d.as_object_mut().unwrap().remove("sweep");
        d
    };
    let cases = [
        (
            json!({"target_knowledge": "exact", "position_noise": 0.1}),
            "sensing.position_noise",
        ),
        (json!({"tracker": {"model": "latest"}}), "sensing.tracker"),
        (
            json!({"target_knowledge": "measured", "velocity_noise": -1}),
            "sensing.velocity_noise",
        ),
        (
            json!({"target_knowledge": "measured", "tracker": {"model": "kalman", "process_noise": 0}}),
            "sensing.tracker.process_noise",
        ),
        (
            json!({"target_knowledge": "measured", "tracker": {"model": "kalman", "process_noise": 1, "acceleration_sd": 1}}),
            "sensing.tracker.acceleration_sd",
        ),
        (
            json!({"target_knowledge": "measured", "tracker": {"model": "alpha-beta"}}),
            "sensing.tracker",
        ),
        (
            json!({"target_knowledge": "guessed"}),
            "sensing.target_knowledge",
        ),
    ];
    for (sensing, path) in cases {
        let mut d = base();
        d["sensing"] = sensing.clone();
        let e = inline_error(d);
        assert!(
            e.path.starts_with(path),
            "{sensing}: {} ({})",
            e.path,
            e.msg
        );
    }
}

/// Noiseless measurements of a constant-velocity target predict it
/// exactly: undisturbed agents of thesis-3.2.2 then reach the true goal
/// to 1e-9 with either tracker, as with exact knowledge.
#[test]
fn noiseless_tracking_of_a_constant_velocity_target_is_exact() {
    for tracker in [
        r#"{"model": "latest"}"#,
        r#"{"model": "kalman", "motion": "constant-acceleration", "process_noise": 1e-6}"#,
    ] {
        let sensing = format!(r#"{{"target_knowledge": "measured", "tracker": {tracker}}}"#);
        let p = points(
            "experiments/thesis-3.2.2.json",
            &[NO_DISTURBANCE, ("sensing", &sensing)],
        );
        for m in run(&p[0], 3) {
            let pos = m.get("max_terminal_error").unwrap();
            let vel = m.get("max_terminal_speed_error").unwrap();
            assert!(pos < 1e-9 && vel < 1e-9, "{tracker}: {pos} {vel}");
        }
    }
}
