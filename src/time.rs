//! Simulated time.
//!
//! [`Time`] is a newtype over `f64` seconds with a total order, so it can key
//! the event queue. Every instant of the protocol grid is computed from an
//! integer index by [`Clock`], never by accumulating a period, so that a
//! communication instant and the control instant it coincides with are equal
//! bit for bit (protocol.md "The events of a run").

use std::cmp::Ordering;

/// ε_tf (protocol.md "Changing t_f"): a proposed final time this close to
/// the current t_f is rounding noise of an estimator, not an update.
#[inline]
pub fn tf_tolerance(tf: f64) -> f64 {
    1e-9 * tf.abs().max(1.0)
}

/// An instant of simulated time, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Time(pub f64);

impl Time {
    /// The value in seconds.
    #[inline]
    pub fn secs(self) -> f64 {
        self.0
    }

    /// The bits of the value as an unsigned integer whose order is the
    /// order of [`Time`] (`f64::total_cmp`): sign flipped for positive
    /// values, every bit flipped for negative ones. Exactly invertible by
    /// [`Time::from_ordered_bits`].
    #[inline]
    pub fn ordered_bits(self) -> u64 {
        let b = self.0.to_bits();
        b ^ ((((b as i64) >> 63) as u64) >> 1) ^ (1 << 63)
    }

    /// The instant whose [`Time::ordered_bits`] are `k`.
    #[inline]
    pub fn from_ordered_bits(k: u64) -> Time {
        let m = k ^ (1 << 63);
        Time(f64::from_bits(m ^ ((((m as i64) >> 63) as u64) >> 1)))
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

    #[test]
    fn ordered_bits_order_like_time_and_invert_exactly() {
        let ts = [
            f64::NEG_INFINITY,
            -1e300,
            -3.5,
            -f64::MIN_POSITIVE,
            -0.0,
            0.0,
            5e-324,
            0.1,
            4.0,
            4.000000000000001,
            1e300,
            f64::INFINITY,
            f64::NAN,
            -f64::NAN,
        ];
        for a in ts {
            let ka = Time(a).ordered_bits();
            assert_eq!(Time::from_ordered_bits(ka).0.to_bits(), a.to_bits(), "{a}");
            for b in ts {
                let kb = Time(b).ordered_bits();
                assert_eq!(ka.cmp(&kb), Time(a).cmp(&Time(b)), "{a} vs {b}");
            }
        }
    }
}
