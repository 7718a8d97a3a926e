//! `sporadic-multiplicative` (thesis ch. 3): at each control instant one
//! uniform draw decides whether a disturbance occurs (probability p); if it
//! does, w ~ N(0, σ²) independently per input component; otherwise w = 0.

use super::Disturb;
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Sporadic multiplicative input errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Sporadic {
    /// Occurrence probability per control instant, ∈ [0, 1]; default 0.1
    /// (the thesis's value).
    #[serde(default = "default_probability")]
    #[schemars(range(min = 0, max = 1))]
    pub probability: f64,
    /// Standard deviation σ of w, 0 ≤ σ ≤ 10 (thesis "±2 %" is 0.02).
    #[schemars(range(min = 0))]
    pub sigma: f64,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

impl Disturb for Sporadic {
    fn draws(&self) -> bool {
        true
    }
    fn draw(&self, rng: &mut Stream, out: &mut [f64]) {
        let occurs = rng.random::<f64>() < self.probability;
        for f in out.iter_mut() {
            *f = if occurs {
                let z: f64 = StandardNormal.sample(rng);
                1.0 + self.sigma * z
            } else {
                1.0
            };
        }
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        c.prob(&format!("{path}.probability"), self.probability)?;
        c.nonneg(&format!("{path}.sigma"), self.sigma)?;
        if self.sigma > 10.0 {
            return Err(c.err(
                &format!("{path}.sigma"),
                "expected σ ≤ 10 (a relative input error)",
            ));
        }
        Ok(())
    }
}

/// The occurrence probability per control instant when the file gives
/// none: the thesis's 0.1.
fn default_probability() -> f64 {
    0.1
}
