//! Message streams: the messages one handler sends, sorted once and held
//! in a single queue slot keyed by the earliest (instead of one slot per
//! message, which costs an all-to-all round N² heap operations).
//!
//! A message travels as a 16-byte head — its arrival time, the agent it
//! ranks by and the index of its body, packed into one integer whose order
//! is the messages' order — and a body that consecutive sends with the same
//! payload share: an all-to-all round at N = 1 000 sends a million messages
//! but only a thousand payloads, so the sort compares integers and the
//! delivery reads 16 bytes a message.
//!
//! # Order
//!
//! Messages are ordered by the key `(time, Message, rank, seq)` with `seq`
//! their scheduling order. Within one stream the heads sort by (time,
//! rank, body index); the body index grows with the send order, and two
//! heads equal in all three are the same message. Every message of an
//! earlier flush was sent before every message of a later one, so among
//! streams the scheduling order is the stream's flush number, which keys
//! its queue slot.

use super::{Key, Kind, Queue, Slot};
use crate::time::Time;

/// A message the kernel can order and store split into a head and a body.
pub trait Keyed: Copy {
    /// What copies of one send share (bodies equal bit for bit are stored
    /// once when sent consecutively): everything but the arrival time and
    /// the rank.
    type Body: Copy + SameBits;
    /// When it arrives.
    fn time(&self) -> Time;
    /// The agent it ranks by among same-time messages (the `order` of its
    /// [`Key`]).
    fn rank(&self) -> u32;
    /// The body of this message.
    fn body(&self) -> Self::Body;
    /// The message of this arrival time, rank and body.
    fn join(time: Time, rank: u32, body: &Self::Body) -> Self;
}

/// A message's head: arrival time (its ordered bits), rank and body index
/// in one integer, most significant first, so that integer order is key
/// order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Head(u128);

impl Head {
    #[inline]
    fn new(time: Time, rank: u32, body: u32) -> Head {
        Head((u128::from(time.ordered_bits()) << 64) | (u128::from(rank) << 32) | u128::from(body))
    }
    #[inline]
    fn time(self) -> Time {
        Time::from_ordered_bits(self.time_bits())
    }
    /// The arrival time's ordered bits.
    #[inline]
    fn time_bits(self) -> u64 {
        (self.0 >> 64) as u64
    }
    #[inline]
    fn rank(self) -> u32 {
        (self.0 >> 32) as u32
    }
    #[inline]
    fn body(self) -> usize {
        self.0 as u32 as usize
    }
}

/// Equality bit for bit (so that sharing a body never changes a value,
/// not even the sign of a zero).
pub trait SameBits {
    /// Whether `self` and `other` are the same bits.
    fn same_bits(&self, other: &Self) -> bool;
}

/// One stream: heads in key order, their bodies, the next head, the
/// flush number.
struct Stream<M: Keyed> {
    heads: Vec<Head>,
    bodies: Vec<M::Body>,
    next: usize,
    seq: u64,
}

impl<M: Keyed> Default for Stream<M> {
    fn default() -> Self {
        Stream {
            heads: Vec::new(),
            bodies: Vec::new(),
            next: 0,
            seq: 0,
        }
    }
}

impl<M: Keyed> Stream<M> {
    fn clear(&mut self) {
        self.heads.clear();
        self.bodies.clear();
        self.next = 0;
    }

    /// The message of head `h`.
    #[inline]
    fn message(&self, h: Head) -> Option<M> {
        Some(M::join(h.time(), h.rank(), self.bodies.get(h.body())?))
    }

    /// The queue key of head `h`.
    #[inline]
    fn key(&self, h: Head) -> Key {
        Key::from_bits(h.time_bits(), Kind::Message, h.rank(), self.seq)
    }
}

/// Sorted message streams, each occupying one queue slot keyed by its head.
pub struct Streams<M: Keyed> {
    streams: Vec<Stream<M>>,
    free: Vec<u32>,
    /// Messages sent by the current handler, not yet in a stream.
    outbox: Stream<M>,
    /// Flushes so far (the next stream's scheduling order).
    seq: u64,
    /// The bucket sort's buffers.
    sorter: Sorter,
}

impl<M: Keyed> Default for Streams<M> {
    fn default() -> Self {
        Streams {
            streams: Vec::new(),
            free: Vec::new(),
            outbox: Stream::default(),
            seq: 0,
            sorter: Sorter::default(),
        }
    }
}

impl<M: Keyed> Streams<M> {
    /// Forgets every stream for a new run (keeps allocations).
    pub fn clear(&mut self) {
        self.free.clear();
        for (i, s) in self.streams.iter_mut().enumerate() {
            s.clear();
            self.free.push(i as u32);
        }
        self.outbox.clear();
        self.seq = 0;
    }

    /// Queues a message for the next [`Streams::flush`].
    #[inline(always)]
    pub fn send(&mut self, msg: M) {
        let body = msg.body();
        let out = &mut self.outbox;
        let index = match out.bodies.last() {
            Some(last) if last.same_bits(&body) => out.bodies.len() - 1,
            _ => {
                out.bodies.push(body);
                out.bodies.len() - 1
            }
        };
        out.heads
            .push(Head::new(msg.time(), msg.rank(), index as u32));
    }

    /// The messages sent since the last flush, in send order.
    #[cfg(test)]
    pub(crate) fn outbox(&self) -> Vec<M> {
        let out = &self.outbox;
        out.heads.iter().filter_map(|h| out.message(*h)).collect()
    }

    /// Takes the messages sent since the last flush (tests that deliver
    /// by hand).
    #[cfg(test)]
    pub(crate) fn take_outbox(&mut self) -> Vec<M> {
        let all = self.outbox();
        self.outbox.clear();
        all
    }

    /// Turns the outbox into one sorted stream with a queue slot (nothing
    /// when it is empty, as after most handlers: decided in line).
    #[inline(always)]
    pub fn flush(&mut self, q: &mut Queue) {
        if !self.outbox.heads.is_empty() {
            self.flush_outbox(q);
        }
    }

    /// [`Streams::flush`] of a non-empty outbox.
    fn flush_outbox(&mut self, q: &mut Queue) {
        let id = match self.free.pop() {
            Some(id) => id,
            None => {
                self.streams.push(Stream::default());
                (self.streams.len() - 1) as u32
            }
        };
        self.seq += 1;
        let stream = &mut self.streams[id as usize];
        std::mem::swap(stream, &mut self.outbox);
        self.outbox.clear();
        stream.seq = self.seq;
        self.sorter.sort(&mut stream.heads);
        q.schedule_key(Slot::Stream(id), stream.key(stream.heads[0]));
    }

    /// The message `ahead` places after the next one of stream `id`, if
    /// any (for a prefetch hint; the stream is unchanged).
    #[inline]
    pub fn peek(&self, id: u32, ahead: usize) -> Option<M> {
        let stream = self.streams.get(id as usize)?;
        stream.message(*stream.heads.get(stream.next + ahead)?)
    }

    /// Takes the head message of stream `id` and reschedules the stream by
    /// its next message (or frees it).
    #[inline(always)]
    pub fn take(&mut self, id: u32, q: &mut Queue) -> Option<M> {
        let stream = self.streams.get_mut(id as usize)?;
        let msg = stream.message(*stream.heads.get(stream.next)?)?;
        stream.next += 1;
        if let Some(&next) = stream.heads.get(stream.next) {
            q.schedule_key(Slot::Stream(id), stream.key(next));
        } else {
            stream.clear();
            self.free.push(id);
        }
        Some(msg)
    }
}

/// Sorts heads by distributing them first into buckets of their time bits
/// (a counting pass and one scatter), then sorting each bucket: an
/// all-to-all round's stream holds N² heads whose times spread over about
/// one timeout, so the buckets stay small and the sort is near linear.
/// Equal heads are equal messages, so unstable sorts give the one order.
#[derive(Default)]
struct Sorter {
    scratch: Vec<Head>,
    counts: Vec<usize>,
}

impl Sorter {
    /// Streams shorter than this are sorted directly.
    const DIRECT: usize = 512;
    /// Heads per bucket, on average.
    const PER_BUCKET: usize = 4;
    /// Bucket bits sorted in one level; above, the top bits first.
    const ONE_LEVEL: u32 = 12;
    /// Bits of the first level of two.
    const TOP: u32 = 8;

    fn sort(&mut self, heads: &mut Vec<Head>) {
        let n = heads.len();
        if n < Self::DIRECT {
            heads.sort_unstable();
            return;
        }
        let (lo, hi) = heads.iter().fold((u64::MAX, 0), |(lo, hi), h| {
            (lo.min(h.time_bits()), hi.max(h.time_bits()))
        });
        // Bucket b holds time bits lo + [b, b + 1)·2^shift: monotone in the
        // bits, so the buckets are in order.
        let bits = (n / Self::PER_BUCKET).next_power_of_two().trailing_zeros();
        let span = 64 - (hi - lo).leading_zeros();
        let shift = span.saturating_sub(bits);
        let bucket = |h: &Head| ((h.time_bits() - lo) >> shift) as usize;
        let scratch = &mut self.scratch;
        // Every position is written below (the counts place each head at
        // its own), so old contents may stay.
        scratch.truncate(n);
        scratch.resize(n, Head(0));
        if bits <= Self::ONE_LEVEL {
            distribute(heads, scratch, &mut self.counts, 1 << bits, bucket);
            sort_buckets(scratch, &self.counts);
            std::mem::swap(heads, scratch);
            return;
        }
        // Two levels, so that each scatter writes to few places at once:
        // the top bits into scratch, then each top bucket (a few thousand
        // heads, in cache) by the rest back into `heads`.
        let low = bits - Self::TOP;
        let mut tops = Vec::with_capacity(1 << Self::TOP);
        distribute(heads, scratch, &mut self.counts, 1 << Self::TOP, |h| {
            bucket(h) >> low
        });
        tops.extend_from_slice(&self.counts[..1 << Self::TOP]);
        let mask = (1 << low) - 1;
        let mut start = 0;
        for end in tops {
            let (from, to) = (&scratch[start..end], &mut heads[start..end]);
            distribute(from, to, &mut self.counts, 1 << low, |h| bucket(h) & mask);
            sort_buckets(to, &self.counts);
            start = end;
        }
    }
}

/// Scatters `from` into `to` by `bucket` (< `buckets`), keeping each
/// bucket's heads together in bucket order; `counts[b]` ends as the end of
/// bucket b.
#[inline]
fn distribute(
    from: &[Head],
    to: &mut [Head],
    counts: &mut Vec<usize>,
    buckets: usize,
    bucket: impl Fn(&Head) -> usize,
) {
    counts.clear();
    counts.resize(buckets + 1, 0);
    for h in from {
        counts[bucket(h) + 1] += 1;
    }
    for b in 1..=buckets {
        counts[b] += counts[b - 1];
    }
    for h in from {
        let at = &mut counts[bucket(h)];
        to[*at] = *h;
        *at += 1;
    }
}

/// Sorts each bucket of `heads` (`ends[b]` the end of bucket b; the last
/// entry of `ends` is ignored). Most buckets hold a few heads: those are
/// sorted in line by insertion, longer ones by the library's sort.
#[inline]
fn sort_buckets(heads: &mut [Head], ends: &[usize]) {
    const SMALL: usize = 8;
    let mut start = 0;
    for &end in &ends[..ends.len() - 1] {
        let bucket = &mut heads[start..end];
        if bucket.len() > SMALL {
            bucket.sort_unstable();
        } else {
            for i in 1..bucket.len() {
                let h = bucket[i];
                let mut j = i;
                while j > 0 && bucket[j - 1] > h {
                    bucket[j] = bucket[j - 1];
                    j -= 1;
                }
                bucket[j] = h;
            }
        }
        start = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// The bucket sort gives the comparison sort's order, for times spread
    /// over one exponent, across exponents and signs, with many equal
    /// times (a constant delay), and for every length around the switch.
    #[test]
    fn the_bucket_sort_orders_heads_like_a_comparison_sort() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut sorter = Sorter::default();
        let spreads: [&dyn Fn(&mut rand_chacha::ChaCha8Rng) -> f64; 4] = [
            &|r| 4.0 + r.random::<f64>(),
            &|r| r.random::<f64>() * 1e3 - 10.0,
            &|r| {
                if r.random::<bool>() {
                    5.0
                } else {
                    5.0 + r.random::<f64>() * 1e-12
                }
            },
            &|r| 2f64.powi(r.random_range(-60..60)),
        ];
        for spread in spreads {
            for n in [0, 1, 511, 512, 513, 3000, 16_384, 16_385, 100_000] {
                let mut heads: Vec<Head> = (0..n)
                    .map(|i| {
                        Head::new(
                            Time(spread(&mut rng)),
                            rng.random_range(0..50),
                            i as u32 / 3,
                        )
                    })
                    .collect();
                let mut expect = heads.clone();
                expect.sort_unstable();
                sorter.sort(&mut heads);
                assert_eq!(heads, expect, "n = {n}");
            }
        }
    }
}
