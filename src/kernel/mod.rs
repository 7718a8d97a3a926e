//! The event kernel: event kinds, the queue and its same-time ordering,
//! and message streams. It knows no topology, plant or protocol: a
//! topology's own timed events (a central unit's deadline, a commit
//! instant) are generic [`Slot::Timer`]s.
//!
//! # Ordering
//!
//! Events are ordered by the key `(time, kind, order, seq)` — [`Key`] derives
//! `Ord` in exactly that field order, and [`Kind`]'s discriminants give the
//! same-time order of SPEC §3: message arrival, timer (central-unit deadline,
//! commit and timeout instants), communication round, control instant, agent
//! arrival, trace sample. `order` is the agent index the event ranks by (a
//! message's receiver, the sender for an uplink to an infrastructure node,
//! a timer's owner); `seq` is the scheduling order. An event scheduled at the
//! current time takes its place among those still pending.
//!
//! Each pending event occupies one [`Slot`] of a `priority_queue`, and a
//! slot's kind is a function of the slot ([`Slot::kind`]), so the two cannot
//! be paired wrongly. Agent timers are rescheduled in place (no stale
//! entries), and the messages of one handler form one sorted
//! [`streams::Streams`] entry that holds a single slot keyed by its head,
//! instead of one slot per message.

pub mod streams;

use crate::time::Time;
use priority_queue::PriorityQueue;
use std::cmp::Reverse;
use std::hash::{BuildHasherDefault, Hasher};

/// Asks the processor to bring the cache line holding `x` closer (a hint:
/// no effect on results, nothing on other architectures).
#[inline(always)]
pub fn prefetch<T>(x: &T) {
    // SAFETY: SSE is part of the x86_64 baseline, and a prefetch reads
    // nothing (any address is allowed; this one is a live reference).
    #[cfg(target_arch = "x86_64")]
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
            (x as *const T).cast(),
        )
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
}

/// Event kinds in same-time processing order (SPEC §3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Kind {
    /// A message reaches its receiver.
    Message = 0,
    /// A topology's timer (central-unit deadline, commit, timeout).
    Timer = 1,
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
    pub order: u32,
    /// Scheduling order at equal time, kind and agent.
    pub seq: u64,
}

impl Key {
    /// The key of an event.
    #[inline]
    pub fn new(time: Time, kind: Kind, order: u32, seq: u64) -> Key {
        Key {
            time,
            kind,
            order,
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
    /// A topology's timer `id` (its meaning is the topology's).
    Timer(u32),
    /// Agent `i`'s arrival at its t_f.
    Arrival(u32),
    /// A stream of messages, keyed by its earliest message.
    Stream(u32),
}

impl Slot {
    /// The kind this slot's events have.
    #[inline]
    pub fn kind(self) -> Kind {
        match self {
            Slot::Stream(_) => Kind::Message,
            Slot::Timer(_) => Kind::Timer,
            Slot::Round => Kind::Round,
            Slot::Control => Kind::Control,
            Slot::Arrival(_) => Kind::Arrival,
            Slot::Trace => Kind::Trace,
        }
    }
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

    /// Schedules (or reschedules) `slot` at `time`, ranked by agent `order`
    /// among same-time events of its kind.
    pub fn schedule(&mut self, slot: Slot, time: Time, order: u32) {
        self.seq += 1;
        self.schedule_key(slot, Key::new(time, slot.kind(), order, self.seq));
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

    /// Applies a handler's timer request: `(id, order, Some(t))` schedules
    /// timer `id` at t, `(id, _, None)` cancels it.
    pub fn request_timer(&mut self, (id, order, at): (u32, u32, Option<Time>)) {
        match at {
            Some(at) => self.schedule(Slot::Timer(id), at, order),
            None => self.cancel(Slot::Timer(id)),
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

#[cfg(test)]
mod tests {
    use super::streams::{Keyed, Streams};
    use super::*;

    #[derive(Clone, Copy, Debug)]
    struct M {
        time: Time,
        order: u32,
        value: f64,
    }
    #[derive(Clone, Copy)]
    struct V(f64);
    impl super::streams::SameBits for V {
        fn same_bits(&self, o: &V) -> bool {
            self.0.to_bits() == o.0.to_bits()
        }
    }
    impl Keyed for M {
        type Body = V;
        fn time(&self) -> Time {
            self.time
        }
        fn rank(&self) -> u32 {
            self.order
        }
        fn body(&self) -> V {
            V(self.value)
        }
        fn join(time: Time, order: u32, v: &V) -> M {
            M {
                time,
                order,
                value: v.0,
            }
        }
    }
    fn msg(t: f64, order: u32, value: f64) -> M {
        M {
            time: Time(t),
            order,
            value,
        }
    }

    #[test]
    fn same_time_events_follow_the_spec_order() {
        let mut q = Queue::new();
        let t = Time(4.0);
        q.schedule(Slot::Arrival(0), t, 0);
        q.schedule(Slot::Control, t, 0);
        q.schedule(Slot::Round, t, 0);
        q.schedule(Slot::Timer(0), t, 0);
        q.schedule(Slot::Trace, t, 0);
        let mut s = Streams::default();
        s.send(msg(4.0, 2, 1.0));
        s.send(msg(4.0, 1, 1.0));
        s.flush(&mut q);
        let mut kinds = Vec::new();
        while let Some((slot, key)) = q.pop() {
            if let Slot::Stream(id) = slot {
                let m = s.take(id, &mut q).unwrap();
                kinds.push((key.kind, m.order));
            } else {
                kinds.push((key.kind, key.order));
            }
        }
        assert_eq!(
            kinds,
            vec![
                (Kind::Message, 1),
                (Kind::Message, 2),
                (Kind::Timer, 0),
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
        assert!(Key::new(t, Kind::Message, 9, 9) < Key::new(t, Kind::Timer, 0, 0));
        assert!(Key::new(t, Kind::Control, 1, 0) < Key::new(t, Kind::Control, 2, 0));
        assert!(Key::new(t, Kind::Control, 1, 3) < Key::new(t, Kind::Control, 1, 4));
    }

    #[test]
    fn rescheduling_moves_a_timer_instead_of_duplicating_it() {
        let mut q = Queue::new();
        q.schedule(Slot::Arrival(3), Time(10.0), 3);
        q.schedule(Slot::Arrival(3), Time(8.0), 3);
        assert_eq!(q.len(), 1);
        assert_eq!(q.pop().unwrap().1.time, Time(8.0));
        assert!(q.is_empty());
    }

    #[test]
    fn two_streams_interleave_by_time_then_agent_then_order() {
        let mut q = Queue::new();
        let mut s = Streams::default();
        s.send(msg(1.5, 0, 10.0));
        s.send(msg(1.0, 2, 11.0));
        s.flush(&mut q);
        s.send(msg(1.2, 1, 12.0));
        s.send(msg(1.0, 2, 13.0));
        s.flush(&mut q);
        let mut seen = Vec::new();
        while let Some((Slot::Stream(id), _)) = q.pop() {
            seen.push(s.take(id, &mut q).unwrap().value);
        }
        assert_eq!(seen, vec![11.0, 13.0, 12.0, 10.0]);
    }
}
