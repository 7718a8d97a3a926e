//! ETA estimators (SPEC §6), evaluated at communication instants.
//!
//! * [`EstimatorKind::HistoryFit`] — thesis eq. 2.32–2.33: interpolate the true
//!   velocity at the last 2n−1 control instants by a polynomial of degree
//!   2n−2, integrate to position, apply the root rule.
//! * [`EstimatorKind::HeldInput`] — exact position under the input that was
//!   being applied before t_k, continued; root rule.
//! * [`EstimatorKind::Plan`] — ETA = current t_f (the control group).
//!
//! Fits and roots are in local time τ = t − t_k. This module sees one agent's
//! axis data at a time; it owns no agent state.

pub mod roots;

use crate::dynamics::{AxisState, Chain};
use crate::poly::Poly;
use roots::{AxisRoot, RootScratch, largest_real_cluster};
use serde::{Deserialize, Serialize};

/// Which ETA estimator agents use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorKind {
    /// Velocity history fit (the thesis's estimator). Requires 2 ≤ n ≤ 3.
    #[default]
    HistoryFit,
    /// Exact extrapolation of the held input polynomial.
    HeldInput,
    /// The agent's own current t_f (no estimation).
    Plan,
}

/// Maximum number of velocity samples (2n−1 for n ≤ 3).
pub const MAX_SAMPLES: usize = 5;

/// One axis of one agent at a communication instant.
pub struct AxisView<'a> {
    /// True state at t_k.
    pub x: &'a AxisState,
    /// Applied input (disturbance factor included) in local time from t_k.
    pub applied: &'a Poly,
    /// Velocities at t_k − jΔu for j = 2n−2 … 0 (oldest first; last is at t_k).
    pub velocities: &'a [f64],
    /// Target position at t_k on this axis.
    pub target_p: f64,
    /// Target velocity on this axis.
    pub target_v: f64,
}

/// An ETA estimator with its precomputed fit matrix and root scratch space.
#[derive(Clone, Debug)]
pub struct Estimator {
    kind: EstimatorKind,
    n: usize,
    du: f64,
    horizon: f64,
    t_max: f64,
    /// Inverse Vandermonde matrix for nodes s = 0, −1, …, −(2n−2).
    vinv: [[f64; MAX_SAMPLES]; MAX_SAMPLES],
    scratch: RootScratch,
}

impl Estimator {
    /// `horizon` is H = t_max − t0.
    pub fn new(kind: EstimatorKind, n: usize, du: f64, t0: f64, t_max: f64) -> Self {
        let samples = Self::samples_for(n);
        let mut vinv = [[0.0; MAX_SAMPLES]; MAX_SAMPLES];
        if kind == EstimatorKind::HistoryFit && samples <= MAX_SAMPLES {
            let v = nalgebra::DMatrix::from_fn(samples, samples, |j, k| {
                // Row j: node s_j = −(samples − 1 − j) (oldest first).
                let s = -((samples - 1 - j) as f64);
                s.powi(k as i32)
            });
            if let Some(inv) = v.try_inverse() {
                for (k, row) in vinv.iter_mut().enumerate().take(samples) {
                    for (j, e) in row.iter_mut().enumerate().take(samples) {
                        *e = inv[(k, j)];
                    }
                }
            }
        }
        Estimator {
            kind,
            n,
            du,
            horizon: t_max - t0,
            t_max,
            vinv,
            scratch: RootScratch::default(),
        }
    }

    /// Number of velocity samples history-fit uses: 2n−1.
    pub fn samples_for(n: usize) -> usize {
        2 * n - 1
    }

    /// The estimator kind.
    pub fn kind(&self) -> EstimatorKind {
        self.kind
    }

    /// The position model p̂(τ) of one axis.
    pub fn position_model(&self, chain: &Chain, a: &AxisView) -> Poly {
        match self.kind {
            EstimatorKind::HeldInput | EstimatorKind::Plan => chain.position_poly(a.x, a.applied),
            EstimatorKind::HistoryFit => {
                let m = Self::samples_for(self.n).min(MAX_SAMPLES);
                let mut c = [0.0; MAX_SAMPLES];
                let mut scale = 1.0;
                for (k, ck) in c.iter_mut().enumerate().take(m) {
                    let s: f64 = (0..m).map(|j| self.vinv[k][j] * a.velocities[j]).sum();
                    *ck = s / scale;
                    scale *= self.du;
                }
                Poly::new(&c[..m]).integral(a.x[0])
            }
        }
    }

    /// The axis ETA (absolute time) or `None` when the axis gives no
    /// estimate (identically zero, no kept root, or beyond t_max).
    pub fn axis_eta(&mut self, chain: &Chain, tk: f64, a: &AxisView) -> Option<f64> {
        let p = self.position_model(chain, a);
        let r = p.sub(&Poly::new(&[a.target_p, a.target_v]));
        let zero_scale = 1f64.max(a.x[0].abs()).max(a.target_p.abs());
        match largest_real_cluster(r.coeffs(), self.horizon, zero_scale, &mut self.scratch) {
            AxisRoot::At(tau) => {
                let eta = tk + tau;
                (eta <= self.t_max).then_some(eta)
            }
            AxisRoot::Zero | AxisRoot::None => None,
        }
    }

    /// The agent's ETA: minimum over axes with an estimate, else `current_tf`.
    pub fn eta<'a>(
        &mut self,
        chain: &Chain,
        tk: f64,
        current_tf: f64,
        axes: impl Iterator<Item = AxisView<'a>>,
    ) -> f64 {
        if self.kind == EstimatorKind::Plan {
            return current_tf;
        }
        let mut best: Option<f64> = None;
        for a in axes {
            if let Some(e) = self.axis_eta(chain, tk, &a) {
                best = Some(best.map_or(e, |b: f64| b.min(e)));
            }
        }
        best.unwrap_or(current_tf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn history_fit_reproduces_a_quartic_velocity_exactly() {
        // Velocity v(τ) = 1 − 0.5τ + 0.1τ² − 0.02τ³ + 0.003τ⁴ sampled at
        // τ = −4Δu … 0 must be interpolated exactly (degree 2n−2 = 4, n = 3).
        let du = 0.4;
        let est = Estimator::new(EstimatorKind::HistoryFit, 3, du, 0.0, 60.0);
        let v = Poly::new(&[1.0, -0.5, 0.1, -0.02, 0.003]);
        let samples: Vec<f64> = (0..5).rev().map(|j| v.eval(-(j as f64) * du)).collect();
        let x = [7.0, v.eval(0.0), 0.0, 0.0];
        let zero = Poly::zero();
        let view = AxisView {
            x: &x,
            applied: &zero,
            velocities: &samples,
            target_p: 0.0,
            target_v: 0.0,
        };
        let p = est.position_model(&Chain::new(3), &view);
        let expect = v.integral(7.0);
        for &t in &[0.0, 1.0, 5.0, 12.0] {
            assert!((p.eval(t) - expect.eval(t)).abs() < 1e-9 * (1.0 + expect.eval(t).abs()));
        }
    }
}
