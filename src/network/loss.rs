//! Loss models (SPEC §7).
//!
//! | model | loss |
//! |---|---|
//! | `bernoulli` | each message lost independently with probability `p` |
//! | `gilbert-elliott` | per-link two-state Markov chain (good/bad), each state with its own loss probability |

use rand::RngExt;
use serde::{Deserialize, Serialize};

/// A loss model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum LossModel {
    /// Independent losses with probability `p` ∈ [0, 1].
    Bernoulli {
        /// Loss probability, default 0.
        #[serde(default)]
        p: f64,
    },
    /// Bursty losses: each link is in a good or bad state; before each
    /// message the state moves good→bad with `p_good_bad`, bad→good with
    /// `p_bad_good`; then the message is lost with the state's probability.
    /// Links start good.
    GilbertElliott {
        /// P(good → bad) per message, ∈ [0, 1].
        p_good_bad: f64,
        /// P(bad → good) per message, ∈ [0, 1].
        p_bad_good: f64,
        /// Loss probability in the good state, default 0.
        #[serde(default)]
        loss_good: f64,
        /// Loss probability in the bad state, default 1.
        #[serde(default = "one")]
        loss_bad: f64,
    },
}

fn one() -> f64 {
    1.0
}

impl Default for LossModel {
    fn default() -> Self {
        LossModel::Bernoulli { p: 0.0 }
    }
}

impl LossModel {
    /// Decides whether the next message on a link is lost. `bad` is the
    /// link's Gilbert–Elliott state (ignored by Bernoulli). Bernoulli makes
    /// one uniform draw; Gilbert–Elliott two (transition, then loss).
    pub fn lost<R: rand::Rng + ?Sized>(&self, rng: &mut R, bad: &mut bool) -> bool {
        match self {
            LossModel::Bernoulli { p } => rng.random::<f64>() < *p,
            LossModel::GilbertElliott {
                p_good_bad,
                p_bad_good,
                loss_good,
                loss_bad,
            } => {
                let u: f64 = rng.random();
                if *bad {
                    if u < *p_bad_good {
                        *bad = false;
                    }
                } else if u < *p_good_bad {
                    *bad = true;
                }
                let q = if *bad { loss_bad } else { loss_good };
                rng.random::<f64>() < *q
            }
        }
    }

    /// Long-run loss rate.
    pub fn mean_loss(&self) -> f64 {
        match self {
            LossModel::Bernoulli { p } => *p,
            LossModel::GilbertElliott {
                p_good_bad,
                p_bad_good,
                loss_good,
                loss_bad,
            } => {
                let s = p_good_bad + p_bad_good;
                if s == 0.0 {
                    return *loss_good;
                }
                let pi_bad = p_good_bad / s;
                pi_bad * loss_bad + (1.0 - pi_bad) * loss_good
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};

    #[test]
    fn loss_rates_match_their_long_run_values() {
        let models = [
            LossModel::Bernoulli { p: 0.2 },
            LossModel::GilbertElliott {
                p_good_bad: 0.05,
                p_bad_good: 0.3,
                loss_good: 0.01,
                loss_bad: 0.9,
            },
        ];
        for (k, m) in models.iter().enumerate() {
            let mut rng = stream(3, k as u64, Purpose::Network, 0);
            let mut bad = false;
            let n = 200_000;
            let lost = (0..n).filter(|_| m.lost(&mut rng, &mut bad)).count();
            let rate = lost as f64 / n as f64;
            assert!(
                (rate - m.mean_loss()).abs() < 0.01,
                "{m:?}: {rate} vs {}",
                m.mean_loss()
            );
        }
    }
}
