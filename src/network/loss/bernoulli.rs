//! `bernoulli`: each message is lost independently with probability `p`.

use super::Loss;
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// Independent losses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Bernoulli {
    /// Loss probability ∈ [0, 1], default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 1))]
    pub p: f64,
}

impl Loss for Bernoulli {
    fn reset(&mut self, _links: usize) {}
    #[inline]
    fn step(&mut self, _rng: &mut Stream, _link: usize) -> f64 {
        self.p
    }
    fn mean_loss(&self) -> f64 {
        self.p
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        c.prob(&format!("{path}.p"), self.p).map(|_| ())
    }
}
