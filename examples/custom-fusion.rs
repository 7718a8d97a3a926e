//! A program that adds its own fusion rule to rendezvous, the way a
//! downstream crate would: its parameters type implements `FuseRule`, and
//! `main` hands a registry holding it to the library's command line.
//!
//! ```text
//! cargo run --release --example custom-fusion -- run examples/custom-fusion.json
//! ```
//!
//! `quantile`: F(K) is the entry of rank ⌊q·(N−1)⌋ in ascending order (N
//! entries). q = 0 is the `min` rule, q = 1 the `max` rule and q = 0.5 the
//! lower median (`median`); values between trade the min rule's early,
//! optimistic agreement against robustness to one agent's outlying ETA.

use rendezvous::input::{Check, InputError};
use rendezvous::network::fusion::FuseRule;
use rendezvous::registry::Registry;

/// The rule's parameters (`protocol.fusion.rule` in the file).
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Quantile {
    /// The quantile, in [0, 1].
    #[schemars(range(min = 0, max = 1))]
    q: f64,
}

impl FuseRule for Quantile {
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        c.prob(&format!("{path}.q"), self.q).map(|_| ())
    }

    fn fuse(&self, entries: &[f64]) -> f64 {
        let mut sorted = entries.to_vec();
        sorted.sort_unstable_by(f64::total_cmp);
        let rank = (self.q * (sorted.len() - 1) as f64).floor() as usize;
        sorted[rank.min(sorted.len() - 1)]
    }
}

fn main() -> std::process::ExitCode {
    rendezvous::cli::main_with(Registry::default().fusion::<Quantile>("quantile"))
}
