//! `none`: no communication at all. Agents fly their initial plan to tf0
//! (the thesis's §2.2 case); there are no rounds and no messages.

use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::input::InputError;
use crate::input::Check;
use super::NetworkModel;
use crate::network::{Msg, Net};
use crate::time::Time;

/// No network.
#[derive(Clone, Debug, Default)]
pub struct NoNetwork;

impl Topology for NoNetwork {
    const PER_LINK_DELAYS: bool = false;
    const HAS_ROUNDS: bool = false;
    fn sends_on_delivery(&self) -> bool {
        false
    }

    fn has_unit(&self) -> bool {
        false
    }

    fn validate(model: &NetworkModel, c: &Check, _agents: usize) -> Result<(), InputError> {
        reject_foreign_settings(model, c)
    }
    fn new(_model: &NetworkModel, _setup: &Setup) -> Self {
        NoNetwork
    }
    fn links(&self, _n: usize) -> usize {
        0
    }
    fn reset(&mut self, _n: usize, _tf0: f64) {}
    fn round<F: Fleet>(&mut self, _k: u32, _t: Time, _fleet: &mut F, _net: &mut Net) {}
    fn deliver<F: Fleet>(&mut self, _msg: &Msg, _fleet: &mut F, _net: &mut Net) {}
}
