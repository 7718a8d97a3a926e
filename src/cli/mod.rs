//! The `rendezvous` command line: arguments (`args`), `run`, `validate`,
//! `fuse`, `merge`, `schema` and `list`, for the built-in models
//! ([`main`]) or with a program's own ([`main_with`]). The only place that uses clap, anyhow,
//! indicatif and signal-hook.
//!
//! Exit status: 0 success; 2 invalid input (one message naming the file and
//! JSON path, or the flag; nothing written); 130 interrupted (partial,
//! complete outputs); 1 any other failure.

mod args;
mod merge;
mod run;

use crate::app::{self, Patch};
use crate::experiment::{Document, InputError, parse_value};

use crate::registry::Registry;
use anyhow::Result;
use args::{Cli, Command};
use clap::Parser;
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

/// The command line with the built-in models: the `rendezvous` binary.
pub fn main() -> ExitCode {
    main_with(Registry::default())
}

/// The command line with the built-in models and `registry`'s: the entry
/// point of a program that adds models of its own (docs/EXTENDING.md).
/// Every subcommand, flag, output and exit status is the `rendezvous`
/// binary's.
pub fn main_with(registry: Registry) -> ExitCode {
    if registry.install().is_err() {
        eprintln!("error: a model registry was installed already in this process");
        return ExitCode::from(1);
    }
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
    let doc = Document::load(experiment)?;
    let mut patches = Vec::with_capacity(set.len());
    for s in set {
        let Some((path, value)) = s.split_once('=') else {
            return Err(flag(
                &format!("--set {s}"),
                "expected PATH=VALUE, e.g. --set protocol.tf0=20",
            ));
        };
        patches.push(Patch {
            path: path.trim().into(),
            value: parse_value(value.trim()),
            origin: format!("{CLI} (--set {s})"),
        });
    }
    app::load(doc, &patches, runs, seed, CLI).map_err(run::app_error)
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
            app::rule_fits(&doc, &batch, points.len())?;
            for w in app::warnings(&points) {
                eprintln!("{w}");
            }
            if print {
                return print_out(&serde_json::to_string_pretty(&doc.resolved(&points)?)?);
            }
            let sc = &points[0].scenario;
            let plant = match sc.order {
                Some(n) => format!("chains of order n = {n}"),
                None => {
                    let mut kinds: Vec<String> =
                        (0..sc.agents()).map(|i| sc.plant(i).describe()).collect();
                    kinds.dedup();
                    kinds.join(" / ")
                }
            };
            print_out(&format!(
                "{}: valid — {} point(s) × {}{} run(s), {} agent(s), {plant}, D = {}",
                experiment.display(),
                points.len(),
                if batch.stop.is_some() { "at most " } else { "" },
                batch.runs,
                sc.agents(),
                sc.axes()
            ))
        }
        Command::Fuse { rounds } => {
            let input = crate::protocol::fuse::read(&rounds)?;
            let out = crate::protocol::fuse::replay(&input);
            print_out(&serde_json::to_string_pretty(&out)?)
        }
        Command::Schema => {
            let schema = crate::experiment::schema::experiment_schema();
            print_out(&serde_json::to_string_pretty(&schema)?)
        }
        Command::List => list(),
        Command::Run(args) => run::run(args),
        Command::Merge { dirs, out, force } => merge::merge(&dirs, &out, force),
    }
}

/// `rendezvous list`: the shipped experiments and models (from the working
/// directory's experiments/ and models/, else the source tree's) with
/// their descriptions.
fn list() -> Result<ExitCode> {
    let here = std::path::Path::new(".");
    let root = if here.join("experiments").is_dir() {
        here.to_path_buf()
    } else {
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
    };
    fn files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        let mut entries: Vec<_> = rd.filter_map(|e| e.ok().map(|e| e.path())).collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                files(&p, out);
            } else if p.extension().is_some_and(|e| e == "json") {
                out.push(p);
            }
        }
    }
    let mut text = String::new();
    for section in ["experiments", "models"] {
        let mut found = Vec::new();
        files(&root.join(section), &mut found);
        text.push_str(&format!("{section}:\n"));
        for p in found {
            let raw = std::fs::read_to_string(&p).unwrap_or_default();
            let v: serde_json::Value = serde_json::from_str(&raw).unwrap_or_default();
            let desc = v.get("description").and_then(|d| d.as_str()).unwrap_or("");
            let shown = p.strip_prefix(&root).unwrap_or(&p).display().to_string();
            text.push_str(&format!("  {shown:<58} {desc}\n"));
        }
    }
    print_out(text.trim_end())
}

/// Prints `text` and a newline to stdout; a closed pipe (`| head`) is not
/// an error.
pub(crate) fn print_out(text: &str) -> Result<ExitCode> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(ExitCode::SUCCESS),
    }
}
