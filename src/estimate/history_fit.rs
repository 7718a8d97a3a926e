//! `history-fit` (thesis eq. 2.32–2.33, Appendix A): per axis, interpolate
//! the true velocity at the last 2n−1 control instants t_k − jΔu,
//! j = 2n−2…0, by the polynomial v̂(τ) of degree 2n−2 (the degree of the
//! velocity under minimum-energy control), integrate it to
//! p̂(τ) = p(t_k) + ∫₀^τ v̂, and apply the root rule. Chains with 2 ≤ n ≤ 3.
//!
//! Memory: each agent's velocities at its recent control instants (a ring
//! buffer per axis), recorded by [`Estimate::on_control`].

use super::root_rule::RootRule;
use super::{AgentView, Estimate, Setup};
use crate::input::InputError;
use crate::input::Check;
use crate::plant::{MAX_AXES, Plant};
use crate::poly::Poly;

/// Maximum number of velocity samples (2n−1 for n ≤ 3).
pub const MAX_SAMPLES: usize = 5;

/// The velocities of one agent at its last control instants.
#[derive(Clone, Debug, Default)]
struct History {
    vel: [[f64; MAX_SAMPLES]; MAX_AXES],
    len: usize,
    head: usize,
}

impl History {
    fn record(&mut self, v: &[f64; MAX_AXES]) {
        for (ring, x) in self.vel.iter_mut().zip(v) {
            ring[self.head] = *x;
        }
        self.head = (self.head + 1) % MAX_SAMPLES;
        self.len = (self.len + 1).min(MAX_SAMPLES);
    }

    /// The last `count − 1` recorded velocities on `axis` followed by
    /// `current`, oldest first, into `out` (missing history is padded with
    /// the oldest available sample).
    fn window(&self, axis: usize, count: usize, current: f64, out: &mut [f64; MAX_SAMPLES]) {
        let past = count.saturating_sub(1).min(MAX_SAMPLES);
        for (slot, o) in out.iter_mut().enumerate().take(past) {
            // slot 0 is the oldest: (past − slot) samples back.
            let back = (past - slot).min(self.len.max(1));
            let idx = (self.head + MAX_SAMPLES - back) % MAX_SAMPLES;
            *o = if self.len == 0 {
                current
            } else {
                self.vel[axis][idx]
            };
        }
        if past < MAX_SAMPLES {
            out[past] = current;
        }
    }
}

/// The velocity-history estimator.
#[derive(Clone, Debug)]
pub struct HistoryFit {
    n: usize,
    du: f64,
    /// Inverse Vandermonde matrix for nodes s = 0, −1, …, −(2n−2).
    vinv: [[f64; MAX_SAMPLES]; MAX_SAMPLES],
    rule: RootRule,
    agents: Vec<History>,
}

impl HistoryFit {
    /// Number of velocity samples: 2n−1.
    pub fn samples_for(n: usize) -> usize {
        2 * n - 1
    }

    /// The position model p̂(τ) of one axis from its velocity samples at
    /// τ = −(m−1)Δu … 0 (oldest first) and its position now.
    pub fn position_model(&self, velocities: &[f64], p0: f64) -> Poly {
        let m = Self::samples_for(self.n).min(MAX_SAMPLES);
        let mut c = [0.0; MAX_SAMPLES];
        let mut scale = 1.0;
        for (k, ck) in c.iter_mut().enumerate().take(m) {
            let s: f64 = (0..m).map(|j| self.vinv[k][j] * velocities[j]).sum();
            *ck = s / scale;
            scale *= self.du;
        }
        Poly::new(&c[..m]).integral(p0)
    }
}

impl Estimate for HistoryFit {
    fn validate(setup: &Setup, c: &Check) -> Result<(), InputError> {
        let Some(m) = setup.m else {
            return Ok(());
        };
        let n = match setup.order {
            Some(n) if (2..=3).contains(&n) => n,
            other => {
                let why = match other {
                    Some(n) => format!(
                        "n = {n}: the degree-{} extrapolation is too ill-conditioned",
                        (2 * n).saturating_sub(2)
                    ),
                    None => "the plant is not a chain of integrators".into(),
                };
                return Err(c.err(
                    "protocol.estimator",
                    format!("history-fit needs 2 ≤ n ≤ 3 ({why}); use \"held-input\""),
                ));
            }
        };
        let need = (2 * n - 2) as u64;
        if m < need {
            return Err(c.err(
                "protocol.comm_period",
                format!("history-fit needs Δc ≥ {need}·Δu (2n−2 past samples), got m = {m}"),
            ));
        }
        Ok(())
    }

    fn new(setup: &Setup) -> Self {
        let n = setup.order.unwrap_or(2).max(1);
        let samples = Self::samples_for(n);
        let mut vinv = [[0.0; MAX_SAMPLES]; MAX_SAMPLES];
        if samples <= MAX_SAMPLES {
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
        HistoryFit {
            n,
            du: setup.du,
            vinv,
            rule: RootRule::new(setup.t0, setup.t_max),
            agents: Vec::new(),
        }
    }

    fn reset(&mut self, agents: usize) {
        self.agents.clear();
        self.agents.resize_with(agents, History::default);
    }

    fn on_control(&mut self, i: usize, view: &AgentView) {
        let plant = view.plant;
        if !plant.has_velocity() {
            return;
        }
        let mut v = [0.0; MAX_AXES];
        for (ax, x) in v.iter_mut().enumerate().take(plant.axes()) {
            *x = plant.velocity(view.x, ax).unwrap_or(0.0);
        }
        if let Some(h) = self.agents.get_mut(i) {
            h.record(&v);
        }
    }

    fn eta(&mut self, i: usize, view: &AgentView) -> f64 {
        let plant = view.plant;
        let count = Self::samples_for(self.n);
        let mut best: Option<f64> = None;
        for ax in 0..plant.axes() {
            let mut window = [0.0; MAX_SAMPLES];
            if let (Some(h), Some(v)) = (self.agents.get(i), plant.velocity(view.x, ax)) {
                h.window(ax, count, v, &mut window);
            }
            let p0 = plant.position(view.x, ax);
            let p = self.position_model(&window[..count.min(MAX_SAMPLES)], p0);
            if let Some(e) = self
                .rule
                .axis_eta(view.t, view.tf, &p, p0, &view.goal_poly(ax))
            {
                best = Some(best.map_or(e, |b: f64| b.min(e)));
            }
        }
        best.unwrap_or(view.tf)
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
        let est = HistoryFit::new(&Setup {
            order: Some(3),
            du,
            m: Some(10),
            t0: 0.0,
            t_max: 60.0,
        });
        let v = Poly::new(&[1.0, -0.5, 0.1, -0.02, 0.003]);
        let samples: Vec<f64> = (0..5).rev().map(|j| v.eval(-(j as f64) * du)).collect();
        let p = est.position_model(&samples, 7.0);
        let expect = v.integral(7.0);
        for &t in &[0.0, 1.0, 5.0, 12.0] {
            assert!((p.eval(t) - expect.eval(t)).abs() < 1e-9 * (1.0 + expect.eval(t).abs()));
        }
    }
}
