//! Loss models (the README's delay models). One file per model, each implementing [`Loss`] and
//! owning its run state; [`LossModel`] is the registry.
//!
//! | model | file | loss |
//! |---|---|---|
//! | `bernoulli` | [`bernoulli`] | each message lost independently with probability `p` |
//! | `gilbert-elliott` | [`gilbert_elliott`] | per-link two-state Markov chain (good/bad), each state with its own loss probability |

use crate::input::Check;
use crate::input::InputError;
use crate::input::tagged::tagged_models;
use crate::rng::Stream;
use rand::RngExt;

/// A loss model with its per-run state. A model is `Clone` (and `Send +
/// Sync`): each worker clones the scenario's and mutates its copy, which
/// [`reset`](Loss::reset) prepares for every run.
pub trait Loss: CopyLoss {
    /// Prepares a run over `links` links (a stateful model resets its state).
    fn reset(&mut self, links: usize);
    /// The next message on `link`'s loss probability q, after the model's
    /// own draws (a state transition); [`LossModel::lost`] then draws the
    /// message's loss uniform.
    fn step(&mut self, rng: &mut Stream, link: usize) -> f64;
    /// The long-run loss probability.
    fn mean_loss(&self) -> f64;
    /// Checks the parameters; `path` is the model's JSON path.
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError>;
}

crate::input::registered::fresh_copies! {
    /// A loss model's copy behind the trait object.
    CopyLoss for Loss
}

tagged_models! {
    /// A loss model (the `loss` of a network model).
    pub open owned enum LossModel: Loss {
        /// Independent losses.
        Bernoulli(bernoulli::Bernoulli) = "bernoulli",
        /// Bursty per-link losses.
        GilbertElliott(gilbert_elliott::GilbertElliott) = "gilbert-elliott",
    }
}

impl LossModel {
    /// Whether the next message on `link` is lost: the model's draws, then
    /// one loss uniform u, lost iff u < 1 − (1 − q)(1 − p_link) with
    /// p_link the link's own loss probability (protocol.md "Topologies"; 0 without a link
    /// model, which leaves u < q exactly, 1 out of range).
    #[inline(always)]
    pub fn lost(&mut self, rng: &mut Stream, link: usize, p_link: f64) -> bool {
        let q = self.with_mut(|m| m.step(rng, link));
        let u: f64 = rng.random();
        if p_link == 0.0 {
            return u < q;
        }
        // q + p(1 − q) is 1 − (1 − q)(1 − p).
        p_link >= 1.0 || u < q + p_link * (1.0 - q)
    }
}

impl Default for LossModel {
    fn default() -> Self {
        LossModel::Bernoulli(bernoulli::Bernoulli { p: 0.0 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};

    #[test]
    fn loss_rates_match_their_long_run_values() {
        let models = [
            LossModel::Bernoulli(bernoulli::Bernoulli { p: 0.2 }),
            LossModel::GilbertElliott(gilbert_elliott::GilbertElliott {
                p_good_bad: 0.05,
                p_bad_good: 0.3,
                loss_good: 0.01,
                loss_bad: 0.9,
                bad: Vec::new(),
            }),
        ];
        for (k, m) in models.iter().enumerate() {
            let mut m = m.clone();
            m.get_mut().reset(1);
            let mut rng = stream(3, k as u64, Purpose::Network, 0);
            let n = 200_000;
            let lost = (0..n).filter(|_| m.lost(&mut rng, 0, 0.0)).count();
            let rate = lost as f64 / n as f64;
            let expect = m.get().mean_loss();
            assert!((rate - expect).abs() < 0.01, "{m:?}: {rate} vs {expect}");
        }
    }
}
