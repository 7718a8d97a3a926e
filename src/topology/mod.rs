//! Topologies: who sends to whom, who fuses, and when t_f changes.
//!
//! | topology | file |
//! |---|---|
//! | `none` — no communication at all (no rounds) | [`none`] |
//! | `all-to-all` — every agent fuses what reached it | [`all_to_all`] |
//! | `central-unit` — one unit fuses and broadcasts | [`central_unit`] |
//! | `graph` — neighbours in a communication graph (ring, edge list, k-nearest, geometric, Erdős–Rényi) | [`graph`] |
//!
//! `peers` is the protocol of the topologies whose agents fuse for
//! themselves (all-to-all, graph); [`delayed`] the receiver side every
//! topology shares (fusion table, rounds, the protocol variants for delayed
//! and lost messages).
//!
//! A topology implements [`Topology`]; it sees agents only through
//! [`Fleet`] and the network only through [`Net`] (sending, its own
//! timers), so the kernel never special-cases one. It builds itself from
//! the network model, validates its own settings there, and holds them.
//! A new topology (ring, k-nearest, random graph) is one new file plus one
//! line in the `topologies!` list below.

use crate::input::{Builtins, Check, Choice, InputError, Registered};
use crate::network::fusion::{Fallback, Fusion, Rule};
use crate::network::{Msg, Net};
use crate::plant::MAX_AXES;
use crate::time::Time;
use delayed::Delayed;
use serde::{Deserialize, Serialize};

pub mod delayed;
pub mod model;
pub mod program;

pub use model::{NetworkModel, RelayCfg};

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
    /// Proposes a new t_f to agent i (the change rule of protocol.md "The events of a run" applies).
    fn propose(&mut self, i: usize, value: f64, t: Time);
    /// Agent i's earliest feasible arrival L at round instant `t`, after
    /// its ETA (protocol.md "Actuator limits"; −∞ without actuator limits): it travels with the
    /// agent's messages and bounds every fusion from below.
    fn earliest(&mut self, _i: usize, _t: Time) -> f64 {
        f64::NEG_INFINITY
    }
    /// Agent i's position at `t` (zero beyond its axes), without changing
    /// its state (for distance-dependent links, protocol.md "Topologies").
    fn position(&self, i: usize, t: Time) -> [f64; MAX_AXES];
}

/// What a topology is built with besides its network model.
#[derive(Clone, Debug)]
pub struct Setup {
    /// Fusion rule.
    pub rule: Fusion,
    /// Fusion fallback.
    pub fallback: Fallback,
    /// The protocol variant for delayed and lost messages (protocol.md "Protocol variants").
    pub delayed: Delayed,
    /// Timeout h_max (s).
    pub h_max: f64,
    /// Communication period Δc (s; 0 without rounds).
    pub comm_period: f64,
    /// Freeze horizon T_freeze (s).
    pub t_freeze: f64,
    /// Actuator limits in force: fusions are bounded by the senders'
    /// earliest arrivals (protocol.md "Actuator limits").
    pub limited: bool,
    /// A program's topology, resolved (`None` for a built-in one).
    pub program: Option<Registered<dyn program::TopologyModel>>,
}

impl Setup {
    /// The thesis protocol with `rule`, `fallback` and timeout `h_max`
    /// (no rounds of its own: Δc and T_freeze 0), e.g. for `fuse`.
    pub fn thesis(rule: Rule, fallback: Fallback, h_max: f64) -> Setup {
        Setup {
            rule: rule.into(),
            fallback,
            delayed: Delayed::default(),
            h_max,
            comm_period: 0.0,
            t_freeze: 0.0,
            limited: false,
            program: None,
        }
    }
}

/// The topology interface.
pub trait Topology: Sized {
    /// Whether a trace delay model gives one delay per link (an N×N matrix
    /// per round) rather than one per sender.
    const PER_LINK_DELAYS: bool;
    /// Whether the topology has communication rounds (and so needs Δc).
    const HAS_ROUNDS: bool = true;
    /// Checks the topology's own settings in `model` (and rejects settings
    /// of other topologies) for a fleet of `agents`.
    fn validate(model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError>;
    /// Builds the topology from a validated network model.
    fn new(model: &NetworkModel, setup: &Setup) -> Self;
    /// Number of links the topology uses (for per-link loss state).
    fn links(&self, n: usize) -> usize;
    /// Draws what is random per run before [`Topology::reset`] (a random
    /// graph, from the run's `graph` stream of (seed, run), protocol.md "Randomness").
    fn draw(&mut self, _n: usize, _seed: u64, _run: u64) {}
    /// Prepares for a run of `n` agents starting from `tf0`.
    fn reset(&mut self, n: usize, tf0: f64);
    /// Connected components of the communication graph at t0 (graph
    /// topology; `None` for the others).
    fn components(&self) -> Option<u64> {
        None
    }
    /// Whether delivering a message can make the topology send at that
    /// very instant (relaying): a transport that simulates ahead must then
    /// stop at every delivery (default yes, the safe answer).
    fn sends_on_delivery(&self) -> bool {
        true
    }
    /// Whether messages go to or come from a central unit: a transport
    /// that simulates nodes gives the unit one only then (default yes, the
    /// safe answer).
    fn has_unit(&self) -> bool {
        true
    }
    /// Communication round `k` at `t`.
    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net);
    /// A delivered message reaches its receiver.
    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net);
    /// Timer `id` (one the topology set through [`Net::set_timer`]) fired.
    fn timer<F: Fleet>(&mut self, _id: u32, _t: Time, _fleet: &mut F, _net: &mut Net) {}
    /// A hint that `msg` will be delivered soon: a topology whose tables
    /// do not fit in cache may prefetch what delivering it touches. Must
    /// not change any state.
    #[inline]
    fn prefetch(&self, _msg: &Msg) {}
}

/// Work done on whichever topology an [`AnyTopology`] holds, compiled for
/// each (a loop over many messages dispatches once, not once a message).
pub trait WithTopology {
    /// What the work returns.
    type Out;
    /// Does the work on `topology`.
    fn run<T: Topology>(self, topology: &mut T) -> Self::Out;
}

/// Generates [`TopologyKind`] (the `topology` field of a network model)
/// and [`AnyTopology`] with its dispatch: one line per topology.
macro_rules! topologies {
    ($($(#[$m:meta])* $name:ident($module:ident :: $tyname:ident) = $tag:literal),* $(,)?) => {
        $(pub mod $module;)*
        topologies!(@gen $($(#[$m])* $name($module::$tyname) = $tag),*);
    };
    (@gen $($(#[$m:meta])* $name:ident($ty:ty) = $tag:literal),*) => {
        /// Which topology (the `topology` field of a network model).
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
        pub enum TopologyKind {
            $($(#[$m])* #[serde(rename = $tag)] $name,)*
        }

        /// Every topology, by value (enum dispatch keeps the hot path
        /// monomorphic; a runner holds one, so sizes do not matter).
        #[derive(Clone, Debug)]
        #[allow(clippy::large_enum_variant)]
        pub enum AnyTopology {
            $(#[doc = stringify!($ty)] $name($ty),)*
            /// A program's topology ([`program`]).
            Program(program::Program),
        }

        impl Builtins for TopologyKind {
            const FAMILY: &'static str = "topology";
            const NAMES: &'static [&'static str] = &[$($tag),*];
        }

        impl TopologyKind {
            /// See [`Topology::PER_LINK_DELAYS`].
            pub fn per_link_delays(self) -> bool {
                match self { $(Self::$name => <$ty>::PER_LINK_DELAYS,)* }
            }
            /// See [`Topology::HAS_ROUNDS`].
            pub fn has_rounds(self) -> bool {
                match self { $(Self::$name => <$ty>::HAS_ROUNDS,)* }
            }
            /// Validates this topology's settings in `model`.
            pub fn validate(self, model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError> {
                match self { $(Self::$name => <$ty>::validate(model, c, agents),)* }
            }
        }

        impl AnyTopology {
            /// Builds the topology a network model names.
            pub fn new(model: &NetworkModel, setup: &Setup) -> AnyTopology {
                match model.topology {
                    $(Choice::Builtin(TopologyKind::$name) => AnyTopology::$name(<$ty>::new(model, setup)),)*
                    Choice::Named { .. } => AnyTopology::Program(program::Program::new(model, setup)),
                }
            }
            /// Number of links the topology uses (for per-link loss state).
            pub fn links(&self, n: usize) -> usize {
                match self { $(Self::$name(t) => t.links(n),)* Self::Program(t) => t.links(n) }
            }
            /// See [`Topology::draw`].
            pub fn draw(&mut self, n: usize, seed: u64, run: u64) {
                match self { $(Self::$name(t) => t.draw(n, seed, run),)* Self::Program(t) => t.draw(n, seed, run) }
            }
            /// See [`Topology::reset`].
            pub fn reset(&mut self, n: usize, tf0: f64) {
                match self { $(Self::$name(t) => t.reset(n, tf0),)* Self::Program(t) => t.reset(n, tf0) }
            }
            /// See [`Topology::sends_on_delivery`].
            pub fn sends_on_delivery(&self) -> bool {
                match self { $(Self::$name(t) => t.sends_on_delivery(),)* Self::Program(t) => t.sends_on_delivery() }
            }
            /// See [`Topology::has_unit`].
            pub fn has_unit(&self) -> bool {
                match self { $(Self::$name(t) => t.has_unit(),)* Self::Program(t) => t.has_unit() }
            }
            /// See [`Topology::components`].
            pub fn components(&self) -> Option<u64> {
                match self { $(Self::$name(t) => t.components(),)* Self::Program(t) => t.components() }
            }
            /// See [`Topology::round`].
            #[inline]
            pub fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
                match self { $(Self::$name(x) => x.round(k, t, fleet, net),)* Self::Program(x) => x.round(k, t, fleet, net) }
            }
            /// See [`Topology::deliver`].
            #[inline]
            pub fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
                match self { $(Self::$name(x) => x.deliver(msg, fleet, net),)* Self::Program(x) => x.deliver(msg, fleet, net) }
            }
            /// See [`Topology::prefetch`].
            #[inline]
            pub fn prefetch(&self, msg: &Msg) {
                match self { $(Self::$name(x) => x.prefetch(msg),)* Self::Program(x) => x.prefetch(msg) }
            }
            /// See [`Topology::timer`].
            #[inline]
            pub fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, net: &mut Net) {
                match self { $(Self::$name(x) => x.timer(id, t, fleet, net),)* Self::Program(x) => x.timer(id, t, fleet, net) }
            }
            /// Runs `work` on the topology held, compiled for its type.
            #[inline]
            pub fn with<W: WithTopology>(&mut self, work: W) -> W::Out {
                match self { $(Self::$name(x) => work.run(x),)* Self::Program(x) => work.run(x) }
            }
        }
    };
}

pub(crate) mod neighbours;
pub(crate) mod peers;

topologies! {
    /// No communication at all (no rounds).
    None(none::NoNetwork) = "none",
    /// Every agent sends to every other (thesis §3.1.2, second part).
    #[default]
    AllToAll(all_to_all::AllToAll) = "all-to-all",
    /// Agents send to a central unit, which broadcasts its fused t_f.
    CentralUnit(central_unit::CentralUnit) = "central-unit",
    /// Agents exchange ETAs with their neighbours in a graph (protocol.md "Topologies").
    Graph(graph::Graph) = "graph",
}

/// Rejects settings that belong to another topology than `model`'s.
pub(crate) fn reject_foreign_settings(model: &NetworkModel, c: &Check) -> Result<(), InputError> {
    let unit = model.is(TopologyKind::CentralUnit);
    if model.downlink_loss.is_some() && !unit {
        return Err(c.err(
            "network.downlink_loss",
            "only the central-unit topology has downlinks",
        ));
    }
    if model.downlink_delay.is_some() && !unit {
        return Err(c.err(
            "network.downlink_delay",
            "only the central-unit topology has downlinks",
        ));
    }
    if model.decision.is_some() && !unit {
        return Err(c.err(
            "network.decision",
            "only the central-unit topology has a decision mode",
        ));
    }
    if model.link.is_some() && !model.is(TopologyKind::AllToAll) && !model.is(TopologyKind::Graph) {
        return Err(c.err(
            "network.link",
            "links depend on the distance between two agents: only the all-to-all and graph topologies have them (the central unit has no position)",
        ));
    }
    if model.medium.as_ref().is_some_and(|m| !m.is_ideal()) && model.is(TopologyKind::None) {
        return Err(c.err(
            "network.medium",
            "topology \"none\" sends no messages: it has no medium",
        ));
    }
    if model.relay.is_some() && !model.is(TopologyKind::Graph) {
        return Err(c.err(
            "network.relay",
            "only the graph topology relays (all-to-all already reaches everyone; set \"topology\": \"graph\")",
        ));
    }
    if model.graph.is_some() && !model.is(TopologyKind::Graph) {
        return Err(c.err(
            "network.graph",
            "only the graph topology has a graph (set \"topology\": \"graph\")",
        ));
    }
    Ok(())
}
