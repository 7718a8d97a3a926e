//! Sweeps and batches from the command line (SPEC §10 rev. 4): axis order,
//! paired axes, labels, seed policies, what cannot be swept or patched, the
//! per-invocation run limit, traced runs and the resolved document.

use crate::common::root;
use crate::montecarlo::bin;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// thesis-3.1.1 with `edit` applied, written into `dir` (model paths made
/// absolute).
fn experiment(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let src = root().join("experiments/thesis-3.1.1.json");
    let mut doc: Value = serde_json::from_str(&std::fs::read_to_string(&src).unwrap()).unwrap();
    for key in ["dynamics", "target", "network", "disturbance"] {
        let rel = doc[key].as_str().unwrap().to_string();
        doc[key] = json!(root().join("experiments").join(rel).to_string_lossy());
    }
    doc["runs"] = json!(4);
    edit(&mut doc);
    let file = dir.join(format!("{name}.json"));
    std::fs::write(&file, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    file
}

fn json_file(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn stderr_of(a: &assert_cmd::assert::Assert) -> String {
    String::from_utf8_lossy(&a.get_output().stderr).to_string()
}

/// Axes keep file order (the first varies slowest, even when it sorts
/// last), a `a+b` axis advances its paths together, a labelled value is
/// reported by its label, and runs.csv carries one column per swept path.
#[test]
fn axes_follow_the_file_with_pairs_and_labels() {
    let tmp = tempfile::tempdir().unwrap();
    let file = experiment(tmp.path(), "s", |d| {
        d["sweep"] = json!({
            "protocol.tf0+protocol.t_max": [[20, 60], {"$label": "late", "$value": [24, 72]}],
            "disturbance.sigma": [0.01, 0.02]
        });
    });
    let out = tmp.path().join("o");
    bin()
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .assert()
        .success();
    let s = json_file(&out.join("summary.json"));
    let params: Vec<Value> = s["points"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["params"].clone())
        .collect();
    assert_eq!(
        params,
        vec![
            json!({"protocol.tf0": 20, "protocol.t_max": 60, "disturbance.sigma": 0.01}),
            json!({"protocol.tf0": 20, "protocol.t_max": 60, "disturbance.sigma": 0.02}),
            json!({"protocol.tf0": "late", "protocol.t_max": "late", "disturbance.sigma": 0.01}),
            json!({"protocol.tf0": "late", "protocol.t_max": "late", "disturbance.sigma": 0.02}),
        ]
    );
    // The labelled level really patched its value: t_f starts at 24.
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let header = runs.lines().next().unwrap();
    assert!(
        header.ends_with(",events,protocol.tf0,protocol.t_max,disturbance.sigma"),
        "{header}"
    );
    let row = runs.lines().find(|l| l.starts_with("3,0,")).unwrap();
    assert!(row.ends_with(",late,late,0.02"), "{row}");
    let doc = json_file(&out.join("experiment.json"));
    assert_eq!(
        doc["document"]["sweep"]["protocol.tf0+protocol.t_max"][1]["$value"],
        json!([24, 72])
    );
    let rv: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
    assert!(rv > 12.0, "the late level starts from tf0 = 24: {row}");
}

/// `seeds: common` (default) gives every point the same draws;
/// `independent` gives each point its own, and runs.csv still says the
/// experiment seed.
#[test]
fn seed_policies_share_or_separate_the_points_draws() {
    let tmp = tempfile::tempdir().unwrap();
    // The swept tolerance changes no trajectory: only draws can differ.
    let metrics = |policy: &str| {
        let file = experiment(tmp.path(), policy, |d| {
            d["seeds"] = json!(policy);
            d["success"] = json!({"max_spread": 0.05});
            d["sweep"] = json!({"success.max_spread": [0.05, 0.06]});
        });
        let out = tmp.path().join(format!("o-{policy}"));
        bin()
            .arg("run")
            .arg(&file)
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
        let rows: Vec<Vec<String>> = runs
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .collect();
        assert!(rows.iter().all(|r| r[2] == "1"), "seed column");
        let of = |p: &str| -> Vec<String> {
            rows.iter()
                .filter(|r| r[0] == p)
                .map(|r| r[4..15].join(","))
                .collect()
        };
        (of("0"), of("1"))
    };
    let (a, b) = metrics("common");
    assert_eq!(a, b);
    let (a, b) = metrics("independent");
    assert_ne!(a, b);
}

/// What cannot be swept or patched is refused, exit 2, naming the path:
/// `seed` and `runs` sweeps, `--set` on a swept path (or a model holding
/// one), an unknown seed policy.
#[test]
fn batch_settings_and_swept_paths_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: Vec<(PathBuf, Vec<&str>, &str)> = vec![
        (
            experiment(tmp.path(), "a", |d| d["sweep"] = json!({"seed": [1, 2]})),
            vec![],
            "`sweep.seed`",
        ),
        (
            experiment(tmp.path(), "b", |d| d["sweep"] = json!({"runs": [10, 20]})),
            vec![],
            "`sweep.runs`",
        ),
        (
            experiment(tmp.path(), "c", |d| {
                d["sweep"] = json!({"disturbance.sigma": [0.01, 0.02]})
            }),
            vec!["--set", "disturbance.sigma=0.5"],
            "disturbance.sigma",
        ),
        (
            experiment(tmp.path(), "d", |d| {
                d["sweep"] = json!({"network.loss.p": [0.1, 0.2]})
            }),
            vec!["--set", r#"network.loss={"model": "bernoulli", "p": 0.3}"#],
            "network.loss.p",
        ),
        (
            experiment(tmp.path(), "e", |d| d["seeds"] = json!("shared")),
            vec![],
            "`seeds`",
        ),
    ];
    for (k, (file, flags, needle)) in cases.into_iter().enumerate() {
        let out = tmp.path().join(format!("out{k}"));
        let a = bin()
            .arg("run")
            .arg(&file)
            .args(&flags)
            .arg("--out")
            .arg(&out)
            .assert()
            .code(2);
        let err = stderr_of(&a);
        assert!(err.contains(needle), "case {k}: {needle} not in {err}");
        assert!(!out.exists(), "case {k}");
    }
}

/// The 10⁷-run limit bounds one invocation: 2·10⁷ runs are refused
/// unsharded and accepted as shard 1 of 2000 (10⁴ runs).
#[test]
fn the_run_limit_applies_per_shard() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-2.2-min-energy.json";
    let a = bin()
        .args(["run", exp, "--runs", "20000000", "--out"])
        .arg(tmp.path().join("a"))
        .assert()
        .code(2);
    assert!(stderr_of(&a).contains("--shard"), "{}", stderr_of(&a));
    assert!(!tmp.path().join("a").exists());
    let out = tmp.path().join("b");
    bin()
        .args([
            "run", exp, "--runs", "20000000", "--shard", "1/2000", "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let runs = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 10_000);
}

/// `--runs N` overrides a file's run count but not its validation: a
/// `runs` of the wrong type is still refused.
#[test]
fn runs_flag_does_not_hide_a_bad_runs_field() {
    let tmp = tempfile::tempdir().unwrap();
    let file = experiment(tmp.path(), "r", |d| d["runs"] = json!("many"));
    let a = bin()
        .arg("run")
        .arg(&file)
        .args(["--runs", "2", "--out"])
        .arg(tmp.path().join("o"))
        .assert()
        .code(2);
    assert!(stderr_of(&a).contains("`runs`"), "{}", stderr_of(&a));
}

/// `--trace-run P:R` traces exactly that run (whatever --trace says), and
/// its traced values are those of the untraced run's row.
#[test]
fn trace_run_replays_exactly_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    bin()
        .args([
            "run",
            "experiments/thesis-3.3.1-disturbance-sweep.json",
            "--runs",
            "5",
            "--trace-run",
            "2:3",
            "--trace-run",
            "0:4",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let mut traced: Vec<String> = std::fs::read_dir(out.join("traces"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|f| f.ends_with("-tf.csv"))
        .collect();
    traced.sort();
    assert_eq!(traced, ["point0-run4-tf.csv", "point2-run3-tf.csv"]);
    for bad in ["3", "9:0", "0:5", "a:b"] {
        let a = bin()
            .args([
                "run",
                "experiments/thesis-3.3.1-disturbance-sweep.json",
                "--runs",
                "5",
                "--trace-run",
                bad,
                "--out",
            ])
            .arg(tmp.path().join("bad"))
            .assert()
            .code(2);
        assert!(
            stderr_of(&a).contains("--trace-run"),
            "{bad}: {}",
            stderr_of(&a)
        );
    }
}

/// `validate --print` prints the composed document with every default
/// filled in, and a run's experiment.json holds that same document.
#[test]
fn validate_print_is_the_resolved_document_of_the_run() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.1.2-central.json";
    let a = bin().args(["validate", exp, "--print"]).assert().success();
    let printed: Value = serde_json::from_slice(&a.get_output().stdout).unwrap();
    // Defaults of SPEC §3: T_min = Δu/2, T_freeze = T_min, t_max = t0 + 3(tf0 − t0).
    assert_eq!(printed["protocol"]["t_min"], json!(0.2));
    assert_eq!(printed["protocol"]["t_freeze"], json!(0.2));
    assert_eq!(printed["protocol"]["t_max"], json!(60.0));
    // Model files are composed in.
    assert_eq!(printed["network"]["topology"], json!("central-unit"));
    let out = tmp.path().join("o");
    bin()
        .args(["run", exp, "--runs", "2", "--out"])
        .arg(&out)
        .assert()
        .success();
    let record = json_file(&out.join("experiment.json"));
    let mut expect = printed.clone();
    expect["runs"] = json!(2);
    assert_eq!(record["document"], expect);
}
