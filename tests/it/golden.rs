//! Golden outputs: runs.csv and metrics.csv of every shipped experiment
//! (and of variants that exercise every model) must stay byte-identical.
//!
//! The cases are listed in `scripts/golden-cases.txt`; `scripts/golden.sh`
//! regenerates `tests/golden/` and may only be run for a deliberate
//! semantic change, in a commit that says so. A refactor keeps this green.

use crate::common::root;
use crate::montecarlo::bin;

struct Case {
    name: String,
    file: String,
    runs: String,
    sets: Vec<String>,
}

fn cases() -> Vec<Case> {
    let text = std::fs::read_to_string(root().join("scripts/golden-cases.txt")).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            let mut w = l.split_whitespace();
            let name = w.next().unwrap().to_string();
            let file = w.next().unwrap().to_string();
            let runs = w.next().unwrap().to_string();
            let sets = w.filter(|a| *a != "--set").map(String::from).collect();
            Case {
                name,
                file,
                runs,
                sets,
            }
        })
        .collect()
}

#[test]
fn outputs_equal_the_recorded_golden_files_byte_for_byte() {
    let cases = cases();
    assert!(cases.len() >= 20, "golden case list too short");
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for c in &cases {
        let out = tmp.path().join(&c.name);
        let mut cmd = bin();
        cmd.args([
            "run",
            &c.file,
            "--runs",
            &c.runs,
            "--seed",
            "7",
            "--threads",
            "2",
        ])
        .arg("--out")
        .arg(&out);
        for s in &c.sets {
            cmd.args(["--set", s]);
        }
        cmd.assert().success();
        for f in ["runs.csv", "metrics.csv"] {
            let want = std::fs::read(root().join("tests/golden").join(&c.name).join(f)).unwrap();
            let got = std::fs::read(out.join(f)).unwrap();
            if want != got {
                let line = want
                    .split(|b| *b == b'\n')
                    .zip(got.split(|b| *b == b'\n'))
                    .position(|(a, b)| a != b)
                    .map_or(0, |i| i + 1);
                failures.push(format!("{}/{f} differs from line {line}", c.name));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "golden outputs changed:\n{}",
        failures.join("\n")
    );
}
