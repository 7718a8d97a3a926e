//! `held-input`: p̂ is the exact position from the true state at t_k under
//! the input that was being applied just before t_k (disturbance factor
//! included), continued beyond its interval. No fitting error.
//!
//! * Plants with polynomial motion (chains): the root rule of protocol.md "ETA estimators".
//! * Other plants (LTI, protocol.md "Agents"): if ‖p̂(t_f − t_k) − g(t_f − t_k)‖ ≤
//!   10⁻⁹·max(1, ‖g‖) the ETA is t_f; otherwise t_k + the local minimiser
//!   of ‖p̂ − g‖ nearest t_f − t_k within (0, min(t_max − t_k, 2(t_f − t_k))]:
//!   a grid of step Δu/8 (ties to the earliest), then bisection on the sign
//!   change of (p̂ − g)·(p̂' − g') to ε_tf/2. With no grid minimiser (the
//!   distance grows from t_k on) the ETA is t_k + Δu/8, which the change
//!   rule clamps to t_k + T_min.

use super::root_rule::RootRule;
use super::{AgentView, Estimate, Setup};
use crate::input::InputError;
use crate::input::Check;
use crate::plant::{AnySignal, MAX_AXES, Plant};
use crate::poly::Poly;

/// The held-input estimator.
#[derive(Clone, Debug)]
pub struct HeldInput {
    rule: RootRule,
    /// Grid step Δu/8 of the distance rule.
    step: f64,
    /// t_max (s).
    t_max: f64,
    /// Distances and φ on the grid from index `grid_base` (scratch).
    grid: Vec<(f64, f64)>,
    grid_base: usize,
}

impl Estimate for HeldInput {
    fn validate(_setup: &Setup, _c: &Check) -> Result<(), InputError> {
        Ok(())
    }

    fn new(setup: &Setup) -> Self {
        HeldInput {
            rule: RootRule::new(setup.t0, setup.t_max),
            step: setup.du / 8.0,
            t_max: setup.t_max,
            grid: Vec::new(),
            grid_base: 0,
        }
    }

    fn eta(&mut self, _i: usize, view: &AgentView) -> f64 {
        let plant = view.plant;
        let Some(applied) = view.applied else {
            return view.tf;
        };
        let mut best: Option<f64> = None;
        for ax in 0..plant.axes() {
            let Some(p) = plant.position_poly(view.x, applied, ax) else {
                return self.nearest_minimiser(view, applied);
            };
            let p0 = plant.position(view.x, ax);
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

impl HeldInput {
    /// The distance rule for plants without polynomial motion (module doc).
    fn nearest_minimiser(&mut self, view: &AgentView, applied: &AnySignal) -> f64 {
        let plant = view.plant;
        let d = plant.axes();
        let (tk, tf) = (view.t, view.tf);
        let goals: [Poly; MAX_AXES] = std::array::from_fn(|ax| view.goal_poly(ax));
        let rates: [Poly; MAX_AXES] = std::array::from_fn(|ax| goals[ax].deriv());
        let goal = |tau: f64, ax: usize| goals[ax].eval(tau);
        // ‖p̂ − g‖ and φ = (p̂ − g)·(p̂' − g') at τ.
        let measure = |tau: f64, p: &[f64; MAX_AXES], r: &[f64; MAX_AXES]| {
            let (mut d2, mut phi) = (0.0, 0.0);
            for ax in 0..d {
                let e = p[ax] - goal(tau, ax);
                d2 += e * e;
                phi += e * (r[ax] - rates[ax].eval(tau));
            }
            (d2.sqrt(), phi)
        };
        let tau_f = tf - tk;
        let (p, r) = plant.position_rate(view.x, applied, tau_f);
        let g_norm = (0..d).map(|ax| goal(tau_f, ax).powi(2)).sum::<f64>().sqrt();
        let (dist_f, _) = measure(tau_f, &p, &r);
        if dist_f <= 1e-9 * g_norm.max(1.0) {
            return tf;
        }
        let horizon = (self.t_max - tk).min(2.0 * tau_f);
        let h = self.step;
        if !(horizon > 0.0 && h > 0.0) {
            return tf;
        }
        let count = ((horizon / h) * (1.0 + 1e-12)).floor() as usize;
        // First a window of grid points around τ_f: its nearest local
        // minimiser is the grid's when every point at most as far from τ_f
        // was testable; otherwise the whole grid.
        let jf = ((tau_f / h).round() as usize).min(count);
        let first = jf.saturating_sub(WINDOW);
        let last = (jf + WINDOW).min(count);
        let mut found = self.grid_minimiser(view, applied, h, first, last, count, tau_f, &measure);
        if let Some(j) = found {
            let off = |k: usize| (k as f64 * h - tau_f).abs();
            let lo_open = if first > 0 { off(first) } else { f64::INFINITY };
            let hi_open = if last < count { off(last) } else { f64::INFINITY };
            if !(off(j) + h < lo_open.min(hi_open)) {
                found = None;
            }
        }
        if found.is_none() && (first > 0 || last < count) {
            found = self.grid_minimiser(view, applied, h, 0, count, count, tau_f, &measure);
        }
        let Some(j) = found else {
            return tk + h;
        };
        let (g, base) = (&self.grid, self.grid_base);
        let at = |k: usize| g[k - base];
        let has = |k: usize| k >= base && k - base < g.len();
        let tj = j as f64 * h;
        let phi_j = at(j).1;
        let (lo, hi) = if phi_j < 0.0 && has(j + 1) {
            (tj, tj + h)
        } else if phi_j > 0.0 {
            (tj - h, tj)
        } else {
            return tk + tj;
        };
        let eps = 0.5 * crate::time::tf_tolerance(tf);
        let mut sign = |tau: f64, p: &[f64; MAX_AXES], r: &[f64; MAX_AXES]| measure(tau, p, r).1;
        let Some((lo, hi)) = plant.bisect_path(view.x, applied, lo, hi, eps, &mut sign) else {
            return tk + tj;
        };
        tk + 0.5 * (lo + hi)
    }

    /// Samples grid points `first..=last` (of `0..=count`) into the scratch
    /// grid and returns the local minimiser of the distance nearest τ_f
    /// (ties to the earliest), among the points whose neighbours were
    /// sampled (or that end the grid). A non-finite sample ends it.
    #[allow(clippy::too_many_arguments)]
    fn grid_minimiser(
        &mut self,
        view: &AgentView,
        applied: &AnySignal,
        h: f64,
        first: usize,
        last: usize,
        count: usize,
        tau_f: f64,
        measure: &Measure,
    ) -> Option<usize> {
        self.grid.clear();
        self.grid_base = first;
        let grid = &mut self.grid;
        view.plant
            .sample_path(view.x, applied, h, first, last, &mut |j, p, r| {
                let m = measure(j as f64 * h, p, r);
                let ok = m.0.is_finite() && m.1.is_finite();
                if ok {
                    grid.push(m);
                }
                ok
            });
        let g = &self.grid;
        if g.is_empty() {
            return None;
        }
        // The grid ends early at a non-finite sample: that is its end.
        let end = if g.len() < last - first + 1 {
            first + g.len() - 1
        } else {
            count
        };
        let mut best: Option<usize> = None;
        for i in 1..g.len() {
            let j = first + i;
            let left = g[i].0 <= g[i - 1].0;
            let right = if i + 1 < g.len() {
                g[i].0 <= g[i + 1].0
            } else {
                j == end
            };
            if left && right {
                let off = |k: usize| (k as f64 * h - tau_f).abs();
                if best.is_none_or(|b| off(j) < off(b)) {
                    best = Some(j);
                }
            }
        }
        best
    }
}

/// ‖p̂ − g‖ and (p̂ − g)·(p̂' − g') at τ from the position and its rate.
type Measure<'a> = dyn Fn(f64, &[f64; MAX_AXES], &[f64; MAX_AXES]) -> (f64, f64) + 'a;

/// Half-width of the first grid window around τ_f (grid points).
const WINDOW: usize = 24;
