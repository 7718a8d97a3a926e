//! `ideal`: no channel; every message leaves the moment it is sent.

use super::{Senders, Medium};
use crate::input::{Check, InputError};
use serde::{Deserialize, Serialize};

/// Independent delays (no channel).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Ideal {}

impl Medium for Ideal {
    fn reset(&mut self, _agents: usize, _t0: f64) {}
    #[inline]
    fn wait(&mut self, _t: f64, _from: usize) -> f64 {
        0.0
    }
    fn validate(&self, _c: &Check, _path: &str, _senders: &Senders) -> Result<(), InputError> {
        Ok(())
    }
}
