//! Metrics of one run (metrics.md), typed.
//!
//! The `run_metrics!` list below is the one place the metric columns are
//! defined: the struct fields, their output names and order (runs.csv takes
//! the first [`RUNS_CSV_METRICS`], metrics.csv and summary.json all of them),
//! and reading them back for `merge`. `None` is an undefined metric (written
//! empty, skipped by aggregates). A NaN or infinity is a bug: it fails a
//! debug assertion (tests, fuzzing) and never silently becomes "undefined".

use crate::network::Counters;
use crate::protocol::Scenario;
use crate::protocol::agent::Agent;
use crate::topology::TopologyKind;
use serde::{Deserialize, Serialize};

/// The runs.csv columns after point, run, seed, success.
pub const RUNS_CSV_METRICS: usize = 11;

/// A metric's value type: a count or an optional real.
pub trait MetricValue: Copy {
    /// Whether it is a real number (else a count).
    const REAL: bool;
    /// As written to outputs.
    fn value(self) -> Option<f64>;
    /// Read back from a CSV cell (empty: undefined).
    fn parse(cell: &str) -> Option<Self>;
}

impl MetricValue for u64 {
    const REAL: bool = false;
    fn value(self) -> Option<f64> {
        Some(self as f64)
    }
    fn parse(cell: &str) -> Option<u64> {
        cell.parse().ok()
    }
}

impl MetricValue for Option<u64> {
    const REAL: bool = false;
    fn value(self) -> Option<f64> {
        self.map(|v| v as f64)
    }
    fn parse(cell: &str) -> Option<Option<u64>> {
        if cell.is_empty() {
            Some(None)
        } else {
            cell.parse().ok().map(Some)
        }
    }
}

impl MetricValue for Option<f64> {
    const REAL: bool = true;
    fn value(self) -> Option<f64> {
        self
    }
    fn parse(cell: &str) -> Option<Option<f64>> {
        if cell.is_empty() {
            Some(None)
        } else {
            cell.parse().ok().filter(|x: &f64| x.is_finite()).map(Some)
        }
    }
}

macro_rules! run_metrics {
    ($($(#[$m:meta])* $name:ident: $ty:ty),* $(,)?) => {
        /// The results of one run.
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
        pub struct RunMetrics {
            /// All arrived, spread and miss within tolerance.
            pub success: bool,
            $($(#[$m])* pub $name: $ty,)*
        }

        impl RunMetrics {
            /// Metric names, in output order.
            pub const NAMES: &'static [&'static str] = &[$(stringify!($name)),*];

            /// Whether each metric is a real number (else a count), in
            /// [`RunMetrics::NAMES`] order.
            pub const REAL: &'static [bool] = &[$(<$ty as MetricValue>::REAL),*];

            /// Values in [`RunMetrics::NAMES`] order.
            pub fn values(&self) -> [Option<f64>; Self::NAMES.len()] {
                [$(MetricValue::value(self.$name)),*]
            }

            /// From CSV cells in [`RunMetrics::NAMES`] order; `Err(name)`
            /// names the first cell that does not parse.
            pub fn from_cells<'c>(
                success: bool,
                mut cells: impl Iterator<Item = &'c str>,
            ) -> Result<RunMetrics, &'static str> {
                Ok(RunMetrics {
                    success,
                    $($name: cells
                        .next()
                        .and_then(<$ty as MetricValue>::parse)
                        .ok_or(stringify!($name))?,)*
                })
            }
        }
    };
}

run_metrics! {
    /// min_i arrival_time (s).
    rendezvous_time: Option<f64>,
    /// max − min arrival time (s); undefined unless all arrived.
    arrival_spread: Option<f64>,
    /// max_i ‖p_i(t*) − p_T(t*)‖ at t* = rendezvous_time (length units).
    max_miss: Option<f64>,
    /// Σ_i ½∫‖u_applied‖² dt.
    energy_total: Option<f64>,
    /// max over agents, axes and time of |u_applied|.
    peak_input: Option<f64>,
    /// Messages sent (= delivered + late + lost).
    messages_sent: u64,
    /// Messages delivered in time.
    messages_delivered: u64,
    /// Messages later than h_max.
    messages_late: u64,
    /// Messages lost.
    messages_lost: u64,
    /// Changes of t_f, over agents.
    tf_updates: u64,
    /// Queue pops (trace samples excluded).
    events: u64,
    /// Proposals clamped to t + T_min.
    clamped_updates: u64,
    /// max_i ‖p_i − p_T‖ at agent i's arrival (length units).
    max_terminal_error: Option<f64>,
    /// max_i ‖v_i − v_T‖ at arrival (plants with a velocity).
    max_terminal_speed_error: Option<f64>,
    /// Downlinks ignored as older than an applied decision (central unit).
    downlinks_stale: Option<u64>,
    /// Downlinks lost (central unit with `downlink_loss`).
    downlinks_lost: Option<u64>,
    /// Late messages that entered a table (`protocol.delayed.late: accept`,
    /// protocol.md "Protocol variants"; also counted in messages_late).
    messages_late_applied: Option<u64>,
    /// Plans whose Gramian did not factorise (LTI plants, protocol.md "Agents"); a run
    /// with one fails.
    numerical_failures: Option<u64>,
    /// Smallest distance between any two agents from t0 to the last
    /// arrival or t_max (protocol.md "Agents"; defined with offsets or
    /// `success.min_separation`).
    min_separation: Option<f64>,
    /// Proposals raised to the agent's own earliest feasible arrival
    /// (protocol.md "Actuator limits"; defined with actuator limits).
    infeasible_updates: Option<u64>,
    /// Σ over agents of the time during which some input component was
    /// clipped (s; protocol.md "Actuator limits", defined with actuator limits).
    saturated_time: Option<f64>,
    /// Connected components of the communication graph at t0, edges taken
    /// both ways (graph topology, protocol.md "Topologies").
    graph_components: Option<u64>,
    /// Forwards of relayed entries (protocol.md "Topologies"; counted in messages_sent too;
    /// defined with relaying).
    messages_relayed: Option<u64>,
    /// The largest hop count of an accepted entry (defined when `relay` is
    /// configured; 0 when no entry was accepted, 1 with hops 0).
    max_hops: Option<u64>,
}

/// A value that must be finite: a NaN or infinity fails loudly in debug
/// builds and is never written.
#[inline]
fn checked(name: &str, v: Option<f64>, ok: &mut bool) -> Option<f64> {
    if let Some(x) = v {
        debug_assert!(
            x.is_finite(),
            "metric {name} is {x}: a NaN or infinity in a run is a bug"
        );
        if !x.is_finite() {
            *ok = false;
            return None;
        }
    }
    v
}

impl RunMetrics {
    /// A metric by name (tests, reports).
    pub fn get(&self, name: &str) -> Option<f64> {
        Self::NAMES
            .iter()
            .position(|m| *m == name)
            .and_then(|i| self.values()[i])
    }

    /// Collects the metrics from the agents at the end of a run.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collect(
        sc: &Scenario,
        agents: &[Agent],
        miss: &[f64],
        first_arrival: Option<f64>,
        c: &Counters,
        events: u64,
        min_separation: Option<f64>,
        graph_components: Option<u64>,
    ) -> RunMetrics {
        let all_arrived = agents.iter().all(|a| a.arrived);
        let arrivals = agents.iter().filter(|a| a.arrived).map(|a| a.arrival_time);
        let (lo, hi) = arrivals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
            (l.min(t), h.max(t))
        });
        let spread = all_arrived.then_some(hi - lo);
        let max_miss = first_arrival.map(|_| miss.iter().copied().fold(0.0, f64::max));
        let energy: f64 = agents.iter().map(|a| a.spend.energy).sum();
        let peak = agents.iter().map(|a| a.spend.peak).fold(0.0, f64::max);
        let arrived_max = |f: fn(&Agent) -> f64| {
            agents
                .iter()
                .filter(|a| a.arrived)
                .map(f)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        let terminal = arrived_max(|a| a.terminal_error);
        let speed = if sc.has_velocity() {
            arrived_max(|a| a.terminal_speed_error)
        } else {
            None
        };
        // Defined whenever `relay` is configured, hops 0 included (then
        // nothing is relayed and every accepted entry travelled one hop).
        let relaying = sc.network.relay.is_some();
        let mut finite = true;
        let mut m = RunMetrics {
            success: false,
            rendezvous_time: checked("rendezvous_time", first_arrival, &mut finite),
            arrival_spread: checked("arrival_spread", spread, &mut finite),
            max_miss: checked("max_miss", max_miss, &mut finite),
            energy_total: checked("energy_total", Some(energy), &mut finite),
            peak_input: checked("peak_input", Some(peak), &mut finite),
            messages_sent: c.sent,
            messages_delivered: c.delivered,
            messages_late: c.late,
            messages_lost: c.lost,
            tf_updates: agents.iter().map(|a| a.tf_updates).sum(),
            events,
            clamped_updates: agents.iter().map(|a| a.clamped).sum(),
            max_terminal_error: checked("max_terminal_error", terminal, &mut finite),
            max_terminal_speed_error: checked("max_terminal_speed_error", speed, &mut finite),
            downlinks_stale: (sc.network.topology == TopologyKind::CentralUnit)
                .then_some(c.downlinks_stale),
            downlinks_lost: sc
                .network
                .downlink_loss
                .is_some()
                .then_some(c.downlinks_lost),
            messages_late_applied: sc.delayed.late_accept.then_some(c.late_applied),
            numerical_failures: sc
                .has_lti()
                .then(|| agents.iter().map(|a| a.failures).sum()),
            min_separation: checked("min_separation", min_separation, &mut finite),
            infeasible_updates: sc.limits.map(|_| agents.iter().map(|a| a.infeasible).sum()),
            saturated_time: checked(
                "saturated_time",
                sc.limits
                    .map(|_| agents.iter().map(|a| a.spend.saturated).sum()),
                &mut finite,
            ),
            graph_components,
            messages_relayed: relaying.then_some(c.relayed),
            max_hops: relaying.then_some(c.max_hops),
        };
        m.success = finite
            && m.numerical_failures.is_none_or(|f| f == 0)
            && sc
                .min_separation
                .is_none_or(|s| m.min_separation.is_some_and(|v| v >= s))
            && all_arrived
            && m.arrival_spread.is_some_and(|s| s <= sc.max_spread)
            && m.max_miss.is_some_and(|x| x <= sc.max_miss);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_round_trip_through_csv_cells() {
        let m = RunMetrics {
            success: true,
            rendezvous_time: Some(16.0275),
            arrival_spread: Some(0.0),
            max_miss: None,
            energy_total: Some(1.2),
            peak_input: Some(3.0),
            messages_sent: 9,
            messages_delivered: 7,
            messages_late: 1,
            messages_lost: 1,
            tf_updates: 4,
            events: 58,
            clamped_updates: 0,
            max_terminal_error: Some(1e-16),
            max_terminal_speed_error: None,
            downlinks_stale: Some(2),
            downlinks_lost: None,
            messages_late_applied: Some(3),
            numerical_failures: None,
            min_separation: Some(0.5),
            infeasible_updates: Some(2),
            saturated_time: None,
            graph_components: Some(4),
            messages_relayed: None,
            max_hops: Some(3),
        };
        let cells: Vec<String> = m
            .values()
            .iter()
            .map(|v| v.map_or(String::new(), |x| x.to_string()))
            .collect();
        let back = RunMetrics::from_cells(true, cells.iter().map(String::as_str)).unwrap();
        assert_eq!(back, m);
        assert_eq!(RunMetrics::NAMES.len(), m.values().len());
        assert_eq!(RunMetrics::NAMES[RUNS_CSV_METRICS - 1], "events");
        let bad = RunMetrics::from_cells(true, cells.iter().map(|_| "x"));
        assert_eq!(bad, Err("rendezvous_time"));
    }

    #[test]
    #[cfg(debug_assertions)]
    #[should_panic(expected = "a NaN or infinity in a run is a bug")]
    fn a_nan_metric_fails_loudly() {
        let mut ok = true;
        checked("energy_total", Some(f64::NAN), &mut ok);
    }
}
