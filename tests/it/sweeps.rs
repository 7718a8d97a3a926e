//! Sweeps and batches from the command line (the README's "Outputs"): axis order,
//! paired axes, labels, seed policies, what cannot be swept or patched, the
//! per-invocation run limit, traced runs and the resolved document.

use crate::common::{read_json, relocatable};
use crate::montecarlo::bin;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

/// thesis-3.1.1 with `edit` applied, written into `dir` (model paths made
/// absolute).
fn experiment(dir: &Path, name: &str, edit: impl FnOnce(&mut Value)) -> PathBuf {
    let mut doc = relocatable("experiments/thesis-3.1.1.json");
    doc["runs"] = json!(4);
    edit(&mut doc);
    let file = dir.join(format!("{name}.json"));
    std::fs::write(&file, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
    file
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
    let s = read_json(&out.join("summary.json"));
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
    let doc = read_json(&out.join("experiment.json"));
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
    // Defaults of protocol.md "The events of a run": T_min = Δu/2, T_freeze = T_min, t_max = t0 + 3(tf0 − t0).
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
    let record = read_json(&out.join("experiment.json"));
    let mut expect = printed.clone();
    expect["runs"] = json!(2);
    assert_eq!(record["document"], expect);
}

/// The texts of an SVG and its width.
fn svg_texts(path: &Path) -> (f64, Vec<(f64, f64, String)>) {
    let svg = std::fs::read_to_string(path).unwrap();
    let attr = |s: &str, name: &str| -> f64 {
        let k = s.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
        s[k..k + s[k..].find('"').unwrap()].parse().unwrap()
    };
    let width = attr(&svg, "width");
    let texts = svg
        .split("<text")
        .skip(1)
        .map(|t| {
            let body = t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].trim();
            (attr(t, "x"), attr(t, "y"), body.to_string())
        })
        .collect();
    (width, texts)
}

/// the README's figures (issue 11 item 6): one line per level of the other
/// path, a categorical axis for text values (`plot.x`), a heatmap for two
/// numeric paths, per-point ECDFs, legends beside the data.
#[test]
fn sweep_figures_draw_levels_categories_heatmaps_and_ecdfs() {
    let tmp = tempfile::tempdir().unwrap();
    let base = relocatable("experiments/central-downlink-delay.json");
    let write = |name: &str, edit: &dyn Fn(&mut Value)| {
        let mut d = base.clone();
        d["runs"] = json!(20);
        edit(&mut d);
        let f = tmp.path().join(format!("{name}.json"));
        std::fs::write(&f, d.to_string()).unwrap();
        let out = tmp.path().join(name);
        bin()
            .arg("run")
            .arg(&f)
            .arg("--out")
            .arg(&out)
            .assert()
            .success();
        out.join("plots")
    };
    // Default x = the first path (numeric); one line per decision mode.
    let plots = write("lines", &|_| {});
    let (width, texts) = svg_texts(&plots.join("sweep-success.svg"));
    for level in ["decision=on-arrival", "decision=deadline"] {
        let (x, _, _) = texts
            .iter()
            .find(|t| t.2 == level)
            .unwrap_or_else(|| panic!("{level}"));
        assert!(
            *x > 900.0 && *x < width,
            "legend entry {level} at x = {x} (data ends at 900)"
        );
    }
    assert!(texts.iter().any(|t| t.2 == "network.downlink_delay.mean"));
    assert!(
        !plots.join("sweep-heatmap.svg").exists(),
        "a text-valued path: no heatmap"
    );
    assert!(plots.join("sweep-ecdf.svg").exists());
    // plot.x = the text-valued path: categories under the axis, in sweep order.
    let plots = write("cats", &|d| d["plot"] = json!({"x": "network.decision"}));
    let (_, texts) = svg_texts(&plots.join("sweep-success.svg"));
    let on = texts.iter().find(|t| t.2 == "on-arrival").unwrap();
    let dl = texts.iter().find(|t| t.2 == "deadline").unwrap();
    assert!(on.0 < dl.0 && (on.1 - dl.1).abs() < 1e-9);
    assert!(texts.iter().any(|t| t.2 == "downlink_delay.mean=0.1"));
    // Two numeric paths: a heatmap of the success rate.
    let plots = write(
        "heat",
        &|d| {
            d["sweep"] = json!({"network.downlink_delay.mean": [0.1, 0.3], "network.delay.mean": [0.05, 0.1]})
        },
    );
    let (_, texts) = svg_texts(&plots.join("sweep-heatmap.svg"));
    assert!(texts.iter().any(|t| t.2 == "delay.mean=0.05"), "{texts:?}");
    assert!(
        texts
            .iter()
            .filter(|t| t.2.parse::<f64>().is_ok_and(|v| (0.0..=1.0).contains(&v)))
            .count()
            >= 4
    );
    // plot.x must name a swept path.
    let f = tmp.path().join("bad.json");
    let mut d = base.clone();
    d["plot"] = json!({"x": "protocol.tf0"});
    std::fs::write(&f, d.to_string()).unwrap();
    let a = bin().arg("validate").arg(&f).assert().code(2);
    assert!(stderr_of(&a).contains("`plot.x`"));
}

/// A traced 40-agent run: the legend wraps into columns and every text
/// stays inside the figure (elision beyond three columns: the plot
/// module's unit test).
#[test]
fn legends_of_large_fleets_stay_inside_the_figure() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("o");
    bin()
        .args([
            "run",
            "experiments/scale-all-to-all-10.json",
            "--set",
            "fleet.count=40",
        ])
        .args(["--runs", "1", "--trace", "1", "--out"])
        .arg(&out)
        .assert()
        .success();
    let (width, texts) = svg_texts(&out.join("plots/point0-run0-inputs.svg"));
    let legend: Vec<_> = texts
        .iter()
        .filter(|t| t.2.starts_with("vehicle "))
        .collect();
    assert_eq!(legend.len(), 40);
    let columns: std::collections::BTreeSet<i64> = legend.iter().map(|t| t.0 as i64).collect();
    assert_eq!(columns.len(), 2);
    for t in &texts {
        assert!(
            t.0 >= 0.0 && t.0 < width && t.1 >= 0.0 && t.1 < 560.0,
            "{t:?} outside {width}"
        );
    }
}
