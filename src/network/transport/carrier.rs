//! What the packet-network transports (`ns3`, `csma`) share: the agents'
//! messages as packets of a network simulated ahead of the run, in integer
//! nanoseconds, and the conservative synchronisation with the run
//! (docs/reference/ns3.md "Synchronisation").
//!
//! The network is a [`Network`]: it is told where the nodes move and what
//! they send, and runs on request up to an instant, reporting receptions.
//! The [`Carrier`] turns the run's messages into packets (one broadcast
//! per agent send to agents, one unicast to the central unit), delivers
//! each reception to the message's receiver, loses what was not received
//! by its expiry, and advances the network only up to the run's horizon.

use super::{Motion, Packet, Wire};
use crate::input::{Check, InputError};
use crate::network::NodeId;
use crate::time::Time;
use rand::RngExt;

/// An ns time (integer nanoseconds) of an instant (s).
pub(crate) fn ns(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// A packet network simulated ahead of the run. Nodes are the agents, in
/// order, then the central unit when the topology has one; times are
/// integer nanoseconds, and no call carries a time before the network's
/// clock.
pub(crate) trait Network {
    /// Starts a run of `nodes` nodes; `run` is the run's own number for
    /// the network's random draws.
    fn begin(&mut self, nodes: usize, run: u64);
    /// From `at`, node `node` is at `m.position` moving at `m.velocity`.
    fn motion(&mut self, at: i64, node: usize, m: &Motion);
    /// At `at`, node `from` sends packet `id` to node `to` (`None`: to all).
    fn send(&mut self, at: i64, id: u32, from: usize, to: Option<usize>);
    /// Processes the events before `until`; with `stop`, stops after the
    /// first event in which a node receives a packet. Each reception is
    /// pushed to `rx` as (packet id, node, ns).
    fn run(&mut self, until: i64, stop: bool, rx: &mut Vec<(u32, usize, i64)>);
}

/// One packet: one send instant of one agent.
#[derive(Clone, Debug)]
struct Flight {
    id: u32,
    /// When it was handed over, by whom, and the entry it carries.
    sent: Time,
    from: usize,
    head: (NodeId, u32, Time, u8),
    /// When it is lost to the receivers that have not received it.
    expires: Time,
    /// The message to each receiver, by receiver node (`None` once
    /// delivered), and how many still wait.
    waiting: Vec<(usize, Option<Packet>)>,
    left: usize,
}

impl Flight {
    fn add(&mut self, node: usize, p: Packet) {
        let k = self.waiting.partition_point(|(n, _)| *n < node);
        self.waiting.insert(k, (node, Some(p)));
        self.left += 1;
    }

    /// The message to `node`, if it still waits for it.
    fn take(&mut self, node: usize) -> Option<Packet> {
        let k = self.waiting.binary_search_by_key(&node, |(n, _)| *n).ok()?;
        let p = self.waiting[k].1.take()?;
        self.left -= 1;
        Some(p)
    }

    fn broadcast(&self) -> bool {
        self.waiting
            .first()
            .and_then(|(_, p)| p.as_ref())
            .is_some_and(|q| q.to.agent().is_some())
    }
}

/// How the packets leave and expire.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Timing {
    /// Each packet leaves U(0, jitter) s after it is handed over.
    pub(crate) jitter: f64,
    /// Lost to whoever has not received it this long after it leaves (s).
    pub(crate) lifetime: f64,
}

/// The run state of a packet-network transport.
#[derive(Default)]
pub(crate) struct Carrier {
    agents: usize,
    started: bool,
    next_id: u32,
    /// In id order.
    flights: Vec<Flight>,
    receptions: Vec<(u32, usize, i64)>,
}

/// A transport's run state kept beside its parameters, which are cloned
/// (one copy per worker), compared and printed as the model: a copy starts
/// afresh, any two are equal, and it prints as its type's name, so that
/// only the parameters identify a transport.
#[derive(Default)]
pub(crate) struct RunState<T>(pub(crate) T);

impl<T: Default> Clone for RunState<T> {
    fn clone(&self) -> Self {
        RunState::default()
    }
}

impl<T> PartialEq for RunState<T> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<T> std::fmt::Debug for RunState<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let name = std::any::type_name::<T>();
        write!(f, "RunState<{}>", name.rsplit("::").next().unwrap_or(name))
    }
}

impl<T> std::ops::Deref for RunState<T> {
    type Target = T;
    fn deref(&self) -> &T {
        &self.0
    }
}

impl<T> std::ops::DerefMut for RunState<T> {
    fn deref_mut(&mut self) -> &mut T {
        &mut self.0
    }
}

impl Carrier {
    /// Prepares a run of `agents` agents (the network starts at the first
    /// motion or send).
    pub(crate) fn reset(&mut self, agents: usize) {
        self.agents = agents;
        self.started = false;
        self.next_id = 0;
        self.flights.clear();
    }

    /// The network's run starts: its number is the run's network stream's
    /// first draw; the central unit's node, when the topology has a unit,
    /// is placed at `unit`.
    fn start(&mut self, net: &mut impl Network, unit: [f64; 3], wire: &mut Wire) {
        self.started = true;
        let run: u64 = wire.rng().random::<u64>() >> 1;
        let with_unit = wire.has_unit();
        net.begin(self.agents + usize::from(with_unit), run);
        if with_unit {
            let m = Motion {
                position: unit,
                velocity: [0.0; 3],
            };
            net.motion(0, self.agents, &m);
        }
    }

    /// After a control instant at `t`: each agent's node moves.
    pub(crate) fn motion(
        &mut self,
        net: &mut impl Network,
        unit: [f64; 3],
        t: Time,
        agents: &[Motion],
        wire: &mut Wire,
    ) {
        if !self.started {
            self.start(net, unit, wire);
        }
        for (i, m) in agents.iter().enumerate() {
            net.motion(ns(t.0), i, m);
        }
    }

    /// `p` is handed over: the same entry from the same agent at the same
    /// instant to other agents joins its broadcast, anything else is a new
    /// packet.
    pub(crate) fn send(
        &mut self,
        net: &mut impl Network,
        unit: [f64; 3],
        timing: Timing,
        p: Packet,
        wire: &mut Wire,
    ) {
        if !self.started {
            self.start(net, unit, wire);
        }
        let broadcast = p.to.agent().is_some();
        let node = p.to.agent().unwrap_or(self.agents);
        debug_assert!(
            broadcast || wire.has_unit(),
            "a message to a unit the topology has not"
        );
        if broadcast
            && let Some(f) = self
                .flights
                .iter_mut()
                .rev()
                .take_while(|f| f.sent == p.sent)
                .find(|f| f.from == p.from && f.head == p.head && f.broadcast())
        {
            f.add(node, p);
            return;
        }
        let jitter = if timing.jitter > 0.0 {
            timing.jitter * wire.rng().random::<f64>()
        } else {
            0.0
        };
        let leaves = p.sent.0 + jitter;
        let id = self.next_id;
        self.next_id += 1;
        let to = (!broadcast).then_some(self.agents);
        self.flights.push(Flight {
            id,
            sent: p.sent,
            from: p.from,
            head: p.head,
            expires: Time(leaves + timing.lifetime),
            waiting: vec![(node, Some(p))],
            left: 1,
        });
        net.send(ns(leaves), id, p.from, to);
        wire.wake_at(wire.now());
    }

    /// Woken: what expired is lost, then the network runs up to the
    /// earlier of the horizon and the next expiry (to its first reception
    /// when the topology reacts to deliveries), and each reception is
    /// delivered at its instant.
    pub(crate) fn wake(&mut self, net: &mut impl Network, wire: &mut Wire) {
        let now = wire.now();
        self.flights.retain(|f| {
            if f.expires.0 > now.0 {
                return true;
            }
            for p in f.waiting.iter().filter_map(|(_, p)| p.as_ref()) {
                wire.lose(p);
            }
            false
        });
        let Some(expiry) = self.flights.iter().map(|f| f.expires.0).reduce(f64::min) else {
            return;
        };
        let until = wire.horizon().0.min(expiry);
        let stop = wire.reactive();
        let mut rx = std::mem::take(&mut self.receptions);
        rx.clear();
        net.run(ns(until), stop, &mut rx);
        let mut received = None;
        for &(id, node, t) in &rx {
            let at = Time((t as f64 * 1e-9).max(now.0));
            received = Some(at);
            let Ok(k) = self.flights.binary_search_by_key(&id, |f| f.id) else {
                continue;
            };
            let f = &mut self.flights[k];
            let Some(p) = f.take(node) else {
                continue;
            };
            wire.deliver(&p, at);
            if f.left == 0 {
                self.flights.remove(k);
            }
        }
        self.receptions = rx;
        if !self.flights.is_empty() {
            // After a reception that stopped the network, at it; else at
            // the instant it was run to.
            let next = match received {
                Some(at) if stop => at,
                _ => Time(until),
            };
            wire.wake_at(next);
        }
    }
}

/// A position given as up to three values, padded with zeros.
pub(crate) fn point(v: &[f64]) -> [f64; 3] {
    let mut p = [0.0; 3];
    p[..v.len().min(3)].copy_from_slice(&v[..v.len().min(3)]);
    p
}

/// Checks the settings both packet-network transports have: the payload
/// size, the unit's position, the jitter and the lifetime.
pub(crate) fn check_common(
    c: &Check,
    path: &str,
    packet_size: u32,
    unit_position: &[f64],
    t: Timing,
) -> Result<(), InputError> {
    if !(4..=1472).contains(&packet_size) {
        return Err(c.err(
            &format!("{path}.packet_size"),
            "expected 4 … 1472 bytes (one UDP datagram in one frame)",
        ));
    }
    if unit_position.len() > 3 {
        return Err(c.err(
            &format!("{path}.unit_position"),
            "expected at most 3 values",
        ));
    }
    for (i, x) in unit_position.iter().enumerate() {
        c.finite(&format!("{path}.unit_position.{i}"), *x)?;
    }
    c.nonneg(&format!("{path}.jitter"), t.jitter)?;
    c.positive(&format!("{path}.lifetime"), t.lifetime)?;
    for (key, v) in [("jitter", t.jitter), ("lifetime", t.lifetime)] {
        if v > 1e3 {
            return Err(c.err(&format!("{path}.{key}"), "expected at most 1000 s"));
        }
    }
    Ok(())
}
