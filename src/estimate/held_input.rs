//! `held-input`: p̂ is the exact position from the true state at t_k under
//! the input that was being applied just before t_k (disturbance factor
//! included), continued as that polynomial beyond its interval; then the
//! root rule. No fitting error. Needs a plant with polynomial motion.

use super::root_rule::RootRule;
use super::{AgentView, Estimate, Setup};
use crate::experiment::InputError;
use crate::experiment::check::Check;
use crate::plant::Plant;

/// The held-input estimator.
#[derive(Clone, Debug)]
pub struct HeldInput {
    rule: RootRule,
}

impl Estimate for HeldInput {
    fn validate(_setup: &Setup, _c: &Check) -> Result<(), InputError> {
        Ok(())
    }

    fn new(setup: &Setup) -> Self {
        HeldInput {
            rule: RootRule::new(setup.t0, setup.t_max),
        }
    }

    fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
        let plant = view.plant;
        let Some(applied) = view.applied else {
            return view.tf;
        };
        let mut best: Option<f64> = None;
        for ax in 0..plant.axes() {
            let Some(p) = plant.position_poly(view.x, applied, ax) else {
                continue;
            };
            let p0 = plant.position(view.x, ax);
            if let Some(e) =
                self.rule
                    .axis_eta(view.t, view.tf, &p, p0, view.target_p[ax], view.target_v[ax])
            {
                best = Some(best.map_or(e, |b: f64| b.min(e)));
            }
        }
        best.unwrap_or(view.tf)
    }
}
