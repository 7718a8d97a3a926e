//! General linear time-invariant plants (protocol.md "Agents"): x' = A x + B u with one
//! state vector x ∈ Rᵐ for the whole agent (axes may be coupled) and an
//! input u ∈ Rᵏ.
//!
//! * **Gramian** W(T) = ∫₀ᵀ e^{Aσ} B Bᵀ e^{Aᵀσ} dσ by the Van Loan block
//!   exponential at T/2^s with ‖A‖₁·T/2^s ≤ ½, then s doublings
//!   W(2t) = W(t) + e^{At} W(t) e^{Aᵀt} (the undoubled block exponential
//!   overflows for stiff or fast modes).
//! * **Plan** u(τ) = Bᵀ e^{Aᵀ(T−τ)} λ, λ = W(T)⁻¹ (x_g − e^{AT} x), by a
//!   Cholesky solve of the diagonally scaled Gramian D⁻¹ W D⁻¹; never an
//!   explicit inverse. The signal keeps λ and the time to go T: μ(τ) =
//!   e^{Aᵀ(T−τ)} λ is evaluated from the plan's end, never propagated
//!   forward by e^{−Aᵀτ} (which for a stiff mode multiplies rounding by
//!   e^{|λ|τ}: the costate's decaying part is a tiny difference of large
//!   terms), and u(τ) = F Bᵀ μ(τ) with F the disturbance factors.
//! * **Flow** of z = [x; μ] under z' = [[A, B F Bᵀ], [0, −Aᵀ]] z over a
//!   segment of length τ: x(τ) = e^{Aτ} x(0) + Σ_k f_k W_k(τ) μ(τ), with
//!   W_k the Gramian of input column k over τ (the off-diagonal block of
//!   the block exponential, times its transposed diagonal block), so the
//!   disturbance factors enter linearly.
//! * **Energy** ½ Σ_k f_k² μ(τ)ᵀ W_k(τ) μ(τ) (exact); **peak** sampled at
//!   both segment ends and [`SAMPLES`] interior points.
//!
//! Exponentials are `plant::expm`'s fixed-degree Padé (no norm
//! estimation, compact storage); Cholesky, SVD and eigenvalues at
//! validation are nalgebra's (dynamic size, m ≤ [`MAX_STATES`]).
//! The exponentials of a segment length and the factorised Gramian of a
//! horizon are pure functions of (A, B, τ): a thread-local cache keyed by
//! the plant and the bits of τ keeps them (segments repeat Δu, horizons
//! repeat across agents and runs). A cached value is bit-identical to a
//! fresh one, so results do not depend on thread count or run order.

use super::expm::{self, Sq};
use super::{Factors, Goal, HorizonGrid, MAX_AXES, MAX_INPUTS, Plant, ScanBound, Sign, Spend, Visit, halve};
use crate::poly::Poly;
use nalgebra::{DMatrix, SymmetricEigen};
use std::cell::RefCell;
use std::collections::HashMap;
use std::hash::BuildHasherDefault;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

mod bound;
mod cache;
mod clip;
mod dense;
mod plant;

pub use bound::GridBound;
use cache::{Horizon, PeakRows, Step, cached, FREE, HORIZONS, SCAN_ROWS, STEPS, POINTS};
use dense::{Dense, expm, to_dmatrix};

/// Largest state dimension m.
pub const MAX_STATES: usize = 12;
// The exponential's fixed size holds the Van Loan block of order 2m.
const _: () = assert!(super::expm::N == 2 * MAX_STATES);
/// Interior sample points per segment for the sampled peak input.
pub const SAMPLES: usize = 32;
/// Smallest reciprocal condition number of the scaled Gramian accepted at
/// validation (protocol.md "Agents").
pub const RCOND_MIN: f64 = 1e-12;
/// Bytes the horizon and peak-row caches of a thread may hold (both
/// generations each): the
/// T_feas scan of actuator limits (protocol.md "Actuator limits") visits every horizon of its
/// grid at every round, about 1 500 a round for the shipped LTI
/// experiments, and the same horizons in every run of a scenario, so a
/// cache that holds a whole run's horizons serves every later run.
const CACHE_BYTES: usize = 96 << 20;
/// Entries of the caches the scan does not need (segment steps, free
/// flows: a run's segment lengths recur within it), and the fewest of the
/// others: a small map stays in the processor's caches.
const CACHE_MIN: usize = 1024;

/// An LTI agent's state.
pub type LtiState = [f64; MAX_STATES];

/// An LTI input signal: u(τ) = F Bᵀ e^{Aᵀ(T−τ)} λ.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LtiSignal {
    /// λ: the costate at the plan's end.
    lambda: [f64; MAX_STATES],
    /// T: the time from local time 0 to the plan's end.
    togo: f64,
    /// Factor per input column (1 in a nominal plan, 0 in the zero input).
    f: [f64; MAX_INPUTS],
    /// The plan could not be computed (the Gramian did not factorise).
    failed: bool,
}

impl LtiSignal {
    fn is_zero(&self) -> bool {
        self.f.iter().all(|f| *f == 0.0) || self.lambda.iter().all(|m| *m == 0.0)
    }
}

/// A general LTI plant (cheap to clone: the matrices are shared), with an
/// optional actuator limit |u_c| ≤ U per input component (protocol.md "Actuator limits").
#[derive(Clone, Debug)]
pub struct LtiPlant {
    inner: Arc<Inner>,
    /// The limit U (∞: none).
    limit: f64,
}

#[derive(Debug)]
struct Inner {
    /// Cache key (unique per constructed plant).
    id: u64,
    m: usize,
    k: usize,
    d: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    position: [usize; MAX_AXES],
    velocity: Option<[usize; MAX_AXES]>,
    goal_rest: [f64; MAX_STATES],
    /// ‖A‖₁ (scaling of the Gramian).
    norm1: f64,
}

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

impl LtiPlant {
    /// A plant from A (m×m), B (m×k), the position indices (one per axis),
    /// optional velocity indices and the rest values of every other state
    /// component at the goal. Shapes and ranges are validated upstream
    /// ([`crate::experiment::validate`]); out-of-range values are clamped
    /// so no input can make this panic.
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        position: &[usize],
        velocity: Option<&[usize]>,
        goal_rest: Option<&[f64]>,
    ) -> LtiPlant {
        let m = a.nrows().clamp(1, MAX_STATES);
        let k = b.ncols().clamp(1, MAX_INPUTS);
        let a = DMatrix::from_fn(m, m, |i, j| a.get((i, j)).copied().unwrap_or(0.0));
        let b = DMatrix::from_fn(m, k, |i, j| b.get((i, j)).copied().unwrap_or(0.0));
        let d = position.len().clamp(1, MAX_AXES);
        let idx = |v: &[usize]| {
            let mut out = [0; MAX_AXES];
            for (o, i) in out.iter_mut().zip(v) {
                *o = (*i).min(m - 1);
            }
            out
        };
        let mut rest = [0.0; MAX_STATES];
        if let Some(g) = goal_rest {
            for (r, v) in rest.iter_mut().zip(g).take(m) {
                *r = *v;
            }
        }
        let norm1 = (0..m)
            .map(|j| (0..m).map(|i| a[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max);
        LtiPlant {
            inner: Arc::new(Inner {
                id: NEXT_ID.fetch_add(1, Ordering::Relaxed),
                m,
                k,
                d,
                a,
                b,
                position: idx(position),
                velocity: velocity.map(idx),
                goal_rest: rest,
                norm1,
            }),
            limit: f64::INFINITY,
        }
    }

    /// The same plant with every applied input component clipped to
    /// [−u_max, u_max] (u_max > 0, validated upstream).
    pub fn limited(mut self, u_max: f64) -> LtiPlant {
        self.limit = u_max;
        self
    }

    /// State dimension m.
    pub fn states(&self) -> usize {
        self.inner.m
    }

    /// The state with the given positions and velocities per axis and every
    /// other component 0 (the initial state of protocol.md "Agents").
    pub fn state_from(&self, position: &[f64], velocity: Option<&[f64]>) -> LtiState {
        let p = &self.inner;
        let mut x = [0.0; MAX_STATES];
        for (ax, v) in position.iter().enumerate().take(p.d) {
            x[p.position[ax]] = *v;
        }
        if let (Some(vi), Some(v)) = (p.velocity, velocity) {
            for (ax, v) in v.iter().enumerate().take(p.d) {
                x[vi[ax]] = *v;
            }
        }
        x
    }

    /// The goal state x_g of protocol.md "Agents".
    fn goal_state(&self, goal: &Goal) -> [f64; MAX_STATES] {
        let p = &self.inner;
        let mut g = p.goal_rest;
        for ax in 0..p.d {
            g[p.position[ax]] = goal.position[ax];
            if let Some(v) = p.velocity {
                g[v[ax]] = goal.velocity[ax];
            }
        }
        g
    }

    /// The reachability Gramian W(T) and e^{AT} by scaling and doubling.
    pub fn gramian(&self, t: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let (w, phi) = self.gramian_of(&self.inner.b, t);
        (to_dmatrix(&w), to_dmatrix(&phi))
    }

    /// The Gramian of (A, `b`) over `t` and e^{At}.
    fn gramian_of(&self, b: &DMatrix<f64>, t: f64) -> (Sq, Sq) {
        let p = &self.inner;
        let m = p.m;
        let mut s = 0u32;
        while s < 60 && p.norm1 * t / 2f64.powi(s as i32) > 0.5 {
            s += 1;
        }
        let h = t / 2f64.powi(s as i32);
        let mut big = Sq::zeros(2 * m);
        for i in 0..m {
            for j in 0..m {
                big.set(i, j, p.a[(i, j)] * h);
                big.set(m + i, m + j, -p.a[(j, i)] * h);
                let bbt: f64 = (0..b.ncols()).map(|c| b[(i, c)] * b[(j, c)]).sum();
                big.set(i, m + j, bbt * h);
            }
        }
        let e = expm::expm(&big);
        let mut phi = e.block(0, 0, m);
        let mut w = e.block(0, m, m).mul_t(&phi);
        for _ in 0..s {
            w = w.add(&phi.mul(&w).mul_t(&phi));
            phi = phi.mul(&phi);
        }
        for i in 0..m {
            for j in 0..i {
                let v = 0.5 * (w.get(i, j) + w.get(j, i));
                w.set(i, j, v);
                w.set(j, i, v);
            }
        }
        (w, phi)
    }

    /// The reciprocal condition number of the scaled Gramian D⁻¹ W(T) D⁻¹
    /// (2-norm; 0 when W has a non-positive or non-finite diagonal).
    pub fn rcond(&self, t: f64) -> f64 {
        let (w, _) = self.gramian(t);
        let m = w.nrows();
        let diag: Vec<f64> = (0..m).map(|i| w[(i, i)]).collect();
        if diag.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return 0.0;
        }
        let ws = DMatrix::from_fn(m, m, |i, j| w[(i, j)] / (diag[i] * diag[j]).sqrt());
        let eig = SymmetricEigen::new(ws).eigenvalues;
        let (lo, hi) = eig.iter().fold((f64::INFINITY, 0.0f64), |(l, h), v| {
            (l.min(*v), h.max(v.abs()))
        });
        if hi > 0.0 && lo.is_finite() {
            (lo / hi).max(0.0)
        } else {
            0.0
        }
    }

    /// Whether (A, B) is controllable: rank [B, AB, …, A^{m−1}B] = m
    /// (relative SVD tolerance 10⁻¹⁰ after scaling each block column).
    pub fn controllable(&self) -> bool {
        let p = &self.inner;
        let (m, k) = (p.m, p.k);
        let mut ctrb = DMatrix::zeros(m, m * k);
        let mut blk = p.b.clone();
        for j in 0..m {
            let n = blk.norm();
            let scaled = if n > 0.0 { &blk / n } else { blk.clone() };
            ctrb.view_mut((0, j * k), (m, k)).copy_from(&scaled);
            blk = &p.a * blk;
        }
        let sv = ctrb.singular_values();
        let max = sv.iter().copied().fold(0.0, f64::max);
        sv.iter().filter(|s| **s > 1e-10 * max).count() == m
    }

    /// Entries per cache: [`CACHE_BYTES`] over the largest entry (a step
    /// with its peak rows), at least [`CACHE_MIN`].
    fn cache_limit(&self) -> usize {
        let (m, k) = (self.inner.m, self.inner.k);
        let doubles = (k + 1) * m * m + k * m * POINTS;
        (CACHE_BYTES / (8 * doubles + 256)).max(CACHE_MIN)
    }

    fn horizon(&self, t: f64) -> Rc<Horizon> {
        cached(&HORIZONS, (self.inner.id, t.to_bits()), self.cache_limit(), || {
            let (w, phi) = self.gramian_of(&self.inner.b, t);
            let m = w.order();
            let mut dinv = [0.0; MAX_STATES];
            for (i, d) in dinv.iter_mut().enumerate().take(m) {
                *d = 1.0 / w.get(i, i).sqrt();
            }
            let ws = DMatrix::from_fn(m, m, |i, j| w.get(i, j) * dinv[i] * dinv[j]);
            let ok = dinv.iter().all(|v| v.is_finite()) && ws.iter().all(|v| v.is_finite());
            let chol = if ok { ws.cholesky() } else { None };
            Horizon {
                phi: Dense::from_sq(&phi),
                chol: chol.map(|c| Dense::from(&c.l())),
                dinv,
            }
        })
    }

    /// The matrices of segment length τ (uncached).
    fn make_step(&self, tau: f64) -> Step {
        let p = &self.inner;
        let (m, k) = (p.m, p.k);
        let mut w = Vec::with_capacity(k);
        let mut phi = Sq::identity(m);
        for c in 0..k {
            let b = p.b.columns(c, 1).into_owned();
            let (wc, ph) = self.gramian_of(&b, tau);
            w.push(Dense::from_sq(&wc));
            phi = ph;
        }
        Step {
            phi: Dense::from_sq(&phi),
            w,
            peak: std::cell::OnceCell::new(),
            tau,
        }
    }

    /// The peak's sample rows of step `s` (see [`Step::peak`]).
    fn peak_rows<'s>(&self, s: &'s Step) -> &'s PeakRows {
        s.peak.get_or_init(|| self.make_peak_rows(s.tau))
    }

    /// The peak's sample rows over a segment of length τ (uncached).
    fn make_peak_rows(&self, tau: f64) -> PeakRows {
        let p = &self.inner;
        let (m, k) = (p.m, p.k);
        // e^{Aᵀ(τ − s_j)} = E^{SAMPLES+1−j}, E = e^{Aᵀτ/(SAMPLES+1)}.
        let e = expm(&(p.a.transpose() * (tau / (SAMPLES + 1) as f64)));
        let bt = p.b.transpose();
        let mut v = vec![[0.0; POINTS]; k * m];
        let mut pow = DMatrix::identity(m, m);
        for j in (0..POINTS).rev() {
            let rows = &bt * &pow;
            for c in 0..k {
                for i in 0..m {
                    v[c * m + i][j] = rows[(c, i)];
                }
            }
            pow = &e * pow;
        }
        PeakRows { m, v }
    }

    /// The rows b_cᵀ E^s (s = 0…SAMPLES+1, E = e^{Aᵀ T/(SAMPLES+1)}) of the
    /// peak samples of a whole plan of horizon T, for the T_feas scan
    /// (cached): sample s from the plan's end is u_c = f_c·row·λ. Built by
    /// repeated vector products — a fresh horizon (the scan's bisection)
    /// costs one small exponential and k·(SAMPLES + 1) matrix-vector
    /// products, not the matrix powers of [`Step::peak`].
    fn scan_rows(&self, horizon: f64) -> Rc<Vec<f64>> {
        cached(&SCAN_ROWS, (self.inner.id, horizon.to_bits()), self.cache_limit(), || {
            let p = &self.inner;
            let (m, k) = (p.m, p.k);
            let e = Dense::from(&expm(&(p.a.transpose() * (horizon / (SAMPLES + 1) as f64))));
            let mut out = Vec::with_capacity(k * POINTS * m);
            for c in 0..k {
                let mut row = [0.0; MAX_STATES];
                for (i, r) in row.iter_mut().enumerate().take(m) {
                    *r = p.b[(i, c)];
                }
                for s in 0..POINTS {
                    if s > 0 {
                        row = e.mul_t(&row);
                    }
                    out.extend_from_slice(&row[..m]);
                }
            }
            out
        })
    }

    fn step(&self, tau: f64) -> Rc<Step> {
        cached(&STEPS, (self.inner.id, tau.to_bits()), CACHE_MIN, || {
            self.make_step(tau)
        })
    }

    /// e^{Aτ} (the free flow).
    fn free(&self, tau: f64) -> Rc<Dense> {
        cached(&FREE, (self.inner.id, tau.to_bits()), CACHE_MIN, || {
            Dense::from(&expm(&(&self.inner.a * tau)))
        })
    }

    /// μ(τ) = e^{Aᵀ(T−τ)} λ of signal `u`.
    #[inline]
    fn mu_at(&self, u: &LtiSignal, tau: f64) -> LtiState {
        self.free(u.togo - tau).mul_t(&u.lambda)
    }

    /// x(τ) = e^{Aτ}x + Σ_c f_c W_c(τ) μ(τ), with μ(τ) = `mu_end`.
    #[inline]
    fn flow_with(&self, s: &Step, x: &LtiState, mu_end: &LtiState, f: &[f64]) -> LtiState {
        let mut nx = s.phi.mul(x);
        for (wc, fc) in s.w.iter().zip(f) {
            if *fc != 0.0 {
                wc.mul_add(mu_end, *fc, &mut nx);
            }
        }
        nx
    }

    /// The applied input components at μ: F Bᵀ μ.
    fn inputs_at(&self, mu: &LtiState, f: &[f64]) -> [f64; MAX_INPUTS] {
        let p = &self.inner;
        let mut u = [0.0; MAX_INPUTS];
        for (c, uc) in u.iter_mut().enumerate().take(p.k) {
            *uc = f[c] * (0..p.m).map(|i| p.b[(i, c)] * mu[i]).sum::<f64>();
        }
        u
    }

    /// ẋ = Ax + BFBᵀμ.
    fn rate(&self, x: &LtiState, mu: &LtiState, f: &[f64]) -> LtiState {
        let p = &self.inner;
        let u = self.inputs_at(mu, f);
        let mut out = [0.0; MAX_STATES];
        for (i, o) in out.iter_mut().enumerate().take(p.m) {
            *o = (0..p.m).map(|j| p.a[(i, j)] * x[j]).sum::<f64>()
                + (0..p.k).map(|c| p.b[(i, c)] * u[c]).sum::<f64>();
        }
        out
    }

    /// Position and its rate per axis for state `x` under μ and factors `f`.
    fn position_rate_at(
        &self,
        x: &LtiState,
        mu: &LtiState,
        f: &[f64],
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        let p = &self.inner;
        let xdot = self.rate(x, mu, f);
        let mut pos = [0.0; MAX_AXES];
        let mut rate = [0.0; MAX_AXES];
        for ax in 0..p.d {
            pos[ax] = x[p.position[ax]];
            rate[ax] = xdot[p.position[ax]];
        }
        (pos, rate)
    }

    /// Energy and sampled peak of `u` over the step `s`, μ(τ) = `mu_end`.
    fn spend_with(&self, s: &Step, u: &LtiSignal, mu_end: &LtiState, spend: &mut Spend) {
        let k = self.inner.k;
        for (wc, fc) in s.w.iter().zip(&u.f[..k]) {
            spend.energy += 0.5 * fc * fc * wc.quad(mu_end);
        }
        let mut peak = spend.peak;
        let rows = self.peak_rows(s);
        for (c, fc) in u.f[..k].iter().enumerate() {
            for v in rows.input(c, mu_end, *fc) {
                peak = peak.max(v.abs());
            }
        }
        spend.peak = peak;
    }
}
