//! The command-line arguments (clap).

use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;

/// Discrete-event network-and-control co-simulator for multi-agent rendezvous.
#[derive(Parser, Debug)]
#[command(name = "rendezvous", version, about)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
}

#[derive(Subcommand, Debug)]
pub(crate) enum Command {
    /// Run an experiment (Monte Carlo runs of every sweep point).
    Run(RunArgs),
    /// Check an experiment file (and --set patches) without running.
    Validate {
        /// Experiment file (JSON).
        experiment: PathBuf,
        /// Patches, as for `run`.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        set: Vec<String>,
        /// Print the composed document with every default filled in.
        #[arg(long)]
        print: bool,
    },
    /// Replay the fusion of recorded ETAs and delays; JSON on stdout.
    Fuse {
        /// Rounds file (JSON).
        rounds: PathBuf,
    },
    /// Print the JSON Schema (draft 2020-12) of experiment and model files.
    Schema,
    /// List the shipped experiments and models with their descriptions.
    List,
    /// Merge shard output folders into one result.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Merged output folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace this tool's outputs in an existing output folder.
        #[arg(long)]
        force: bool,
    },
}

/// `rendezvous run`.
#[derive(Args, Debug)]
pub(crate) struct RunArgs {
    /// Experiment file (JSON).
    pub(crate) experiment: PathBuf,
    /// Output folder [default: results/<experiment name>].
    #[arg(long)]
    pub(crate) out: Option<PathBuf>,
    /// Runs per point (overrides the file's `runs`).
    #[arg(long)]
    pub(crate) runs: Option<u64>,
    /// Experiment seed (overrides the file's `seed`).
    #[arg(long)]
    pub(crate) seed: Option<u64>,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub(crate) threads: Option<usize>,
    /// Patch the experiment at a dotted JSON path before validation
    /// (repeatable), e.g. --set network.delay.sigma=0.45.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub(crate) set: Vec<String>,
    /// Write traces and plots for the first K runs of each point.
    #[arg(long, value_name = "K", default_value_t = 0)]
    pub(crate) trace: u64,
    /// Trace exactly run R of point P (repeatable), e.g. --trace-run 3:17.
    #[arg(long = "trace-run", value_name = "P:R")]
    pub(crate) trace_run: Vec<String>,
    /// Run only the I-th of M slices of the run indices (for clusters).
    #[arg(long, value_name = "I/M")]
    pub(crate) shard: Option<String>,
    /// Replace this tool's outputs in an existing output folder.
    #[arg(long)]
    pub(crate) force: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_definition_is_consistent() {
        Cli::command().debug_assert();
    }
}
