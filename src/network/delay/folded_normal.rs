//! `folded-normal` (thesis eq. 3.4 and 3.11): h = |μ + σZ|, Z ~ N(0, 1).

use super::{Delay, Link, LinkShape, at_most_1e9, erf};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// |μ + σZ|.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct FoldedNormal {
    /// Offset μ (s), default 0, |μ| ≤ 1e9.
    #[serde(default)]
    #[schemars(range(min = -1e9, max = 1e9))]
    pub mu: f64,
    /// Scale σ (s), 0 ≤ σ ≤ 1e9.
    #[schemars(range(min = 0, max = 1e9))]
    pub sigma: f64,
}

impl Delay for FoldedNormal {
    fn sample(&self, rng: &mut Stream, _link: Link) -> Option<f64> {
        let z: f64 = StandardNormal.sample(rng);
        Some((self.mu + self.sigma * z).abs())
    }
    fn mean(&self) -> Option<f64> {
        let (mu, sigma) = (self.mu, self.sigma);
        if sigma == 0.0 {
            return Some(mu.abs());
        }
        let r = mu / sigma;
        Some(
            sigma * (2.0 / std::f64::consts::PI).sqrt() * (-0.5 * r * r).exp()
                + mu * erf(r / std::f64::consts::SQRT_2),
        )
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.finite(&format!("{path}.mu"), self.mu)?;
        c.nonneg(&format!("{path}.sigma"), self.sigma)?;
        at_most_1e9(c, path, self.mu)?;
        at_most_1e9(c, path, self.sigma)
    }
}
