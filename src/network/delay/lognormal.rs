//! `lognormal`: h = exp(μ + σZ), Z ~ N(0, 1).

use super::{Delay, Link, LinkShape};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// exp(μ + σZ).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Lognormal {
    /// μ (log-seconds), |μ| ≤ 50.
    pub mu: f64,
    /// σ (log-seconds), 0 ≤ σ ≤ 10.
    #[schemars(range(min = 0))]
    pub sigma: f64,
}

impl Delay for Lognormal {
    fn sample(&self, rng: &mut Stream, _link: Link) -> Option<f64> {
        let z: f64 = StandardNormal.sample(rng);
        Some((self.mu + self.sigma * z).exp())
    }
    fn mean(&self) -> Option<f64> {
        Some((self.mu + 0.5 * self.sigma * self.sigma).exp())
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.finite(&format!("{path}.mu"), self.mu)?;
        c.nonneg(&format!("{path}.sigma"), self.sigma)?;
        if self.mu.abs() > 50.0 || self.sigma > 10.0 {
            return Err(c.err(path, "expected |mu| ≤ 50 and sigma ≤ 10 (log-seconds)"));
        }
        Ok(())
    }
}
