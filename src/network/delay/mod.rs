//! Delay models (the README's delay models). One file per model, each implementing [`Delay`];
//! [`DelayModel`] is the registry (one line per model).
//!
//! | model | file | delay h |
//! |---|---|---|
//! | `none` | [`none`] | 0 |
//! | `constant` | [`constant`] | `value` |
//! | `uniform` | [`uniform`] | U(`low`, `high`) |
//! | `folded-normal` | [`folded_normal`] | \|μ + σZ\| (thesis eq. 3.4, 3.11) |
//! | `exponential` | [`exponential`] | Exp with mean `mean` |
//! | `shifted-exponential` | [`shifted_exponential`] | `offset` + Exp with mean `mean` |
//! | `lognormal` | [`lognormal`] | exp(μ + σZ) |
//! | `trace` | [`trace`] | read per round and link from recorded data (`null` = lost) |

pub use trace::TraceRound;

use crate::input::Check;
use crate::input::InputError;
use crate::input::tagged::tagged_models;
use crate::rng::Stream;

/// The message a delay is drawn for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Link {
    /// Communication round (≥ 1).
    pub round: u32,
    /// Sender agent.
    pub from: usize,
    /// Receiver agent (`None`: the central unit).
    pub to: Option<usize>,
}

/// What a delay model is validated against.
#[derive(Clone, Copy, Debug)]
pub struct LinkShape {
    /// Number of agents.
    pub agents: usize,
    /// Per-link (all-to-all) rather than per-sender delays.
    pub matrix: bool,
}

/// A delay model.
pub trait Delay {
    /// One delay (s) for `link`; `None`: the message is lost (trace `null`).
    fn sample(&self, rng: &mut Stream, link: Link) -> Option<f64>;
    /// The model's mean delay (s), when it has a closed form.
    fn mean(&self) -> Option<f64>;
    /// Checks the parameters; `path` is the model's JSON path.
    fn validate(&self, c: &Check, path: &str, shape: LinkShape) -> Result<(), InputError>;
}

tagged_models! {
    /// A delay model (the `delay` of a network model).
    pub open enum DelayModel: Delay {
        /// No delay.
        None(none::NoDelay) = "none",
        /// A fixed delay.
        Constant(constant::Constant) = "constant",
        /// Uniform delays.
        Uniform(uniform::Uniform) = "uniform",
        /// |μ + σZ|.
        FoldedNormal(folded_normal::FoldedNormal) = "folded-normal",
        /// Exponential delays.
        Exponential(exponential::Exponential) = "exponential",
        /// A fixed latency plus exponential delays.
        ShiftedExponential(shifted_exponential::ShiftedExponential) = "shifted-exponential",
        /// exp(μ + σZ).
        Lognormal(lognormal::Lognormal) = "lognormal",
        /// Recorded delays.
        Trace(trace::Trace) = "trace",
    }
}

impl Default for DelayModel {
    fn default() -> Self {
        DelayModel::None(none::NoDelay {})
    }
}

/// Rejects delay parameters above 1e9 s (they would overflow event times).
pub(crate) fn at_most_1e9(c: &Check, path: &str, v: f64) -> Result<(), InputError> {
    if v.abs() > 1e9 {
        return Err(c.err(path, "delay parameters above 1e9 s"));
    }
    Ok(())
}

/// erf(x) by Abramowitz–Stegun 7.1.26 (|error| ≤ 1.5e-7): enough for the
/// documented means that tests compare against.
pub fn erf(x: f64) -> f64 {
    let t = 1.0 / (1.0 + 0.327_591_1 * x.abs());
    let y = 1.0
        - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t
            + 0.254_829_592)
            * t
            * (-x * x).exp();
    if x >= 0.0 { y } else { -y }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};

    #[test]
    fn every_delay_model_has_its_documented_mean() {
        let models = [
            DelayModel::None(none::NoDelay {}),
            DelayModel::Constant(constant::Constant { value: 0.3 }),
            DelayModel::Uniform(uniform::Uniform {
                low: 0.1,
                high: 0.7,
            }),
            DelayModel::FoldedNormal(folded_normal::FoldedNormal {
                mu: 0.0,
                sigma: 0.9,
            }),
            DelayModel::FoldedNormal(folded_normal::FoldedNormal {
                mu: 0.45,
                sigma: 0.05f64.sqrt(),
            }),
            DelayModel::Exponential(exponential::Exponential { mean: 0.25 }),
            DelayModel::ShiftedExponential(shifted_exponential::ShiftedExponential {
                offset: 0.05,
                mean: 0.2,
            }),
            DelayModel::Lognormal(lognormal::Lognormal {
                mu: -1.0,
                sigma: 0.5,
            }),
        ];
        let n = 200_000;
        let link = Link {
            round: 1,
            from: 0,
            to: None,
        };
        for (k, m) in models.iter().enumerate() {
            let mut rng = stream(42, k as u64, Purpose::Network, 0);
            let samples: Vec<f64> = (0..n)
                .map(|_| m.get().sample(&mut rng, link).unwrap())
                .collect();
            let mean = samples.iter().sum::<f64>() / n as f64;
            let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let se = (var / n as f64).sqrt();
            let expect = m.get().mean().unwrap();
            assert!(
                (mean - expect).abs() <= 5.0 * se + 1e-9 * expect.abs(),
                "{m:?}: sample mean {mean}, documented {expect}, se {se}"
            );
            assert!(samples.iter().all(|h| *h >= 0.0));
        }
        let thesis = folded_normal::FoldedNormal {
            mu: 0.0,
            sigma: 0.9,
        };
        assert!((thesis.mean().unwrap() - 0.718_096).abs() < 1e-5);
    }
}
