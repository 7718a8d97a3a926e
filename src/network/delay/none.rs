//! `none`: h = 0.

use super::{Delay, Link, LinkShape};
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// No delay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoDelay {}

impl Delay for NoDelay {
    fn sample(&self, _rng: &mut Stream, _link: Link) -> Option<f64> {
        Some(0.0)
    }
    fn mean(&self) -> Option<f64> {
        Some(0.0)
    }
    fn validate(&self, _c: &Check, _path: &str, _shape: LinkShape) -> Result<(), InputError> {
        Ok(())
    }
}
