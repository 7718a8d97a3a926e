//! The reference protocol (protocol.md "The events of a run"): agents, the change rule, the event
//! handlers and the run loop.
//!
//! * [`scenario`] — [`Scenario`]: everything one run needs.
//! * [`metrics`] — what a run measures; [`observe`] — hooks that see a run
//!   without changing it (traces).
//! * [`agent`] — one agent's exact state, plan and spending.
//! * [`runner`] — [`Runner`]: one run over the kernel's queue.
//! * [`fleet`] — the agents as a handler sees them, the change rule.
//! * [`delayed`] — the variants for delayed and lost messages (protocol.md
//!   "Protocol variants"); the receiver side the topologies share, so it
//!   lives beside them (`topology::delayed`).
//! * [`fuse`] — `rendezvous fuse`: the network part replayed from recorded
//!   data, through the same topology calls the runner makes.

pub mod agent;
pub mod avoidance;
pub mod fleet;
pub mod fuse;
pub mod metrics;
pub mod observe;
pub mod runner;
pub mod scenario;
pub mod separation;

pub use crate::topology::delayed;
pub use runner::{RunId, Runner};
pub use scenario::Scenario;

use crate::kernel::Queue;
use crate::kernel::streams::Streams;
use crate::network::delay::DelayModel;
use crate::network::loss::LossModel;
use crate::network::medium::MediumModel;
use crate::network::transport::{Shape, TransportModel, Wakes};
use crate::network::{Counters, Msg, Net, TimerRequest};
use crate::rng::{Purpose, Stream, stream};
use crate::time::Time;
use crate::topology::{AnyTopology, Fleet};

/// A network event for the topology.
#[derive(Clone, Copy, Debug)]
pub(crate) enum NetEvent {
    /// Communication round k at t.
    Round(u32, Time),
    /// A delivered message arrives.
    Message(Msg),
    /// Topology timer `id` fires at t.
    Timer(u32, Time),
}

/// The network's run state: loss-model state, stream, counters, messages
/// in flight and pending timer requests.
pub(crate) struct NetState {
    pub(crate) loss: LossModel,
    pub(crate) rng: Stream,
    pub(crate) counters: Counters,
    pub(crate) streams: Streams<Msg>,
    pub(crate) timers: Vec<TimerRequest>,
    pub(crate) medium: MediumModel,
    /// The scenario's start, where TDMA frames begin.
    t0: f64,
    pub(crate) transport: Option<TransportModel>,
    pub(crate) wakes: Wakes,
    /// What a transport may rely on about the topology.
    pub(crate) shape: Shape,
}

impl NetState {
    /// The state of a network with loss model `loss` and `medium` in a
    /// scenario that starts at `t0`.
    pub(crate) fn new(loss: &LossModel, medium: &MediumModel, t0: f64) -> NetState {
        NetState {
            loss: loss.clone(),
            rng: stream(0, 0, Purpose::Network, 0),
            counters: Counters::default(),
            streams: Streams::default(),
            timers: Vec::new(),
            medium: medium.clone(),
            t0,
            transport: None,
            wakes: Wakes::default(),
            shape: Shape::default(),
        }
    }

    /// [`NetState::new`] for a network whose agents' messages travel over
    /// `transport` (a program's own) instead.
    pub(crate) fn with_transport(mut self, transport: Option<&TransportModel>) -> NetState {
        self.transport = transport.cloned();
        self
    }

    /// Resets for a run of `agents` agents with the given stream over
    /// `links` links.
    pub(crate) fn reset(&mut self, rng: Stream, links: usize, agents: usize) {
        self.rng = rng;
        self.medium.get_mut().reset(agents, self.t0);
        self.loss.get_mut().reset(links);
        self.counters = Counters::default();
        self.streams.clear();
        self.timers.clear();
        self.wakes = Wakes::default();
        if let Some(tr) = &mut self.transport {
            tr.get_mut().reset(links, agents);
        }
    }

    /// The handler-facing view.
    pub(crate) fn net<'a>(&'a mut self, delay: &'a DelayModel, h_max: f64, now: Time) -> Net<'a> {
        Net {
            delay,
            loss: &mut self.loss,
            h_max,
            rng: &mut self.rng,
            counters: &mut self.counters,
            streams: &mut self.streams,
            timers: &mut self.timers,
            medium: &mut self.medium,
            transport: self.transport.as_mut(),
            wake: &mut self.wakes,
            shape: self.shape,
            now,
        }
    }

    /// After a handler: its messages become one stream, its timer requests
    /// are applied.
    #[inline(always)]
    pub(crate) fn settle(&mut self, q: &mut Queue) {
        settle(&mut self.streams, &mut self.timers, &mut self.wakes, q);
    }
}

/// After a handler: the messages it sent become one stream, its timer
/// requests are applied (in request order).
#[inline(always)]
pub(crate) fn settle(
    streams: &mut Streams<Msg>,
    timers: &mut Vec<TimerRequest>,
    wakes: &mut Wakes,
    q: &mut Queue,
) {
    streams.flush(q);
    if !timers.is_empty() {
        apply_timers(timers, q);
    }
    wakes.settle(q);
}

/// Applies the pending timer requests, in request order.
fn apply_timers(timers: &mut Vec<TimerRequest>, q: &mut Queue) {
    for req in timers.drain(..) {
        q.request_timer(req);
    }
}

/// Hands one network event to the topology: every event of the `fuse`
/// replay, and the simulator's rounds and timers (the simulator delivers
/// its messages in its message loop, with the same [`Topology::deliver`]
/// compiled for the topology's type).
///
/// In line, so that a message goes straight to its delivery; rounds and
/// timers stay calls.
///
/// [`Topology::deliver`]: crate::topology::Topology::deliver
#[inline(always)]
pub(crate) fn network_event<F: Fleet>(
    event: NetEvent,
    topology: &mut AnyTopology,
    fleet: &mut F,
    net: &mut Net,
) {
    match event {
        NetEvent::Round(k, t) => round(k, t, topology, fleet, net),
        NetEvent::Message(m) => topology.deliver(&m, fleet, net),
        NetEvent::Timer(id, t) => timer(id, t, topology, fleet, net),
    }
}

#[inline(never)]
fn round<F: Fleet>(k: u32, t: Time, topology: &mut AnyTopology, fleet: &mut F, net: &mut Net) {
    topology.round(k, t, fleet, net);
}

#[inline(never)]
fn timer<F: Fleet>(id: u32, t: Time, topology: &mut AnyTopology, fleet: &mut F, net: &mut Net) {
    topology.timer(id, t, fleet, net);
}
