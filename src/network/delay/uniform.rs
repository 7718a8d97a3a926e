//! `uniform`: h ~ U(`low`, `high`).

use super::{Delay, Link, LinkShape, at_most_1e9};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Uniform delays on [low, high].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Uniform {
    /// Lower end (s), ≥ 0.
    #[schemars(range(min = 0))]
    pub low: f64,
    /// Upper end (s), ≥ low, ≤ 1e9.
    #[schemars(range(min = 0))]
    pub high: f64,
}

impl Delay for Uniform {
    fn sample(&self, rng: &mut Stream, _link: Link) -> Option<f64> {
        let u: f64 = rng.random();
        Some(self.low + (self.high - self.low) * u)
    }
    fn mean(&self) -> Option<f64> {
        Some(0.5 * (self.low + self.high))
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.low"), self.low)?;
        c.nonneg(&format!("{path}.high"), self.high)?;
        if self.high < self.low {
            return Err(c.err(&format!("{path}.high"), "expected high ≥ low"));
        }
        at_most_1e9(c, &format!("{path}.high"), self.high)
    }
}
