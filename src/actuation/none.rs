//! `none`: the applied input is the nominal one.

use super::Disturb;
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use serde::{Deserialize, Serialize};

/// No disturbance: every factor is 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoDisturbance {}

impl Disturb for NoDisturbance {
    fn draws(&self) -> bool {
        false
    }
    fn draw(&self, _rng: &mut Stream, out: &mut [f64]) {
        out.iter_mut().for_each(|f| *f = 1.0);
    }
    fn validate(&self, _c: &Check, _path: &str) -> Result<(), InputError> {
        Ok(())
    }
}
