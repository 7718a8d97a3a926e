//! `shared`: one channel for the whole network. Messages occupy it one at
//! a time for 1/R s each, in send order, lost ones too; a message waits
//! until every message sent before it in the current busy period has been
//! transmitted, then its own transmission.

use super::{Senders, Medium};
use crate::input::{Check, InputError};
use serde::{Deserialize, Serialize};

/// One channel shared by every sender.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Shared {
    /// Messages per second R > 0; each occupies the channel 1/R s, lost or
    /// not.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub rate: f64,
    /// When the current busy period began (run state).
    #[serde(skip)]
    busy_from: f64,
    /// How many messages it has carried: the channel is next free at
    /// `busy_from + busy_count / R`, computed from the count (protocol.md
    /// "The events of a run": instants from an integer index).
    #[serde(skip)]
    busy_count: u64,
}

impl Shared {
    /// A shared channel of `rate` messages per second.
    pub fn new(rate: f64) -> Shared {
        Shared {
            rate,
            busy_from: f64::NEG_INFINITY,
            busy_count: 0,
        }
    }
}

impl Medium for Shared {
    fn reset(&mut self, _agents: usize, _t0: f64) {
        self.busy_from = f64::NEG_INFINITY;
        self.busy_count = 0;
    }

    #[inline]
    fn wait(&mut self, t: f64, _from: usize) -> f64 {
        let free = self.busy_from + self.busy_count as f64 / self.rate;
        if !(free > t) {
            // Idle: a new busy period starts now.
            self.busy_from = t;
            self.busy_count = 0;
        }
        self.busy_count += 1;
        // Transmission ends busy_count/R into the busy period.
        (self.busy_from - t) + self.busy_count as f64 / self.rate
    }

    fn validate(&self, c: &Check, path: &str, _senders: &Senders) -> Result<(), InputError> {
        c.positive(&format!("{path}.rate"), self.rate).map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shared_channel_queues_a_burst_in_send_order() {
        let mut ch = Shared::new(4.0);
        ch.reset(3, 0.0);
        // A burst of 5 at t = 2: the n-th leaves the channel n/R after 2.
        let waits: Vec<f64> = (0..5).map(|_| ch.wait(2.0, 0)).collect();
        assert_eq!(waits, [0.25, 0.5, 0.75, 1.0, 1.25]);
        // Idle until 10: the next message waits only its own transmission.
        assert_eq!(ch.wait(10.0, 1), 0.25);
        ch.reset(3, 0.0);
        assert_eq!(ch.wait(2.0, 0), 0.25, "reset frees the channel");
    }
}
