//! `exponential`: h ~ Exp with mean `mean`.

use super::{Delay, Link, LinkShape};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand_distr::{Distribution, Exp1};
use serde::{Deserialize, Serialize};

/// Exponential delays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Exponential {
    /// Mean (s), 0 < mean ≤ 1e9.
    #[schemars(range(max = 1e9), extend("exclusiveMinimum" = 0))]
    pub mean: f64,
}

impl Delay for Exponential {
    fn sample(&self, rng: &mut Stream, _link: Link) -> Option<f64> {
        let e: f64 = Exp1.sample(rng);
        Some(self.mean * e)
    }
    fn mean(&self) -> Option<f64> {
        Some(self.mean)
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.positive(&format!("{path}.mean"), self.mean)?;
        if self.mean > 1e9 {
            return Err(c.err(&format!("{path}.mean"), "mean above 1e9 s"));
        }
        Ok(())
    }
}
