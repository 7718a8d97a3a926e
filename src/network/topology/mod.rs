//! Topologies: who sends to whom, who fuses, and when t_f changes.
//!
//! | topology | file |
//! |---|---|
//! | `all-to-all` — every agent fuses what reached it | [`all_to_all`] |
//! | `central-unit` — one unit fuses and broadcasts | [`central_unit`] |
//!
//! A topology implements [`Topology`]; it sees agents only through
//! [`Fleet`] and the network only through [`Net`], so the kernel never
//! special-cases one. A new topology (ring, k-nearest, random graph) is one
//! new file plus a variant of [`AnyTopology`].

pub mod all_to_all;
pub mod central_unit;

use super::fusion::{Fallback, Rule};
use super::{Decision, Net, NetworkModel, TopologyKind};
use crate::kernel::Msg;
use crate::time::Time;

/// What a topology may ask of the agents.
pub trait Fleet {
    /// Number of agents.
    fn len(&self) -> usize;
    /// True when there are no agents.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// En route (not arrived).
    fn en_route(&self, i: usize) -> bool;
    /// En route and not frozen at `t`: computes, sends and accepts values.
    fn listening(&self, i: usize, t: Time) -> bool;
    /// Agent i's current t_f.
    fn tf(&self, i: usize) -> f64;
    /// Agent i's ETA at communication instant `t` (round `k`).
    fn eta(&mut self, i: usize, k: u32, t: Time) -> f64;
    /// Proposes a new t_f to agent i (the change rule of SPEC §3 applies).
    fn propose(&mut self, i: usize, value: f64, t: Time);
}

/// The topology interface.
pub trait Topology {
    /// Prepares for a run of `n` agents starting from `tf0`.
    fn reset(&mut self, n: usize, tf0: f64);
    /// Communication round `k` at `t`.
    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net);
    /// A delivered message reaches its receiver.
    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net);
    /// The pending deadline fired.
    fn deadline<F: Fleet>(&mut self, t: Time, fleet: &mut F, net: &mut Net);
}

/// Every topology, by value (enum dispatch keeps the hot path monomorphic).
#[derive(Clone, Debug)]
pub enum AnyTopology {
    /// No rounds at all.
    None,
    /// See [`all_to_all::AllToAll`].
    AllToAll(all_to_all::AllToAll),
    /// See [`central_unit::CentralUnit`].
    CentralUnit(central_unit::CentralUnit),
}

impl AnyTopology {
    /// Builds the topology a network model names.
    pub fn new(model: &NetworkModel, rule: Rule, fallback: Fallback) -> AnyTopology {
        match model.topology {
            TopologyKind::None => AnyTopology::None,
            TopologyKind::AllToAll => {
                AnyTopology::AllToAll(all_to_all::AllToAll::new(rule, fallback))
            }
            TopologyKind::CentralUnit => AnyTopology::CentralUnit(central_unit::CentralUnit::new(
                rule,
                fallback,
                model.decision == Decision::Deadline,
            )),
        }
    }

    /// Number of links the topology uses (for per-link loss state).
    pub fn links(&self, n: usize) -> usize {
        match self {
            AnyTopology::None => 0,
            AnyTopology::AllToAll(_) => n * n,
            AnyTopology::CentralUnit(_) => n,
        }
    }
}

impl Topology for AnyTopology {
    fn reset(&mut self, n: usize, tf0: f64) {
        match self {
            AnyTopology::None => {}
            AnyTopology::AllToAll(t) => t.reset(n, tf0),
            AnyTopology::CentralUnit(t) => t.reset(n, tf0),
        }
    }
    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        match self {
            AnyTopology::None => {}
            AnyTopology::AllToAll(x) => x.round(k, t, fleet, net),
            AnyTopology::CentralUnit(x) => x.round(k, t, fleet, net),
        }
    }
    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        match self {
            AnyTopology::None => {}
            AnyTopology::AllToAll(x) => x.deliver(msg, fleet, net),
            AnyTopology::CentralUnit(x) => x.deliver(msg, fleet, net),
        }
    }
    fn deadline<F: Fleet>(&mut self, t: Time, fleet: &mut F, net: &mut Net) {
        match self {
            AnyTopology::None => {}
            AnyTopology::AllToAll(x) => x.deadline(t, fleet, net),
            AnyTopology::CentralUnit(x) => x.deadline(t, fleet, net),
        }
    }
}
