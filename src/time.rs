//! Simulated time.
//!
//! [`Time`] is a newtype over `f64` seconds with a total order, so it can key
//! the event queue. Every instant of the protocol grid is computed from an
//! integer index by [`Clock`], never by accumulating a period, so that a
//! communication instant and the control instant it coincides with are equal
//! bit for bit (SPEC §3).

use std::cmp::Ordering;

/// An instant of simulated time, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Time(pub f64);

impl Time {
    /// The value in seconds.
    #[inline]
    pub fn secs(self) -> f64 {
        self.0
    }
}

impl Eq for Time {}

impl PartialOrd for Time {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Time {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The protocol's time grid: control instants `t0 + j·Δu` and communication
/// instants `t0 + (k·m)·Δu`.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    /// Start time t0 (s).
    pub t0: f64,
    /// Control period Δu (s), > 0.
    pub du: f64,
    /// Communication period in control periods (Δc = m·Δu); `None`: no rounds.
    pub m: Option<u64>,
}

impl Clock {
    /// Control instant number `j`.
    #[inline]
    pub fn control(&self, j: u64) -> Time {
        Time(self.t0 + (j as f64) * self.du)
    }

    /// Communication instant number `k` (k ≥ 1), identical to control instant `k·m`.
    #[inline]
    pub fn round(&self, k: u64) -> Option<Time> {
        self.m.map(|m| self.control(k * m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_instants_equal_control_instants_bit_for_bit() {
        let c = Clock {
            t0: 0.0,
            du: 0.1,
            m: Some(7),
        };
        let mut acc = 0.0f64;
        let mut accumulated_differs = false;
        for k in 1..200u64 {
            let r = c.round(k).unwrap();
            assert_eq!(r.0.to_bits(), c.control(k * 7).0.to_bits());
            for _ in 0..7 {
                acc += 0.1;
            }
            accumulated_differs |= acc.to_bits() != r.0.to_bits();
        }
        // The pitfall this guards against is real: summing Δu drifts.
        assert!(accumulated_differs);
    }

    #[test]
    fn time_orders_totally() {
        assert!(Time(1.0) < Time(2.0));
        assert_eq!(Time(-0.0).cmp(&Time(0.0)), Ordering::Less);
    }
}
