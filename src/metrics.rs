//! Metrics of one run (SPEC §9).

use crate::agent::Agent;
use crate::experiment::Scenario;
use crate::network::Counters;

/// Names of the scalar metrics, in output order. The first ones are the
/// runs.csv columns; `metrics.csv` and `summary.json` carry all of them.
pub const METRICS: [&str; 14] = [
    "rendezvous_time",
    "arrival_spread",
    "max_miss",
    "energy_total",
    "peak_input",
    "messages_sent",
    "messages_delivered",
    "messages_late",
    "messages_lost",
    "tf_updates",
    "events",
    "clamped_updates",
    "max_terminal_error",
    "max_terminal_speed_error",
];

/// The scalar results of one run. `None` is an undefined metric (written
/// empty, skipped by aggregates).
#[derive(Clone, Debug, PartialEq)]
pub struct RunMetrics {
    /// All arrived, spread and miss within tolerance.
    pub success: bool,
    /// Values in [`METRICS`] order.
    pub values: [Option<f64>; METRICS.len()],
}

impl RunMetrics {
    /// A metric by name (tests, reports).
    pub fn get(&self, name: &str) -> Option<f64> {
        METRICS
            .iter()
            .position(|m| *m == name)
            .and_then(|i| self.values[i])
    }

    /// Collects the metrics from the agents at the end of a run.
    pub fn collect(
        sc: &Scenario,
        agents: &[Agent],
        miss: &[f64],
        first_arrival: Option<f64>,
        c: &Counters,
        events: u64,
    ) -> RunMetrics {
        let all_arrived = agents.iter().all(|a| a.arrived);
        let arrivals = agents.iter().filter(|a| a.arrived).map(|a| a.arrival_time);
        let (lo, hi) = arrivals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
            (l.min(t), h.max(t))
        });
        let rendezvous = first_arrival;
        let spread = all_arrived.then_some(hi - lo);
        let max_miss = first_arrival.map(|_| miss.iter().copied().fold(0.0, f64::max));
        let energy: f64 = agents.iter().map(|a| a.energy).sum();
        let peak = agents.iter().map(|a| a.peak).fold(0.0, f64::max);
        let arrived_max = |f: fn(&Agent) -> f64| {
            agents
                .iter()
                .filter(|a| a.arrived)
                .map(f)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        let terminal = arrived_max(|a| a.terminal_error);
        let speed = if sc.n >= 2 {
            arrived_max(|a| a.terminal_speed_error)
        } else {
            None
        };
        let tf_updates: u64 = agents.iter().map(|a| a.tf_updates).sum();
        let clamped: u64 = agents.iter().map(|a| a.clamped).sum();
        let success = all_arrived
            && spread.is_some_and(|s| s <= sc.max_spread)
            && max_miss.is_some_and(|m| m <= sc.max_miss);
        let finite = |v: Option<f64>| v.filter(|x| x.is_finite());
        RunMetrics {
            success,
            values: [
                finite(rendezvous),
                finite(spread),
                finite(max_miss),
                finite(Some(energy)),
                finite(Some(peak)),
                Some(c.sent as f64),
                Some(c.delivered as f64),
                Some(c.late as f64),
                Some(c.lost as f64),
                Some(tf_updates as f64),
                Some(events as f64),
                Some(clamped as f64),
                finite(terminal),
                finite(speed),
            ],
        }
    }
}
