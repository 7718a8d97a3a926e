//! Disturbance models (SPEC §5): a factor (1 + w) per axis multiplying the
//! input until the next control instant.
//!
//! | model | w |
//! |---|---|
//! | `none` | 0 |
//! | `sporadic-multiplicative` | with probability p, N(0, σ²) per axis; else 0 (thesis ch. 3) |

use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// A disturbance model (a `models/disturbance/*.json` file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Disturbance {
    /// No disturbance.
    #[default]
    None,
    /// At each control instant, one uniform draw decides whether a
    /// disturbance occurs (probability `probability`, thesis 0.1); if so,
    /// w ~ N(0, σ²) independently per axis.
    SporadicMultiplicative {
        /// Occurrence probability per control instant, ∈ [0, 1]; default 0.1.
        #[serde(default = "default_p")]
        probability: f64,
        /// Standard deviation σ ≥ 0 of w (thesis "±2 %" is 0.02).
        sigma: f64,
        /// Free text.
        #[serde(default, skip_serializing_if = "String::is_empty")]
        description: String,
    },
}

fn default_p() -> f64 {
    0.1
}

impl Disturbance {
    /// Draws the factors 1 + w for `axes` axes into `out`.
    pub fn draw<R: rand::Rng + ?Sized>(&self, rng: &mut R, out: &mut [f64]) {
        match self {
            Disturbance::None => out.iter_mut().for_each(|f| *f = 1.0),
            Disturbance::SporadicMultiplicative {
                probability, sigma, ..
            } => {
                let occurs = rng.random::<f64>() < *probability;
                for f in out.iter_mut() {
                    *f = if occurs {
                        let z: f64 = StandardNormal.sample(rng);
                        1.0 + sigma * z
                    } else {
                        1.0
                    };
                }
            }
        }
    }
}
