//! Trace recording for `--trace K`: time series of every agent's state and
//! input on a uniform grid plus at every event, the per-round ETA / t_f log
//! and every change of t_f.

use super::Observer;
use crate::network::{Msg, NodeId};
use crate::plant::{Factors, Plant};
use crate::protocol::Scenario;
use crate::protocol::agent::Agent;

/// One sample of one agent's axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time.
    pub t: f64,
    /// Agent index.
    pub agent: usize,
    /// Axis index.
    pub axis: usize,
    /// Position.
    pub p: f64,
    /// Velocity (for a single integrator: the input).
    pub v: f64,
    /// Acceleration (double integrator: the input; single: its derivative).
    pub a: f64,
    /// Applied input at t (after the event).
    pub u: f64,
    /// Agent's t_f.
    pub tf: f64,
}

/// One agent's turn in a round.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundEntry {
    /// Round k.
    pub round: u32,
    /// Instant t_k.
    pub t: f64,
    /// Agent.
    pub agent: usize,
    /// ETA sent (None: did not send — arrived or frozen).
    pub eta: Option<f64>,
    /// t_f after the round's own processing.
    pub tf: f64,
}

/// A change of t_f.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TfChange {
    /// When.
    pub t: f64,
    /// Agent.
    pub agent: usize,
    /// Before.
    pub old: f64,
    /// After.
    pub new: f64,
    /// The proposal was clamped to t + T_min.
    pub clamped: bool,
}

/// Largest fleet a trace records (`--trace`, and the sweep overlay
/// figure): every agent is sampled at every event.
pub const MAX_TRACED_AGENTS: usize = 100;

/// A finished traced run as the batch hands it to the exporters: what the
/// [`Recorder`] saw, and each agent as the run left it (its arrival,
/// spending and t_f counts) with its miss distance.
#[derive(Clone, Debug)]
pub struct Trace {
    /// The recorded series.
    pub records: Recorder,
    /// The agents after the run.
    pub agents: Vec<Agent>,
    /// Each agent's miss distance (metrics.md's per-agent metrics).
    pub miss: Vec<f64>,
}

/// A message as it reached its receiver.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MessageEntry {
    /// Arrival.
    pub t: f64,
    /// Last hop's sender, receiver, and the node whose value it carries.
    pub from: NodeId,
    pub to: NodeId,
    pub origin: NodeId,
    /// The origin's round and send time.
    pub round: u32,
    pub sent: f64,
    /// Later than its receiver's timeout (kept by a protocol variant).
    pub late: bool,
    /// Hops travelled.
    pub hops: u8,
}

/// A traced run's records.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    /// State samples, in time order.
    pub samples: Vec<Sample>,
    /// Per-round log.
    pub rounds: Vec<RoundEntry>,
    /// t_f changes.
    pub changes: Vec<TfChange>,
    /// Disturbance factors drawn: (agent, control index, 1 + w per axis).
    pub draws: Vec<(usize, u64, Factors)>,
    /// Every message that reached its receiver, in arrival order.
    pub messages: Vec<MessageEntry>,
    pending_eta: Vec<Option<f64>>,
    last_t: Option<f64>,
    /// Row groups already recorded at `last_t` (1: before its events, 2: after).
    groups_at_last: usize,
}

impl Observer for Recorder {
    fn clear(&mut self) {
        self.samples.clear();
        self.rounds.clear();
        self.changes.clear();
        self.draws.clear();
        self.messages.clear();
        self.pending_eta.clear();
        self.last_t = None;
        self.groups_at_last = 0;
    }

    fn is_new_time(&self, t: f64) -> bool {
        self.last_t != Some(t)
    }

    fn message(&mut self, m: &Msg) {
        self.messages.push(MessageEntry {
            t: m.time.0,
            from: m.sender,
            to: m.to,
            origin: m.origin,
            round: m.round,
            sent: m.sent_at.0,
            late: m.late,
            hops: m.hops,
        });
    }

    /// Samples every agent at `t`. At an event time the first call records
    /// the state just before the time's events (the input's left limit) and
    /// later calls keep only the latest state after them, so input jumps
    /// show as vertical steps.
    fn sample(&mut self, sc: &Scenario, agents: &[Agent], t: f64) {
        let d = sc.axes();
        if self.last_t == Some(t) {
            if self.groups_at_last >= 2 {
                let keep = self.samples.len() - agents.len() * d;
                self.samples.truncate(keep);
            } else {
                self.groups_at_last += 1;
            }
        } else {
            self.groups_at_last = 1;
        }
        self.last_t = Some(t);
        for (i, a) in agents.iter().enumerate() {
            let plant = sc.plant(i);
            let x = a.state_at(plant, t);
            let applied = a.applied(plant);
            for ax in 0..d {
                let tau = (t - a.seg_start).max(0.0);
                let u = plant.input(&applied, ax, tau);
                let [p, v, acc] = plant.kinematics(&x, &applied, ax, tau);
                self.samples.push(Sample {
                    t,
                    agent: i,
                    axis: ax,
                    p,
                    v,
                    a: acc,
                    u,
                    tf: a.tf,
                });
            }
        }
    }

    fn eta(&mut self, agent: usize, eta: f64) {
        if self.pending_eta.len() <= agent {
            self.pending_eta.resize(agent + 1, None);
        }
        self.pending_eta[agent] = Some(eta);
    }

    fn round_done(&mut self, k: u32, t: f64, agents: &[Agent]) {
        for (i, a) in agents.iter().enumerate() {
            let eta = self.pending_eta.get_mut(i).and_then(Option::take);
            self.rounds.push(RoundEntry {
                round: k,
                t,
                agent: i,
                eta,
                tf: a.tf,
            });
        }
    }

    fn tf_change(&mut self, t: f64, agent: usize, old: f64, new: f64, clamped: bool) {
        self.changes.push(TfChange {
            t,
            agent,
            old,
            new,
            clamped,
        });
    }

    fn draw(&mut self, agent: usize, j: u64, factors: Factors) {
        self.draws.push((agent, j, factors));
    }
}
