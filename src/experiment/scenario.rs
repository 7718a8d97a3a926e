//! What validation produces: a [`Batch`] (what a Monte Carlo batch needs)
//! and one [`Scenario`] per sweep point (everything one run needs; it lives
//! with the protocol that runs it, [`crate::protocol::Scenario`]).

/// The batch settings of an experiment.
#[derive(Clone, Debug, PartialEq)]
pub struct Batch {
    /// Experiment name (default output folder `results/<name>`).
    pub name: String,
    /// Experiment seed.
    pub seed: u64,
    /// Runs per point (with `stop`, the most).
    pub runs: u64,
    /// When a point may stop before `runs` (`runs.until`).
    pub stop: Option<super::runs::StopRule>,
    /// The x parameter of the sweep figures (`plot.x`; default the first
    /// sweep path).
    pub plot_x: Option<String>,
}

pub use crate::protocol::Scenario;
