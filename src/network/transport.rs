//! Transports: how agents' messages travel (protocol.md "Transports").
//!
//! The built-in transport is the network model's delay, loss, link and
//! medium models, which decide each message's fate the moment it is sent
//! ([`super::Net::send`]). A transport can carry the messages instead —
//! the built-in [`ns3`] (an ns-3 802.11 network), or a program's own (or
//! a packet-level simulator behind it): it implements [`Transport`], is
//! handed every agent message as a [`Packet`] when it is sent, and reports
//! each one's fate through the [`Wire`] — at once, or at a later instant it
//! asked to be woken at. A delivered message is then classified exactly as
//! the built-in transport's are (delivered, or late against the receiver's
//! timeout) and reaches its receiver at the instant the transport gave.
//!
//! A message is counted as sent when it is handed over, and as lost,
//! late or delivered when the transport reports it; one still in flight at
//! the end of the run is none of the three.

mod carrier;

use super::{Counters, Msg, NodeId, Out};
use crate::input::tagged::tagged_models;
use crate::input::{Check, InputError};
use crate::kernel::streams::Streams;
use crate::rng::Stream;
use crate::time::Time;

/// An agent's message as a transport carries it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Packet {
    /// When it was handed over (s).
    pub sent: Time,
    /// The sending agent.
    pub from: usize,
    /// The receiver (an agent, or the central unit).
    pub to: NodeId,
    /// The topology's link index (below the `links` of the last reset).
    pub link: usize,
    /// What it carries and how its receiver classifies it.
    pub out: Out,
    /// The entry's origin, origin round, origin send time and hops (a
    /// relayed entry keeps its origin's; the timeout applies to the age
    /// since the origin's send).
    pub(crate) head: (NodeId, u32, Time, u8),
}

impl Packet {
    /// The communication round the entry was sent in by its origin.
    pub fn round(&self) -> u32 {
        self.head.1
    }
}

/// The wake-up a transport asked for: the earliest instant asked since
/// its last wake, and the one in the queue.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Wakes {
    pub(crate) asked: Option<Time>,
    pub(crate) queued: Option<Time>,
}

impl Wakes {
    /// After a handler: the queue holds the wake asked for.
    #[inline(always)]
    pub(crate) fn settle(&mut self, q: &mut crate::kernel::Queue) {
        if let Some(t) = self.asked
            && self.queued != Some(t)
        {
            q.schedule(crate::kernel::Slot::Wake, t, 0);
            self.queued = Some(t);
        }
    }
}

/// Where an agent is and how it moves, as a transport sees it after a
/// control instant (zero beyond the plant's axes; a plant without a
/// velocity in its state gives the position's rate).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Position (length units).
    pub position: [f64; 3],
    /// Velocity (length units per second).
    pub velocity: [f64; 3],
}

/// What a transport may rely on about a run's topology.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shape {
    /// A delivery can make its receiver send at that instant.
    pub(crate) reactive: bool,
    /// Messages go to or come from a central unit.
    pub(crate) unit: bool,
}

impl Default for Shape {
    /// The safe answers.
    fn default() -> Self {
        Shape {
            reactive: true,
            unit: true,
        }
    }
}

/// What a transport reports through, while it handles a send or a wake.
pub struct Wire<'a> {
    pub(crate) now: Time,
    pub(crate) horizon: Time,
    pub(crate) shape: Shape,
    pub(crate) counters: &'a mut Counters,
    pub(crate) streams: &'a mut Streams<Msg>,
    pub(crate) wake: &'a mut Wakes,
    pub(crate) rng: &'a mut Stream,
}

impl Wire<'_> {
    /// The current instant.
    pub fn now(&self) -> Time {
        self.now
    }

    /// The instant of the run's next event: nothing is handed over before
    /// it, so a transport may simulate its network up to it (exclusive)
    /// and no further. Woken, the run's next event is later than now
    /// (a wake comes after every other event of its instant); handling a
    /// send, more sends may follow at once and the horizon is now.
    pub fn horizon(&self) -> Time {
        self.horizon
    }

    /// Whether a delivered message can make its receiver send at the
    /// delivery's instant (a relaying topology): a transport that
    /// simulates ahead then stops at every delivery and asks to be woken
    /// there; otherwise it may deliver everything up to the horizon at
    /// once.
    pub fn reactive(&self) -> bool {
        self.shape.reactive
    }

    /// Whether the topology has a central unit that messages go to or
    /// come from (a transport that simulates nodes needs one for it only
    /// then).
    pub fn has_unit(&self) -> bool {
        self.shape.unit
    }

    /// The run's network stream: a stochastic transport draws from it (and
    /// from nothing else), so that its runs are reproducible.
    pub fn rng(&mut self) -> &mut Stream {
        self.rng
    }

    /// `p` arrives at `at` (≥ now): classified against its receiver's
    /// timeout and, when delivered (or late and kept), queued for it.
    ///
    /// # Panics
    /// If `at` is before now: a transport cannot deliver into the past.
    pub fn deliver(&mut self, p: &Packet, at: Time) {
        assert!(
            at.0 >= self.now.0,
            "a transport delivered a message at {} before now ({})",
            at.0,
            self.now.0
        );
        let hop = Hop {
            sent: p.sent,
            from: p.from,
            to: p.to,
            head: p.head,
        };
        arrive(self.counters, self.streams, hop, p.out, at.0 - p.sent.0, at);
    }

    /// `p` is lost.
    pub fn lose(&mut self, _p: &Packet) {
        self.counters.lost += 1;
    }

    /// Wake the transport at `t` (≥ now; the earliest of the instants
    /// asked for since the last wake is kept, and after a wake it asks
    /// again for the next).
    pub fn wake_at(&mut self, t: Time) {
        let t = Time(t.0.max(self.now.0));
        if self.wake.asked.is_none_or(|w| t.0 < w.0) {
            self.wake.asked = Some(t);
        }
    }
}

/// One hop of a message: when and by whom it was sent, to whom, and its
/// entry's (origin, origin round, origin send time, hops).
#[derive(Clone, Copy)]
pub(crate) struct Hop {
    pub(crate) sent: Time,
    pub(crate) from: usize,
    pub(crate) to: NodeId,
    pub(crate) head: (NodeId, u32, Time, u8),
}

/// Classifies the message `out` of hop `p`, which took `h` seconds to
/// arrive at `at`, and queues it when delivered or late and kept (the rule
/// of every transport).
#[inline(always)]
pub(crate) fn arrive(
    c: &mut Counters,
    streams: &mut Streams<Msg>,
    p: Hop,
    out: Out,
    h: f64,
    at: Time,
) {
    let (origin, round, sent_at, hops) = p.head;
    // Age already spent before this hop (0 for an origin's own send).
    let spent = p.sent.0 - sent_at.0;
    let late = if !(spent + h <= out.timeout) {
        c.late += 1;
        if !out.keep_late {
            return;
        }
        true
    } else {
        c.delivered += 1;
        false
    };
    let sender = NodeId::of_agent(p.from as u32);
    streams.send(Msg {
        rho: out.rho,
        late,
        earliest: out.earliest,
        origin,
        hops,
        delay: if out.observe { spent + h } else { 0.0 },
        ..Msg::direct(at, sent_at, round, sender, p.to, out.value)
    });
}

/// A transport (see the module docs). The type is
/// `Clone`: each worker clones the model as the file gave it, and
/// [`Transport::reset`] prepares it for every run.
pub trait Transport: CopyTransport + Send + Sync {
    /// Prepares a run of `agents` agents over `links` links.
    fn reset(&mut self, links: usize, agents: usize);
    /// `p` is handed over at `wire.now()`: report its fate now
    /// ([`Wire::deliver`], [`Wire::lose`]) or keep it and ask to be woken
    /// ([`Wire::wake_at`]).
    fn send(&mut self, p: Packet, wire: &mut Wire);
    /// Woken at `wire.now()` (an instant asked for), after every other
    /// event of that instant: report what happened by now (or later, up
    /// to [`Wire::horizon`]), and ask again for the next instant if
    /// messages remain.
    fn wake(&mut self, wire: &mut Wire);
    /// After every control instant at `t` (the run's first included): each
    /// agent's motion, for a transport whose network depends on where the
    /// agents are. Called only when [`Transport::follows_motion`] says so.
    fn motion(&mut self, _t: Time, _agents: &[Motion], _wire: &mut Wire) {}
    /// Whether [`Transport::motion`] is wanted (default: no).
    fn follows_motion(&self) -> bool {
        false
    }
    /// Checks the parameters; `path` is the model's JSON path.
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError>;
}

crate::input::registered::fresh_copies! {
    /// A transport's copy behind the trait object.
    CopyTransport for Transport
}

tagged_models! {
    /// A transport (`network.transport`) instead of the network model's
    /// own delay, loss, link and medium models.
    pub open owned enum TransportModel: Transport {
        /// An ns-3 802.11 ad hoc network.
        Ns3(ns3::Ns3) = "ns3",
        /// An embedded 802.11 DCF contention channel.
        Csma(csma::Csma) = "csma",
    }
}
