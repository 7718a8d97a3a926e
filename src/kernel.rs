//! The event kernel: event kinds, the queue and its same-time ordering,
//! and message streams.
//!
//! # Ordering
//!
//! Events are ordered by the key `(time, kind, agent, seq)` — [`Key`] derives
//! `Ord` in exactly that field order, and [`Kind`]'s discriminants give the
//! same-time order of SPEC §3: message arrival, central-unit deadline,
//! communication round, control instant, agent arrival, trace sample. `agent`
//! is the receiver of a message (the sender for an uplink to the central
//! unit) or the agent of an arrival; `seq` is the scheduling order. An event
//! scheduled at the current time takes its place among those still pending.
//!
//! Each pending event occupies one [`Slot`] of a `priority_queue`: agent
//! timers are rescheduled in place (no stale entries), and the messages of
//! one round form one sorted [`Streams`] entry that holds a single slot keyed
//! by its head, instead of one slot per message.

use crate::time::Time;
use priority_queue::PriorityQueue;
use std::cmp::Reverse;
use std::hash::{BuildHasherDefault, Hasher};

/// Event kinds in same-time processing order (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    /// A message reaches its receiver.
    Message = 0,
    /// The central unit's per-round decision deadline.
    Deadline = 1,
    /// A communication round.
    Round = 2,
    /// A control instant.
    Control = 3,
    /// An agent reaches its final time.
    Arrival = 4,
    /// A trace sample (recording only; never counted as an event).
    Trace = 5,
}

/// The total order of events.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Key {
    /// When.
    pub time: Time,
    /// Kind rank at equal times.
    pub kind: Kind,
    /// Agent index at equal time and kind.
    pub agent: u32,
    /// Scheduling order at equal time, kind and agent.
    pub seq: u64,
}

impl Key {
    /// The key of an event.
    #[inline]
    pub fn new(time: Time, kind: Kind, agent: u32, seq: u64) -> Key {
        Key {
            time,
            kind,
            agent,
            seq,
        }
    }
}

/// The identity of a pending event in the queue.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Slot {
    /// The next control instant.
    Control,
    /// The next communication round.
    Round,
    /// The next trace sample.
    Trace,
    /// The central unit's pending deadline.
    Deadline,
    /// Agent `i`'s arrival at its t_f.
    Arrival(u32),
    /// A stream of messages, keyed by its earliest message.
    Stream(u32),
}

/// Slots are tiny and never iterated into an output: hash them cheaply and
/// deterministically (a multiply-rotate mix of the written words).
#[derive(Default, Clone, Copy)]
pub struct SlotHasher(u64);

impl SlotHasher {
    #[inline]
    fn mix(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

impl Hasher for SlotHasher {
    #[inline]
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.mix(u64::from(*b));
        }
    }
    #[inline]
    fn write_u32(&mut self, v: u32) {
        self.mix(u64::from(v));
    }
    #[inline]
    fn write_u64(&mut self, v: u64) {
        self.mix(v);
    }
    #[inline]
    fn write_isize(&mut self, v: isize) {
        self.mix(v as u64);
    }
    #[inline]
    fn write_usize(&mut self, v: usize) {
        self.mix(v as u64);
    }
}

/// The event queue.
///
/// `pop` leaves the popped slot in the heap until the next queue operation:
/// when its handler reschedules the same slot (the next control instant,
/// the next message of a stream), that is one in-place priority change
/// instead of a removal and an insertion.
#[derive(Default)]
pub struct Queue {
    pq: PriorityQueue<Slot, Reverse<Key>, BuildHasherDefault<SlotHasher>>,
    seq: u64,
    /// The slot last returned by `pop`, still in `pq` unless rescheduled.
    current: Option<Slot>,
}

impl Queue {
    /// An empty queue.
    pub fn new() -> Self {
        Self::default()
    }

    /// Empties the queue for a new run (keeps its allocation).
    pub fn clear(&mut self) {
        self.pq.clear();
        self.seq = 0;
        self.current = None;
    }

    /// Drops the last popped slot if its handler did not reschedule it.
    #[inline]
    fn settle(&mut self) {
        if let Some(c) = self.current.take() {
            if self.pq.peek().is_some_and(|(s, _)| *s == c) {
                self.pq.pop();
            } else {
                self.pq.remove(&c);
            }
        }
    }

    /// Schedules (or reschedules) `slot` at `time`.
    pub fn schedule(&mut self, slot: Slot, time: Time, kind: Kind, agent: u32) {
        self.seq += 1;
        self.schedule_key(slot, Key::new(time, kind, agent, self.seq));
    }

    /// Schedules `slot` with a fully given key (message streams carry their
    /// own scheduling order).
    pub fn schedule_key(&mut self, slot: Slot, key: Key) {
        if self.current == Some(slot) {
            self.current = None;
            self.pq.change_priority(&slot, Reverse(key));
        } else {
            self.pq.push(slot, Reverse(key));
        }
    }

    /// Applies a handler's deadline request: `Some(Some(t))` schedules the
    /// central unit's deadline at t, `Some(None)` cancels it.
    pub fn request_deadline(&mut self, request: Option<Option<Time>>) {
        match request {
            Some(Some(at)) => self.schedule(Slot::Deadline, at, Kind::Deadline, 0),
            Some(None) => self.cancel(Slot::Deadline),
            None => {}
        }
    }

    /// Removes a pending slot, if any.
    pub fn cancel(&mut self, slot: Slot) {
        if self.current == Some(slot) {
            self.current = None;
        }
        self.pq.remove(&slot);
    }

    /// The earliest pending event, without removing it.
    pub fn peek(&mut self) -> Option<(Slot, Key)> {
        self.settle();
        self.pq.peek().map(|(s, k)| (*s, k.0))
    }

    /// Removes and returns the earliest pending event.
    pub fn pop(&mut self) -> Option<(Slot, Key)> {
        self.settle();
        let (s, k) = self.pq.peek().map(|(s, k)| (*s, k.0))?;
        self.current = Some(s);
        Some((s, k))
    }

    /// Number of pending slots.
    pub fn len(&mut self) -> usize {
        self.settle();
        self.pq.len()
    }

    /// True when nothing is pending.
    pub fn is_empty(&mut self) -> bool {
        self.len() == 0
    }
}

/// Where a message goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dest {
    /// An agent.
    Agent(u32),
    /// The central unit.
    Unit,
}

/// A message in flight.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Msg {
    /// Arrival time.
    pub time: Time,
    /// Ordering agent (receiver; sender for uplinks).
    pub order: u32,
    /// Scheduling order.
    pub seq: u64,
    /// Receiver.
    pub dest: Dest,
    /// Sender agent index (for downlinks: the receiver).
    pub sender: u32,
    /// The communication round it belongs to.
    pub round: u32,
    /// Carried value (an ETA, or the unit's t_f on a downlink).
    pub value: f64,
}

impl Msg {
    /// The queue key of this message.
    pub fn key(&self) -> Key {
        Key::new(self.time, Kind::Message, self.order, self.seq)
    }
}

/// Sorted message streams, each occupying one queue slot keyed by its head.
#[derive(Default)]
pub struct Streams {
    streams: Vec<(Vec<Msg>, usize)>,
    free: Vec<u32>,
    /// Messages sent by the current handler, not yet in a stream.
    pub outbox: Vec<Msg>,
    /// Next message scheduling order.
    seq: u64,
}

impl Streams {
    /// Forgets every stream for a new run (keeps allocations).
    pub fn clear(&mut self) {
        self.free.clear();
        for (i, s) in self.streams.iter_mut().enumerate() {
            s.0.clear();
            s.1 = 0;
            self.free.push(i as u32);
        }
        self.outbox.clear();
        self.seq = 0;
    }

    /// Queues a message for the next [`Streams::flush`].
    pub fn send(&mut self, time: Time, dest: Dest, sender: u32, round: u32, value: f64) {
        self.seq += 1;
        let order = match dest {
            Dest::Agent(j) => j,
            Dest::Unit => sender,
        };
        self.outbox.push(Msg {
            time,
            order,
            seq: self.seq,
            dest,
            sender,
            round,
            value,
        });
    }

    /// Turns the outbox into one sorted stream with a queue slot.
    pub fn flush(&mut self, q: &mut Queue) {
        if self.outbox.is_empty() {
            return;
        }
        let id = match self.free.pop() {
            Some(id) => id,
            None => {
                self.streams.push((Vec::new(), 0));
                (self.streams.len() - 1) as u32
            }
        };
        let (buf, head) = &mut self.streams[id as usize];
        std::mem::swap(buf, &mut self.outbox);
        self.outbox.clear();
        *head = 0;
        buf.sort_unstable_by_key(|m| m.key());
        q.schedule_key(Slot::Stream(id), buf[0].key());
    }

    /// Takes the head message of stream `id` and reschedules the stream by
    /// its next message (or frees it).
    pub fn take(&mut self, id: u32, q: &mut Queue) -> Option<Msg> {
        let (buf, head) = self.streams.get_mut(id as usize)?;
        let msg = *buf.get(*head)?;
        *head += 1;
        if let Some(next) = buf.get(*head) {
            q.schedule_key(Slot::Stream(id), next.key());
        } else {
            buf.clear();
            *head = 0;
            self.free.push(id);
        }
        Some(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_time_events_follow_the_spec_order() {
        let mut q = Queue::new();
        let t = Time(4.0);
        q.schedule(Slot::Arrival(0), t, Kind::Arrival, 0);
        q.schedule(Slot::Control, t, Kind::Control, 0);
        q.schedule(Slot::Round, t, Kind::Round, 0);
        q.schedule(Slot::Deadline, t, Kind::Deadline, 0);
        q.schedule(Slot::Trace, t, Kind::Trace, 0);
        let mut s = Streams::default();
        s.send(t, Dest::Agent(2), 0, 1, 1.0);
        s.send(t, Dest::Agent(1), 0, 1, 1.0);
        s.flush(&mut q);
        let mut kinds = Vec::new();
        while let Some((slot, key)) = q.pop() {
            if let Slot::Stream(id) = slot {
                let m = s.take(id, &mut q).unwrap();
                kinds.push((key.kind, m.order));
            } else {
                kinds.push((key.kind, key.agent));
            }
        }
        assert_eq!(
            kinds,
            vec![
                (Kind::Message, 1),
                (Kind::Message, 2),
                (Kind::Deadline, 0),
                (Kind::Round, 0),
                (Kind::Control, 0),
                (Kind::Arrival, 0),
                (Kind::Trace, 0)
            ]
        );
    }

    #[test]
    fn key_order_matches_total_cmp_of_times() {
        let ts = [
            -3.5,
            -0.0,
            0.0,
            1e-300,
            0.1,
            0.30000000000000004,
            4.0,
            1e300,
        ];
        for a in ts {
            for b in ts {
                let (ka, kb) = (
                    Key::new(Time(a), Kind::Round, 0, 0),
                    Key::new(Time(b), Kind::Round, 0, 0),
                );
                assert_eq!(ka.cmp(&kb), a.total_cmp(&b), "{a} vs {b}");
            }
        }
        let t = Time(1.0);
        assert!(Key::new(t, Kind::Message, 9, 9) < Key::new(t, Kind::Deadline, 0, 0));
        assert!(Key::new(t, Kind::Control, 1, 0) < Key::new(t, Kind::Control, 2, 0));
        assert!(Key::new(t, Kind::Control, 1, 3) < Key::new(t, Kind::Control, 1, 4));
    }

    #[test]
    fn rescheduling_moves_a_timer_instead_of_duplicating_it() {
        let mut q = Queue::new();
        q.schedule(Slot::Arrival(3), Time(10.0), Kind::Arrival, 3);
        q.schedule(Slot::Arrival(3), Time(8.0), Kind::Arrival, 3);
        assert_eq!(q.len(), 1);
        assert_eq!(q.pop().unwrap().1.time, Time(8.0));
        assert!(q.is_empty());
    }

    #[test]
    fn two_streams_interleave_by_time_then_agent_then_order() {
        let mut q = Queue::new();
        let mut s = Streams::default();
        s.send(Time(1.5), Dest::Agent(0), 1, 1, 10.0);
        s.send(Time(1.0), Dest::Agent(2), 1, 1, 11.0);
        s.flush(&mut q);
        s.send(Time(1.2), Dest::Agent(1), 0, 1, 12.0);
        s.send(Time(1.0), Dest::Agent(2), 0, 1, 13.0);
        s.flush(&mut q);
        let mut seen = Vec::new();
        while let Some((Slot::Stream(id), _)) = q.pop() {
            seen.push(s.take(id, &mut q).unwrap().value);
        }
        assert_eq!(seen, vec![11.0, 13.0, 12.0, 10.0]);
    }
}
