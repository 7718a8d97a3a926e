//! Delay models (SPEC §7). One enum, one `sample` per variant.
//!
//! | model | delay h |
//! |---|---|
//! | `none` | 0 |
//! | `constant` | `value` |
//! | `uniform` | U(`low`, `high`) |
//! | `folded-normal` | \|μ + σZ\| (thesis eq. 3.4, 3.11) |
//! | `exponential` | Exp with mean `mean` |
//! | `lognormal` | exp(μ + σZ) |
//! | `trace` | read per round and link from recorded data (`null` = lost) |

use rand::RngExt;
use rand_distr::{Distribution, Exp1, StandardNormal};
use serde::{Deserialize, Serialize};

/// A recorded round of delays: one per uplink (central unit) or an N×N
/// matrix `delay[i][j]` from agent i to agent j (all-to-all). `None` = lost.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TraceRound {
    /// Per-sender delays.
    Vector(Vec<Option<f64>>),
    /// Per-link delays, `[sender][receiver]`.
    Matrix(Vec<Vec<Option<f64>>>),
}

/// A delay model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DelayModel {
    /// No delay.
    #[default]
    None,
    /// A fixed delay `value` ≥ 0 (s).
    Constant {
        /// Delay (s), ≥ 0.
        value: f64,
    },
    /// Uniform on [`low`, `high`], 0 ≤ low ≤ high (s).
    Uniform {
        /// Lower bound (s).
        low: f64,
        /// Upper bound (s).
        high: f64,
    },
    /// |μ + σZ|, Z standard normal; σ ≥ 0.
    FoldedNormal {
        /// Offset μ (s), default 0.
        #[serde(default)]
        mu: f64,
        /// Scale σ (s), ≥ 0.
        sigma: f64,
    },
    /// Exponential with the given mean (s), > 0.
    Exponential {
        /// Mean delay (s).
        mean: f64,
    },
    /// exp(μ + σZ): μ, σ of the underlying normal (log-seconds).
    Lognormal {
        /// Location of log h.
        mu: f64,
        /// Scale of log h, ≥ 0.
        sigma: f64,
    },
    /// Recorded delays; round k uses entry (k−1) mod len. `file` (relative
    /// to the experiment file) is read into `rounds` when loading.
    Trace {
        /// Recorded rounds.
        #[serde(default)]
        rounds: Vec<TraceRound>,
        /// Optional file holding `{"rounds": [...]}`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        file: Option<String>,
    },
}

impl DelayModel {
    /// Samples a delay for the message from `from` to `to` (None: the unit)
    /// in round `round` (≥ 1). Returns `None` for a recorded loss.
    /// Random models draw exactly one variate per call, so the stream's
    /// consumption does not depend on the outcome.
    pub fn sample<R: rand::Rng + ?Sized>(
        &self,
        rng: &mut R,
        round: u32,
        from: usize,
        to: Option<usize>,
    ) -> Option<f64> {
        match self {
            DelayModel::None => Some(0.0),
            DelayModel::Constant { value } => Some(*value),
            DelayModel::Uniform { low, high } => {
                let u: f64 = rng.random();
                Some(low + (high - low) * u)
            }
            DelayModel::FoldedNormal { mu, sigma } => {
                let z: f64 = StandardNormal.sample(rng);
                Some((mu + sigma * z).abs())
            }
            DelayModel::Exponential { mean } => {
                let e: f64 = Exp1.sample(rng);
                Some(mean * e)
            }
            DelayModel::Lognormal { mu, sigma } => {
                let z: f64 = StandardNormal.sample(rng);
                Some((mu + sigma * z).exp())
            }
            DelayModel::Trace { rounds, .. } => {
                if rounds.is_empty() {
                    return None;
                }
                let r = &rounds[(round.max(1) as usize - 1) % rounds.len()];
                match (r, to) {
                    (TraceRound::Vector(v), _) => v.get(from).copied().flatten(),
                    (TraceRound::Matrix(m), Some(j)) => {
                        m.get(from).and_then(|row| row.get(j)).copied().flatten()
                    }
                    (TraceRound::Matrix(m), None) => {
                        m.get(from).and_then(|row| row.first()).copied().flatten()
                    }
                }
            }
        }
    }

    /// The model's mean delay where it has a closed form (for documentation
    /// and the statistical tests); `None` for traces.
    pub fn mean(&self) -> Option<f64> {
        match self {
            DelayModel::None => Some(0.0),
            DelayModel::Constant { value } => Some(*value),
            DelayModel::Uniform { low, high } => Some(0.5 * (low + high)),
            DelayModel::FoldedNormal { mu, sigma } => {
                if *sigma == 0.0 {
                    return Some(mu.abs());
                }
                let r = mu / sigma;
                Some(
                    sigma * (2.0 / std::f64::consts::PI).sqrt() * (-0.5 * r * r).exp()
                        + mu * erf(r / std::f64::consts::SQRT_2),
                )
            }
            DelayModel::Exponential { mean } => Some(*mean),
            DelayModel::Lognormal { mu, sigma } => Some((mu + 0.5 * sigma * sigma).exp()),
            DelayModel::Trace { .. } => None,
        }
    }
}

/// The error function (Abramowitz–Stegun 7.1.26, |error| < 1.5·10⁻⁷), enough
/// for the folded-normal mean used in documentation and tests.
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

    /// Each model's sample mean matches its documented mean (fixed seed,
    /// 200 000 samples: the tolerance is several standard errors).
    #[test]
    fn every_delay_model_has_its_documented_mean() {
        let models = [
            DelayModel::None,
            DelayModel::Constant { value: 0.3 },
            DelayModel::Uniform {
                low: 0.1,
                high: 0.7,
            },
            DelayModel::FoldedNormal {
                mu: 0.0,
                sigma: 0.9,
            },
            DelayModel::FoldedNormal {
                mu: 0.45,
                sigma: 0.05f64.sqrt(),
            },
            DelayModel::Exponential { mean: 0.25 },
            DelayModel::Lognormal {
                mu: -1.0,
                sigma: 0.5,
            },
        ];
        let n = 200_000;
        for (k, m) in models.iter().enumerate() {
            let mut rng = stream(42, k as u64, Purpose::Network, 0);
            let samples: Vec<f64> = (0..n)
                .map(|_| m.sample(&mut rng, 1, 0, None).unwrap())
                .collect();
            let mean = samples.iter().sum::<f64>() / n as f64;
            let var = samples.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            let se = (var / n as f64).sqrt();
            let expect = m.mean().unwrap();
            assert!(
                (mean - expect).abs() <= 5.0 * se + 1e-9 * expect.abs(),
                "{m:?}: sample mean {mean}, documented {expect}, se {se}"
            );
            assert!(samples.iter().all(|h| *h >= 0.0));
        }
        // Thesis §3.1.2: σ = 0.9 folded normal has mean 0.9·√(2/π) ≈ 0.718.
        let thesis = DelayModel::FoldedNormal {
            mu: 0.0,
            sigma: 0.9,
        };
        assert!((thesis.mean().unwrap() - 0.718_096).abs() < 1e-5);
    }

    #[test]
    fn trace_delays_replay_by_round_and_link() {
        let m = DelayModel::Trace {
            rounds: vec![
                TraceRound::Vector(vec![Some(0.1), None]),
                TraceRound::Vector(vec![Some(0.2), Some(0.3)]),
            ],
            file: None,
        };
        let mut rng = stream(0, 0, Purpose::Network, 0);
        assert_eq!(m.sample(&mut rng, 1, 0, None), Some(0.1));
        assert_eq!(m.sample(&mut rng, 1, 1, None), None);
        assert_eq!(m.sample(&mut rng, 2, 1, None), Some(0.3));
        assert_eq!(m.sample(&mut rng, 3, 0, None), Some(0.1)); // cycles
    }
}
