//! `gilbert-elliott`: bursty losses. Each link (one per ordered pair of
//! nodes the topology uses) is in a good or bad state, starting good. Before
//! each message on a link its state moves good→bad with `p_good_bad` and
//! bad→good with `p_bad_good` (one uniform draw); the message is then lost
//! with the state's probability (a second draw).

use super::Loss;
use crate::input::InputError;
use crate::input::Check;
use crate::rng::Stream;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Bursty per-link losses; owns the link states of the current run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GilbertElliott {
    /// P(good → bad) per message, ∈ [0, 1].
    #[schemars(range(min = 0, max = 1))]
    pub p_good_bad: f64,
    /// P(bad → good) per message, ∈ [0, 1].
    #[schemars(range(min = 0, max = 1))]
    pub p_bad_good: f64,
    /// Loss probability in the good state ∈ [0, 1], default 0.
    #[serde(default)]
    #[schemars(range(min = 0, max = 1))]
    pub loss_good: f64,
    /// Loss probability in the bad state ∈ [0, 1], default 1.
    #[serde(default = "default_loss_bad")]
    #[schemars(range(min = 0, max = 1))]
    pub loss_bad: f64,
    /// Per-link state of the current run (true: bad).
    #[serde(skip)]
    pub bad: Vec<bool>,
}

impl Loss for GilbertElliott {
    fn reset(&mut self, links: usize) {
        self.bad.clear();
        self.bad.resize(links, false);
    }
    fn step(&mut self, rng: &mut Stream, link: usize) -> f64 {
        let mut bad = self.bad.get(link).copied().unwrap_or(false);
        let u: f64 = rng.random();
        if bad {
            if u < self.p_bad_good {
                bad = false;
            }
        } else if u < self.p_good_bad {
            bad = true;
        }
        if let Some(b) = self.bad.get_mut(link) {
            *b = bad;
        }
        if bad { self.loss_bad } else { self.loss_good }
    }
    fn mean_loss(&self) -> f64 {
        let s = self.p_good_bad + self.p_bad_good;
        if s == 0.0 {
            return self.loss_good;
        }
        let pb = self.p_good_bad / s;
        (1.0 - pb) * self.loss_good + pb * self.loss_bad
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        c.prob(&format!("{path}.p_good_bad"), self.p_good_bad)?;
        c.prob(&format!("{path}.p_bad_good"), self.p_bad_good)?;
        c.prob(&format!("{path}.loss_good"), self.loss_good)?;
        c.prob(&format!("{path}.loss_bad"), self.loss_bad)?;
        Ok(())
    }
}

/// The loss probability in the bad state when the file gives none: every
/// message is lost there.
fn default_loss_bad() -> f64 {
    1.0
}
