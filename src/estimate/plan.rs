//! `plan`: the ETA is the agent's current t_f (no estimation noise; the
//! control group).

use super::{AgentView, Estimate, Setup};
use crate::input::InputError;
use crate::input::Check;

/// The plan estimator.
#[derive(Clone, Debug)]
pub struct PlanEstimator;

impl Estimate for PlanEstimator {
    fn validate(_setup: &Setup, _c: &Check) -> Result<(), InputError> {
        Ok(())
    }
    fn new(_setup: &Setup) -> Self {
        PlanEstimator
    }
    fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
        view.tf
    }
}
