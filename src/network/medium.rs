//! Network media (protocol.md "Topologies"), the `medium` field of a network model: how
//! long a message waits for the channel before its sampled delay starts.
//!
//! | model | wait |
//! |---|---|
//! | `ideal` (default) | none: every message travels independently |
//! | `shared` | one channel for the whole network, one message at a time for 1/R s each, in send order |
//! | `tdma` | a frame of N slots of `slot` s from t0: an agent's messages leave at the start of its own next slot |
//!
//! The wait is part of the delay the timeout sees. Only counted sends use
//! the medium (a central unit's downlinks do not).

use crate::input::Check;
use crate::input::InputError;
use serde::{Deserialize, Serialize};

/// The `medium` of a network model.
#[derive(Clone, Copy, Debug, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Medium {
    /// Independent delays (no channel).
    #[default]
    Ideal,
    /// One channel shared by every sender.
    Shared {
        /// Messages per second R > 0; each occupies the channel 1/R s,
        /// lost or not.
        #[schemars(extend("exclusiveMinimum" = 0))]
        rate: f64,
    },
    /// Time-division multiple access.
    Tdma {
        /// Slot length s > 0 (N·s ≤ Δc).
        #[schemars(extend("exclusiveMinimum" = 0))]
        slot: f64,
    },
}

impl Medium {
    /// Checks the parameters for a fleet of `agents` with communication
    /// period `comm_period` (`path`: the model's JSON path).
    pub fn validate(
        &self,
        c: &Check,
        path: &str,
        agents: usize,
        comm_period: f64,
    ) -> Result<(), InputError> {
        match *self {
            Medium::Ideal => Ok(()),
            Medium::Shared { rate } => c.positive(&format!("{path}.rate"), rate).map(|_| ()),
            Medium::Tdma { slot } => {
                c.positive(&format!("{path}.slot"), slot)?;
                if !(agents as f64 * slot <= comm_period) {
                    return Err(c.err(
                        &format!("{path}.slot"),
                        format!("a frame of {agents} slots of {slot} s is longer than Δc = {comm_period} s (need N·slot ≤ Δc)"),
                    ));
                }
                Ok(())
            }
        }
    }
}

/// The medium's run state.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Channel {
    medium: Medium,
    /// Start of the TDMA frames (t0).
    t0: f64,
    /// Agents (slots per TDMA frame).
    agents: usize,
    /// The shared channel's current busy period: when it began and how
    /// many messages it has carried (the channel is next free at
    /// `busy_from + busy_count / R`, computed from the count, protocol.md "The events of a run").
    busy_from: f64,
    busy_count: u64,
}

impl Channel {
    pub(crate) fn new(medium: Medium, t0: f64) -> Channel {
        Channel {
            medium,
            t0,
            agents: 0,
            busy_from: f64::NEG_INFINITY,
            busy_count: 0,
        }
    }

    /// Prepares a run of `agents` agents: the channel is free.
    pub(crate) fn reset(&mut self, agents: usize) {
        self.agents = agents;
        self.busy_from = f64::NEG_INFINITY;
        self.busy_count = 0;
    }

    /// How long a message that agent `from` sends at `t` waits for the
    /// medium before its sampled delay starts (exactly 0 when ideal).
    #[inline(always)]
    pub(crate) fn wait(&mut self, t: f64, from: usize) -> f64 {
        match self.medium {
            Medium::Ideal => 0.0,
            Medium::Shared { rate } => {
                let free = self.busy_from + self.busy_count as f64 / rate;
                if !(free > t) {
                    // Idle: a new busy period starts now.
                    self.busy_from = t;
                    self.busy_count = 0;
                }
                self.busy_count += 1;
                // Transmission ends busy_count/R into the busy period.
                (self.busy_from - t) + self.busy_count as f64 / rate
            }
            Medium::Tdma { slot } => {
                // Slot m·N + from, from its index (protocol.md "The events of a run": instants from
                // an integer index), the first starting at or after t.
                let n = self.agents.max(1) as f64;
                let frame = slot * n;
                let at = |m: f64| self.t0 + (m * n + from as f64) * slot;
                let mut m = ((t - self.t0 - from as f64 * slot) / frame).ceil().max(0.0);
                // Rounding in the division can land one frame off.
                if m > 0.0 && at(m - 1.0) >= t {
                    m -= 1.0;
                }
                if at(m) < t {
                    m += 1.0;
                }
                at(m) - t
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shared_channel_queues_a_burst_in_send_order() {
        let mut ch = Channel::new(Medium::Shared { rate: 4.0 }, 0.0);
        ch.reset(3);
        // A burst of 5 at t = 2: the n-th leaves the channel n/R after 2.
        let waits: Vec<f64> = (0..5).map(|_| ch.wait(2.0, 0)).collect();
        assert_eq!(waits, [0.25, 0.5, 0.75, 1.0, 1.25]);
        // Idle until 10: the next message waits only its own transmission.
        assert_eq!(ch.wait(10.0, 1), 0.25);
        ch.reset(3);
        assert_eq!(ch.wait(2.0, 0), 0.25, "reset frees the channel");
    }

    #[test]
    fn tdma_messages_leave_at_the_start_of_their_senders_next_slot() {
        let mut ch = Channel::new(Medium::Tdma { slot: 0.1 }, 1.0);
        ch.reset(4);
        // Frame 0.4 s from t0 = 1: agent 2's slots start at 1.2, 1.6, 2.0…
        for (t, leave) in [(1.0, 1.2), (1.2, 1.2), (1.21, 1.6), (5.0, 5.2), (0.0, 1.2)] {
            let w = ch.wait(t, 2);
            assert!(
                (t + w - leave).abs() < 1e-12,
                "t {t}: leaves {} not {leave}",
                t + w
            );
            assert!(w >= 0.0);
        }
        // Every agent's departures fall in its own slot of the frame, so
        // no two agents transmit in overlapping slots.
        for from in 0..4 {
            for k in 0..200 {
                let t = 1.0 + k as f64 * 0.037;
                let leave = t + ch.wait(t, from);
                let slot = ((leave - 1.0) / 0.1).round();
                assert!(((leave - 1.0) / 0.1 - slot).abs() < 1e-9);
                assert_eq!(slot as usize % 4, from, "t {t} agent {from}");
                assert!(leave - t < 0.4 + 1e-12, "waits less than a frame");
            }
        }
    }
}
