//! Models from outside the crate: the example programs (examples/) register
//! an estimator and a fusion rule of their own and run experiment files
//! through the library's command line (docs/EXTENDING.md).

use crate::common::root;
use crate::montecarlo::bin;
use assert_cmd::Command;
use std::path::{Path, PathBuf};

/// An example program, as `cargo test` builds it (beside the test binary's
/// folder, in `examples/`).
fn example(name: &str) -> Command {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(Path::parent).unwrap();
    let path: PathBuf = dir.join("examples").join(name);
    assert!(
        path.exists(),
        "{} missing: `cargo test` builds the examples (`cargo test --test it` alone does not)",
        path.display()
    );
    let mut c = Command::new(path);
    c.current_dir(root());
    c
}

fn read(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

/// Runs `cmd run <file> --runs 300 --out <dir> <args>`, expecting success.
fn run_into(mut cmd: Command, file: &str, dir: &Path, args: &[&str]) {
    cmd.args(["run", file, "--runs", "300", "--out"])
        .arg(dir)
        .args(args)
        .assert()
        .success();
}

/// The quantile rule of examples/custom-fusion.rs at q = 0, 0.5 and 1 is
/// the built-in min, median and max rule: the same runs, byte for byte
/// (the registered rule runs through the same tables, floors and protocol).
#[test]
fn a_registered_fusion_rule_runs_and_its_special_cases_are_the_built_in_rules() {
    let tmp = tempfile::tempdir().unwrap();
    let file = "examples/custom-fusion.json";
    for (q, rule) in [("0", "min"), ("0.5", "median"), ("1", "max")] {
        let mine = tmp.path().join(format!("q{q}"));
        let theirs = tmp.path().join(rule);
        let set_q = format!("protocol.fusion.rule.q={q}");
        run_into(example("custom-fusion"), file, &mine, &["--set", &set_q]);
        let set_rule = format!("protocol.fusion.rule=\"{rule}\"");
        run_into(bin(), file, &theirs, &["--set", &set_rule]);
        for f in ["runs.csv", "metrics.csv"] {
            assert_eq!(read(&mine, f), read(&theirs, f), "q = {q} vs {rule}: {f}");
        }
    }
    // Not all three the same (the comparison above could not pass vacuously).
    assert_ne!(
        read(&tmp.path().join("min"), "runs.csv"),
        read(&tmp.path().join("median"), "runs.csv")
    );
}

/// The closest-approach estimator of examples/custom-estimator.rs at weight
/// 0 is the `plan` estimator exactly; at its file's weight 0.5 it is not.
#[test]
fn a_registered_estimator_runs_with_its_parameters() {
    let tmp = tempfile::tempdir().unwrap();
    let file = "examples/custom-estimator.json";
    let (zero, half, plan) = (
        tmp.path().join("w0"),
        tmp.path().join("w05"),
        tmp.path().join("plan"),
    );
    let set = ["--set", "protocol.estimator.weight=0"];
    run_into(example("custom-estimator"), file, &zero, &set);
    run_into(example("custom-estimator"), file, &half, &[]);
    run_into(
        bin(),
        file,
        &plan,
        &["--set", "protocol.estimator=\"plan\""],
    );
    assert_eq!(read(&zero, "runs.csv"), read(&plan, "runs.csv"));
    assert_ne!(read(&half, "runs.csv"), read(&plan, "runs.csv"));
    // The resolved experiment keeps the model and its parameters.
    let echoed: serde_json::Value = serde_json::from_str(&read(&half, "experiment.json")).unwrap();
    assert_eq!(
        echoed["document"]["protocol"]["estimator"],
        serde_json::json!({"model": "closest-approach", "weight": 0.5})
    );
}

/// A registered model's bad parameters are refused like a built-in one's:
/// exit 2, the JSON path inside the model, nothing written.
#[test]
fn a_registered_models_bad_parameters_are_reported_at_their_path() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("never");
    for (set, path, what) in [
        (
            "protocol.estimator.weight=2",
            "protocol.estimator.weight",
            "weight in [0, 1]",
        ),
        (
            "protocol.estimator.weight=\"x\"",
            "protocol.estimator.weight",
            "invalid type",
        ),
        (
            "protocol.estimator.wieght=1",
            "protocol.estimator.wieght",
            "`weight`",
        ),
        (
            "protocol.estimator.min_speed=0",
            "protocol.estimator.min_speed",
            "> 0",
        ),
    ] {
        let o = example("custom-estimator")
            .args(["run", "examples/custom-estimator.json", "--out"])
            .arg(&out)
            .args(["--set", set])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{set}: {err}");
        assert!(
            err.contains(&format!("at `{path}`")) && err.contains(what),
            "{set}: {err}"
        );
        assert!(!out.exists(), "{set}: wrote {}", out.display());
    }
    // A chain of order 1 has no velocity: the model's own validate refuses it.
    let o = example("custom-estimator")
        .args(["validate", "examples/custom-estimator.json"])
        .args(["--set", "dynamics.order=1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("order n ≥ 2"));
}

/// Without the program that registers it, a model's name is refused at its
/// path, listing the built-in names.
#[test]
fn the_plain_binary_refuses_a_model_it_does_not_have() {
    let o = bin()
        .args(["validate", "examples/custom-fusion.json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("at `protocol.fusion.rule`: unknown fusion rule `quantile`")
            && err.contains("`median`"),
        "{err}"
    );
}

/// A registered model's parameters join the experiment file's schema.
#[test]
fn a_registered_models_parameters_are_in_the_schema() {
    let o = example("custom-estimator").arg("schema").output().unwrap();
    assert!(o.status.success());
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let alts = s["$defs"]["EstimatorKindChoice"]["anyOf"]
        .as_array()
        .unwrap();
    let mine = alts
        .iter()
        .find(|a| a["properties"]["model"]["const"] == "closest-approach")
        .expect("the registered estimator's alternative");
    assert!(mine["properties"]["min_speed"].is_object(), "{mine}");
    // The plain binary's schema has the built-in alternatives only.
    let o = bin().arg("schema").output().unwrap();
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        s["$defs"]["EstimatorKindChoice"]["anyOf"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
}

/// A program's estimator sees the agent's goal — the moving target plus
/// the agent's formation offset — at control instants as at communication
/// instants (it was handed zeros at control instants).
#[test]
fn a_programs_estimator_sees_the_goal_at_control_instants() {
    use rendezvous::estimate::{AgentView, EstimateRun, Estimator, EstimatorModel, Setup};
    use rendezvous::experiment::ScenarioBuilder;
    use rendezvous::input::Registered;
    use rendezvous::protocol::{RunId, Runner};
    use std::sync::{Arc, Mutex};

    type Seen = Arc<Mutex<Vec<(bool, f64, f64)>>>;
    #[derive(Debug)]
    struct Spy(Seen);
    struct Run(Seen);
    impl EstimatorModel for Spy {
        fn build(&self, _setup: &Setup) -> Box<dyn EstimateRun> {
            Box::new(Run(Arc::clone(&self.0)))
        }
    }
    impl EstimateRun for Run {
        fn reset(&mut self, _agents: usize) {}
        fn on_control(&mut self, _i: usize, view: &AgentView) {
            self.0
                .lock()
                .unwrap()
                .push((true, view.t, view.target_p[0]));
        }
        fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
            self.0
                .lock()
                .unwrap()
                .push((false, view.t, view.target_p[0]));
            view.tf
        }
    }

    let seen: Seen = Arc::default();
    let (batch, mut sc) = ScenarioBuilder::new("spy")
        .chain(2, 1)
        .timing(10.0, 0.5, Some(1.0))
        .target(&[3.0], &[0.25])
        .agent(&[-4.0])
        .agent(&[6.0])
        .network(rendezvous::topology::NetworkModel::default())
        .build()
        .unwrap();
    sc.estimator = Estimator::Custom(Registered {
        name: "spy".into(),
        params: Default::default(),
        model: Arc::new(Spy(Arc::clone(&seen))),
    });
    let m = Runner::new(&sc).run(
        RunId {
            seed: batch.seed,
            run: 0,
        },
        &mut (),
    );
    assert!(m.success);
    let seen = seen.lock().unwrap();
    let controls = seen.iter().filter(|s| s.0).count();
    assert!(controls >= 2 * 19 && seen.len() > controls, "{seen:?}");
    for &(_, t, p) in seen.iter() {
        assert!((p - (3.0 + 0.25 * t)).abs() < 1e-12, "at t = {t}: goal {p}");
    }
}
