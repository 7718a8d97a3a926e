//! A program that adds its own ETA estimator to rendezvous, the way a
//! downstream crate would: its parameters type implements
//! `EstimatorModel`, its run-time part `EstimateRun`, and `main` hands a
//! registry holding it to the library's command line. Every subcommand and
//! flag of `rendezvous` works unchanged:
//!
//! ```text
//! cargo run --release --example custom-estimator -- run examples/custom-estimator.json
//! ```
//!
//! `closest-approach`: the agent keeps its current velocity; the ETA is the
//! instant its straight line passes closest to its (moving) goal,
//! t + τ*, τ* = −(Δp·Δv)/‖Δv‖² with Δp, Δv the position and velocity
//! relative to the goal — blended with the agent's current t_f by `weight`
//! (0: the `plan` estimator exactly; 1: the straight-line ETA alone). When
//! the relative speed is below `min_speed` or the closest approach is not
//! ahead, the straight line says nothing and the ETA is t_f.

use rendezvous::estimate::{AgentView, EstimateRun, EstimatorModel, Setup};
use rendezvous::input::{Check, InputError};
use rendezvous::plant::Plant;
use rendezvous::registry::Registry;

/// The estimator's parameters (`protocol.estimator` in the file).
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct ClosestApproach {
    /// Weight of the straight-line ETA against the current t_f, in [0, 1].
    #[serde(default = "one")]
    #[schemars(range(min = 0, max = 1))]
    weight: f64,
    /// Relative speed below which the straight line says nothing
    /// (length units / s), > 0.
    #[serde(default = "tiny")]
    #[schemars(extend("exclusiveMinimum" = 0))]
    min_speed: f64,
}

fn one() -> f64 {
    1.0
}

fn tiny() -> f64 {
    1e-6
}

impl EstimatorModel for ClosestApproach {
    fn validate(&self, setup: &Setup, c: &Check, path: &str) -> Result<(), InputError> {
        if !(0.0..=1.0).contains(&self.weight) {
            return Err(c.err(
                &format!("{path}.weight"),
                format!("expected a weight in [0, 1], got {}", self.weight),
            ));
        }
        c.positive(&format!("{path}.min_speed"), self.min_speed)?;
        match setup.order {
            Some(n) if n >= 2 => Ok(()),
            _ => Err(c.err(
                path,
                "closest-approach needs each agent's velocity: chains of order n ≥ 2",
            )),
        }
    }

    fn build(&self, _setup: &Setup) -> Box<dyn EstimateRun> {
        Box::new(Run {
            weight: self.weight,
            min_speed: self.min_speed,
        })
    }
}

/// The run-time estimator: no memory between communication instants.
struct Run {
    weight: f64,
    min_speed: f64,
}

impl EstimateRun for Run {
    fn reset(&mut self, _agents: usize) {}

    fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
        let (mut dp_dv, mut dv2) = (0.0, 0.0);
        for ax in 0..view.plant.axes() {
            let Some(v) = view.plant.velocity(view.x, ax) else {
                return view.tf;
            };
            let dp = view.plant.position(view.x, ax) - view.target_p[ax];
            let dv = v - view.target_v[ax];
            dp_dv += dp * dv;
            dv2 += dv * dv;
        }
        let approaching = dp_dv < 0.0;
        if dv2.sqrt() < self.min_speed || !approaching {
            return view.tf;
        }
        let straight = view.t - dp_dv / dv2;
        view.tf + self.weight * (straight - view.tf)
    }
}

fn main() -> std::process::ExitCode {
    rendezvous::cli::main_with(Registry::default().estimator::<ClosestApproach>("closest-approach"))
}
