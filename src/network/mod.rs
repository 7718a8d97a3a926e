//! The network: sending, classification, counting and timers, over delay
//! and loss models, with fusion tables for the topologies.
//!
//! * [`delay`] — delay models (the README's delay models), one file each.
//! * [`loss`] — loss models, one file each; stateful ones own their state.
//! * [`fusion`] — fusion tables and rules (protocol.md "Fusion").
//! * [`link`] — range and distance loss of agent-to-agent links (protocol.md "Topologies").
//! * [`medium`] — ideal, shared and TDMA media (protocol.md "Topologies").
//!
//! A message is classified when it is sent (lost, late, delivered); only
//! delivered messages are scheduled. The network owns its random stream and
//! its counters; it never touches agent state. Who sends to whom is the
//! topology's business ([`crate::topology`]).

pub mod delay;
pub mod fusion;
pub mod link;
pub mod loss;
pub mod medium;
pub mod transport;

use crate::kernel::streams::{Keyed, SameBits, Streams};
use crate::metric::metric_group;
use crate::rng::Stream;
use crate::time::Time;
use delay::{DelayModel, Link};
use loss::LossModel;
use transport::{Hop, Packet, TransportModel, Wakes, Wire};

/// A node of the network: an agent, or an infrastructure node (the
/// central unit is infrastructure node 0). Four bytes (the high bit marks
/// infrastructure), so a message stays small: all-to-all at N = 1 000 keeps
/// a million in flight. Agents sort before infrastructure, each by index.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u32);

/// What a [`NodeId`] names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Node {
    /// Agent `i`.
    Agent(u32),
    /// Infrastructure node `k`.
    Infra(u32),
}

const INFRA: u32 = 1 << 31;

impl NodeId {
    /// Agent `i` (i < 2³¹; fleets are far smaller).
    #[inline]
    pub const fn of_agent(i: u32) -> NodeId {
        NodeId(i & !INFRA)
    }
    /// Infrastructure node `k`.
    #[inline]
    pub const fn of_infra(k: u32) -> NodeId {
        NodeId(INFRA | k)
    }
    /// What this names.
    #[inline]
    pub fn node(self) -> Node {
        if self.0 & INFRA == 0 {
            Node::Agent(self.0)
        } else {
            Node::Infra(self.0 & !INFRA)
        }
    }
    /// The agent index, for an agent.
    #[inline]
    pub fn agent(self) -> Option<usize> {
        match self.node() {
            Node::Agent(i) => Some(i as usize),
            Node::Infra(_) => None,
        }
    }
}

impl std::fmt::Debug for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.node().fmt(f)
    }
}

/// A message in flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Msg {
    /// Arrival time.
    pub time: Time,
    /// Receiver.
    pub to: NodeId,
    /// Sender (the last hop).
    pub sender: NodeId,
    /// The node whose value it carries.
    pub origin: NodeId,
    /// The origin's communication round.
    pub round: u32,
    /// When the origin sent it.
    pub sent_at: Time,
    /// The origin's ETA rate ρ when it sent it (protocol.md "Protocol variants").
    pub rho: f64,
    /// Hops travelled (1: sent by its origin).
    pub hops: u8,
    /// Later than its receiver's timeout for its round (delivered only
    /// when a protocol variant accepts or observes late messages).
    pub late: bool,
    /// The sender's sequence number (a central unit's decision number; 0
    /// for ETAs).
    pub stamp: u32,
    /// Carried value (an ETA, or a central unit's t_f).
    pub value: f64,
    /// The origin's earliest feasible arrival L when it sent it (protocol.md "Actuator limits";
    /// −∞ without actuator limits).
    pub earliest: f64,
    /// The delay the timeout saw (medium wait + drawn delay), kept only
    /// for a receiver that learns its timeout from observed delays (0
    /// otherwise, so that the sends of one payload still share a body):
    /// arrival − send time would round below the drawn delay.
    pub delay: f64,
}

impl Msg {
    /// A message from `sender` (its own origin, first hop) to `to`, sent at
    /// `sent_at` in `round` and arriving at `at`; no rate, not late, no
    /// stamp.
    #[inline]
    fn direct(at: Time, sent_at: Time, round: u32, sender: NodeId, to: NodeId, value: f64) -> Msg {
        Msg {
            time: at,
            to,
            sender,
            origin: sender,
            round,
            sent_at,
            rho: 0.0,
            hops: 1,
            late: false,
            stamp: 0,
            value,
            earliest: f64::NEG_INFINITY,
            delay: 0.0,
        }
    }
}

/// The agent a message from `sender` to `to` ranks by at equal times: its
/// receiver, or its sender for an uplink to an infrastructure node
/// (protocol.md "The events of a run").
#[inline]
fn order(to: NodeId, sender: NodeId) -> u32 {
    let (to, sender) = (to.0, sender.0);
    if to & INFRA == 0 {
        to
    } else if sender & INFRA == 0 {
        sender
    } else {
        0
    }
}

/// A message's payload in flight, shared by consecutive sends of the same
/// payload (an agent's ETA to each of its neighbours): everything but the
/// arrival time and the receiver when that is an agent (then the receiver
/// is the rank).
#[derive(Clone, Copy, Debug)]
pub struct MsgBody {
    sender: NodeId,
    /// The receiver when it is an infrastructure node; `None`: the rank.
    infra: Option<NodeId>,
    origin: NodeId,
    round: u32,
    sent_at: Time,
    rho: f64,
    hops: u8,
    late: bool,
    stamp: u32,
    value: f64,
    earliest: f64,
    delay: f64,
}

impl SameBits for MsgBody {
    #[inline]
    fn same_bits(&self, o: &Self) -> bool {
        // Every field compared (`&`, not `&&`): branch-free, and most
        // sends repeat the previous body.
        (self.sender == o.sender)
            & (self.infra == o.infra)
            & (self.origin == o.origin)
            & (self.round == o.round)
            & (self.hops == o.hops)
            & (self.late == o.late)
            & (self.stamp == o.stamp)
            & (self.sent_at.0.to_bits() == o.sent_at.0.to_bits())
            & (self.rho.to_bits() == o.rho.to_bits())
            & (self.value.to_bits() == o.value.to_bits())
            & (self.earliest.to_bits() == o.earliest.to_bits())
            & (self.delay.to_bits() == o.delay.to_bits())
    }
}

impl Keyed for Msg {
    type Body = MsgBody;
    #[inline]
    fn time(&self) -> Time {
        self.time
    }
    #[inline]
    fn rank(&self) -> u32 {
        order(self.to, self.sender)
    }
    #[inline]
    fn body(&self) -> MsgBody {
        MsgBody {
            sender: self.sender,
            infra: (self.to.0 & INFRA != 0).then_some(self.to),
            origin: self.origin,
            round: self.round,
            sent_at: self.sent_at,
            rho: self.rho,
            hops: self.hops,
            late: self.late,
            stamp: self.stamp,
            value: self.value,
            earliest: self.earliest,
            delay: self.delay,
        }
    }
    #[inline]
    fn join(time: Time, rank: u32, b: &MsgBody) -> Msg {
        Msg {
            time,
            to: b.infra.unwrap_or(NodeId(rank)),
            sender: b.sender,
            origin: b.origin,
            round: b.round,
            sent_at: b.sent_at,
            rho: b.rho,
            hops: b.hops,
            late: b.late,
            stamp: b.stamp,
            value: b.value,
            earliest: b.earliest,
            delay: b.delay,
        }
    }
}

/// Message counters of one run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Messages sent (= delivered + late + lost).
    pub sent: u64,
    /// Accepted (delay ≤ h_max).
    pub delivered: u64,
    /// Timed out (delay > h_max).
    pub late: u64,
    /// Lost.
    pub lost: u64,
    /// Downlinks ignored because a newer decision was applied (protocol.md "Fusion").
    pub downlinks_stale: u64,
    /// Downlinks lost.
    pub downlinks_lost: u64,
    /// Late messages that entered a table (protocol.md "Protocol variants", `late: accept`).
    pub late_applied: u64,
    /// Forwards of relayed entries (protocol.md "Topologies"; also counted in `sent`).
    pub relayed: u64,
    /// The largest hop count of an accepted entry (relaying).
    pub max_hops: u64,
}

/// What one ETA message carries besides its addresses, and how its
/// receiver classifies it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Out {
    /// The ETA.
    pub value: f64,
    /// The sender's ETA rate ρ.
    pub rho: f64,
    /// The receiver's timeout for this round (h_max unless adaptive).
    pub timeout: f64,
    /// Deliver late messages too (flagged `late`).
    pub keep_late: bool,
    /// Carry the delay the timeout sees ([`Msg::delay`]): the receiver
    /// learns its timeout from observed delays.
    pub observe: bool,
    /// The sender's earliest feasible arrival L (protocol.md "Actuator limits"; −∞: none).
    pub earliest: f64,
    /// The link's own loss probability p_link for this message (protocol.md "Topologies":
    /// 1 out of range, the distance loss otherwise; 0 without a link
    /// model).
    pub link_loss: f64,
}

/// A timer request of a topology handler: (timer id, ranking agent, when;
/// `None` cancels).
pub type TimerRequest = (u32, u32, Option<Time>);

/// What the network offers a topology during one handler: sampling,
/// classification, counting, sending and timers.
pub struct Net<'a> {
    /// Per-message delay model.
    pub(crate) delay: &'a DelayModel,
    /// Per-message loss model with its run state.
    pub(crate) loss: &'a mut LossModel,
    /// Timeout (s).
    pub(crate) h_max: f64,
    /// The run's network stream.
    pub(crate) rng: &'a mut Stream,
    /// Counters.
    pub(crate) counters: &'a mut Counters,
    /// Outgoing messages.
    pub(crate) streams: &'a mut Streams<Msg>,
    /// Timers the handler asks for, applied after it returns.
    pub(crate) timers: &'a mut Vec<TimerRequest>,
    /// The medium with its run state.
    pub(crate) medium: &'a mut medium::MediumModel,
    /// A transport of a program's own, with its run state.
    pub(crate) transport: Option<&'a mut TransportModel>,
    /// The wake-up that transport asked for.
    pub(crate) wake: &'a mut Wakes,
    /// What a transport may rely on about the topology.
    pub(crate) shape: transport::Shape,
    /// The current instant.
    pub(crate) now: Time,
}

impl Net<'_> {
    /// The timeout h_max (s).
    #[inline]
    pub fn h_max(&self) -> f64 {
        self.h_max
    }

    /// Sends a counted message from agent `from` to `to` on link `link` at
    /// time `t` in round `round`: one loss draw then one delay draw (always
    /// both, protocol.md "Fusion"), then the medium's wait, classified as lost, late
    /// (wait + delay later than `out.timeout`) or delivered; delivered ones
    /// are queued, and late ones too when `out.keep_late`.
    #[inline(always)]
    pub fn send(&mut self, t: Time, round: u32, from: usize, to: NodeId, link: usize, out: Out) {
        let origin = NodeId::of_agent(from as u32);
        self.transmit(t, from, to, link, out, (origin, round, t, 1));
    }

    /// Forwards entry `msg` from agent `from` (which just received it) to
    /// `to` on link `link` (protocol.md "Topologies" relaying): counted as sent and
    /// relayed, with its own loss and delay draws; it keeps its origin,
    /// round and send time, travels one hop more, and is late when its age
    /// at arrival exceeds `out.timeout`.
    pub fn relay(&mut self, msg: &Msg, from: usize, to: NodeId, link: usize, out: Out) {
        self.counters.relayed += 1;
        let head = (
            msg.origin,
            msg.round,
            msg.sent_at,
            msg.hops.saturating_add(1),
        );
        self.transmit(msg.time, from, to, link, out, head);
    }

    /// [`Net::send`] and [`Net::relay`]: `head` is the entry's (origin,
    /// origin round, origin send time, hops); the timeout applies to the
    /// age since the origin's send. A transport of a program's own takes
    /// the message over; the built-in one decides its fate here.
    #[inline(always)]
    fn transmit(
        &mut self,
        t: Time,
        from: usize,
        to: NodeId,
        link: usize,
        out: Out,
        head: (NodeId, u32, Time, u8),
    ) {
        self.counters.sent += 1;
        if self.transport.is_some() {
            return self.carry(Packet {
                sent: t,
                from,
                to,
                link,
                out,
                head,
            });
        }
        let lost = self.loss.lost(self.rng, link, out.link_loss);
        let link = Link {
            round: head.1,
            from,
            to: to.agent(),
        };
        let h = self.delay.with(|m| m.sample(self.rng, link));
        // Waiting for the medium counts against the timeout, and a lost
        // message occupies a shared channel too (protocol.md "Topologies").
        let wait = self.medium.wait(t.0, from);
        match h {
            _ if lost => self.counters.lost += 1,
            None => self.counters.lost += 1,
            Some(h) => {
                let h = wait + h;
                let hop = Hop {
                    sent: t,
                    from,
                    to,
                    head,
                };
                transport::arrive(self.counters, self.streams, hop, out, h, Time(t.0 + h));
            }
        }
    }

    /// Hands a message to a transport of a program's own (out of line: the
    /// built-in transport's path stays lean).
    #[cold]
    #[inline(never)]
    fn carry(&mut self, p: Packet) {
        let now = self.now;
        self.with_transport(now, |tr, wire| tr.send(p, wire));
    }

    /// A wake-up of a transport of a program's own at the current instant:
    /// it reports what arrived by now (and may ask for its next wake).
    /// `horizon` is the run's next event (after this one).
    pub(crate) fn wake(&mut self, horizon: Time) {
        *self.wake = Wakes::default();
        self.with_transport(horizon, |tr, wire| tr.wake(wire));
    }

    /// Whether the transport wants the agents' motion after control instants.
    pub(crate) fn follows_motion(&self) -> bool {
        self.transport
            .as_deref()
            .is_some_and(|tr| tr.get().follows_motion())
    }

    /// The agents' motion after the control instant now, to the transport.
    pub(crate) fn motion(&mut self, agents: &[transport::Motion]) {
        let now = self.now;
        self.with_transport(now, |tr, wire| tr.motion(now, agents, wire));
    }

    /// Calls `f` with the program's transport and the wire it reports
    /// through now (nothing without one); nothing is handed over before
    /// `horizon`.
    fn with_transport(
        &mut self,
        horizon: Time,
        f: impl FnOnce(&mut dyn transport::Transport, &mut Wire),
    ) {
        if let Some(tr) = self.transport.as_deref_mut() {
            let mut wire = Wire {
                now: self.now,
                horizon,
                shape: self.shape,
                counters: self.counters,
                streams: self.streams,
                wake: self.wake,
                rng: self.rng,
            };
            f(tr.get_mut(), &mut wire);
        }
    }

    /// Draws one delay from `model` on this run's network stream (for a
    /// topology's own uncounted links, e.g. downlinks).
    pub fn sample(&mut self, model: &DelayModel, link: Link) -> Option<f64> {
        model.get().sample(self.rng, link)
    }

    /// Whether the next message on `link` of `model` is lost, drawn from
    /// this run's network stream (a topology's own uncounted links).
    pub fn lost(&mut self, model: &mut LossModel, link: usize) -> bool {
        model.lost(self.rng, link, 0.0)
    }

    /// The run's counters (a topology counts its own links' outcomes).
    pub fn counters(&mut self) -> &mut Counters {
        self.counters
    }

    /// Queues an uncounted message from `sender` (its own origin) arriving
    /// at `to` at time `at`, with the sender's sequence number `stamp`.
    #[allow(clippy::too_many_arguments)]
    pub fn post(
        &mut self,
        at: Time,
        sent_at: Time,
        round: u32,
        sender: NodeId,
        to: NodeId,
        value: f64,
        stamp: u32,
    ) {
        self.streams.send(Msg {
            stamp,
            ..Msg::direct(at, sent_at, round, sender, to, value)
        });
    }

    /// Asks for timer `id` at `at`, ranked by agent `order` (replaces a
    /// pending one).
    pub fn set_timer(&mut self, id: u32, order: u32, at: Time) {
        self.timers.push((id, order, Some(at)));
    }

    /// Cancels timer `id`.
    pub fn cancel_timer(&mut self, id: u32) {
        self.timers.push((id, 0, None));
    }
}

metric_group! {
    /// The messages of a run, by what became of them.
    pub struct MessageMetrics {
        /// Messages sent (= delivered + late + lost).
        messages_sent: u64 = "—",
        /// Messages delivered in time.
        messages_delivered: u64 = "—",
        /// Messages later than h_max.
        messages_late: u64 = "—",
        /// Messages lost.
        messages_lost: u64 = "—",
    }
}

impl Counters {
    /// The run's message metrics.
    pub fn messages(&self) -> MessageMetrics {
        MessageMetrics {
            messages_sent: self.sent,
            messages_delivered: self.delivered,
            messages_late: self.late,
            messages_lost: self.lost,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::Queue;

    /// Messages come out of a stream exactly as sent (every field, bit for
    /// bit), in key order, whether consecutive sends share a body (an
    /// agent's ETA to each neighbour) or differ only in a zero's sign.
    #[test]
    fn streams_return_every_message_exactly_with_shared_bodies() {
        let mut sent = Vec::new();
        for (i, value) in [12.5, 12.5, -0.0, 0.0, 0.0, f64::NAN, f64::NAN, 7.25]
            .into_iter()
            .enumerate()
        {
            let sender = NodeId::of_agent((i / 2) as u32);
            let to = if i == 4 {
                NodeId::of_infra(0)
            } else {
                NodeId::of_agent(9 - i as u32)
            };
            let mut m = Msg::direct(Time(10.0 - i as f64 * 0.5), Time(1.0), 3, sender, to, value);
            m.hops = (i % 3) as u8 + 1;
            m.late = i % 2 == 0;
            m.rho = if i < 4 { 0.25 } else { -0.25 };
            sent.push(m);
        }
        let mut streams = Streams::default();
        let mut q = Queue::new();
        for m in &sent {
            streams.send(*m);
        }
        streams.flush(&mut q);
        let mut got = Vec::new();
        while let Some((slot, _)) = q.pop() {
            let crate::kernel::Slot::Stream(id) = slot else {
                panic!("{slot:?}")
            };
            got.push(streams.take(id, &mut q).unwrap());
        }
        assert_eq!(got.len(), sent.len());
        // Sent at decreasing times: they arrive in reverse order.
        for (g, s) in got.iter().zip(sent.iter().rev()) {
            let bits = |m: &Msg| {
                (
                    m.time.0.to_bits(),
                    m.to,
                    m.sender,
                    m.origin,
                    m.round,
                    m.sent_at.0.to_bits(),
                    m.rho.to_bits(),
                    m.hops,
                    m.late,
                    m.stamp,
                    m.value.to_bits(),
                    m.earliest.to_bits(),
                )
            };
            assert_eq!(bits(g), bits(s));
        }
        assert!(got.windows(2).all(|w| w[0].time < w[1].time));
    }
}
