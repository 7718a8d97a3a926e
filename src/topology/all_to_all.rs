//! All-to-all (thesis §3.1.2, second part): every agent i sends its ETA to
//! every j ≠ i with independent delays; each receiver fuses its own table.

use super::{Fleet, Topology, reject_foreign_settings};
use crate::experiment::InputError;
use crate::experiment::check::Check;
use crate::network::fusion::{Fallback, Rule, Table};
use crate::network::{Msg, Net, NetworkModel, NodeId};
use crate::time::Time;

/// Largest all-to-all fleet (N² links per round).
pub const MAX_AGENTS: usize = 2_000;

/// All-to-all state: one fusion table per receiver.
#[derive(Clone, Debug)]
pub struct AllToAll {
    rule: Rule,
    fallback: Fallback,
    tables: Vec<Table>,
}

impl AllToAll {
    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.tables[r]
    }
}

impl Topology for AllToAll {
    const PER_LINK_DELAYS: bool = true;

    fn validate(model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError> {
        reject_foreign_settings(model, c)?;
        if agents > MAX_AGENTS {
            return Err(c.err(
                "network.topology",
                format!("all-to-all with {agents} agents: at most {MAX_AGENTS} (N² links); use central-unit"),
            ));
        }
        Ok(())
    }

    fn new(_model: &NetworkModel, rule: Rule, fallback: Fallback) -> Self {
        AllToAll {
            rule,
            fallback,
            tables: Vec::new(),
        }
    }

    fn links(&self, n: usize) -> usize {
        n * n
    }

    fn reset(&mut self, n: usize, tf0: f64) {
        self.tables.resize_with(n, Table::default);
        for t in &mut self.tables {
            t.reset(n, tf0, self.rule);
        }
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        let n = fleet.len();
        if self.fallback == Fallback::PreviousFinalTime {
            for r in 0..n {
                if fleet.listening(r, t) {
                    self.tables[r].reset_except(Some(r), fleet.tf(r));
                }
            }
        }
        for i in 0..n {
            if !fleet.listening(i, t) {
                continue;
            }
            let eta = fleet.eta(i, k, t);
            let fused = self.tables[i].set(i, eta);
            fleet.propose(i, fused, t);
            for j in 0..n {
                if j != i {
                    net.send(t, k, i, NodeId::of_agent(j as u32), i * n + j, eta);
                }
            }
        }
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, _net: &mut Net) {
        let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) else {
            return;
        };
        if !fleet.listening(r, msg.time) {
            return;
        }
        let fused = self.tables[r].set(from, msg.value);
        fleet.propose(r, fused, msg.time);
    }
}
