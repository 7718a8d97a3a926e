//! Chain-of-integrators dynamics and closed-form minimum-energy control (protocol.md "Agents").
//!
//! Per axis the state is `x = [p, v, a, …]` (n components, 1 ≤ n ≤ 4) with
//! `x' = A x + B u`, A the shift matrix and B = e_n. This module owns the
//! exact flow under a polynomial input, the reachability Gramian and the
//! minimum-energy plan; it knows nothing of events, agents or networks.
//!
//! The Gramian is never inverted at run time: W(T) = S(T) W(1) S(T) with
//! S = diag(T^(n−i−1/2)), and W(1)⁻¹ is computed once per [`Chain`].

use super::clip;
use super::{Factors, Goal, HorizonGrid, MAX_AXES, Plant, ScanBound, Spend};
use crate::poly::{CAP, Poly, RECIPROCALS, integral_of_square_of};
use nalgebra::DMatrix;

/// Largest supported chain length.
pub const MAX_ORDER: usize = 4;

/// State of one axis; components beyond `n` are zero.
pub type AxisState = [f64; MAX_ORDER];

/// Φ(τ) x over the first `n` components (inlined, so a constant `n` gives
/// constant trip counts).
#[inline(always)]
fn free_flow(x: &AxisState, tau: f64, n: usize) -> AxisState {
    // pw[m] = τ^m/m!, by the recursion pw[m] = pw[m−1]·τ·(1/m).
    let mut pw = [1.0; MAX_ORDER];
    for m in 1..n {
        pw[m] = pw[m - 1] * (tau * RECIPROCALS[m - 1]);
    }
    let mut out = [0.0; MAX_ORDER];
    for (i, o) in out.iter_mut().enumerate().take(n) {
        let mut s = 0.0;
        for (xj, p) in x[i..n].iter().zip(&pw) {
            s += xj * p;
        }
        *o = s;
    }
    out
}

/// The exact state of a chain of `n` integrators after `tau` from `x`
/// under the input with coefficients `u`: the free flow, and component
/// n − j gains the j-fold integral of u at τ, τ^j Σ_k u_k k!/(k+j)! τ^k,
/// by Horner. Always inlined, so constant `n` and lengths give loops of
/// constant trip count.
#[inline(always)]
fn flow_of(x: &AxisState, u: &[f64], tau: f64, n: usize) -> AxisState {
    let mut out = free_flow(x, tau, n);
    for j in 1..=n {
        let mut acc = 0.0;
        for (k, uk) in u.iter().enumerate().rev() {
            acc = acc * tau + uk * INTEGRALS[j][k];
        }
        for _ in 0..j {
            acc *= tau;
        }
        out[n - j] += acc;
    }
    out
}

/// `INTEGRALS[j][k]` = k!/(k+j)!: the j-fold integral from 0 of τ^k is
/// `INTEGRALS[j][k]`·τ^(k+j).
const INTEGRALS: [[f64; CAP]; MAX_ORDER + 1] = {
    let mut t = [[1.0; CAP]; MAX_ORDER + 1];
    let mut j = 1;
    while j <= MAX_ORDER {
        let mut k = 0;
        while k < CAP {
            // k!/(k+j)! = (k!/(k+j−1)!)·1/(k+j)
            t[j][k] = t[j - 1][k] / (k + j) as f64;
            k += 1;
        }
        j += 1;
    }
    t
};

fn factorial(k: usize) -> f64 {
    (1..=k).map(|i| i as f64).product()
}

/// A chain of `n` integrators with its precomputed unit-horizon Gramian inverse.
#[derive(Clone, Debug)]
pub struct Chain {
    n: usize,
    w1: [[f64; MAX_ORDER]; MAX_ORDER],
    w1_inv: [[f64; MAX_ORDER]; MAX_ORDER],
}

impl Chain {
    /// A chain of `n` integrators, 1 ≤ n ≤ [`MAX_ORDER`] (validated upstream;
    /// out-of-range values are clamped so no input can make this panic).
    pub fn new(n: usize) -> Chain {
        let n = n.clamp(1, MAX_ORDER);
        let w1 = DMatrix::from_fn(n, n, |i, j| gramian_entry(n, i, j, 1.0));
        // W(1) is symmetric positive definite (the chain is controllable).
        let inv = w1
            .clone()
            .cholesky()
            .map(|c| c.inverse())
            .unwrap_or_else(|| DMatrix::identity(n, n));
        let mut w1_inv = [[0.0; MAX_ORDER]; MAX_ORDER];
        let mut w1_arr = [[0.0; MAX_ORDER]; MAX_ORDER];
        for i in 0..n {
            for j in 0..n {
                w1_inv[i][j] = inv[(i, j)];
                w1_arr[i][j] = w1[(i, j)];
            }
        }
        Chain {
            n,
            w1: w1_arr,
            w1_inv,
        }
    }

    /// Chain length n.
    pub fn order(&self) -> usize {
        self.n
    }

    /// The reachability Gramian W(T) by the direct formula (reference for
    /// tests and documentation; the planner uses the scaled form).
    pub fn gramian(&self, t: f64) -> DMatrix<f64> {
        DMatrix::from_fn(self.n, self.n, |i, j| gramian_entry(self.n, i, j, t))
    }

    /// Φ(τ) x: the free flow.
    pub fn free_flow(&self, x: &AxisState, tau: f64) -> AxisState {
        free_flow(x, tau, self.n)
    }

    /// Exact state after `tau` under input `u` (polynomial in local time).
    pub fn flow(&self, x: &AxisState, u: &Poly, tau: f64) -> AxisState {
        flow_of(x, u.coeffs(), tau, self.n)
    }

    /// [`Chain::flow`] of `x` in place and ∫₀^τ u² for a chain of `N` = n
    /// integrators and an input of `N` coefficients: the same code as the
    /// generic path with constant lengths, so loops of constant trip count
    /// and the same bits.
    #[inline(always)]
    fn advance_n<const N: usize>(&self, x: &mut AxisState, u: &Poly, tau: f64) -> f64 {
        let c = &u.coeffs()[..N];
        *x = flow_of(x, c, tau, N);
        integral_of_square_of(c, tau)
    }

    /// The contribution of `u` to state component `i`: the (n−i)-fold
    /// integral of u from 0, a polynomial in τ.
    fn forced_component(&self, u: &Poly, i: usize) -> Poly {
        let mut p = *u;
        for _ in 0..(self.n - i) {
            p = p.integral(0.0);
        }
        p
    }

    /// Position (component 0) as a polynomial in τ from state `x` under `u`.
    pub fn position_poly(&self, x: &AxisState, u: &Poly) -> Poly {
        let mut free = [0.0; MAX_ORDER];
        for (k, f) in free.iter_mut().enumerate().take(self.n) {
            *f = x[k] / factorial(k);
        }
        let forced = self.forced_component(u, 0);
        let free = Poly::new(&free[..self.n]);
        forced.add(&free)
    }

    /// Minimum-energy input from `x` to `goal` over horizon `t` > 0, as a
    /// polynomial of degree n−1 in local time, and its energy J* = ½ dᵀW⁻¹d.
    ///
    /// With μ = W(1)⁻¹ S⁻¹ d, the input's τ^k coefficient is
    /// (−1)^k T^(−1/2−k)/k! · Σ_{i ≤ n−1−k} μ_i/(n−1−i−k)!, which stays well
    /// conditioned as T → 0 (no T-dependent matrix is ever formed). It is
    /// computed with μ·T^(1/2) and T^(−1−k), which needs no square root.
    pub fn plan(&self, x: &AxisState, goal: &AxisState, t: f64) -> (Poly, f64) {
        let mut u = Poly::zero();
        let energy = self.plan_into(x, goal, t, &mut u);
        (u, energy)
    }

    /// [`Chain::plan`] written into `u`, returning the energy.
    #[inline]
    pub fn plan_into(&self, x: &AxisState, goal: &AxisState, t: f64, u: &mut Poly) -> f64 {
        // One copy per chain length, so every loop below has a constant
        // trip count (the plan runs at every control instant of every agent).
        match self.n {
            1 => self.plan_n::<1>(x, goal, t, u),
            2 => self.plan_n::<2>(x, goal, t, u),
            3 => self.plan_n::<3>(x, goal, t, u),
            _ => self.plan_n::<MAX_ORDER>(x, goal, t, u),
        }
    }

    #[inline(always)]
    fn plan_n<const N: usize>(&self, x: &AxisState, goal: &AxisState, t: f64, u: &mut Poly) -> f64 {
        const INV_FACT: [f64; MAX_ORDER] = [1.0, 1.0, 0.5, 1.0 / 6.0];
        let phi = free_flow(x, t, N);
        // S⁻¹ = T^(−1/2)·diag(T^(i+1−n)) and the input's T^(−1/2−k): the
        // two T^(−1/2) meet in the product, so one division and integer
        // powers do (powf dominated the profile, then the square root and
        // divisions on the critical path).
        let inv = 1.0 / t;
        // inv^e for e < N, by the products `powi`'s square-and-multiply
        // forms for these exponents (bit for bit: 1, a, a·a, a·(a·a)),
        // without its library call (13 % of a limited run's profile).
        let sq = inv * inv;
        let pow = [1.0, inv, sq, inv * sq];
        let mut sd = [0.0; N]; // T^(1/2)·S⁻¹ d
        for i in 0..N {
            sd[i] = (goal[i] - phi[i]) * pow[N - i - 1];
        }
        let mat_vec = |m: &[[f64; MAX_ORDER]; MAX_ORDER], v: &[f64; N]| -> [f64; N] {
            std::array::from_fn(|i| (0..N).map(|j| m[i][j] * v[j]).sum())
        };
        let mut mu = mat_vec(&self.w1_inv, &sd);
        // One step of iterative refinement: W(1)⁻¹ times a vector is not
        // backward stable (W(1) has condition ~1e4 at n = 4), and the
        // residual is the plan's miss at t_f, which splits the ETA
        // polynomial's n-fold root there (protocol.md "ETA estimators").
        let w_mu = mat_vec(&self.w1, &mu);
        let res: [f64; N] = std::array::from_fn(|i| sd[i] - w_mu[i]);
        let fix = mat_vec(&self.w1_inv, &res);
        let mut energy = 0.0;
        for i in 0..N {
            mu[i] += fix[i];
            energy += 0.5 * sd[i] * mu[i];
        }
        energy *= inv;
        let mut c = [0.0; CAP];
        let mut scale = inv; // (−1)^k T^(−1−k) / k! (with μ's T^(1/2))
        for (k, ck) in c.iter_mut().enumerate().take(N) {
            let s: f64 = (0..N - k).map(|i| mu[i] * INV_FACT[N - 1 - i - k]).sum();
            *ck = scale * s;
            scale *= -inv * RECIPROCALS[k];
        }
        u.set(c, N);
        energy
    }
}

/// D independent chains of n integrators: the [`Plant`] of protocol.md "Agents", with
/// an optional actuator limit |u| ≤ U per axis (protocol.md "Actuator limits").
#[derive(Clone, Debug)]
pub struct ChainPlant {
    chain: Chain,
    d: usize,
    /// The limit U of each applied input component (∞: none).
    limit: f64,
}

impl ChainPlant {
    /// `axes` chains of `order` integrators (validated upstream; clamped so
    /// no input can make this panic).
    pub fn new(order: usize, axes: usize) -> ChainPlant {
        ChainPlant {
            chain: Chain::new(order),
            d: axes.clamp(1, MAX_AXES),
            limit: f64::INFINITY,
        }
    }

    /// The same plant with every applied input component clipped to
    /// [−u_max, u_max] (u_max > 0, validated upstream).
    pub fn limited(mut self, u_max: f64) -> ChainPlant {
        self.limit = u_max;
        self
    }

    /// The per-axis chain.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// One axis under clip(u, ±U) over [0, tau], piece by piece (the flow
    /// is exact on each): the state at tau and ½∫clip(u)²; each clipped
    /// piece is reported to `clipped(start, end)`.
    fn clipped_axis(
        &self,
        x: &AxisState,
        u: &Poly,
        tau: f64,
        mut clipped: impl FnMut(f64, f64),
    ) -> (AxisState, f64) {
        let mut at = *x;
        let mut energy = 0.0;
        for piece in clip::pieces(u, tau, self.limit).iter() {
            let len = piece.end - piece.start;
            at = self.chain.flow(&at, &piece.input, len);
            energy += 0.5 * piece.input.integral_of_square(len);
            if piece.clipped {
                clipped(piece.start, piece.end);
            }
        }
        (at, energy)
    }

    /// Adds the applied input's energy, peak and saturated time over
    /// [0, tau] to `s` and returns the state at tau, for every axis of `x`
    /// under `u` (already scaled by its factors) with the limit in force.
    /// Out of line: the unlimited hot loop of [`Plant::advance`] stays small.
    #[inline(never)]
    fn clipped_flow(&self, x: &ChainState, u: &ChainSignal, tau: f64, s: &mut Spend) -> ChainState {
        let mut out = *x;
        let mut intervals = [(0.0, 0.0); MAX_AXES * CAP];
        let mut k = 0;
        for ax in 0..self.d {
            let peak = u[ax].max_abs_on(tau);
            if peak > self.limit {
                let (at, energy) = self.clipped_axis(&x[ax], &u[ax], tau, |a, b| {
                    if k < intervals.len() {
                        intervals[k] = (a, b);
                        k += 1;
                    }
                });
                out[ax] = at;
                s.energy += energy;
                s.peak = s.peak.max(self.limit);
            } else {
                out[ax] = self.chain.flow(&x[ax], &u[ax], tau);
                s.energy += 0.5 * u[ax].integral_of_square(tau);
                s.peak = s.peak.max(peak);
            }
        }
        s.saturated += clip::union_length(&mut intervals[..k]);
        out
    }
}

/// A bound on peak(T) of protocol.md "Actuator limits" over intervals of T, for one chain state
/// and a goal moving at constant velocity (its position at horizon T is
/// p + v·T): it lets the T_feas scan skip grid points it can prove
/// feasible, with the same result as evaluating them.
///
/// Per axis, the plan over horizon T is u(sT) = Σ_j b_j(T) B_j(s), s ∈
/// [0, 1], in the Bernstein basis of degree n − 1, so max |u| ≤ max_j
/// |b_j(T)| (the convex hull). Each b_j is a Laurent polynomial
/// Σ_{p=−n}^{0} β_{j,p} T^p (from the closed-form plan: d(T) = g(T) −
/// Φ(T)x is polynomial in T and W(T)⁻¹ scales by powers of T), bounded
/// over [T_a, T_b] by |b_j(T_b)| + Σ_p |β_{j,p}| (T_a^p − T_b^p).
#[derive(Clone, Copy, Debug)]
pub struct PeakBound {
    d: usize,
    n: usize,
    /// β[axis][j][p + n].
    beta: [[[f64; MAX_ORDER + 1]; MAX_ORDER]; MAX_AXES],
}

impl PeakBound {
    /// An upper bound of peak(T) for every T in [ta, tb], 0 < ta ≤ tb.
    pub fn over(&self, ta: f64, tb: f64) -> f64 {
        let n = self.n;
        // T^p for p = −n…0 at index p + n, by repeated division-free
        // products (a bound's rounding is covered by the scan's margin).
        let (ia, ib) = (1.0 / ta, 1.0 / tb);
        let mut pa = [0.0; MAX_ORDER + 1];
        let mut pb = [0.0; MAX_ORDER + 1];
        let (mut a, mut b) = (1.0, 1.0);
        for pi in (0..=n).rev() {
            pa[pi] = a;
            pb[pi] = b;
            a *= ia;
            b *= ib;
        }
        let mut best: f64 = 0.0;
        for axis in &self.beta[..self.d] {
            for row in &axis[..n] {
                let mut at_b = 0.0;
                let mut spread = 0.0;
                for pi in 0..=n {
                    at_b += row[pi] * pb[pi];
                    spread += row[pi].abs() * (pa[pi] - pb[pi]);
                }
                best = best.max(at_b.abs() + spread);
            }
        }
        best
    }
}

/// C(a, b).
fn binomial(a: usize, b: usize) -> f64 {
    factorial(a) / (factorial(b) * factorial(a - b))
}

impl ChainPlant {
    /// The [`PeakBound`] of state `x` towards a goal now at `goal.position`
    /// moving at `goal.velocity`.
    pub fn bound_of(&self, x: &ChainState, goal: &Goal) -> PeakBound {
        let n = self.chain.n;
        let w1_inv = &self.chain.w1_inv;
        let mut beta = [[[0.0; MAX_ORDER + 1]; MAX_ORDER]; MAX_AXES];
        for (ax, out) in beta.iter_mut().enumerate().take(self.d) {
            // d_l(T) = g_l(T) − φ_l(T), coefficients of T^q.
            let mut dl = [[0.0; MAX_ORDER + 1]; MAX_ORDER];
            for (l, row) in dl.iter_mut().enumerate().take(n) {
                for (q, c) in row.iter_mut().enumerate().take(n - l) {
                    *c = -x[ax][l + q] / factorial(q);
                }
            }
            // g_0(T) = p + vT; g_1 = v when the state has a velocity.
            dl[0][0] += goal.position[ax];
            dl[0][1] += goal.velocity[ax];
            if n >= 2 {
                dl[1][0] += goal.velocity[ax];
            }
            // a_k = (−1)^k/k! Σ_l Q_kl d_l(T) T^−(n−l): coefficient of T^p
            // at index p + n = q + l.
            let mut a = [[0.0; MAX_ORDER + 1]; MAX_ORDER];
            for (k, ak) in a.iter_mut().enumerate().take(n) {
                let sign = if k % 2 == 0 { 1.0 } else { -1.0 } / factorial(k);
                for l in 0..n {
                    let q_kl: f64 = (0..n - k)
                        .map(|i| w1_inv[i][l] / factorial(n - 1 - i - k))
                        .sum();
                    for q in 0..=n - l {
                        ak[q + l] += sign * q_kl * dl[l][q];
                    }
                }
            }
            // Bernstein coefficients of degree n − 1.
            for (j, row) in out.iter_mut().enumerate().take(n) {
                for (k, ak) in a.iter().enumerate().take(j + 1) {
                    let w = binomial(j, k) / binomial(n - 1, k);
                    for (r, v) in row.iter_mut().zip(ak) {
                        *r += w * v;
                    }
                }
            }
        }
        PeakBound { d: self.d, n, beta }
    }
}

/// A chain agent's state: one [`AxisState`] per axis.
pub type ChainState = [AxisState; MAX_AXES];
/// A chain agent's input: one polynomial per axis.
pub type ChainSignal = [Poly; MAX_AXES];

impl Plant for ChainPlant {
    type State = ChainState;
    type Signal = ChainSignal;

    fn axes(&self) -> usize {
        self.d
    }
    fn inputs(&self) -> usize {
        self.d
    }
    fn has_velocity(&self) -> bool {
        self.chain.n >= 2
    }
    fn zero_signal(&self) -> ChainSignal {
        [Poly::zero(); MAX_AXES]
    }
    fn plan(&self, x: &ChainState, goal: &Goal, horizon: f64) -> ChainSignal {
        let mut u = [Poly::zero(); MAX_AXES];
        self.plan_into(x, goal, horizon, &mut u);
        u
    }
    #[inline]
    fn plan_into(&self, x: &ChainState, goal: &Goal, horizon: f64, u: &mut ChainSignal) {
        for ax in 0..MAX_AXES {
            if ax >= self.d {
                u[ax] = Poly::zero();
                continue;
            }
            let mut g = [0.0; MAX_ORDER];
            g[0] = goal.position[ax];
            if self.chain.n >= 2 {
                g[1] = goal.velocity[ax];
            }
            self.chain.plan_into(&x[ax], &g, horizon, &mut u[ax]);
        }
    }
    #[inline]
    fn applied(&self, u: &ChainSignal, f: &Factors) -> ChainSignal {
        let mut out = *u;
        for ax in 0..self.d {
            out[ax] = u[ax].scale(f[ax]);
        }
        out
    }
    #[inline]
    fn flow(&self, x: &ChainState, u: &ChainSignal, tau: f64) -> ChainState {
        if self.limit < f64::INFINITY {
            return self.clipped_flow(x, u, tau, &mut Spend::default());
        }
        let mut out = *x;
        for ax in 0..self.d {
            out[ax] = self.chain.flow(&x[ax], &u[ax], tau);
        }
        out
    }
    #[inline]
    fn advance(
        &self,
        x: &mut ChainState,
        plan: &mut ChainSignal,
        f: &Factors,
        coasting: bool,
        tau: f64,
        s: &mut Spend,
    ) {
        if self.limit < f64::INFINITY && !coasting {
            let u = self.applied(plan, f);
            *x = self.clipped_flow(x, &u, tau, s);
            *plan = self.shift(plan, tau);
            return;
        }
        // Per axis in place: the composed default copies every axis's
        // polynomials three times per event.
        for ax in 0..self.d {
            if coasting {
                x[ax] = self.chain.flow(&x[ax], &Poly::zero(), tau);
                continue;
            }
            let u = plan[ax].scale(f[ax]);
            let energy = match (self.chain.n, u.len()) {
                // The plan's own length: loops of constant trip count.
                (3, 3) => self.chain.advance_n::<3>(&mut x[ax], &u, tau),
                (2, 2) => self.chain.advance_n::<2>(&mut x[ax], &u, tau),
                _ => {
                    x[ax] = self.chain.flow(&x[ax], &u, tau);
                    u.integral_of_square(tau)
                }
            };
            s.energy += 0.5 * energy;
            s.peak = s.peak.max(u.max_abs_on(tau));
            plan[ax].shift_in_place(tau);
        }
    }
    #[inline]
    fn spend(&self, u: &ChainSignal, tau: f64, s: &mut Spend) {
        if self.limit < f64::INFINITY {
            self.clipped_flow(&[[0.0; MAX_ORDER]; MAX_AXES], u, tau, s);
            return;
        }
        for p in u.iter().take(self.d) {
            s.energy += 0.5 * p.integral_of_square(tau);
            s.peak = s.peak.max(p.max_abs_on(tau));
        }
    }
    #[inline]
    fn shift(&self, u: &ChainSignal, tau: f64) -> ChainSignal {
        let mut out = *u;
        for p in out.iter_mut().take(self.d) {
            p.shift_in_place(tau);
        }
        out
    }
    fn position(&self, x: &ChainState, axis: usize) -> f64 {
        x[axis][0]
    }
    fn velocity(&self, x: &ChainState, axis: usize) -> Option<f64> {
        (self.chain.n >= 2).then(|| x[axis][1])
    }
    fn input(&self, u: &ChainSignal, axis: usize, tau: f64) -> f64 {
        u[axis].eval(tau).clamp(-self.limit, self.limit)
    }
    fn kinematics(&self, x: &ChainState, u: &ChainSignal, axis: usize, tau: f64) -> [f64; 3] {
        let n = self.chain.n;
        let mut out = [0.0; 3];
        let mut du = u[axis];
        let raw = du.eval(tau);
        for (k, o) in out.iter_mut().enumerate() {
            if k < n {
                *o = x[axis][k];
            } else if raw.abs() > self.limit {
                // Clipped: the input is ±U, its derivatives 0.
                *o = if k == n { raw.clamp(-self.limit, self.limit) } else { 0.0 };
            } else {
                // Derivative k of the position is derivative k − n of u.
                *o = du.eval(tau);
                du = du.deriv();
            }
        }
        out
    }
    fn position_poly(&self, x: &ChainState, u: &ChainSignal, axis: usize) -> Option<Poly> {
        // Unclipped: the estimators continue the input polynomial (protocol.md "Actuator limits").
        Some(self.chain.position_poly(&x[axis], &u[axis]))
    }
    fn clips(&self, u: &ChainSignal, tau: f64) -> bool {
        self.limit < f64::INFINITY
            && u.iter().take(self.d).any(|p| p.max_abs_on(tau) > self.limit)
    }
    fn scan_bound(&self, x: &ChainState, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>> {
        Some(ScanBound::Chain(self.bound_of(x, goal), *grid))
    }
    fn plan_peak(&self, x: &ChainState, goal: &Goal, horizon: f64) -> f64 {
        let u = self.plan(x, goal, horizon);
        u.iter()
            .take(self.d)
            .map(|p| p.max_abs_on(horizon))
            .fold(0.0, f64::max)
    }
}

/// W(T)_{ij} = T^(q+1) / ((q+1)(n−1−i)!(n−1−j)!), q = (n−1−i)+(n−1−j).
fn gramian_entry(n: usize, i: usize, j: usize, t: f64) -> f64 {
    let a = n - 1 - i;
    let b = n - 1 - j;
    let q = a + b;
    t.powi(q as i32 + 1) / ((q + 1) as f64 * factorial(a) * factorial(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// Uniforms in [−1, 1) from the test LCG seeded with `seed`.
    fn signed_uniforms(seed: u64) -> impl FnMut() -> f64 {
        let mut u = crate::rng::test_uniforms(seed);
        move || u() * 2.0 - 1.0
    }

    fn state(v: &[f64]) -> AxisState {
        let mut s = [0.0; MAX_ORDER];
        s[..v.len()].copy_from_slice(v);
        s
    }

    /// Golden case, thesis eq. 2.30–2.31 (protocol.md "Agents"): n = 2, x0 = [5, 0], g = 0,
    /// T = 5: u(t) = 12t/25 − 6/5, p = 5 − 3t²/5 + 2t³/25,
    /// v = −6t/5 + 6t²/25, J* = 1.2, W(5) = [[125/3, 25/2], [25/2, 5]].
    #[test]
    fn thesis_golden_double_integrator() {
        let ch = Chain::new(2);
        let w = ch.gramian(5.0);
        assert!((w[(0, 0)] - 125.0 / 3.0).abs() < 1e-12);
        assert!((w[(0, 1)] - 12.5).abs() < 1e-12);
        assert!((w[(1, 1)] - 5.0).abs() < 1e-12);
        let x0 = state(&[5.0, 0.0]);
        let (u, j) = ch.plan(&x0, &state(&[0.0, 0.0]), 5.0);
        assert!((u.coeffs()[0] + 1.2).abs() < 1e-12);
        assert!((u.coeffs()[1] - 12.0 / 25.0).abs() < 1e-12);
        assert!((j - 1.2).abs() < 1e-12);
        assert!((0.5 * u.integral_of_square(5.0) - 1.2).abs() < 1e-12);
        for k in 0..=50 {
            let t = k as f64 * 0.1;
            let x = ch.flow(&x0, &u, t);
            let p = 5.0 - 3.0 * t * t / 5.0 + 2.0 * t.powi(3) / 25.0;
            let v = -6.0 * t / 5.0 + 6.0 * t * t / 25.0;
            assert!((x[0] - p).abs() < 1e-12, "p at {t}");
            assert!((x[1] - v).abs() < 1e-12, "v at {t}");
            assert!((ch.position_poly(&x0, &u).eval(t) - p).abs() < 1e-12);
        }
    }

    #[test]
    fn scaled_gramian_equals_direct_formula() {
        for n in 1..=4 {
            let ch = Chain::new(n);
            for &t in &[1e-3, 0.37, 1.0, 5.0, 60.0] {
                let w = ch.gramian(t);
                let s = DMatrix::from_fn(n, n, |i, j| {
                    if i == j {
                        t.powf(n as f64 - i as f64 - 0.5)
                    } else {
                        0.0
                    }
                });
                let scaled = &s * ch.gramian(1.0) * &s;
                let rel = (&scaled - &w).norm() / w.norm();
                assert!(rel < 1e-13, "n={n} T={t} rel={rel}");
                // And the precomputed inverse really inverts W(1).
                let w1inv = DMatrix::from_fn(n, n, |i, j| ch.w1_inv[i][j]);
                let id = &w1inv * ch.gramian(1.0);
                assert!((id - DMatrix::identity(n, n)).norm() < 1e-9);
            }
        }
    }

    /// Reference flow: e^{[A B; 0 0]}-style augmented system integrated by a
    /// truncated Taylor series of the matrix exponential on small substeps.
    fn reference_flow(n: usize, x: &AxisState, u: &Poly, tau: f64) -> Vec<f64> {
        // Augment the state with the input's derivatives: z = [x, u, u', u'', …].
        let m = u.len();
        let dim = n + m;
        let mut a = DMatrix::<f64>::zeros(dim, dim);
        for i in 0..dim - 1 {
            a[(i, i + 1)] = 1.0;
        }
        let mut z = DVector::<f64>::zeros(dim);
        for i in 0..n {
            z[i] = x[i];
        }
        for k in 0..m {
            z[n + k] = factorial(k) * u.coeffs()[k];
        }
        let steps = 64;
        let h = tau / steps as f64;
        let ah = &a * h;
        let mut e = DMatrix::<f64>::identity(dim, dim);
        let mut term = DMatrix::<f64>::identity(dim, dim);
        for k in 1..30 {
            term = &term * &ah / k as f64;
            e += &term;
        }
        for _ in 0..steps {
            z = &e * z;
        }
        (0..n).map(|i| z[i]).collect()
    }

    #[test]
    fn polynomial_flow_matches_matrix_exponential() {
        for n in 1..=4 {
            let ch = Chain::new(n);
            let x = state(&[1.5, -0.3, 0.2, 0.05][..n]);
            let u = Poly::new(&[0.4, -0.7, 0.25, -0.02][..n]);
            for &tau in &[0.0, 0.3, 1.7, 4.0] {
                let exact = ch.flow(&x, &u, tau);
                let reference = reference_flow(n, &x, &u, tau);
                for i in 0..n {
                    assert!(
                        (exact[i] - reference[i]).abs() < 1e-10 * (1.0 + reference[i].abs()),
                        "n={n} tau={tau} i={i}: {} vs {}",
                        exact[i],
                        reference[i]
                    );
                }
            }
        }
    }

    #[test]
    fn plan_reaches_goal_exactly_for_every_order() {
        for n in 1..=4 {
            let ch = Chain::new(n);
            let x = state(&[10.0, 0.5, -0.1, 0.01][..n]);
            let goal = state(&[2.0, 0.25, 0.0, 0.0][..n]);
            for &t in &[1e-3, 0.2, 7.0, 40.0] {
                let (u, j) = ch.plan(&x, &goal, t);
                let end = ch.flow(&x, &u, t);
                for i in 0..n {
                    // Component i of the state is of size |Δp|/T^i mid-manoeuvre.
                    let scale = (1.0 + goal[0].abs() + x[0].abs()) * t.powi(-(i as i32)).max(1.0);
                    assert!(
                        (end[i] - goal[i]).abs() < 1e-9 * scale,
                        "n={n} T={t} i={i} end={} goal={}",
                        end[i],
                        goal[i]
                    );
                }
                let measured = 0.5 * u.integral_of_square(t);
                assert!((measured - j).abs() < 1e-9 * (1.0 + j), "n={n} T={t}");
            }
        }
    }

    /// protocol.md "Actuator limits": the clipped input's exact piecewise flow, energy and
    /// saturated time equal a fine-step reference of the clipped system
    /// (RK4 at 2·10⁵ steps, trapezoidal energy, midpoint-counted
    /// saturation) for every order, one to three axes, and random cubic
    /// inputs that cross the limit.
    #[test]
    fn clipped_flow_equals_a_fine_step_reference() {
        let mut next = signed_uniforms(11);
        let mut clipped_cases = 0;
        for case in 0..24 {
            let n = 1 + case % 4;
            let d = 1 + case % 3;
            let tau = 1.0 + next().abs() * 2.0;
            let lim = 0.4 + 0.3 * next().abs();
            let plant = ChainPlant::new(n, d).limited(lim);
            let mut x = [[0.0; MAX_ORDER]; MAX_AXES];
            let mut u = [Poly::zero(); MAX_AXES];
            for ax in 0..d {
                for xi in x[ax].iter_mut().take(n) {
                    *xi = next();
                }
                let c: Vec<f64> = (0..n).map(|k| 1.5 * next() / tau.powi(k as i32)).collect();
                u[ax] = Poly::new(&c);
            }
            let mut state = x;
            let mut plan = u;
            let mut spend = Spend::default();
            plant.advance(&mut state, &mut plan, &[1.0; 4], false, tau, &mut spend);
            // The plan moved its origin; flow() from x agrees with advance.
            assert_eq!(plant.flow(&x, &u, tau), state);
            let clip = |ax: usize, t: f64| u[ax].eval(t).clamp(-lim, lim);
            let steps = 200_000;
            let h = tau / steps as f64;
            let (mut energy, mut saturated) = (0.0, 0.0);
            for ax in 0..d {
                let deriv = |z: &[f64; MAX_ORDER], t: f64| {
                    let mut dz = [0.0; MAX_ORDER];
                    dz[..n - 1].copy_from_slice(&z[1..n]);
                    dz[n - 1] = clip(ax, t);
                    dz
                };
                let mut z = x[ax];
                for k in 0..steps {
                    let t = k as f64 * h;
                    let add = |a: &[f64; MAX_ORDER], b: &[f64; MAX_ORDER], s: f64| {
                        std::array::from_fn::<f64, MAX_ORDER, _>(|i| a[i] + s * b[i])
                    };
                    let k1 = deriv(&z, t);
                    let k2 = deriv(&add(&z, &k1, h / 2.0), t + h / 2.0);
                    let k3 = deriv(&add(&z, &k2, h / 2.0), t + h / 2.0);
                    let k4 = deriv(&add(&z, &k3, h), t + h);
                    for i in 0..n {
                        z[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    }
                    let (a, b) = (clip(ax, t), clip(ax, t + h));
                    energy += 0.25 * h * (a * a + b * b);
                }
                for i in 0..n {
                    let err = (state[ax][i] - z[i]).abs();
                    assert!(err < 1e-9 * (1.0 + z[i].abs()), "case {case} n={n} ax={ax} i={i}: {err}");
                }
            }
            for k in 0..steps {
                let t = (k as f64 + 0.5) * h;
                if (0..d).any(|ax| u[ax].eval(t).abs() > lim) {
                    saturated += h;
                }
            }
            assert!((spend.energy - energy).abs() < 1e-8 * (1.0 + energy), "case {case}: energy {} vs {energy}", spend.energy);
            assert!((spend.saturated - saturated).abs() < 1e-4, "case {case}: saturated {} vs {saturated}", spend.saturated);
            assert!(spend.peak <= lim);
            let raw_peak = (0..d).map(|ax| u[ax].max_abs_on(tau)).fold(0.0, f64::max);
            if raw_peak > lim {
                assert_eq!(spend.peak, lim);
                assert!(spend.saturated > 0.0);
                clipped_cases += 1;
            }
        }
        assert!(clipped_cases >= 12, "only {clipped_cases} cases clip");
    }

    /// The peak bound holds: over random states, moving goals, orders and
    /// intervals of T, it is at least the plan's exact peak at 200 points
    /// of the interval; at a single T it is within 4× of the peak.
    #[test]
    fn peak_bound_bounds_the_plan_peak() {
        let mut next = signed_uniforms(5);
        for case in 0..400 {
            let n = 1 + case % 4;
            let d = 1 + case % 3;
            let plant = ChainPlant::new(n, d);
            let mut x = [[0.0; MAX_ORDER]; MAX_AXES];
            let mut goal = Goal::default();
            for (ax, xa) in x.iter_mut().enumerate().take(d) {
                for (i, xi) in xa.iter_mut().enumerate().take(n) {
                    *xi = 10.0 * next() / (i + 1) as f64;
                }
                goal.position[ax] = 5.0 * next();
                goal.velocity[ax] = next();
            }
            let b = plant.bound_of(&x, &goal);
            let ta = 0.05 + 30.0 * next().abs();
            let tb = ta * (1.0 + next().abs());
            let bound = b.over(ta, tb);
            for j in 0..=200 {
                let t = ta + (tb - ta) * j as f64 / 200.0;
                let mut g = goal;
                for ax in 0..d {
                    g.position[ax] += goal.velocity[ax] * t;
                }
                let peak = plant.plan_peak(&x, &g, t);
                assert!(peak <= bound * (1.0 + 1e-9), "case {case} n={n} T={t}: {peak} > {bound}");
                if j == 0 {
                    let tight = b.over(t, t);
                    assert!(tight <= 4.0 * peak + 1e-12, "case {case}: {tight} vs {peak}");
                }
            }
        }
    }
}
