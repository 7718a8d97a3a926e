//! All-to-all (thesis §3.1.2, second part): every agent i sends its ETA to
//! every j ≠ i with independent delays; each receiver fuses its own table.

use super::{Fleet, Topology};
use crate::kernel::{Dest, Msg};
use crate::network::Net;
use crate::network::fusion::{Fallback, Rule, Table};
use crate::time::Time;

/// All-to-all state: one fusion table per receiver.
#[derive(Clone, Debug)]
pub struct AllToAll {
    rule: Rule,
    fallback: Fallback,
    tables: Vec<Table>,
}

impl AllToAll {
    /// A topology with the given fusion rule and fallback.
    pub fn new(rule: Rule, fallback: Fallback) -> Self {
        AllToAll {
            rule,
            fallback,
            tables: Vec::new(),
        }
    }

    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.tables[r]
    }
}

impl Topology for AllToAll {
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
                    net.send(t, k, i, Dest::Agent(j as u32), i * n + j, eta);
                }
            }
        }
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, _net: &mut Net) {
        let Dest::Agent(r) = msg.dest else { return };
        let r = r as usize;
        if !fleet.listening(r, msg.time) {
            return;
        }
        let fused = self.tables[r].set(msg.sender as usize, msg.value);
        fleet.propose(r, fused, msg.time);
    }

    fn deadline<F: Fleet>(&mut self, _t: Time, _fleet: &mut F, _net: &mut Net) {}
}
