//! The network: links with delay and loss models, fusion tables, topologies.
//!
//! * [`delay`] — delay models (SPEC §7).
//! * [`loss`] — Bernoulli and Gilbert–Elliott loss.
//! * [`fusion`] — fusion tables and rules (SPEC §4).
//! * [`topology`] — who sends to whom and who fuses: all-to-all, central unit.
//!
//! A message is classified when it is sent (lost, late, delivered); only
//! delivered messages are scheduled. The network owns its random stream and
//! its counters; it never touches agent state except through the
//! [`topology::Fleet`] interface.

pub mod delay;
pub mod fusion;
pub mod loss;
pub mod topology;

use crate::kernel::{Dest, Streams};
use crate::time::Time;
use delay::DelayModel;
use loss::LossModel;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Which topology.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TopologyKind {
    /// No communication at all (no rounds).
    None,
    /// Every agent sends to every other (thesis §3.1.2, second part).
    #[default]
    AllToAll,
    /// Agents send to a central unit, which broadcasts its fused t_f.
    CentralUnit,
}

/// When the central unit decides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Decision {
    /// After each accepted arrival (matches the thesis figures).
    #[default]
    OnArrival,
    /// Once per round, at t_k + h_max or when all messages have arrived.
    Deadline,
}

/// The network model (a `models/network/*.json` file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Topology, default `all-to-all`.
    #[serde(default)]
    pub topology: TopologyKind,
    /// Per-message delay, default `none`.
    #[serde(default)]
    pub delay: DelayModel,
    /// Per-message loss, default Bernoulli 0.
    #[serde(default)]
    pub loss: LossModel,
    /// Timeout h_max (s), 0 < h_max ≤ Δc; default Δc.
    #[serde(default)]
    pub h_max: Option<f64>,
    /// Central-unit decision mode, default `on-arrival`.
    #[serde(default)]
    pub decision: Decision,
    /// Central-unit downlink delay; default instantaneous.
    #[serde(default)]
    pub downlink_delay: Option<DelayModel>,
}

impl Default for NetworkModel {
    /// The perfect network of SPEC §4 (h_max defaults to Δc).
    fn default() -> Self {
        NetworkModel {
            description: String::new(),
            topology: TopologyKind::AllToAll,
            delay: DelayModel::None,
            loss: LossModel::default(),
            h_max: None,
            decision: Decision::OnArrival,
            downlink_delay: None,
        }
    }
}

/// Message counters of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Messages sent (= delivered + late + lost).
    pub sent: u64,
    /// Accepted (delay ≤ h_max).
    pub delivered: u64,
    /// Timed out (delay > h_max).
    pub late: u64,
    /// Lost.
    pub lost: u64,
}

/// What the network offers a topology during one handler: sampling,
/// classification, counting and sending.
pub struct Net<'a> {
    /// The model.
    pub model: &'a NetworkModel,
    /// Timeout.
    pub h_max: f64,
    /// The run's network stream.
    pub rng: &'a mut ChaCha8Rng,
    /// Gilbert–Elliott link states.
    pub bad: &'a mut Vec<bool>,
    /// Counters.
    pub counters: &'a mut Counters,
    /// Outgoing messages.
    pub streams: &'a mut Streams,
    /// A deadline the handler asks for (`Some(None)`: cancel).
    pub deadline: Option<Option<Time>>,
}

impl Net<'_> {
    /// Sends a counted message on link `link` at time `t` in round `round`:
    /// one loss draw then one delay draw (always both, SPEC §4), classified
    /// as lost, late or delivered; delivered ones are queued.
    pub fn send(&mut self, t: Time, round: u32, from: usize, dest: Dest, link: usize, value: f64) {
        let mut bad = self.bad.get(link).copied().unwrap_or(false);
        let lost = self.model.loss.lost(self.rng, &mut bad);
        if let Some(b) = self.bad.get_mut(link) {
            *b = bad;
        }
        let to = match dest {
            Dest::Agent(j) => Some(j as usize),
            Dest::Unit => None,
        };
        let h = self.model.delay.sample(self.rng, round, from, to);
        self.counters.sent += 1;
        match h {
            _ if lost => self.counters.lost += 1,
            None => self.counters.lost += 1,
            Some(h) if !(h <= self.h_max) => self.counters.late += 1,
            Some(h) => {
                self.counters.delivered += 1;
                self.streams
                    .send(Time(t.0 + h), dest, from as u32, round, value);
            }
        }
    }

    /// Sends an uncounted downlink from the central unit to agent `to`.
    /// Returns `false` when the downlink is instantaneous (the caller
    /// applies it at once).
    pub fn downlink(&mut self, t: Time, round: u32, to: usize, value: f64) -> bool {
        match &self.model.downlink_delay {
            None => false,
            Some(d) => {
                let h = d.sample(self.rng, round, to, None).unwrap_or(0.0);
                self.streams.send(
                    Time(t.0 + h),
                    Dest::Agent(to as u32),
                    to as u32,
                    round,
                    value,
                );
                true
            }
        }
    }
}
