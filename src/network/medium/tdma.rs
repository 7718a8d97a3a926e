//! `tdma`: time-division multiple access. From t0, frames of N slots of
//! `slot` s follow each other (N the number of agents); agent i owns slot i
//! of every frame, and its messages leave at the start of its next slot
//! (now, if one starts now).

use super::{Senders, Medium};
use crate::input::{Check, InputError};
use serde::{Deserialize, Serialize};

/// Time-division multiple access.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Tdma {
    /// Slot length s > 0 (N·s ≤ Δc).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub slot: f64,
    /// Start of the frames (t0) and slots per frame (run state).
    #[serde(skip)]
    frame: (f64, usize),
}

impl Tdma {
    /// Slots of `slot` s.
    pub fn new(slot: f64) -> Tdma {
        Tdma {
            slot,
            frame: (0.0, 0),
        }
    }
}

impl Medium for Tdma {
    fn reset(&mut self, agents: usize, t0: f64) {
        self.frame = (t0, agents);
    }

    #[inline]
    fn wait(&mut self, t: f64, from: usize) -> f64 {
        let (t0, agents) = self.frame;
        let slot = self.slot;
        // Slot m·N + from, from its index (protocol.md "The events of a
        // run": instants from an integer index), the first starting at or
        // after t.
        let n = agents.max(1) as f64;
        let frame = slot * n;
        let at = |m: f64| t0 + (m * n + from as f64) * slot;
        let mut m = ((t - t0 - from as f64 * slot) / frame).ceil().max(0.0);
        // Rounding in the division can land one frame off.
        if m > 0.0 && at(m - 1.0) >= t {
            m -= 1.0;
        }
        if at(m) < t {
            m += 1.0;
        }
        at(m) - t
    }

    fn validate(&self, c: &Check, path: &str, senders: &Senders) -> Result<(), InputError> {
        let slot = self.slot;
        c.positive(&format!("{path}.slot"), slot)?;
        let agents = senders.agents;
        if !(agents as f64 * slot <= senders.comm_period) {
            return Err(c.err(
                &format!("{path}.slot"),
                format!(
                    "a frame of {agents} slots of {slot} s is longer than Δc = {} s (need N·slot ≤ Δc)",
                    senders.comm_period
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tdma_messages_leave_at_the_start_of_their_senders_next_slot() {
        let mut ch = Tdma::new(0.1);
        ch.reset(4, 1.0);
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
