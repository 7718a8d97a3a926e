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
