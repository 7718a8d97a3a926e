//! The event kernel: event kinds, the queue and its same-time ordering,
//! and message streams. It knows no topology, plant or protocol: a
//! topology's own timed events (a central unit's deadline, a commit
//! instant) are generic [`Slot::Timer`]s.
//!
//! # Ordering
//!
//! Events are ordered by the key `(time, kind, order, seq)` — [`Key`] derives
//! `Ord` in exactly that field order (the time as its ordered bits), and
//! [`Kind`]'s discriminants give the same-time order of protocol.md "The events of a run": message
//! arrival, timer (central-unit deadline, commit and timeout instants),
//! communication round, control instant, agent arrival, trace sample,
//! and last a transport's wake-up.
//! `order` is the agent index the event ranks by (a message's receiver, the
//! sender for an uplink to an infrastructure node, a timer's owner); `seq`
//! is the scheduling order. An event scheduled at the current time takes
//! its place among those still pending.
//!
//! Each pending event occupies one [`Slot`] of a `priority_queue` (or the
//! queue's held place beside it, see [`Queue`]), and a slot's kind is a
//! function of the slot ([`Slot::kind`]), so the two cannot be paired
//! wrongly. Agent timers are rescheduled in place (no stale entries), and
//! the messages of one handler form one sorted [`streams::Streams`] entry
//! that holds a single slot keyed by its head, instead of one slot per
//! message.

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

/// Event kinds in same-time processing order (protocol.md "The events of a run").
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
    /// A transport's wake-up: after everything else at its instant, so
    /// that it sees every message handed over then.
    Wake = 6,
}

/// The total order of events.
///
/// The time is held as its order-preserving bits ([`Time::ordered_bits`]),
/// so that the heap's comparisons are integer comparisons; [`Key::time`]
/// gives it back exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Key {
    /// When, as ordered bits.
    at: u64,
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
        Key::from_bits(time.ordered_bits(), kind, order, seq)
    }

    /// The key of an event at the instant whose ordered bits are `at`.
    #[inline]
    pub fn from_bits(at: u64, kind: Kind, order: u32, seq: u64) -> Key {
        Key {
            at,
            kind,
            order,
            seq,
        }
    }

    /// When.
    #[inline]
    pub fn time(&self) -> Time {
        Time::from_ordered_bits(self.at)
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
    /// A transport of a program's own asked to be woken (after every
    /// other event of its instant; what it delivers now comes after it).
    Wake,
}

impl Slot {
    /// The kind this slot's events have.
    #[inline]
    pub fn kind(self) -> Kind {
        match self {
            Slot::Stream(_) => Kind::Message,
            Slot::Wake => Kind::Wake,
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

/// Where the slot last returned by [`Queue::pop`] is while its handler
/// runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
enum Current {
    /// Nothing popped since the last queue operation settled it.
    #[default]
    None,
    /// Still in the heap (removed when its handler does not reschedule it).
    InHeap(Slot),
    /// Taken from the held place: pending nowhere until rescheduled.
    Out(Slot),
}

/// The event queue.
///
/// The pending slots are the heap's and at most one held beside it: the
/// slot a handler reschedules while it is popped (the next message of a
/// stream, the next control instant) moves out of the heap into the held
/// place, and while its key stays below the heap's least, popping and
/// rescheduling it again are a comparison each instead of a heap update
/// (an all-to-all round at N = 1 000 delivers most of its million messages
/// so). Keys of pending slots are distinct (each carries its own
/// scheduling order), so the pop order is that of the keys alone, wherever
/// a slot waits.
///
/// `pop` leaves a popped heap slot in the heap until the next queue
/// operation: when its handler reschedules it, that is one move to the
/// held place or one in-place priority change, instead of a removal and
/// an insertion.
#[derive(Default)]
pub struct Queue {
    pq: PriorityQueue<Slot, Reverse<Key>, BuildHasherDefault<SlotHasher>>,
    seq: u64,
    /// The slot last returned by `pop`.
    current: Current,
    /// The held slot and its key (never also in `pq`).
    held: Option<(Slot, Key)>,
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
        self.current = Current::None;
        self.held = None;
    }

    /// Drops the last popped slot if its handler did not reschedule it.
    #[inline]
    fn settle(&mut self) {
        if let Current::InHeap(c) = std::mem::take(&mut self.current) {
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
    #[inline(always)]
    pub fn schedule_key(&mut self, slot: Slot, key: Key) {
        // The popped held slot back to its place (the pop emptied it).
        if self.current == Current::Out(slot) && self.held.is_none() {
            self.current = Current::None;
            self.held = Some((slot, key));
            return;
        }
        self.schedule_any(slot, key);
    }

    /// [`Queue::schedule_key`] in every case.
    fn schedule_any(&mut self, slot: Slot, key: Key) {
        match self.current {
            // With the held place empty, `schedule_key` took it back.
            Current::Out(c) if c == slot => {
                self.current = Current::None;
                self.pq.push(slot, Reverse(key));
            }
            Current::InHeap(c) if c == slot => {
                self.current = Current::None;
                // The held place goes to whichever of the two comes first.
                let first = self.held.is_none_or(|(_, k)| key < k);
                if first && self.pq.peek().is_some_and(|(s, _)| *s == slot) {
                    self.pq.pop();
                    if let Some((h, k)) = self.held.replace((slot, key)) {
                        self.pq.push(h, Reverse(k));
                    }
                } else {
                    self.pq.change_priority(&slot, Reverse(key));
                }
            }
            _ => match &mut self.held {
                Some((h, k)) if *h == slot => *k = key,
                _ => {
                    self.pq.push(slot, Reverse(key));
                }
            },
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
        match self.current {
            Current::InHeap(c) | Current::Out(c) if c == slot => self.current = Current::None,
            _ => {}
        }
        if self.held.is_some_and(|(h, _)| h == slot) {
            self.held = None;
        } else {
            self.pq.remove(&slot);
        }
    }

    /// The earliest pending event (the held slot's or the heap's least),
    /// and whether it is the held one.
    #[inline]
    fn least(&mut self) -> Option<(Slot, Key, bool)> {
        self.settle();
        let top = self.pq.peek();
        match (&self.held, top) {
            (Some((hs, hk)), Some((_, tk))) if *hk < tk.0 => Some((*hs, *hk, true)),
            (Some((hs, hk)), None) => Some((*hs, *hk, true)),
            (_, Some((s, k))) => Some((*s, k.0, false)),
            (None, None) => None,
        }
    }

    /// The earliest pending event, without removing it.
    pub fn peek(&mut self) -> Option<(Slot, Key)> {
        self.least().map(|(s, k, _)| (s, k))
    }

    /// Removes and returns the earliest pending event.
    pub fn pop(&mut self) -> Option<(Slot, Key)> {
        self.pop_until(None)
    }

    /// Removes and returns the earliest pending event if it is due by
    /// `limit` (any, without one); a later one stays pending.
    #[inline]
    pub fn pop_until(&mut self, limit: Option<Time>) -> Option<(Slot, Key)> {
        let (s, k, held) = self.least()?;
        if limit.is_some_and(|l| k.time() > l) {
            return None;
        }
        if held {
            self.held = None;
            self.current = Current::Out(s);
        } else {
            self.current = Current::InHeap(s);
        }
        Some((s, k))
    }

    /// Number of pending slots.
    pub fn len(&mut self) -> usize {
        self.settle();
        self.pq.len() + usize::from(self.held.is_some())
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
        assert_eq!(q.pop().unwrap().1.time(), Time(8.0));
        assert!(q.is_empty());
    }

    /// The queue against a plain list of pending (slot, key) pairs over
    /// random schedules, reschedules of the popped slot (which take the
    /// held place), cancels and pops, with many equal times: every pop,
    /// peek and length agree.
    #[test]
    fn the_queue_pops_like_a_sorted_list_wherever_slots_wait() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let slots = [
            Slot::Control,
            Slot::Round,
            Slot::Trace,
            Slot::Timer(0),
            Slot::Timer(1),
            Slot::Arrival(0),
            Slot::Arrival(1),
            Slot::Arrival(2),
            Slot::Stream(0),
            Slot::Stream(1),
        ];
        let mut q = Queue::new();
        let mut list: Vec<(Slot, Key)> = Vec::new();
        let mut seq = 0;
        let mut now = 0.0;
        let mut schedule =
            |q: &mut Queue, list: &mut Vec<(Slot, Key)>, slot: Slot, t: f64, order: u32| {
                seq += 1;
                q.schedule(slot, Time(t), order);
                list.retain(|(s, _)| *s != slot);
                list.push((slot, Key::new(Time(t), slot.kind(), order, seq)));
            };
        let least = |list: &[(Slot, Key)]| list.iter().copied().min_by_key(|(_, k)| *k);
        let mut held_pops = 0;
        for step in 0..20_000 {
            let r = rng.random_range(0..10);
            if r < 3 {
                let slot = slots[rng.random_range(0..slots.len())];
                let t = now + f64::from(rng.random_range(0..4u8)) * 0.5;
                schedule(&mut q, &mut list, slot, t, rng.random_range(0..3));
            } else if r < 4 {
                let slot = slots[rng.random_range(0..slots.len())];
                q.cancel(slot);
                list.retain(|(s, _)| *s != slot);
            } else {
                let expect = least(&list);
                let held = q.held.is_some_and(|(s, _)| Some(s) == expect.map(|e| e.0));
                assert_eq!(q.pop(), expect, "step {step}");
                let Some((slot, key)) = expect else {
                    continue;
                };
                held_pops += usize::from(held);
                list.retain(|(s, _)| *s != slot);
                now = key.time().0;
                // Most handlers reschedule their own slot, often at once
                // and sometimes after scheduling others.
                if rng.random_range(0..4) > 0 {
                    if rng.random::<bool>() {
                        let other = slots[rng.random_range(0..slots.len())];
                        let t = now + f64::from(rng.random_range(0..4u8)) * 0.5;
                        schedule(&mut q, &mut list, other, t, 1);
                    }
                    let t = now + f64::from(rng.random_range(0..3u8)) * 0.5;
                    schedule(&mut q, &mut list, slot, t, key.order);
                }
            }
            assert_eq!(q.peek(), least(&list), "step {step}");
            assert_eq!(q.len(), list.len(), "step {step}");
        }
        assert!(
            held_pops > 1_000,
            "the held place was rarely used: {held_pops}"
        );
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
