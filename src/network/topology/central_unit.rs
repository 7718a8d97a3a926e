//! Central unit (thesis §3.1.2, first part): agents send their ETAs to a
//! unit that keeps one table (no own entry) and broadcasts its fused t_f.
//!
//! Decision `on-arrival` re-fuses after each accepted arrival; `deadline`
//! decides once per round at t_k + h_max, or as soon as every message sent
//! to it this round has arrived. Downlinks are uncounted, go only to agents
//! en route, and are instantaneous unless a downlink delay model is given.

use super::{Fleet, Topology};
use crate::kernel::{Dest, Msg};
use crate::network::Net;
use crate::network::fusion::{Fallback, Rule, Table};
use crate::time::Time;

/// Central-unit state.
#[derive(Clone, Debug)]
pub struct CentralUnit {
    rule: Rule,
    fallback: Fallback,
    deadline_mode: bool,
    table: Table,
    tf: f64,
    round: u32,
    sent: usize,
    arrived: usize,
    decided: bool,
    /// (time, fused t_f) of every decision that changed t_f (for tests and traces).
    pub decisions: Vec<(f64, f64)>,
}

impl CentralUnit {
    /// A unit with the given rule, fallback and decision mode.
    pub fn new(rule: Rule, fallback: Fallback, deadline_mode: bool) -> Self {
        CentralUnit {
            rule,
            fallback,
            deadline_mode,
            table: Table::default(),
            tf: 0.0,
            round: 0,
            sent: 0,
            arrived: 0,
            decided: true,
            decisions: Vec::new(),
        }
    }

    /// The unit's current t_f.
    pub fn tf(&self) -> f64 {
        self.tf
    }

    fn decide<F: Fleet>(&mut self, t: Time, fleet: &mut F, net: &mut Net) {
        self.decided = true;
        let fused = self.table.fused();
        if fused == self.tf {
            return;
        }
        self.tf = fused;
        self.decisions.push((t.0, fused));
        for i in 0..fleet.len() {
            if fleet.en_route(i) && !net.downlink(t, self.round, i, fused) {
                fleet.propose(i, fused, t);
            }
        }
    }
}

impl Topology for CentralUnit {
    fn reset(&mut self, n: usize, tf0: f64) {
        self.table.reset(n, tf0, self.rule);
        self.tf = tf0;
        self.round = 0;
        self.sent = 0;
        self.arrived = 0;
        self.decided = true;
        self.decisions.clear();
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        if self.fallback == Fallback::PreviousFinalTime {
            self.table.reset_except(None, self.tf);
        }
        self.round = k;
        self.sent = 0;
        self.arrived = 0;
        for i in 0..fleet.len() {
            if fleet.listening(i, t) {
                let eta = fleet.eta(i, k, t);
                net.send(t, k, i, Dest::Unit, i, eta);
                self.sent += 1;
            }
        }
        self.decided = false;
        if self.deadline_mode {
            if self.sent == 0 {
                self.decided = true;
            } else {
                // Cancelled early if every message sent this round arrives.
                net.deadline = Some(Some(Time(t.0 + net.h_max)));
            }
        }
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        match msg.dest {
            Dest::Agent(i) => fleet.propose(i as usize, msg.value, msg.time),
            Dest::Unit => {
                self.table.set(msg.sender as usize, msg.value);
                if !self.deadline_mode {
                    self.decide(msg.time, fleet, net);
                } else if msg.round == self.round && !self.decided {
                    self.arrived += 1;
                    if self.arrived == self.sent {
                        net.deadline = Some(None);
                        self.decide(msg.time, fleet, net);
                    }
                }
            }
        }
    }

    fn deadline<F: Fleet>(&mut self, t: Time, fleet: &mut F, net: &mut Net) {
        if !self.decided {
            self.decide(t, fleet, net);
        }
    }
}
