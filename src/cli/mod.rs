//! The `rendezvous` command line (SPEC §10): arguments ([`args`]), `run`,
//! `validate`, `fuse` and `merge`. The only place that uses clap, anyhow,
//! indicatif and ctrlc.
//!
//! Exit status: 0 success; 2 invalid input (one message naming the file and
//! JSON path, or the flag; nothing written); 130 interrupted (partial,
//! complete outputs); 1 any other failure.

mod args;
mod merge;
mod run;

use anyhow::Result;
use args::{Cli, Command};
use clap::Parser;
use rendezvous::experiment::{Document, InputError, parse_value};
use serde_json::json;
use std::path::Path;
use std::process::ExitCode;

/// The command line's name in error messages.
pub(crate) const CLI: &str = "command line";

/// Bad input that is not in a file: a flag, an output folder (exit 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct Usage(pub String);

/// An error at a flag, in the shape of [`InputError`].
pub(crate) fn flag(flag: &str, msg: impl std::fmt::Display) -> anyhow::Error {
    Usage(format!("{CLI}: {flag}: {msg}")).into()
}

/// Entry point for the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(code) => code,
        Err(e) if e.is::<InputError>() || e.is::<Usage>() => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// Loads an experiment and applies `--set`, `--runs` and `--seed`.
pub(crate) fn load(
    experiment: &Path,
    set: &[String],
    runs: Option<u64>,
    seed: Option<u64>,
) -> Result<Document> {
    let mut doc = Document::load(experiment)?;
    for s in set {
        let Some((path, value)) = s.split_once('=') else {
            return Err(flag(
                &format!("--set {s}"),
                "expected PATH=VALUE, e.g. --set protocol.tf0=20",
            ));
        };
        let origin = format!("{CLI} (--set {s})");
        doc.check_not_swept(path.trim(), &origin)?;
        doc.patch(path.trim(), parse_value(value.trim()), &origin)?;
    }
    // The file's own batch settings must be valid even when flags replace them.
    doc.batch()?;
    if let Some(r) = runs {
        if r == 0 {
            return Err(flag("--runs", "expected at least 1"));
        }
        doc.patch("runs", json!(r), CLI)?;
    }
    if let Some(s) = seed {
        doc.patch("seed", json!(s), CLI)?;
    }
    Ok(doc)
}

fn dispatch(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Validate {
            experiment,
            set,
            print,
        } => {
            let doc = load(&experiment, &set, None, None)?;
            let batch = doc.batch()?;
            let points = doc.points()?;
            if print {
                println!("{}", serde_json::to_string_pretty(&doc.resolved(&points)?)?);
                return Ok(ExitCode::SUCCESS);
            }
            let sc = &points[0].scenario;
            println!(
                "{}: valid — {} point(s) × {} run(s), {} agent(s), n = {}, D = {}",
                experiment.display(),
                points.len(),
                batch.runs,
                sc.agents(),
                sc.order.unwrap_or(0),
                sc.axes()
            );
            Ok(ExitCode::SUCCESS)
        }
        Command::Fuse { rounds } => {
            let shown = rounds.display().to_string();
            let text = std::fs::read_to_string(&rounds)
                .map_err(|e| InputError::new(&shown, "", format!("cannot read file: {e}")))?;
            let input = rendezvous::protocol::fuse::parse(&text, &shown)?;
            let out = rendezvous::protocol::fuse::replay(&input);
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run::run(args),
        Command::Merge { dirs, out, force } => merge::merge(&dirs, &out, force),
    }
}
