//! `shifted-exponential`: h = `offset` + Exp with mean `mean` — a fixed
//! propagation/processing latency plus exponential queueing, the usual
//! first model of measured network latencies.

use super::{Delay, Link, LinkShape, at_most_1e9};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand_distr::{Distribution, Exp1};
use serde::{Deserialize, Serialize};

/// offset + Exp(mean).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ShiftedExponential {
    /// Fixed part (s), 0 ≤ offset ≤ 1e9.
    #[schemars(range(min = 0))]
    pub offset: f64,
    /// Mean of the exponential part (s), 0 < mean ≤ 1e9.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub mean: f64,
}

impl Delay for ShiftedExponential {
    fn sample(&self, rng: &mut Stream, _link: Link) -> Option<f64> {
        let e: f64 = Exp1.sample(rng);
        Some(self.offset + self.mean * e)
    }
    fn mean(&self) -> Option<f64> {
        Some(self.offset + self.mean)
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.offset"), self.offset)?;
        c.positive(&format!("{path}.mean"), self.mean)?;
        at_most_1e9(c, &format!("{path}.offset"), self.offset)?;
        at_most_1e9(c, &format!("{path}.mean"), self.mean)
    }
}
