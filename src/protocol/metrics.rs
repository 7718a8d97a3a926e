//! Metrics of one run (metrics.md), typed.
//!
//! Each model declares the metrics it contributes, with their units and
//! definitions, as a group in its own file (`metric_group!` in `crate::metric`)
//! and computes them from its own state; [`RunMetrics`] lists the groups in
//! column order (runs.csv takes the first [`RUNS_CSV_METRICS`], metrics.csv
//! and summary.json all of them) and knows no model's metric. This file
//! owns the protocol's own groups (arrival, agents) and `success`. `None`
//! is an undefined metric (written empty, skipped by aggregates).

use crate::actuation::limits::LimitsMetrics;
use crate::metric::{MetricGroup, concat, metric_group};
use crate::network::Counters;
use crate::network::MessageMetrics;
use crate::plant::PlantMetrics;
use crate::protocol::Scenario;
use crate::protocol::agent::Agent;
use crate::protocol::avoidance::AvoidanceMetrics;
use crate::protocol::separation::SeparationMetrics;
use crate::topology::central_unit::CentralUnitMetrics;
use crate::topology::delayed::DelayedMetrics;
use crate::topology::graph::GraphMetrics;
use crate::topology::peers::RelayMetrics;

/// The runs.csv columns after point, run, seed, success.
pub const RUNS_CSV_METRICS: usize = 11;

metric_group! {
    /// When and how accurately the fleet met, and what it spent.
    pub struct ArrivalMetrics {
        /// min_i arrival_time (s).
        rendezvous_time: Option<f64> = "s",
        /// max − min arrival time (s); undefined unless all arrived.
        arrival_spread: Option<f64> = "s",
        /// max_i ‖p_i(t*) − p_T(t*)‖ at t* = rendezvous_time (length units).
        max_miss: Option<f64> = "L",
        /// Σ_i ½∫‖u_applied‖² dt.
        energy_total: Option<f64> = "input²·s",
        /// max over agents, axes and time of |u_applied|.
        peak_input: Option<f64> = "input",
    }
}

metric_group! {
    /// The agents' t_f changes, the run's events, and the agents' errors at
    /// their own arrivals.
    pub struct AgentMetrics {
        /// Changes of t_f, over agents.
        tf_updates: u64 = "—",
        /// Queue pops (trace samples excluded).
        events: u64 = "—",
        /// Proposals clamped to t + T_min.
        clamped_updates: u64 = "—",
        /// max_i ‖p_i − p_T‖ at agent i's arrival (length units).
        max_terminal_error: Option<f64> = "L",
        /// max_i ‖v_i − v_T‖ at arrival (plants with a velocity).
        max_terminal_speed_error: Option<f64> = "L/s",
    }
}

macro_rules! run_metrics {
    ($($(#[$m:meta])* $field:ident: $group:ty),* $(,)?) => {
        /// How many metrics a run has (every group's).
        pub const COUNT: usize = 0 $(+ <$group as MetricGroup>::NAMES.len())*;

        /// The results of one run: `success` and each model's group, in
        /// column order.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct RunMetrics {
            /// All arrived, spread and miss within tolerance.
            pub success: bool,
            $($(#[$m])* pub $field: $group,)*
        }

        impl RunMetrics {
            /// Metric names, in output order.
            pub const NAMES: &'static [&'static str] =
                &concat::<&str, COUNT>(&[$(<$group as MetricGroup>::NAMES),*], "");
            /// Whether each metric is a real number (else a count), in
            /// [`RunMetrics::NAMES`] order.
            pub const REAL: &'static [bool] =
                &concat::<bool, COUNT>(&[$(<$group as MetricGroup>::REAL),*], false);
            /// Each metric's unit, in [`RunMetrics::NAMES`] order.
            pub const UNITS: &'static [&'static str] =
                &concat::<&str, COUNT>(&[$(<$group as MetricGroup>::UNITS),*], "");
            /// Each metric's definition, in [`RunMetrics::NAMES`] order.
            pub const DEFINITIONS: &'static [&'static str] =
                &concat::<&str, COUNT>(&[$(<$group as MetricGroup>::DEFINITIONS),*], "");

            /// Values in [`RunMetrics::NAMES`] order.
            pub fn values(&self) -> [Option<f64>; COUNT] {
                let mut out = [None; COUNT];
                let mut at = 0;
                $(
                    let n = <$group as MetricGroup>::NAMES.len();
                    self.$field.write(&mut out[at..at + n]);
                    at += n;
                )*
                let _ = at;
                out
            }

            /// From CSV cells in [`RunMetrics::NAMES`] order; `Err(name)`
            /// names the first cell that does not parse.
            pub fn from_cells<'c>(
                success: bool,
                mut cells: impl Iterator<Item = &'c str>,
            ) -> Result<RunMetrics, &'static str> {
                Ok(RunMetrics {
                    success,
                    $($field: <$group as MetricGroup>::read(&mut cells)?,)*
                })
            }

            /// Makes every non-finite real undefined, clearing `ok`.
            fn finite(&mut self, ok: &mut bool) {
                $(self.$field.finite(ok);)*
            }
        }
    };
}

run_metrics! {
    /// The protocol's: arrival, miss and effort.
    arrival: ArrivalMetrics,
    /// The network's message counts.
    messages: MessageMetrics,
    /// The protocol's: t_f changes, events, terminal errors.
    agents: AgentMetrics,
    /// The central unit's downlinks.
    central_unit: CentralUnitMetrics,
    /// The protocol variants for delayed messages.
    delayed: DelayedMetrics,
    /// The plants' numerical failures.
    plant: PlantMetrics,
    /// Separation between agents.
    separation: SeparationMetrics,
    /// Actuator limits.
    limits: LimitsMetrics,
    /// The communication graph.
    graph: GraphMetrics,
    /// Relaying.
    relay: RelayMetrics,
    /// The tail: how late the fleet finished.
    tail: TailMetrics,
    /// Collisions and obstacle hits.
    avoidance: AvoidanceMetrics,
}

metric_group! {
    /// How far a run's end strayed from its first plan (a group added after
    /// the others: new columns go last, so that existing files keep their
    /// column order).
    pub struct TailMetrics {
        /// Last arrival − tf0 (s; an agent that never arrived counts the
        /// run's end t_max; negative: the fleet finished early).
        lateness: Option<f64> = "s",
    }
}

impl TailMetrics {
    /// From the agents at the end of a run: the last arrival (t_max for
    /// an agent that never arrived) minus tf0.
    pub fn of(sc: &Scenario, agents: &[Agent]) -> Self {
        let end = |a: &Agent| if a.arrived { a.arrival_time } else { sc.t_max };
        let last = agents.iter().map(end).fold(f64::NEG_INFINITY, f64::max);
        TailMetrics {
            lateness: Some(last - sc.tf0),
        }
    }
}

impl RunMetrics {
    /// A metric by name (tests, reports).
    pub fn get(&self, name: &str) -> Option<f64> {
        Self::NAMES
            .iter()
            .position(|m| *m == name)
            .and_then(|i| self.values()[i])
    }

    /// Collects the metrics at the end of a run: the protocol's own groups
    /// from the agents, each model's from its own state.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn collect(
        sc: &Scenario,
        agents: &[Agent],
        miss: &[f64],
        first_arrival: Option<f64>,
        c: &Counters,
        events: u64,
        (separation, avoidance): (SeparationMetrics, AvoidanceMetrics),
        graph: GraphMetrics,
    ) -> RunMetrics {
        let all_arrived = agents.iter().all(|a| a.arrived);
        let arrivals = agents.iter().filter(|a| a.arrived).map(|a| a.arrival_time);
        let (lo, hi) = arrivals.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
            (l.min(t), h.max(t))
        });
        let arrived_max = |f: fn(&Agent) -> f64| {
            agents
                .iter()
                .filter(|a| a.arrived)
                .map(f)
                .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))))
        };
        let mut m = RunMetrics {
            success: false,
            arrival: ArrivalMetrics {
                rendezvous_time: first_arrival,
                arrival_spread: all_arrived.then_some(hi - lo),
                max_miss: first_arrival.map(|_| miss.iter().copied().fold(0.0, f64::max)),
                energy_total: Some(agents.iter().map(|a| a.spend.energy).sum()),
                peak_input: Some(agents.iter().map(|a| a.spend.peak).fold(0.0, f64::max)),
            },
            messages: c.messages(),
            agents: AgentMetrics {
                tf_updates: agents.iter().map(|a| a.tf_updates).sum(),
                events,
                clamped_updates: agents.iter().map(|a| a.clamped).sum(),
                max_terminal_error: arrived_max(|a| a.terminal_error),
                max_terminal_speed_error: if sc.has_velocity() {
                    arrived_max(|a| a.terminal_speed_error)
                } else {
                    None
                },
            },
            central_unit: CentralUnitMetrics::of(&sc.network, c),
            delayed: DelayedMetrics::of(&sc.delayed, c),
            plant: PlantMetrics::of(&sc.plants, agents.iter().map(|a| a.failures)),
            separation,
            limits: LimitsMetrics::of(
                sc.limits.as_ref(),
                agents.iter().map(|a| (a.infeasible, a.spend.saturated)),
            ),
            graph,
            relay: RelayMetrics::of(&sc.network, c),
            tail: TailMetrics::of(sc, agents),
            avoidance,
        };
        let mut finite = true;
        m.finite(&mut finite);
        m.success = finite
            && m.plant.numerical_failures.is_none_or(|f| f == 0)
            && sc
                .min_separation
                .is_none_or(|s| m.separation.min_separation.is_some_and(|v| v >= s))
            && all_arrived
            && m.arrival.arrival_spread.is_some_and(|s| s <= sc.max_spread)
            && m.arrival.max_miss.is_some_and(|x| x <= sc.max_miss);
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> RunMetrics {
        RunMetrics {
            success: true,
            arrival: ArrivalMetrics {
                rendezvous_time: Some(16.0275),
                arrival_spread: Some(0.0),
                max_miss: None,
                energy_total: Some(1.2),
                peak_input: Some(3.0),
            },
            messages: MessageMetrics {
                messages_sent: 9,
                messages_delivered: 7,
                messages_late: 1,
                messages_lost: 1,
            },
            agents: AgentMetrics {
                tf_updates: 4,
                events: 58,
                clamped_updates: 0,
                max_terminal_error: Some(1e-16),
                max_terminal_speed_error: None,
            },
            central_unit: CentralUnitMetrics {
                downlinks_stale: Some(2),
                downlinks_lost: None,
            },
            delayed: DelayedMetrics {
                messages_late_applied: Some(3),
            },
            plant: PlantMetrics {
                numerical_failures: None,
            },
            separation: SeparationMetrics {
                min_separation: Some(0.5),
            },
            limits: LimitsMetrics {
                infeasible_updates: Some(2),
                saturated_time: None,
            },
            graph: GraphMetrics {
                graph_components: Some(4),
            },
            relay: RelayMetrics {
                messages_relayed: None,
                max_hops: Some(3),
            },
            tail: TailMetrics {
                lateness: Some(-0.25),
            },
            avoidance: AvoidanceMetrics {
                collisions: Some(2),
                obstacle_hits: None,
            },
        }
    }

    #[test]
    fn columns_round_trip_through_csv_cells() {
        let m = sample();
        let cells: Vec<String> = m
            .values()
            .iter()
            .map(|v| v.map_or(String::new(), |x| x.to_string()))
            .collect();
        let back = RunMetrics::from_cells(true, cells.iter().map(String::as_str)).unwrap();
        assert_eq!(back, m);
        assert_eq!(RunMetrics::NAMES.len(), m.values().len());
        assert_eq!(RunMetrics::NAMES[RUNS_CSV_METRICS - 1], "events");
        assert_eq!(m.get("max_hops"), Some(3.0));
        assert_eq!(m.get("graph_components"), Some(4.0));
        let bad = RunMetrics::from_cells(true, cells.iter().map(|_| "x"));
        assert_eq!(bad, Err("rendezvous_time"));
    }

    #[test]
    fn the_columns_are_the_groups_in_order_with_a_unit_and_a_definition_each() {
        // The column order users' files have had since rev. 4 of the
        // outputs (docs/reference/metrics.md lists the same names).
        let expect = "rendezvous_time arrival_spread max_miss energy_total peak_input \
            messages_sent messages_delivered messages_late messages_lost tf_updates events \
            clamped_updates max_terminal_error max_terminal_speed_error downlinks_stale \
            downlinks_lost messages_late_applied numerical_failures min_separation \
            infeasible_updates saturated_time graph_components messages_relayed max_hops \
            lateness collisions obstacle_hits";
        assert_eq!(
            RunMetrics::NAMES.join(" "),
            expect.split_whitespace().collect::<Vec<_>>().join(" ")
        );
        assert_eq!(RunMetrics::UNITS.len(), COUNT);
        assert_eq!(RunMetrics::REAL.len(), COUNT);
        assert!(
            RunMetrics::DEFINITIONS
                .iter()
                .all(|d| !d.is_empty() && !d.starts_with(' '))
        );
        assert_eq!(RunMetrics::UNITS[1], "s");
        assert!(RunMetrics::REAL[1] && !RunMetrics::REAL[5]);
    }

    #[test]
    #[cfg(debug_assertions)]
    #[should_panic(expected = "a NaN or infinity in a run is a bug")]
    fn a_nan_metric_fails_loudly() {
        let mut m = sample();
        m.arrival.energy_total = Some(f64::NAN);
        let mut ok = true;
        m.finite(&mut ok);
    }

    #[test]
    #[cfg(not(debug_assertions))]
    fn a_nan_metric_becomes_undefined_and_fails_the_run() {
        let mut m = sample();
        m.arrival.energy_total = Some(f64::NAN);
        let mut ok = true;
        m.finite(&mut ok);
        assert!(!ok);
        assert_eq!(m.arrival.energy_total, None);
    }
}
