//! Golden outputs: runs.csv and metrics.csv of every shipped experiment
//! (and of variants that exercise every model) must stay byte-identical,
//! column by column: every recorded column is present under its name with
//! the same text in every row, in the same row order. A column added since
//! the recording (a new metric) does not fail the comparison, so adding
//! one does not churn every golden file; removing or changing one does.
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
            if let Err(e) = same_columns(&want, &got) {
                failures.push(format!("{}/{f}: {e}", c.name));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "golden outputs changed:\n{}",
        failures.join("\n")
    );
}

/// Whether every column of the CSV `want` is in `got` under its name with
/// byte-identical cells, row for row (`got` may have more columns).
fn same_columns(want: &[u8], got: &[u8]) -> Result<(), String> {
    fn table(bytes: &[u8]) -> Result<(Vec<String>, Vec<csv::StringRecord>), String> {
        let mut r = csv::ReaderBuilder::new().from_reader(bytes);
        let header = r.headers().map_err(|e| e.to_string())?;
        let names = header.iter().map(String::from).collect();
        let rows = r
            .records()
            .collect::<Result<_, _>>()
            .map_err(|e| e.to_string())?;
        Ok((names, rows))
    }
    let (wnames, wrows) = table(want)?;
    let (gnames, grows) = table(got)?;
    if wrows.len() != grows.len() {
        return Err(format!("{} rows, {} recorded", grows.len(), wrows.len()));
    }
    for (wi, name) in wnames.iter().enumerate() {
        let Some(gi) = gnames.iter().position(|g| g == name) else {
            return Err(format!("column `{name}` is gone"));
        };
        if let Some(row) = (0..wrows.len()).find(|&r| wrows[r].get(wi) != grows[r].get(gi)) {
            return Err(format!(
                "column `{name}` differs from data row {} ({:?} recorded, {:?} now)",
                row + 1,
                wrows[row].get(wi).unwrap_or(""),
                grows[row].get(gi).unwrap_or("")
            ));
        }
    }
    Ok(())
}

/// The comparison fails on a changed cell, a lost column and a lost row, and
/// allows a new column.
#[test]
fn golden_files_compare_by_column_name() {
    let want = b"run,energy\n0,1.5\n1,2.5\n";
    assert_eq!(
        same_columns(want, b"run,new,energy\n0,x,1.5\n1,y,2.5\n"),
        Ok(())
    );
    assert!(
        same_columns(want, b"run,energy\n0,1.5\n1,2.50\n")
            .unwrap_err()
            .contains("`energy`")
    );
    assert!(
        same_columns(want, b"run\n0\n1\n")
            .unwrap_err()
            .contains("gone")
    );
    assert!(
        same_columns(want, b"run,energy\n0,1.5\n")
            .unwrap_err()
            .contains("rows")
    );
}
