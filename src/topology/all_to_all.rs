//! All-to-all (thesis §3.1.2, second part): every agent i sends its ETA to
//! every j ≠ i with independent delays; each receiver fuses its own table
//! (`topology::peers`, which carries the protocol variants of SPEC §17).

use super::peers::Peers;
use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::experiment::InputError;
use crate::experiment::check::Check;
use crate::network::fusion::Table;
use crate::network::{Msg, Net, NetworkModel, NodeId, Out};
use crate::time::Time;

/// Largest all-to-all fleet (N² links per round).
pub const MAX_AGENTS: usize = 2_000;

/// All-to-all state: one inbox per receiver, entry i for agent i.
#[derive(Clone, Debug)]
pub struct AllToAll {
    peers: Peers,
}

impl AllToAll {
    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.peers.inboxes[r].table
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

    fn new(_model: &NetworkModel, setup: &Setup) -> Self {
        AllToAll {
            peers: Peers::new(setup),
        }
    }

    fn links(&self, n: usize) -> usize {
        n * n
    }

    fn reset(&mut self, n: usize, tf0: f64) {
        self.peers.reset(n, tf0, |_| n);
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        let n = fleet.len();
        let send = |i: usize, mut out: Out, timeouts: &[f64], net: &mut Net| {
            for (j, &timeout) in timeouts.iter().enumerate().take(n) {
                if j != i {
                    out.timeout = timeout;
                    net.send(t, k, i, NodeId::of_agent(j as u32), i * n + j, out);
                }
            }
        };
        self.peers.round(k, t, fleet, net, |i| i, send);
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) else {
            return;
        };
        self.peers.deliver(r, Some(from), msg, fleet, net);
    }

    fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, _net: &mut Net) {
        self.peers.timer(id as usize, t, fleet, |s| s);
    }
}
