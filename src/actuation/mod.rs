//! Actuation: what turns a plan's nominal input into the applied one.
//! The disturbance (protocol.md "Disturbances"): a factor (1 + w) per input component, drawn
//! at each control instant from the agent's own stream, multiplying the
//! input until the next control instant; then the actuator limits
//! ([`limits`], protocol.md "Actuator limits"), clipping each component to [−U, U].
//!
//! | model | file | w |
//! |---|---|---|
//! | `none` | [`none`] | 0 |
//! | `sporadic-multiplicative` | [`sporadic`] | with probability p, N(0, σ²) per component; else 0 (thesis ch. 3) |
//!
//! A model implements [`Disturb`] and is one line in [`Disturbance`].

use crate::input::Check;
use crate::input::InputError;
use crate::input::tagged::tagged_models;
use crate::rng::Stream;

pub mod limits;

/// A disturbance model.
pub trait Disturb {
    /// False when the model never draws (no stream is created for it).
    fn draws(&self) -> bool;
    /// Draws the factors 1 + w, one per input component, into `out`.
    fn draw(&self, rng: &mut Stream, out: &mut [f64]);
    /// Checks the parameters; `path` is the model's JSON path.
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError>;
}

tagged_models! {
    /// A disturbance model (a `models/disturbance/*.json` file).
    pub open enum Disturbance: Disturb {
        /// No disturbance.
        None(none::NoDisturbance) = "none",
        /// Thesis ch. 3: sporadic multiplicative input errors.
        SporadicMultiplicative(sporadic::Sporadic) = "sporadic-multiplicative",
    }
}

impl Default for Disturbance {
    fn default() -> Self {
        Disturbance::None(none::NoDisturbance {})
    }
}
