//! The documented cluster workflow: the example script's shards, run as
//! separate processes and merged, equal one unsharded run.

use crate::common::root;
use crate::montecarlo::{assert_same_results, bin};
use std::process::Command;

#[test]
fn sharded_script_merges_into_the_unsharded_result() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.3.1-disturbance-sweep.json";
    bin()
        .args(["run", exp, "--runs", "30", "--out"])
        .arg(tmp.path().join("full"))
        .assert()
        .success();
    let status = Command::new("bash")
        .current_dir(root())
        .env("RENDEZVOUS", assert_cmd::cargo::cargo_bin("rendezvous"))
        .arg("scripts/sharded-run.sh")
        .arg(exp)
        .arg("3")
        .arg(tmp.path().join("sharded"))
        .args(["--runs", "30", "--threads", "1"])
        .status()
        .unwrap();
    assert!(status.success());
    assert_same_results(&tmp.path().join("full"), &tmp.path().join("sharded/merged"));
}

fn script(name: &str) -> Command {
    let mut c = Command::new("bash");
    c.current_dir(root())
        .env("RENDEZVOUS", assert_cmd::cargo::cargo_bin("rendezvous"))
        .arg(format!("scripts/{name}"));
    c
}

/// The Slurm array script computes shard I/M from the task index and the
/// M argument (a rerun of task 2 alone is still shard 2/3), forwards extra
/// flags, and refuses a task index outside 1..M.
#[test]
fn slurm_array_task_runs_its_own_shard() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.3.1-disturbance-sweep.json";
    let out = tmp.path().join("o");
    let status = script("slurm-array.sbatch")
        .env("SLURM_ARRAY_TASK_ID", "2")
        .arg(exp)
        .arg(&out)
        .args(["3", "--runs", "30", "--set", "protocol.tf0=12"])
        .status()
        .unwrap();
    assert!(status.success());
    let rec: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("shard-2/experiment.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(rec["shard"], serde_json::json!([2, 3]));
    assert_eq!(rec["document"]["protocol"]["tf0"].as_f64(), Some(12.0));
    let runs = std::fs::read_to_string(out.join("shard-2/runs.csv")).unwrap();
    assert_eq!(runs.lines().count(), 1 + 6 * 10);
    for bad in ["0", "4"] {
        let status = script("slurm-array.sbatch")
            .env("SLURM_ARRAY_TASK_ID", bad)
            .arg(exp)
            .arg(&out)
            .arg("3")
            .status()
            .unwrap();
        assert_eq!(status.code(), Some(2), "task {bad}");
    }
}

/// `sharded-run.sh … --force` reruns into the same folder (the merge gets
/// --force too); the merged result carries the shards' traces and per-run
/// figures; logs live outside the merged shard-* folders.
#[test]
fn sharded_rerun_with_force_keeps_traces_of_every_shard() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.1.1.json";
    let out = tmp.path().join("s");
    for _ in 0..2 {
        let status = script("sharded-run.sh")
            .arg(exp)
            .arg("3")
            .arg(&out)
            .args([
                "--runs",
                "30",
                "--threads",
                "1",
                "--trace-run",
                "0:25",
                "--force",
            ])
            .status()
            .unwrap();
        assert!(status.success());
    }
    assert!(out.join("logs/shard-3.log").exists());
    let merged = out.join("merged");
    assert!(merged.join("traces/point0-run25-tf.csv").exists());
    assert!(std::fs::read_dir(merged.join("plots")).unwrap().any(|e| {
        e.unwrap()
            .file_name()
            .to_string_lossy()
            .starts_with("point0-run25")
    }));
}

/// merge refuses shards of different experiments and names the field.
#[test]
fn merge_mismatch_names_the_differing_field() {
    let tmp = tempfile::tempdir().unwrap();
    let exp = "experiments/thesis-3.1.1.json";
    for (i, tf0) in [(1, "20"), (2, "21")] {
        bin()
            .args(["run", exp, "--runs", "10", "--shard", &format!("{i}/2")])
            .args(["--set", &format!("protocol.tf0={tf0}"), "--out"])
            .arg(tmp.path().join(format!("shard-{i}")))
            .assert()
            .success();
    }
    let a = bin()
        .arg("merge")
        .arg(tmp.path().join("shard-1"))
        .arg(tmp.path().join("shard-2"))
        .arg("--out")
        .arg(tmp.path().join("m"))
        .assert()
        .code(2);
    let err = String::from_utf8_lossy(&a.get_output().stderr).to_string();
    assert!(err.contains("protocol.tf0"), "{err}");
    assert!(!tmp.path().join("m").exists());
}
