//! Message streams: the messages one handler sends, sorted once and held
//! in a single queue slot keyed by the earliest (instead of one slot per
//! message, which costs an all-to-all round N² heap operations).

use super::{Key, Queue, Slot};

/// A message the kernel can order: its queue key, with the scheduling
/// order assigned when it is sent.
pub trait Keyed: Copy {
    /// The queue key.
    fn key(&self) -> Key;
    /// Sets the scheduling order (the last field of the key).
    fn set_seq(&mut self, seq: u64);
}

/// Outboxes up to this size are sorted in place.
const SORT_DIRECT: usize = 256;

/// Sorted message streams, each occupying one queue slot keyed by its head.
pub struct Streams<M> {
    streams: Vec<(Vec<M>, usize)>,
    free: Vec<u32>,
    /// Messages sent by the current handler, not yet in a stream.
    outbox: Vec<M>,
    /// Next message scheduling order.
    seq: u64,
    /// Scratch for sorting large outboxes by (key, index).
    keys: Vec<(Key, u32)>,
}

impl<M> Default for Streams<M> {
    fn default() -> Self {
        Streams {
            streams: Vec::new(),
            free: Vec::new(),
            outbox: Vec::new(),
            seq: 0,
            keys: Vec::new(),
        }
    }
}

impl<M: Keyed> Streams<M> {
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

    /// Queues a message for the next [`Streams::flush`], assigning its
    /// scheduling order.
    #[inline]
    pub fn send(&mut self, mut msg: M) {
        self.seq += 1;
        msg.set_seq(self.seq);
        self.outbox.push(msg);
    }

    /// The messages sent since the last flush, in send order.
    #[cfg(test)]
    pub(crate) fn outbox(&self) -> &[M] {
        &self.outbox
    }

    /// Takes the messages sent since the last flush (tests that deliver
    /// by hand).
    #[cfg(test)]
    pub(crate) fn take_outbox(&mut self) -> Vec<M> {
        std::mem::take(&mut self.outbox)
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
        let Streams {
            streams,
            outbox,
            keys,
            ..
        } = self;
        let (buf, head) = &mut streams[id as usize];
        *head = 0;
        if outbox.len() <= SORT_DIRECT {
            std::mem::swap(buf, outbox);
            outbox.clear();
            buf.sort_unstable_by_key(|m| m.key());
        } else {
            // Large rounds (a million messages at N = 1 000): sort small
            // (key, index) pairs, then move each message once. Keys are
            // distinct (the scheduling order is unique), so the order is
            // the same as sorting the messages themselves.
            keys.clear();
            keys.extend(outbox.iter().enumerate().map(|(i, m)| (m.key(), i as u32)));
            keys.sort_unstable_by_key(|k| k.0);
            buf.clear();
            buf.extend(keys.iter().map(|&(_, i)| outbox[i as usize]));
            outbox.clear();
        }
        q.schedule_key(Slot::Stream(id), buf[0].key());
    }

    /// Takes the head message of stream `id` and reschedules the stream by
    /// its next message (or frees it).
    pub fn take(&mut self, id: u32, q: &mut Queue) -> Option<M> {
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
