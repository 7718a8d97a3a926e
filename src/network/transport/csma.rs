//! `csma`: an embedded 802.11 DCF-style contention channel
//! (docs/reference/csma.md): carrier sense within range, DIFS and random
//! backoff in slots frozen while the channel is busy, collisions where
//! transmissions overlap at a receiver, broadcasts without acknowledgement,
//! unicasts acknowledged and retried. Exact in event time (integer
//! nanoseconds), through the same packet carrier as the `ns3` transport,
//! without ns-3.
//!
//! It is a transport rather than a medium: whether a frame arrives depends
//! on frames sent after it (a later transmission can collide with it), so
//! its fate cannot be decided when it is sent.

use super::carrier::{Carrier, Network, RunState, Timing, check_common, ns, point};
use super::{Motion, Packet, Transport, Wire};
use crate::input::{Check, InputError};
use crate::time::Time;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};

fn six() -> f64 {
    6.0
}
fn packet_size() -> u32 {
    64
}
fn slot() -> f64 {
    9e-6
}
fn sifs() -> f64 {
    16e-6
}
fn cw_min() -> u32 {
    15
}
fn cw_max() -> u32 {
    1023
}
fn retry_limit() -> u32 {
    7
}
fn lifetime() -> f64 {
    0.5
}

/// The rates of 802.11a OFDM (Mb/s).
const RATES: [f64; 8] = [6.0, 9.0, 12.0, 18.0, 24.0, 36.0, 48.0, 54.0];
/// Bytes a message's frame adds to its payload: UDP 8, IPv4 20, LLC/SNAP
/// 8, MAC header 24, FCS 4.
const OVERHEAD: u32 = 64;
/// An acknowledgement frame (bytes).
const ACK_BYTES: u32 = 14;

/// An 802.11 DCF contention channel (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Csma {
    /// The data rate of every frame (Mb/s, an 802.11a rate; default 6).
    #[serde(default = "six")]
    pub data_rate: f64,
    /// The UDP payload of a message (bytes, 4 … 1472; default 64).
    #[serde(default = "packet_size")]
    pub packet_size: u32,
    /// Carrier sense and reception range (m): a node hears a transmission
    /// from within it, and nothing from beyond. Default: every node hears
    /// every other.
    #[serde(default)]
    pub range: Option<f64>,
    /// Capture: a frame being received survives a later overlapping one
    /// received weaker by at least `ratio_db` (powers falling with
    /// distance^exponent). Default: every overlap loses both.
    #[serde(default)]
    pub capture: Option<Capture>,
    /// The slot time (s; default 9 µs).
    #[serde(default = "slot")]
    pub slot: f64,
    /// SIFS (s; default 16 µs); DIFS is SIFS + 2 slots.
    #[serde(default = "sifs")]
    pub sifs: f64,
    /// The smallest contention window (slots; default 15).
    #[serde(default = "cw_min")]
    pub cw_min: u32,
    /// The largest contention window (slots; default 1023).
    #[serde(default = "cw_max")]
    pub cw_max: u32,
    /// Retransmissions of an unacknowledged unicast before it is dropped
    /// (default 7).
    #[serde(default = "retry_limit")]
    pub retry_limit: u32,
    /// The central unit's position (one value per axis; default the origin).
    #[serde(default)]
    pub unit_position: Vec<f64>,
    /// Each message leaves a uniform random time in [0, jitter] after it
    /// is handed over (s; default 0).
    #[serde(default)]
    pub jitter: f64,
    /// A message not received within this long after it leaves is lost;
    /// a frame still queued then is dropped (s; default 0.5).
    #[serde(default = "lifetime")]
    pub lifetime: f64,
    /// The packets in the channel (run state).
    #[serde(skip)]
    #[schemars(skip)]
    carrier: RunState<Carrier>,
    /// The channel (run state).
    #[serde(skip)]
    #[schemars(skip)]
    dcf: RunState<Box<Dcf>>,
}

/// The capture rule of [`Csma::capture`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Capture {
    /// The power ratio a frame keeps over a later one (dB, ≥ 0).
    pub ratio_db: f64,
    /// The path-loss exponent n (> 0; default 3).
    #[serde(default = "three")]
    pub exponent: f64,
}

fn three() -> f64 {
    3.0
}

/// The duration of a frame of `bytes` bytes at `rate` Mb/s (ns): 20 µs of
/// preamble and header, then 4 µs OFDM symbols of 4·rate bits carrying 16
/// service bits, the frame and 6 tail bits.
fn airtime(bytes: u32, rate: f64) -> i64 {
    let bits = 22.0 + 8.0 * f64::from(bytes);
    let symbols = (bits / (4.0 * rate)).ceil() as i64;
    20_000 + 4_000 * symbols
}

/// A frame waiting at its node.
#[derive(Clone, Copy, Debug)]
struct Frame {
    id: u32,
    to: Option<usize>,
    queued: i64,
    retries: u32,
}

/// A node's channel access state.
#[derive(Clone, Debug, Default)]
struct Node {
    position: [f64; 3],
    velocity: [f64; 3],
    moved: i64,
    frames: VecDeque<Frame>,
    /// Transmissions it hears now (its own excluded).
    busy: u32,
    /// When the channel last became idle for it.
    idle_since: i64,
    /// Backoff slots left, counted from `count_from` while idle.
    backoff: u32,
    count_from: i64,
    cw: u32,
    /// Its pending access instant, and the generation that names it.
    access: Option<i64>,
    generation: u64,
    sending: bool,
    awaiting_ack: bool,
}

/// A transmission on the air.
#[derive(Clone, Debug)]
struct Tx {
    key: u64,
    from: usize,
    end: i64,
    /// The data frame's packet id and receiver, or the acknowledged node.
    data: Option<Frame>,
    ack_to: usize,
    /// The nodes in range at its start.
    hearers: Vec<usize>,
    /// Nodes where it was corrupted (an overlap, or their own sending).
    bad: Vec<bool>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Ev {
    Enqueue(usize, u32, Option<usize>),
    Motion(usize),
    Access(usize, u64),
    End(u64),
    Ack(usize, usize),
    AckTimeout(usize, u64),
}

/// The channel's run state.
#[derive(Clone, Debug)]
struct Dcf {
    now: i64,
    seq: u64,
    events: BinaryHeap<Reverse<(i64, u64, Ev)>>,
    /// Motions waiting for their instant, in the order they come due
    /// (they are given in time order), with their sequence numbers.
    motions: VecDeque<(u64, Motion)>,
    nodes: Vec<Node>,
    air: Vec<Tx>,
    next_key: u64,
    rng: ChaCha8Rng,
    /// Settings in ns.
    slot: i64,
    sifs: i64,
    difs: i64,
    data: i64,
    ack: i64,
    lifetime: i64,
    cw_min: u32,
    cw_max: u32,
    retry_limit: u32,
    range: Option<f64>,
    capture: Option<Capture>,
}

impl Default for Dcf {
    fn default() -> Self {
        Dcf {
            now: 0,
            seq: 0,
            events: BinaryHeap::new(),
            motions: VecDeque::new(),
            nodes: Vec::new(),
            air: Vec::new(),
            next_key: 0,
            rng: ChaCha8Rng::seed_from_u64(0),
            slot: 0,
            sifs: 0,
            difs: 0,
            data: 0,
            ack: 0,
            lifetime: 0,
            cw_min: 0,
            cw_max: 0,
            retry_limit: 0,
            range: None,
            capture: None,
        }
    }
}

impl Dcf {
    fn at(&mut self, t: i64, ev: Ev) {
        self.seq += 1;
        self.events.push(Reverse((t.max(self.now), self.seq, ev)));
    }

    /// Node `i`'s position now.
    fn position(&self, i: usize) -> [f64; 3] {
        let n = &self.nodes[i];
        let dt = (self.now - n.moved) as f64 * 1e-9;
        std::array::from_fn(|k| n.position[k] + n.velocity[k] * dt)
    }

    /// Whether node `j`, receiving `a`'s frame, keeps it while `b`'s
    /// overlaps it: with capture, when a's power at j exceeds b's by the
    /// capture ratio, i.e. (d_bj / d_aj)^n ≥ 10^(ratio/10).
    fn captures(&self, a: usize, b: usize, j: usize) -> bool {
        let Some(c) = self.capture else {
            return false;
        };
        let (da, db) = (self.distance2(a, j).sqrt(), self.distance2(b, j).sqrt());
        // Power ratio in dB: 10·n·log10(d_b / d_a).
        da > 0.0 && 10.0 * c.exponent * (db / da).log10() >= c.ratio_db
    }

    /// The squared distance between nodes `a` and `b` now.
    fn distance2(&self, a: usize, b: usize) -> f64 {
        let (p, q) = (self.position(a), self.position(b));
        (0..3).map(|k| (p[k] - q[k]).powi(2)).sum()
    }

    /// Whether `a` and `b` hear each other now.
    fn hear(&self, a: usize, b: usize) -> bool {
        self.range.is_none_or(|r| self.distance2(a, b) <= r * r)
    }

    fn draw(&mut self, cw: u32) -> u32 {
        self.rng.random_range(0..=cw)
    }

    /// Schedules node `i`'s access: at once when it has no backoff left
    /// and the channel has been idle for DIFS, else after DIFS and its
    /// backoff slots (slot boundaries counted from the end of the last
    /// busy period plus DIFS).
    fn schedule_access(&mut self, i: usize) {
        let (now, difs, slot) = (self.now, self.difs, self.slot);
        let n = &mut self.nodes[i];
        if n.sending || n.awaiting_ack || n.frames.is_empty() || n.busy > 0 || n.access.is_some() {
            return;
        }
        // The countdown runs from DIFS after the channel became idle, or
        // from when it was (re)started, whichever is later.
        let from = n.count_from.max(n.idle_since + difs);
        let at = if from < now && ((now - from) / slot) >= i64::from(n.backoff) {
            n.backoff = 0;
            now
        } else {
            from + i64::from(n.backoff) * slot
        };
        n.generation += 1;
        n.access = Some(at);
        let g = n.generation;
        self.at(at, Ev::Access(i, g));
    }

    /// A frame was queued at node `i` now.
    fn queued(&mut self, i: usize) {
        let (now, difs, slot) = (self.now, self.difs, self.slot);
        let n = &mut self.nodes[i];
        if n.frames.len() > 1 || n.sending || n.awaiting_ack {
            return;
        }
        if n.busy == 0 {
            // The slots a backoff counted down meanwhile are spent.
            let start = n.count_from.max(n.idle_since + difs);
            if now > start {
                let done = ((now - start) / slot).min(i64::from(n.backoff));
                n.backoff -= done as u32;
                n.count_from = start + done * slot;
            }
        }
        if n.backoff == 0 {
            if n.busy == 0 && now - n.idle_since >= difs {
                // Idle for DIFS already: it goes once the channel has
                // stayed idle DIFS more.
                n.count_from = now + difs;
            } else {
                // Busy, or idle for less than DIFS: a backoff.
                let cw = n.cw;
                let b = self.draw(cw);
                let n = &mut self.nodes[i];
                n.backoff = b;
                n.count_from = n.idle_since + difs;
            }
        }
        self.schedule_access(i);
    }

    /// Node `i` starts hearing one more transmission.
    fn busy(&mut self, i: usize) {
        let (now, slot, difs) = (self.now, self.slot, self.difs);
        let n = &mut self.nodes[i];
        n.busy += 1;
        if n.busy > 1 {
            return;
        }
        if let Some(a) = n.access
            && a > now
        {
            // Frozen: the slots that passed are spent.
            let from = n.count_from.max(n.idle_since + difs);
            let done = ((now - from) / slot).max(0).min(i64::from(n.backoff));
            n.backoff -= done as u32;
            n.access = None;
            n.generation += 1;
        }
    }

    /// Node `i` hears one transmission fewer.
    fn idle(&mut self, i: usize) {
        let n = &mut self.nodes[i];
        n.busy -= 1;
        if n.busy == 0 {
            n.idle_since = self.now;
            n.count_from = self.now + self.difs;
            self.schedule_access(i);
        }
    }

    /// Node `from` puts a frame on the air (`data`, or an acknowledgement
    /// to `ack_to`).
    fn transmit(&mut self, from: usize, data: Option<Frame>, ack_to: usize) {
        let nodes = self.nodes.len();
        let hearers: Vec<usize> = (0..nodes).filter(|&j| j != from && self.hear(from, j)).collect();
        let mut bad = vec![false; nodes];
        for k in 0..self.air.len() {
            let other = self.air[k].from;
            // Where both are heard, the later one is lost, and so is the
            // earlier unless it is captured (received that much stronger);
            // a sender receives nothing.
            for &j in &hearers {
                if j == other {
                    bad[j] = true;
                } else if self.air[k].hearers.binary_search(&j).is_ok() {
                    bad[j] = true;
                    if !self.captures(other, from, j) {
                        self.air[k].bad[j] = true;
                    }
                }
            }
            self.air[k].bad[from] = true;
            bad[other] = true;
        }
        let dur = if data.is_some() { self.data } else { self.ack };
        let key = self.next_key;
        self.next_key += 1;
        for &j in &hearers {
            self.busy(j);
        }
        self.air.push(Tx {
            key,
            from,
            end: self.now + dur,
            data,
            ack_to,
            hearers,
            bad,
        });
        self.at(self.now + dur, Ev::End(key));
    }

    /// Node `i`'s access instant: its first frame still in its lifetime
    /// goes on the air.
    fn access(&mut self, i: usize) {
        let now = self.now;
        let lifetime = self.lifetime;
        let n = &mut self.nodes[i];
        n.access = None;
        while n.frames.front().is_some_and(|f| f.queued + lifetime <= now) {
            n.frames.pop_front();
        }
        let Some(&f) = n.frames.front() else {
            return;
        };
        n.sending = true;
        n.backoff = 0;
        self.transmit(i, Some(f), 0);
    }

    /// A frame leaves node `i` (acknowledged, broadcast, or given up): the
    /// contention window resets and a new backoff is drawn.
    fn done(&mut self, i: usize) {
        self.nodes[i].frames.pop_front();
        self.nodes[i].cw = self.cw_min;
        self.after(i);
    }

    /// After a transmission of node `i`: a fresh backoff from its window.
    fn after(&mut self, i: usize) {
        let cw = self.nodes[i].cw;
        let b = self.draw(cw);
        let now = self.now;
        let n = &mut self.nodes[i];
        n.backoff = b;
        if n.busy == 0 {
            n.idle_since = n.idle_since.max(now);
            n.count_from = n.idle_since + self.difs;
        }
        self.schedule_access(i);
    }

    fn end(&mut self, key: u64, rx: &mut Vec<(u32, usize, i64)>) -> bool {
        let Some(k) = self.air.iter().position(|t| t.key == key) else {
            return false;
        };
        let tx = self.air.swap_remove(k);
        for &j in &tx.hearers {
            self.idle(j);
        }
        let mut received = false;
        match tx.data {
            Some(f) => {
                self.nodes[tx.from].sending = false;
                match f.to {
                    None => {
                        for &j in &tx.hearers {
                            if !tx.bad[j] {
                                rx.push((f.id, j, tx.end));
                                received = true;
                            }
                        }
                        self.done(tx.from);
                    }
                    Some(to) => {
                        if tx.hearers.binary_search(&to).is_ok() && !tx.bad[to] {
                            rx.push((f.id, to, tx.end));
                            received = true;
                            self.at(tx.end + self.sifs, Ev::Ack(to, tx.from));
                        }
                        let n = &mut self.nodes[tx.from];
                        n.awaiting_ack = true;
                        n.generation += 1;
                        let g = n.generation;
                        let timeout = tx.end + self.sifs + self.ack + self.slot;
                        self.at(timeout, Ev::AckTimeout(tx.from, g));
                    }
                }
            }
            None => {
                self.nodes[tx.from].sending = false;
                self.schedule_access(tx.from);
                let to = tx.ack_to;
                if tx.hearers.binary_search(&to).is_ok()
                    && !tx.bad[to]
                    && self.nodes[to].awaiting_ack
                {
                    self.nodes[to].awaiting_ack = false;
                    self.nodes[to].generation += 1;
                    self.done(to);
                }
            }
        }
        received
    }

    fn ack_timeout(&mut self, i: usize, g: u64) {
        let n = &mut self.nodes[i];
        if !n.awaiting_ack || n.generation != g {
            return;
        }
        n.awaiting_ack = false;
        let Some(f) = n.frames.front_mut() else {
            return;
        };
        f.retries += 1;
        if f.retries > self.retry_limit {
            self.done(i);
        } else {
            n.cw = (2 * n.cw + 1).min(self.cw_max);
            self.after(i);
        }
    }
}

impl Network for Dcf {
    fn begin(&mut self, nodes: usize, run: u64) {
        self.now = 0;
        self.seq = 0;
        self.events.clear();
        self.motions.clear();
        self.air.clear();
        self.next_key = 0;
        self.rng = ChaCha8Rng::seed_from_u64(run);
        self.nodes.clear();
        self.nodes.resize(
            nodes,
            Node {
                idle_since: i64::MIN / 4,
                count_from: i64::MIN / 4,
                cw: self.cw_min,
                ..Node::default()
            },
        );
    }

    fn motion(&mut self, at: i64, node: usize, m: &Motion) {
        self.seq += 1;
        self.motions.push_back((self.seq, *m));
        self.events.push(Reverse((at.max(self.now), self.seq, Ev::Motion(node))));
    }

    fn send(&mut self, at: i64, id: u32, from: usize, to: Option<usize>) {
        self.at(at, Ev::Enqueue(from, id, to));
    }

    fn run(&mut self, until: i64, stop: bool, rx: &mut Vec<(u32, usize, i64)>) {
        while let Some(&Reverse((t, seq, ev))) = self.events.peek() {
            if t >= until {
                return;
            }
            self.events.pop();
            self.now = t;
            let received = match ev {
                Ev::Enqueue(i, id, to) => {
                    self.nodes[i].frames.push_back(Frame {
                        id,
                        to,
                        queued: t,
                        retries: 0,
                    });
                    self.queued(i);
                    false
                }
                Ev::Motion(i) => {
                    let (s, m) = self.motions.pop_front().expect("queued");
                    debug_assert_eq!(s, seq, "motions come due in the order given");
                    let n = &mut self.nodes[i];
                    (n.position, n.velocity, n.moved) = (m.position, m.velocity, t);
                    false
                }
                Ev::Access(i, g) => {
                    if self.nodes[i].generation == g && self.nodes[i].access == Some(t) {
                        self.access(i);
                    }
                    false
                }
                Ev::End(key) => self.end(key, rx),
                Ev::Ack(from, to) => {
                    // Sent SIFS after the data, without sensing; the node
                    // defers its own access meanwhile.
                    let n = &mut self.nodes[from];
                    n.sending = true;
                    if n.access.take().is_some() {
                        n.generation += 1;
                    }
                    self.transmit(from, None, to);
                    false
                }
                Ev::AckTimeout(i, g) => {
                    self.ack_timeout(i, g);
                    false
                }
            };
            if stop && received {
                return;
            }
        }
    }
}

impl Csma {
    /// How its packets leave and expire.
    fn timing(&self) -> Timing {
        Timing {
            jitter: self.jitter,
            lifetime: self.lifetime,
        }
    }

    /// The channel's settings in ns, given to it once per run.
    fn configure(&mut self) {
        let d = &mut *self.dcf;
        d.slot = ns(self.slot).max(1);
        d.sifs = ns(self.sifs);
        d.difs = d.sifs + 2 * d.slot;
        d.data = airtime(self.packet_size + OVERHEAD, self.data_rate);
        d.ack = airtime(ACK_BYTES, self.data_rate);
        d.lifetime = ns(self.lifetime);
        d.cw_min = self.cw_min;
        d.cw_max = self.cw_max;
        d.retry_limit = self.retry_limit;
        d.range = self.range;
        d.capture = self.capture;
    }

    fn parts(&mut self) -> (&mut Carrier, &mut Dcf, [f64; 3], Timing) {
        let timing = self.timing();
        (&mut self.carrier, &mut self.dcf, point(&self.unit_position), timing)
    }
}

impl Transport for Csma {
    fn reset(&mut self, _links: usize, agents: usize) {
        self.carrier.reset(agents);
        self.configure();
    }

    fn follows_motion(&self) -> bool {
        self.range.is_some() || self.capture.is_some()
    }

    fn motion(&mut self, t: Time, agents: &[Motion], wire: &mut Wire) {
        let (carrier, dcf, unit, _) = self.parts();
        carrier.motion(dcf, unit, t, agents, wire);
    }

    fn send(&mut self, p: Packet, wire: &mut Wire) {
        let (carrier, dcf, unit, timing) = self.parts();
        carrier.send(dcf, unit, timing, p, wire);
    }

    fn wake(&mut self, wire: &mut Wire) {
        let (carrier, dcf, _, _) = self.parts();
        carrier.wake(dcf, wire);
    }

    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if !RATES.contains(&self.data_rate) {
            return Err(c.err(
                &format!("{path}.data_rate"),
                format!("expected an 802.11a rate {RATES:?} Mb/s, got {}", self.data_rate),
            ));
        }
        if let Some(r) = self.range {
            c.positive(&format!("{path}.range"), r)?;
        }
        if let Some(cap) = self.capture {
            c.nonneg(&format!("{path}.capture.ratio_db"), cap.ratio_db)?;
            c.positive(&format!("{path}.capture.exponent"), cap.exponent)?;
        }
        for (key, v) in [("slot", self.slot), ("sifs", self.sifs)] {
            c.positive(&format!("{path}.{key}"), v)?;
            if v > 1e-3 {
                return Err(c.err(&format!("{path}.{key}"), "expected at most 0.001 s"));
            }
        }
        if !(1..=65535).contains(&self.cw_max) {
            return Err(c.err(&format!("{path}.cw_max"), "expected 1 … 65535 slots"));
        }
        if self.cw_min > self.cw_max {
            return Err(c.err(&format!("{path}.cw_min"), "expected at most cw_max"));
        }
        if self.retry_limit > 100 {
            return Err(c.err(&format!("{path}.retry_limit"), "expected at most 100"));
        }
        check_common(c, path, self.packet_size, &self.unit_position, self.timing())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A channel of `nodes` nodes with the default settings, all in range.
    fn channel(nodes: usize) -> Dcf {
        let mut c: Csma = serde_json::from_str("{}").unwrap();
        c.configure();
        let mut d = (**c.dcf).clone();
        d.begin(nodes, 7);
        d
    }

    fn run(d: &mut Dcf, until: i64) -> Vec<(u32, usize, i64)> {
        let mut rx = Vec::new();
        d.run(until, false, &mut rx);
        rx
    }

    const S: i64 = 1_000_000_000;

    #[test]
    fn a_frame_on_an_idle_channel_leaves_after_difs_and_lasts_its_airtime() {
        // 64 bytes of payload + 64 of headers at 6 Mb/s: 20 µs + 44
        // symbols of 4 µs.
        assert_eq!(airtime(128, 6.0), 196_000);
        assert_eq!(airtime(ACK_BYTES, 6.0), 44_000);
        let mut d = channel(3);
        d.send(S, 0, 0, None);
        let rx = run(&mut d, 2 * S);
        // As ns-3 does: it waits DIFS (16 + 2·9 µs) of idle channel first.
        assert_eq!(rx, [(0, 1, S + 230_000), (0, 2, S + 230_000)]);
    }

    #[test]
    fn the_second_frame_waits_difs_and_a_backoff_after_the_first() {
        let mut d = channel(2);
        d.send(S, 0, 0, None);
        d.send(S, 1, 0, None);
        let rx = run(&mut d, 2 * S);
        assert_eq!(rx.len(), 2);
        let gap = rx[1].2 - rx[0].2 - 196_000 - 34_000;
        assert!((0..=15 * 9_000).contains(&gap) && gap % 9_000 == 0, "{rx:?}");
    }

    #[test]
    fn simultaneous_transmissions_collide_and_a_unicast_is_retried() {
        // Two broadcasts starting together: neither arrives anywhere.
        let mut d = channel(3);
        d.send(S, 0, 0, None);
        d.send(S, 1, 1, None);
        assert_eq!(run(&mut d, 2 * S), []);
        // Two unicasts to node 2 starting together collide, and both are
        // retried after a backoff from a doubled window: both arrive.
        let mut d = channel(3);
        d.send(S, 0, 0, Some(2));
        d.send(S, 1, 1, Some(2));
        let rx = run(&mut d, 2 * S);
        let mut got: Vec<u32> = rx.iter().map(|r| r.0).collect();
        got.sort();
        assert_eq!(got, [0, 1], "{rx:?}");
        assert!(rx.iter().all(|r| r.1 == 2 && r.2 > S + 196_000));
    }

    #[test]
    fn a_near_frame_is_captured_over_a_later_far_one() {
        // Node 2 is 1 m from node 0 and 10 m from node 1, which are hidden
        // from each other (11 m apart, range 10.5 m); node 1 starts 10 µs
        // after node 0: without capture both are lost at 2, with a 4 dB
        // capture ratio (30·log10(10) = 30 dB here) node 0's frame
        // survives there.
        let place = |d: &mut Dcf| {
            d.range = Some(10.5);
            for (i, x) in [0.0, 11.0, 1.0].into_iter().enumerate() {
                let m = Motion {
                    position: [x, 0.0, 0.0],
                    velocity: [0.0; 3],
                };
                d.motion(0, i, &m);
            }
            d.send(S, 0, 0, None);
            d.send(S + 10_000, 1, 1, None);
        };
        let mut d = channel(3);
        place(&mut d);
        assert_eq!(run(&mut d, 2 * S), []);
        let mut d = channel(3);
        d.capture = Some(Capture {
            ratio_db: 4.0,
            exponent: 3.0,
        });
        place(&mut d);
        assert_eq!(run(&mut d, 2 * S), [(0, 2, S + 230_000)]);
    }

    #[test]
    fn beyond_range_nothing_is_heard_and_a_unicast_is_dropped_after_its_retries() {
        let mut d = channel(2);
        d.range = Some(10.0);
        let far = Motion {
            position: [20.0, 0.0, 0.0],
            velocity: [0.0; 3],
        };
        d.motion(0, 1, &far);
        d.send(S, 0, 0, None);
        d.send(S, 1, 0, Some(1));
        assert_eq!(run(&mut d, 2 * S), []);
        // The unicast was sent 1 + 7 times (after the broadcast), then
        // dropped: the queue is empty.
        assert_eq!(d.next_key, 1 + 8);
        assert!(d.nodes[0].frames.is_empty());
        // Moving into range (at 1.5 m/s for 10 s), the node hears the next one.
        let closing = Motion {
            position: [20.0, 0.0, 0.0],
            velocity: [-1.5, 0.0, 0.0],
        };
        d.motion(2 * S, 1, &closing);
        d.send(12 * S, 2, 0, None);
        assert_eq!(run(&mut d, 13 * S), [(2, 1, 12 * S + 230_000)]);
    }
}
