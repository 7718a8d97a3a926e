//! Message streams: the messages one handler sends, sorted once and held
//! in a single queue slot keyed by the earliest (instead of one slot per
//! message, which costs an all-to-all round N² heap operations).
//!
//! A message travels as a small head (its key's fields and an index) and
//! a body that consecutive sends with the same payload share: an
//! all-to-all round at N = 1 000 sends a million messages but only a
//! thousand payloads, so the sort and the delivery move 32-byte heads.

use super::{Key, Queue, Slot};

/// A message the kernel can order and store split into a head and a body.
pub trait Keyed: Copy {
    /// What travels through the queue: the key's fields and the index of
    /// its body in its stream.
    type Head: Copy;
    /// What copies of one send share (bodies equal bit for bit are stored
    /// once when sent consecutively).
    type Body: Copy + SameBits;
    /// The body of this message.
    fn body(&self) -> Self::Body;
    /// The head of this message sent with scheduling order `seq` (the last
    /// field of the key), its body stored at index `body`.
    fn head(&self, seq: u64, body: u32) -> Self::Head;
    /// The queue key of a head.
    fn key(head: &Self::Head) -> Key;
    /// The index of a head's body.
    fn body_index(head: &Self::Head) -> usize;
    /// The message again.
    fn join(head: &Self::Head, body: &Self::Body) -> Self;
}

/// Equality bit for bit (so that sharing a body never changes a value,
/// not even the sign of a zero).
pub trait SameBits {
    /// Whether `self` and `other` are the same bits.
    fn same_bits(&self, other: &Self) -> bool;
}

impl SameBits for () {
    fn same_bits(&self, _: &()) -> bool {
        true
    }
}

/// One stream: heads in key order, their bodies, the next head.
struct Stream<M: Keyed> {
    heads: Vec<M::Head>,
    bodies: Vec<M::Body>,
    next: usize,
}

impl<M: Keyed> Default for Stream<M> {
    fn default() -> Self {
        Stream {
            heads: Vec::new(),
            bodies: Vec::new(),
            next: 0,
        }
    }
}

impl<M: Keyed> Stream<M> {
    fn clear(&mut self) {
        self.heads.clear();
        self.bodies.clear();
        self.next = 0;
    }
}

/// Sorted message streams, each occupying one queue slot keyed by its head.
pub struct Streams<M: Keyed> {
    streams: Vec<Stream<M>>,
    free: Vec<u32>,
    /// Messages sent by the current handler, not yet in a stream.
    outbox: Stream<M>,
    /// Next message scheduling order.
    seq: u64,
}

impl<M: Keyed> Default for Streams<M> {
    fn default() -> Self {
        Streams {
            streams: Vec::new(),
            free: Vec::new(),
            outbox: Stream::default(),
            seq: 0,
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

    /// Queues a message for the next [`Streams::flush`], assigning its
    /// scheduling order.
    #[inline]
    pub fn send(&mut self, msg: M) {
        self.seq += 1;
        let body = msg.body();
        let out = &mut self.outbox;
        let index = match out.bodies.last() {
            Some(last) if last.same_bits(&body) => out.bodies.len() - 1,
            _ => {
                out.bodies.push(body);
                out.bodies.len() - 1
            }
        };
        out.heads.push(msg.head(self.seq, index as u32));
    }

    /// The messages sent since the last flush, in send order.
    #[cfg(test)]
    pub(crate) fn outbox(&self) -> Vec<M> {
        let out = &self.outbox;
        out.heads
            .iter()
            .map(|h| M::join(h, &out.bodies[M::body_index(h)]))
            .collect()
    }

    /// Takes the messages sent since the last flush (tests that deliver
    /// by hand).
    #[cfg(test)]
    pub(crate) fn take_outbox(&mut self) -> Vec<M> {
        let all = self.outbox();
        self.outbox.clear();
        all
    }

    /// Turns the outbox into one sorted stream with a queue slot.
    pub fn flush(&mut self, q: &mut Queue) {
        if self.outbox.heads.is_empty() {
            return;
        }
        let id = match self.free.pop() {
            Some(id) => id,
            None => {
                self.streams.push(Stream::default());
                (self.streams.len() - 1) as u32
            }
        };
        let stream = &mut self.streams[id as usize];
        std::mem::swap(stream, &mut self.outbox);
        self.outbox.clear();
        // Keys are distinct (the scheduling order is unique), so an
        // unstable sort gives the one order.
        stream.heads.sort_unstable_by_key(M::key);
        q.schedule_key(Slot::Stream(id), M::key(&stream.heads[0]));
    }

    /// The message `ahead` places after the next one of stream `id`, if
    /// any (for a prefetch hint; the stream is unchanged).
    #[inline]
    pub fn peek(&self, id: u32, ahead: usize) -> Option<M> {
        let stream = self.streams.get(id as usize)?;
        let head = stream.heads.get(stream.next + ahead)?;
        Some(M::join(head, stream.bodies.get(M::body_index(head))?))
    }

    /// Takes the head message of stream `id` and reschedules the stream by
    /// its next message (or frees it).
    pub fn take(&mut self, id: u32, q: &mut Queue) -> Option<M> {
        let stream = self.streams.get_mut(id as usize)?;
        let head = *stream.heads.get(stream.next)?;
        let msg = M::join(&head, stream.bodies.get(M::body_index(&head))?);
        stream.next += 1;
        if let Some(next) = stream.heads.get(stream.next) {
            q.schedule_key(Slot::Stream(id), M::key(next));
        } else {
            stream.clear();
            self.free.push(id);
        }
        Some(msg)
    }
}
