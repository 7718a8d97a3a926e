//! `constant`: h = `value`.

use super::{Delay, Link, LinkShape, at_most_1e9};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// A fixed delay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Constant {
    /// Delay (s), 0 ≤ value ≤ 1e9.
    #[schemars(range(min = 0, max = 1e9))]
    pub value: f64,
}

impl Delay for Constant {
    fn sample(&self, _rng: &mut Stream, _link: Link) -> Option<f64> {
        Some(self.value)
    }
    fn mean(&self) -> Option<f64> {
        Some(self.value)
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.value"), self.value)?;
        at_most_1e9(c, &format!("{path}.value"), self.value)
    }
}
