//! Central unit (thesis §3.1.2, first part): agents send their ETAs to a
//! unit that keeps one table (no own entry) and broadcasts its fused t_f.
//!
//! Decision `on-arrival` re-fuses after each accepted arrival; `deadline`
//! decides once per round at t_k + h_max, or as soon as every message sent
//! to it this round has arrived. Downlinks are uncounted, go only to agents
//! en route, and are instantaneous unless a downlink delay model is given.
//! Each decision carries a sequence number (1, 2, … per run): an agent
//! applies a downlink only when it is newer than the last decision it
//! applied, so a delayed older decision cannot undo a newer one (counted in
//! `downlinks_stale`). An optional downlink loss model draws after the
//! downlink's delay (`downlinks_lost`).

use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::input::InputError;
use crate::input::Check;
use crate::network::delay::{DelayModel, Link, LinkShape};
use crate::network::loss::LossModel;
use super::NetworkModel;
use crate::network::{Msg, Net, Node, NodeId, Out};
use crate::topology::delayed::{EtaRates, Inbox, Receipt, fallback_reset};
use crate::time::tf_tolerance;
use crate::time::Time;
use serde::{Deserialize, Serialize};
use crate::metric::metric_group;
use crate::network::Counters;
use super::TopologyKind;

/// The unit's node id.
pub const UNIT: NodeId = NodeId::of_infra(0);
/// Its deadline timer (decision `deadline`).
const DEADLINE: u32 = 0;
/// Its commit timer (protocol.md "Protocol variants" commit delay).
const COMMIT: u32 = 1;
/// Its timeout timer (predicted missing entries under on-arrival decisions).
const TIMEOUT: u32 = 2;

/// When the central unit decides.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Decision {
    /// After each accepted arrival (matches the thesis figures).
    #[default]
    OnArrival,
    /// Once per round, at t_k + h_max or when all messages have arrived.
    Deadline,
}

/// Central-unit state.
#[derive(Clone, Debug)]
pub struct CentralUnit {
    setup: Setup,
    deadline_mode: bool,
    downlink: Option<DelayModel>,
    downlink_loss: Option<LossModel>,
    /// Number of the last decision sent (1, 2, … per run).
    seq: u32,
    /// Per agent, the number of the last decision it applied.
    applied: Vec<u32>,
    inbox: Inbox,
    rates: EtaRates,
    tf: f64,
    round: u32,
    sent: usize,
    arrived: usize,
    decided: bool,
    /// (time, fused t_f) of every decision that changed t_f (for tests and traces).
    pub decisions: Vec<(f64, f64)>,
}

impl CentralUnit {
    /// The unit's current t_f.
    pub fn tf(&self) -> f64 {
        self.tf
    }

    fn decide<F: Fleet>(&mut self, t: Time, fleet: &mut F, net: &mut Net) {
        self.decided = true;
        let fused = self.inbox.table.fused();
        if (fused - self.tf).abs() <= tf_tolerance(self.tf) {
            return;
        }
        self.tf = fused;
        self.seq += 1;
        self.decisions.push((t.0, fused));
        for i in 0..fleet.len() {
            if fleet.en_route(i) {
                self.downlink(t, i, fused, fleet, net);
            }
        }
    }

    /// Sends decision `self.seq` to agent `to`: a delay draw (when the
    /// downlink is delayed), then a loss draw (when it is lossy); an
    /// instantaneous downlink is applied at once.
    fn downlink<F: Fleet>(&mut self, t: Time, to: usize, value: f64, fleet: &mut F, net: &mut Net) {
        let link = Link {
            round: self.round,
            from: to,
            to: None,
        };
        let h = self
            .downlink
            .as_ref()
            .map(|model| net.sample(model, link).unwrap_or(0.0));
        if let Some(loss) = &mut self.downlink_loss
            && net.lost(loss, to)
        {
            net.counters().downlinks_lost += 1;
            return;
        }
        match h {
            None => self.apply(to, self.seq, value, t, fleet, net),
            Some(h) => net.post(
                Time(t.0 + h),
                t,
                self.round,
                UNIT,
                NodeId::of_agent(to as u32),
                value,
                self.seq,
            ),
        }
    }

    /// Agent `i` receives decision `seq`: applied only when newer than the
    /// last decision it applied (an older one is stale); ignored, and not
    /// counted, when the agent is frozen or arrived.
    fn apply<F: Fleet>(&mut self, i: usize, seq: u32, value: f64, t: Time, fleet: &mut F, net: &mut Net) {
        if !fleet.listening(i, t) {
            return;
        }
        let Some(last) = self.applied.get_mut(i) else {
            return;
        };
        if seq > *last {
            *last = seq;
            fleet.propose(i, value, t);
        } else {
            net.counters().downlinks_stale += 1;
        }
    }
}

impl Topology for CentralUnit {
    const PER_LINK_DELAYS: bool = false;

    fn sends_on_delivery(&self) -> bool {
        false
    }

    fn validate(model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError> {
        reject_foreign_settings(model, c)?;
        if let Some(dl) = &model.downlink_delay {
            let shape = LinkShape {
                agents,
                matrix: false,
            };
            dl.get().validate(c, "network.downlink_delay", shape)?;
            if matches!(dl, DelayModel::Trace(_)) {
                return Err(c.err(
                    "network.downlink_delay",
                    "a trace downlink is not supported; use a random model",
                ));
            }
        }
        if let Some(loss) = &model.downlink_loss {
            loss.get().validate(c, "network.downlink_loss")?;
        }
        Ok(())
    }

    fn new(model: &NetworkModel, setup: &Setup) -> Self {
        CentralUnit {
            setup: setup.clone(),
            deadline_mode: model.decision == Some(Decision::Deadline),
            downlink: model.downlink_delay.clone(),
            downlink_loss: model.downlink_loss.clone(),
            seq: 0,
            applied: Vec::new(),
            inbox: Inbox::default(),
            rates: EtaRates::default(),
            tf: 0.0,
            round: 0,
            sent: 0,
            arrived: 0,
            decided: true,
            decisions: Vec::new(),
        }
    }

    fn links(&self, n: usize) -> usize {
        n
    }

    fn reset(&mut self, n: usize, tf0: f64) {
        let s = &self.setup;
        self.inbox.reset(n, tf0, &s.rule, &s.delayed, s.h_max);
        if s.limited {
            self.inbox.limit();
        }
        self.rates.reset(n, s.comm_period);
        self.tf = tf0;
        self.round = 0;
        self.sent = 0;
        self.arrived = 0;
        self.decided = true;
        self.decisions.clear();
        self.seq = 0;
        self.applied.clear();
        self.applied.resize(n, 0);
        if let Some(loss) = &mut self.downlink_loss {
            loss.get_mut().reset(n);
        }
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        let s = &self.setup;
        let policy = &s.delayed;
        let reset = fallback_reset(s.fallback, None, self.tf);
        self.inbox.begin_round(k, t.0, policy, s.h_max, reset);
        self.round = k;
        self.sent = 0;
        self.arrived = 0;
        let keep_late = policy.keeps_late();
        for i in 0..fleet.len() {
            if fleet.listening(i, t) {
                let eta = fleet.eta(i, k, t);
                let out = Out {
                    value: eta,
                    rho: self.rates.rate(i, eta),
                    timeout: self.inbox.timeout(),
                    keep_late,
                    observe: policy.observes_delays(),
                    earliest: fleet.earliest(i, t),
                    link_loss: 0.0,
                };
                net.send(t, k, i, UNIT, i, out);
                self.sent += 1;
            }
        }
        self.decided = false;
        if let Some(d) = policy.commit {
            // The unit decides at the common commit instant.
            net.set_timer(COMMIT, 0, Time(t.0 + d));
        } else if self.deadline_mode {
            if self.sent == 0 {
                self.decided = true;
            } else {
                // Cancelled early if every message sent this round arrives.
                net.set_timer(DEADLINE, 0, Time(t.0 + self.inbox.timeout()));
            }
        } else if policy.predict {
            net.set_timer(TIMEOUT, 0, Time(t.0 + self.inbox.timeout()));
        }
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let from = match (msg.to.node(), msg.origin.agent()) {
            (Node::Agent(i), _) => {
                return self.apply(i as usize, msg.stamp, msg.value, msg.time, fleet, net);
            }
            (Node::Infra(_), None) => return,
            (Node::Infra(_), Some(from)) => from,
        };
        let policy = self.setup.delayed;
        self.inbox.observe(&policy, msg.delay);
        match self.inbox.receive(from, msg, &policy, net.counters()) {
            Receipt::Ignored | Receipt::Waiting => {}
            // A commit delay, or on-arrival decisions: decide now.
            Receipt::Apply(_) if policy.commit.is_some() || !self.deadline_mode => {
                self.decide(msg.time, fleet, net)
            }
            // Deadline decisions: a late message is applied once its
            // round's deadline has passed; timely ones count towards the
            // early decision.
            Receipt::Apply(_) if msg.late => {
                if self.decided || msg.round < self.round {
                    self.decide(msg.time, fleet, net);
                }
            }
            Receipt::Apply(_) => {
                if msg.round == self.round && !self.decided {
                    self.arrived += 1;
                    if self.arrived == self.sent {
                        net.cancel_timer(DEADLINE);
                        self.decide(msg.time, fleet, net);
                    }
                }
            }
        }
    }

    fn timer<F: Fleet>(&mut self, _id: u32, t: Time, fleet: &mut F, net: &mut Net) {
        // The deadline (cancelled once every message of the round arrived;
        // skipped if the round is already decided), the commit instant or
        // the timeout: predictions if any, then the decision.
        if self.deadline_mode && self.decided {
            return;
        }
        let policy = self.setup.delayed;
        // (No consensus here: validation refuses it, so the t_f argument
        // is unused.)
        self.inbox.commit(&policy, f64::NAN, |s| !fleet.en_route(s));
        self.decide(t, fleet, net);
    }
}

metric_group! {
    /// The central unit's downlinks.
    pub struct CentralUnitMetrics {
        /// Downlinks ignored as older than an applied decision (central unit).
        downlinks_stale: Option<u64> = "—",
        /// Downlinks lost (central unit with `downlink_loss`).
        downlinks_lost: Option<u64> = "—",
    }
}

impl CentralUnitMetrics {
    /// Defined for the central-unit topology (lost downlinks: with a
    /// downlink loss model).
    pub fn of(net: &NetworkModel, c: &Counters) -> Self {
        CentralUnitMetrics {
            downlinks_stale: net.is(TopologyKind::CentralUnit)
                .then_some(c.downlinks_stale),
            downlinks_lost: net.downlink_loss.is_some().then_some(c.downlinks_lost),
        }
    }
}
