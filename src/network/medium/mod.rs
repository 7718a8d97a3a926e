//! Network media (protocol.md "Topologies"), the `medium` of a network
//! model: how long a message waits for the channel before its sampled
//! delay starts. One file per medium, each implementing [`Medium`] and
//! owning its run state; [`MediumModel`] is the registry.
//!
//! | model | file | wait |
//! |---|---|---|
//! | `ideal` (default) | [`ideal`] | none: every message travels independently |
//! | `shared` | [`shared`] | one channel for the whole network, one message at a time for 1/R s each, in send order |
//! | `tdma` | [`tdma`] | a frame of N slots of `slot` s from t0: an agent's messages leave at the start of its own next slot |
//!
//! The wait is part of the delay the timeout sees. Only counted sends use
//! the medium (a central unit's downlinks do not).

use crate::input::tagged::tagged_models;
use crate::input::{Check, InputError};

/// The network a medium's parameters are checked against.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Senders {
    /// Agents (senders).
    pub agents: usize,
    /// The communication period Δc (s; infinite without rounds).
    pub comm_period: f64,
}

/// A medium with its per-run state. A medium is `Clone` (and `Send +
/// Sync`): each worker clones the scenario's and mutates its copy, which
/// [`reset`](Medium::reset) prepares for every run.
pub trait Medium: CopyMedium {
    /// Prepares a run of `agents` agents starting at `t0` (s): the channel
    /// is free.
    fn reset(&mut self, agents: usize, t0: f64);
    /// How long a message that agent `from` sends at `t` waits for the
    /// channel before its sampled delay starts (≥ 0; exactly 0 for a
    /// message that does not wait). Called once per counted send, in send
    /// order, lost messages included.
    fn wait(&mut self, t: f64, from: usize) -> f64;
    /// Checks the parameters for `fleet`; `path` is the model's JSON path.
    fn validate(&self, c: &Check, path: &str, senders: &Senders) -> Result<(), InputError>;
}

crate::input::registered::fresh_copies! {
    /// A medium's copy behind the trait object.
    CopyMedium for Medium
}

tagged_models! {
    /// A medium (the `medium` of a network model).
    pub open owned enum MediumModel: Medium {
        /// Independent delays (no channel).
        Ideal(ideal::Ideal) = "ideal",
        /// One channel shared by every sender.
        Shared(shared::Shared) = "shared",
        /// Time-division multiple access.
        Tdma(tdma::Tdma) = "tdma",
    }
}

impl MediumModel {
    /// [`Medium::wait`] from the model's own arm (a direct call).
    #[inline(always)]
    pub fn wait(&mut self, t: f64, from: usize) -> f64 {
        self.with_mut(|m| m.wait(t, from))
    }

    /// Whether this is the ideal medium (no channel).
    pub fn is_ideal(&self) -> bool {
        matches!(self, MediumModel::Ideal(_))
    }
}

impl Default for MediumModel {
    fn default() -> Self {
        MediumModel::Ideal(ideal::Ideal {})
    }
}
