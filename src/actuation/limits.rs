//! Actuator limits and feasible final times (protocol.md "Actuator limits").
//!
//! `actuation: {"u_max": U, "margin": 0.05}` clips every applied input
//! component to [−U, U] (the plant does the clipping, exactly). Each agent
//! also computes, at every round, the shortest horizon its unconstrained
//! plan can fly within (1 − margin)·U from then on ([`feasible_horizon`]),
//! and its earliest arrival L = t + T_feas travels with its messages so
//! that every fusion waits for the slowest feasible member.

use crate::input::Check;
use crate::input::InputError;
use crate::metric::metric_group;
use crate::plant::HorizonGrid;
use serde::{Deserialize, Serialize};

/// `actuation` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ActuationCfg {
    /// The limit U > 0 of every input component (input units).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub u_max: f64,
    /// The feasibility margin m, 0 ≤ m < 1: a horizon is feasible when the
    /// plan's peak stays within (1 − m)·U; default 0.05.
    #[serde(default = "default_margin")]
    #[schemars(range(min = 0), extend("exclusiveMaximum" = 1))]
    pub margin: f64,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

fn default_margin() -> f64 {
    0.05
}

/// The validated limits of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// U.
    pub u_max: f64,
    /// m.
    pub margin: f64,
}

impl Limits {
    /// Validates `actuation`.
    pub fn validate(cfg: &ActuationCfg, c: &Check) -> Result<Limits, InputError> {
        let u_max = c.positive("actuation.u_max", cfg.u_max)?;
        if !(cfg.margin >= 0.0 && cfg.margin < 1.0) {
            return Err(c.err(
                "actuation.margin",
                format!("expected 0 ≤ margin < 1, got {}", cfg.margin),
            ));
        }
        Ok(Limits {
            u_max,
            margin: cfg.margin,
        })
    }

    /// The largest peak a feasible plan may have: (1 − m)·U.
    pub fn bound(&self) -> f64 {
        (1.0 - self.margin) * self.u_max
    }
}

/// T_feas of protocol.md "Actuator limits": inf{T ≥ t_min : peak(T') ≤ bound for every T' in
/// [T, span]}, from a downward scan of the `grid` (each instant from its
/// index) and a bisection of the first violation's step to `eps`; `span`
/// itself when peak(span) > bound (no feasible horizon), or when span <
/// t_min.
///
/// `proven(first, last, target)` says whether peak ≤ target is proven at
/// every grid point `first` to `last` (false when nothing is known): points
/// in a block proven feasible (with a margin of 10⁻⁶ for rounding) are not
/// evaluated, which changes nothing of the result — they would have passed
/// — and saves most of the scan.
pub fn feasible_horizon(
    mut peak: impl FnMut(f64) -> f64,
    mut proven: impl FnMut(u64, u64, f64) -> bool,
    bound: f64,
    grid: &HorizonGrid,
    eps: f64,
) -> f64 {
    let ok = |p: f64| p <= bound;
    let (span, t_min, last) = (grid.span, grid.t_min, grid.last);
    if !(span >= t_min) || !ok(peak(span)) {
        return span;
    }
    let at = |j: u64| grid.at(j);
    let certain = bound * (1.0 - 1e-6);
    let mut good = span;
    let mut j: u64 = 1;
    let mut width: u64 = 16;
    // After the bound fails on a pair of points, the next `wait` points are
    // evaluated without asking it (doubling while it keeps failing): near
    // the boundary the bound is too loose to help, and asking costs about
    // an evaluation. Which points are evaluated changes no result.
    let (mut wait, mut backoff) = (0u64, 1u64);
    let bad = loop {
        if j > last {
            // Every scanned horizon down to t_min is feasible: so is t_min,
            // or the boundary lies in [t_min, good].
            if ok(peak(t_min)) {
                return t_min;
            }
            break t_min;
        }
        if width > 1 && wait == 0 {
            let end = (j + width - 1).min(last);
            if proven(j, end, certain) {
                good = at(end);
                j = end + 1;
                width *= 2;
                backoff = 1;
            } else {
                if width == 2 {
                    wait = backoff;
                    backoff = (2 * backoff).min(64);
                }
                width /= 2;
            }
            continue;
        }
        let t = at(j);
        if !ok(peak(t)) {
            break t;
        }
        good = t;
        j += 1;
        width = 2;
        wait = wait.saturating_sub(1);
    };
    // peak(bad) > bound ≥ peak(good): halve to the feasible side.
    let (mut lo, mut hi) = (bad, good);
    while hi - lo > eps {
        let mid = 0.5 * (lo + hi);
        if !(mid > lo && mid < hi) {
            break;
        }
        if ok(peak(mid)) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

metric_group! {
    /// Actuator limits.
    pub struct LimitsMetrics {
        /// Proposals raised to the agent's own earliest feasible arrival
        /// (protocol.md "Actuator limits"; defined with actuator limits).
        infeasible_updates: Option<u64> = "—",
        /// Σ over agents of the time during which some input component was
        /// clipped (s; protocol.md "Actuator limits", defined with actuator limits).
        saturated_time: Option<f64> = "s",
    }
}

impl LimitsMetrics {
    /// Defined with actuator limits, from each agent's (raised proposals,
    /// saturated time).
    pub fn of(limits: Option<&Limits>, agents: impl Iterator<Item = (u64, f64)> + Clone) -> Self {
        LimitsMetrics {
            infeasible_updates: limits.map(|_| agents.clone().map(|a| a.0).sum()),
            saturated_time: limits.map(|_| agents.map(|a| a.1).sum()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// No bound known.
    const NONE: fn(u64, u64, f64) -> bool = |_, _, _| false;

    fn grid(t_min: f64, span: f64, step: f64) -> HorizonGrid {
        HorizonGrid::new(span, step, t_min)
    }

    /// A rest-to-rest double integrator over distance d: peak(T) = 6d/T²,
    /// monotone; T_feas solves 6d/T² = bound.
    #[test]
    fn monotone_peak_gives_the_crossing() {
        let d = 10.0;
        let bound = 0.95 * 2.0;
        let t = feasible_horizon(
            |t| 6.0 * d / (t * t),
            NONE,
            bound,
            &grid(0.1, 50.0, 0.0125),
            1e-9,
        );
        let exact = (6.0 * d / bound).sqrt();
        assert!(t >= exact && t - exact < 1e-9, "{t} vs {exact}");
    }

    /// Feasible horizons forming two intervals, [1, 2] and [5, 50]: the
    /// scan from above stops at the gap, so T_feas is 5, not the lower
    /// interval's 1 (where a bisection over [t_min, span] would end).
    #[test]
    fn two_feasible_intervals_give_the_upper_ones_start() {
        let peak = |t: f64| {
            if (1.0..=2.0).contains(&t) || t >= 5.0 {
                1.0
            } else {
                3.0
            }
        };
        let t = feasible_horizon(peak, NONE, 2.0, &grid(0.5, 50.0, 0.0125), 1e-9);
        assert!((t - 5.0).abs() < 1e-9, "{t}");
    }

    #[test]
    fn infeasible_everywhere_and_feasible_at_t_min() {
        assert_eq!(
            feasible_horizon(|_| 9.0, NONE, 1.0, &grid(0.1, 30.0, 0.0125), 1e-9),
            30.0
        );
        assert_eq!(
            feasible_horizon(|_| 0.5, NONE, 1.0, &grid(0.1, 30.0, 0.0125), 1e-9),
            0.1
        );
        // Too little time left for T_min: the whole remaining span.
        assert_eq!(
            feasible_horizon(|_| 0.5, NONE, 1.0, &grid(0.1, 0.05, 0.0125), 1e-9),
            0.05
        );
        // The boundary below the last scanned point, above t_min.
        let t = feasible_horizon(
            |t| if t < 0.104 { 3.0 } else { 0.5 },
            NONE,
            1.0,
            &grid(0.1, 0.2, 0.0125),
            1e-12,
        );
        assert!((t - 0.104).abs() < 1e-11, "{t}");
    }
}
