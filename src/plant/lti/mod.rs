//! General linear time-invariant plants (SPEC §13): x' = A x + B u with one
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
use super::{Factors, Goal, MAX_AXES, MAX_INPUTS, Plant, Sign, Spend, Visit, halve};
use crate::poly::Poly;
use nalgebra::{DMatrix, SymmetricEigen};
use std::cell::RefCell;
use std::collections::HashMap;
use std::hash::BuildHasherDefault;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// Largest state dimension m.
pub const MAX_STATES: usize = 12;
/// Interior sample points per segment for the sampled peak input.
pub const SAMPLES: usize = 32;
/// Smallest reciprocal condition number of the scaled Gramian accepted at
/// validation (SPEC §13).
pub const RCOND_MIN: f64 = 1e-12;
/// Bytes the horizon and peak-row caches of a thread may hold (both
/// generations each): the
/// T_feas scan of actuator limits (SPEC §14) visits every horizon of its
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
/// optional actuator limit |u_c| ≤ U per input component (SPEC §14).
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

/// A dense row-major matrix, for the allocation-free hot path.
#[derive(Debug, Clone)]
struct Dense {
    rows: usize,
    cols: usize,
    v: Vec<f64>,
}

impl Dense {
    fn from(m: &DMatrix<f64>) -> Dense {
        let (rows, cols) = m.shape();
        Dense {
            rows,
            cols,
            v: (0..rows * cols).map(|i| m[(i / cols, i % cols)]).collect(),
        }
    }
    fn from_sq(m: &Sq) -> Dense {
        let n = m.order();
        Dense {
            rows: n,
            cols: n,
            v: (0..n * n).map(|i| m.get(i / n, i % n)).collect(),
        }
    }
    /// out = self · x (the first `cols` entries of x, `rows` of out).
    #[inline]
    fn mul(&self, x: &[f64; MAX_STATES]) -> [f64; MAX_STATES] {
        let mut out = [0.0; MAX_STATES];
        for (o, row) in out.iter_mut().zip(self.v.chunks_exact(self.cols)) {
            *o = row.iter().zip(x).map(|(a, b)| a * b).sum();
        }
        out
    }
    /// out += c · self · x.
    #[inline]
    fn mul_add(&self, x: &[f64; MAX_STATES], c: f64, out: &mut [f64; MAX_STATES]) {
        for (o, row) in out.iter_mut().zip(self.v.chunks_exact(self.cols)) {
            *o += c * row.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
        }
    }
    /// selfᵀ · x (square matrices).
    #[inline]
    fn mul_t(&self, x: &[f64; MAX_STATES]) -> [f64; MAX_STATES] {
        let mut out = [0.0; MAX_STATES];
        for (row, xi) in self.v.chunks_exact(self.cols).zip(x) {
            for (o, a) in out.iter_mut().zip(row) {
                *o += a * xi;
            }
        }
        out
    }
    /// xᵀ · self · x.
    #[inline]
    fn quad(&self, x: &[f64; MAX_STATES]) -> f64 {
        self.mul(x).iter().zip(x).take(self.rows).map(|(a, b)| a * b).sum()
    }
}

/// The matrices of one segment length τ.
#[derive(Debug)]
struct Step {
    /// e^{Aτ}.
    phi: Dense,
    /// W_k(τ) = ∫₀^τ e^{Aσ} b_k b_kᵀ e^{Aᵀσ} dσ per input column.
    w: Vec<Dense>,
    /// b_cᵀ e^{Aᵀ(τ − s_j)} at the peak's sample points s_j = jτ/(SAMPLES+1),
    /// j = 0…SAMPLES+1, so u_c(s_j) = f_c·row·μ(τ); built on first use
    /// (flows for estimators never need it).
    peak: std::cell::OnceCell<PeakRows>,
    /// τ.
    tau: f64,
}

/// Points of the sampled peak per segment (both ends and the interior).
const POINTS: usize = SAMPLES + 2;

/// The rows b_cᵀ e^{Aᵀ(τ − s_j)} of a step's peak samples, stored by
/// (input c, state i) with the samples j contiguous, so that evaluating
/// every sample is a few vector sweeps.
#[derive(Debug)]
struct PeakRows {
    m: usize,
    /// Entry (c, i) at c·m + i: the samples j of b_cᵀ e^{Aᵀ(τ − s_j)} e_i.
    v: Vec<[f64; POINTS]>,
}

impl PeakRows {
    /// u_c(s_j) = f_c Σ_i (c, i, j) μ_i at every sample j (the sum in index
    /// order, as a row's dot product).
    #[inline]
    fn input(&self, c: usize, mu: &LtiState, fc: f64) -> [f64; POINTS] {
        let mut o = [0.0; POINTS];
        let m = self.m;
        for (col, w) in self.v[c * m..(c + 1) * m].iter().zip(mu) {
            for (x, r) in o.iter_mut().zip(col) {
                *x += r * w;
            }
        }
        for x in o.iter_mut() {
            *x *= fc;
        }
        o
    }
}

/// The factorised Gramian of one horizon T.
#[derive(Debug)]
struct Horizon {
    /// e^{AT}.
    phi: Dense,
    /// 1/√W_ii.
    dinv: [f64; MAX_STATES],
    /// Lower Cholesky factor L of D⁻¹ W D⁻¹, row-major (None: not
    /// positive definite).
    chol: Option<Dense>,
}

/// A map of one cache generation.
type Map<T> = HashMap<(u64, u64), Rc<T>, BuildHasherDefault<KeyHasher>>;

/// A per-thread cache keyed by (plant id, bits of a time), in two
/// generations (young, old): see [`cached`].
type Cache<T> = RefCell<(Map<T>, Map<T>)>;

/// The caches' hasher: their keys are two integers, and the default
/// SipHash was a tenth of a limited run's profile (a scan looks up about
/// 1 500 horizons a round). Nothing reaches an output through the maps'
/// order.
#[derive(Default)]
struct KeyHasher(u64);

impl std::hash::Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        // A final mix (SplitMix64's): a product alone carries low input
        // bits upward only, and times such as 0.5 or 2.0 have all-zero low
        // bits, which the map's bucket index would then share.
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.write_u64(u64::from(*b));
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

thread_local! {
    static STEPS: Cache<Step> = RefCell::new(Default::default());
    static FREE: Cache<Dense> = RefCell::new(Default::default());
    static HORIZONS: Cache<Horizon> = RefCell::new(Default::default());
    static PEAKS: Cache<PeakRows> = RefCell::new(Default::default());
}

fn cached<T>(
    map: &'static std::thread::LocalKey<Cache<T>>,
    key: (u64, u64),
    limit: usize,
    make: impl FnOnce() -> T,
) -> Rc<T> {
    // Two generations: a hit in the old one moves the entry to the young
    // one, and when the young one holds half the limit it becomes the old
    // one (the former old one is dropped). What recurs — the T_feas scan's
    // grid horizons in every run, a held-input estimator's horizons within
    // a run — stays; what does not (replans' horizons, bisection
    // midpoints) ages out. Emptying a full cache recomputed the scan's
    // every Gramian in every run; keeping a full one froze out the
    // horizons a run reuses.
    let found = map.with(|m| {
        let mut m = m.borrow_mut();
        let (young, old) = &mut *m;
        if let Some(v) = young.get(&key) {
            return Some(v.clone());
        }
        let v = old.remove(&key)?;
        young.insert(key, v.clone());
        Some(v)
    });
    if let Some(v) = found {
        return v;
    }
    let v = Rc::new(make());
    map.with(|m| {
        let mut m = m.borrow_mut();
        let (young, old) = &mut *m;
        if young.len() >= (limit / 2).max(1) {
            *old = std::mem::take(young);
        }
        young.insert(key, v.clone());
    });
    v
}

/// e^M by `plant::expm` (a matrix of NaN when M is not finite).
fn expm(m: &DMatrix<f64>) -> DMatrix<f64> {
    let n = m.nrows();
    if n > expm::N || m.ncols() != n {
        // Never reached (orders are at most 2·MAX_STATES): nalgebra's.
        return if m.iter().all(|v| v.is_finite()) {
            m.exp()
        } else {
            DMatrix::from_element(n, m.ncols(), f64::NAN)
        };
    }
    let mut s = Sq::zeros(n);
    for i in 0..n {
        for j in 0..n {
            s.set(i, j, m[(i, j)]);
        }
    }
    to_dmatrix(&expm::expm(&s))
}

fn to_dmatrix(s: &Sq) -> DMatrix<f64> {
    DMatrix::from_fn(s.order(), s.order(), |i, j| s.get(i, j))
}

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
    /// other component 0 (SPEC §13's initial state).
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

    /// The goal state x_g of SPEC §13.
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

    /// The peak's sample rows over a whole plan of horizon T, for the
    /// T_feas scan: cached apart from [`Self::step`], whose per-column
    /// Gramians (for the energy) the scan does not need.
    fn plan_peak_rows(&self, horizon: f64) -> Rc<PeakRows> {
        cached(&PEAKS, (self.inner.id, horizon.to_bits()), self.cache_limit(), || {
            self.make_peak_rows(horizon)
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

impl LtiPlant {
    /// The exact flow under the unclipped input (the estimators continue
    /// it, SPEC §14).
    fn flow_unclipped(&self, x: &LtiState, u: &LtiSignal, tau: f64) -> LtiState {
        if !(tau > 0.0) {
            return *x;
        }
        if u.is_zero() {
            return self.free(tau).mul(x);
        }
        let mu = self.mu_at(u, tau);
        self.flow_with(&self.step(tau), x, &mu, &u.f[..self.inner.k])
    }

    /// ∫₀^h e^{As} b_c ds: the state a constant unit input on column `c`
    /// adds over h (the top-right block of e^{[A b_c; 0 0]h}).
    fn held_column(&self, c: usize, h: f64) -> LtiState {
        let p = &self.inner;
        let m = p.m;
        let mut aug = DMatrix::zeros(m + 1, m + 1);
        aug.view_mut((0, 0), (m, m)).copy_from(&(&p.a * h));
        for i in 0..m {
            aug[(i, m)] = p.b[(i, c)] * h;
        }
        let e = expm(&aug);
        let mut out = [0.0; MAX_STATES];
        for (i, o) in out.iter_mut().enumerate().take(m) {
            *o = e[(i, m)];
        }
        out
    }

    /// SPEC §14 for LTI plants: the state after `tau` under clip(u, ±U)
    /// (`u` the applied signal), adding its energy, peak and saturated time
    /// to `spend`. Breakpoints are bracketed on the peak's grid (both ends
    /// and SAMPLES interior points) and refined by bisection to 10⁻¹²·τ;
    /// between breakpoints the unclipped columns flow exactly through
    /// their Gramians and the clipped ones add ±U ∫e^{As}b_c ds.
    fn clipped(&self, x: &LtiState, u: &LtiSignal, tau: f64, spend: &mut Spend) -> LtiState {
        let p = &self.inner;
        let k = p.k;
        let lim = self.limit;
        let f = &u.f[..k];
        let s = self.step(tau);
        let mu_end = self.mu_at(u, tau);
        let rows = self.peak_rows(&s);
        let mut samples = [[0.0; POINTS]; MAX_INPUTS];
        for (c, out) in samples.iter_mut().enumerate().take(k) {
            *out = rows.input(c, &mu_end, f[c]);
        }
        let grid = |j: usize, c: usize| samples[c][j];
        let n = POINTS;
        let over = (0..n).any(|j| (0..k).any(|c| grid(j, c).abs() > lim));
        if !over {
            self.spend_with(&s, u, &mu_end, spend);
            return self.flow_with(&s, x, &mu_end, f);
        }
        // Component c's input at local time t (exact).
        let at = |c: usize, t: f64| self.inputs_at(&self.mu_at(u, t), f)[c];
        let h = tau / (SAMPLES + 1) as f64;
        let mut breaks = vec![0.0];
        for c in 0..k {
            for j in 0..n - 1 {
                let (a, b) = (grid(j, c).abs() - lim, grid(j + 1, c).abs() - lim);
                if (a > 0.0) == (b > 0.0) {
                    continue;
                }
                let (mut lo, mut hi) = (j as f64 * h, (j + 1) as f64 * h);
                let lo_over = a > 0.0;
                while hi - lo > 1e-12 * tau {
                    let mid = 0.5 * (lo + hi);
                    if !(mid > lo && mid < hi) {
                        break;
                    }
                    if (at(c, mid).abs() > lim) == lo_over {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                breaks.push(0.5 * (lo + hi));
            }
        }
        breaks.push(tau);
        breaks.sort_unstable_by(f64::total_cmp);
        let mut xa = *x;
        for w in breaks.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = b - a;
            if !(len > 0.0) {
                continue;
            }
            let mid = self.inputs_at(&self.mu_at(u, 0.5 * (a + b)), f);
            let piece = self.step(len);
            let mu_b = self.mu_at(u, b);
            let mut nx = piece.phi.mul(&xa);
            let mut any = false;
            for c in 0..k {
                if mid[c].abs() > lim {
                    any = true;
                    let held = self.held_column(c, len);
                    let v = lim.copysign(mid[c]);
                    for (o, g) in nx.iter_mut().zip(&held).take(p.m) {
                        *o += v * g;
                    }
                    spend.energy += 0.5 * lim * lim * len;
                } else if f[c] != 0.0 {
                    piece.w[c].mul_add(&mu_b, f[c], &mut nx);
                    spend.energy += 0.5 * f[c] * f[c] * piece.w[c].quad(&mu_b);
                }
            }
            if any {
                spend.saturated += len;
            }
            xa = nx;
        }
        // Some grid value exceeds U: the clipped input reaches it.
        spend.peak = spend.peak.max(lim);
        xa
    }
}

impl Plant for LtiPlant {
    type State = LtiState;
    type Signal = LtiSignal;

    fn axes(&self) -> usize {
        self.inner.d
    }
    fn inputs(&self) -> usize {
        self.inner.k
    }
    fn has_velocity(&self) -> bool {
        self.inner.velocity.is_some()
    }
    fn zero_signal(&self) -> LtiSignal {
        LtiSignal::default()
    }
    fn plan(&self, x: &LtiState, goal: &Goal, horizon: f64) -> LtiSignal {
        let m = self.inner.m;
        let h = self.horizon(horizon);
        let failed = LtiSignal {
            failed: true,
            ..LtiSignal::default()
        };
        let Some(l) = &h.chol else {
            return failed;
        };
        // λ = D⁻¹ (L Lᵀ)⁻¹ D⁻¹ (x_g − e^{AT} x), by two triangular solves.
        let free = h.phi.mul(x);
        let g = self.goal_state(goal);
        let mut y = [0.0; MAX_STATES];
        for i in 0..m {
            let row = &l.v[i * m..i * m + m];
            let s: f64 = (0..i).map(|j| row[j] * y[j]).sum();
            y[i] = ((g[i] - free[i]) * h.dinv[i] - s) / row[i];
        }
        let mut lambda = [0.0; MAX_STATES];
        for i in (0..m).rev() {
            let s: f64 = (i + 1..m).map(|j| l.v[j * m + i] * lambda[j]).sum();
            lambda[i] = (y[i] - s) / l.v[i * m + i];
        }
        for (l, d) in lambda.iter_mut().zip(&h.dinv) {
            *l *= d;
        }
        if lambda.iter().any(|v| !v.is_finite()) {
            return failed;
        }
        let mut f = [0.0; MAX_INPUTS];
        f[..self.inner.k].fill(1.0);
        LtiSignal {
            lambda,
            togo: horizon,
            f,
            failed: false,
        }
    }
    fn failed(&self, u: &LtiSignal) -> bool {
        u.failed
    }
    fn applied(&self, u: &LtiSignal, factors: &Factors) -> LtiSignal {
        let mut out = *u;
        for (o, f) in out.f.iter_mut().zip(factors).take(self.inner.k) {
            *o *= f;
        }
        out
    }
    fn flow(&self, x: &LtiState, u: &LtiSignal, tau: f64) -> LtiState {
        if self.limit < f64::INFINITY && tau > 0.0 && !u.is_zero() {
            return self.clipped(x, u, tau, &mut Spend::default());
        }
        self.flow_unclipped(x, u, tau)
    }
    fn spend(&self, u: &LtiSignal, tau: f64, spend: &mut Spend) {
        if tau > 0.0 && !u.is_zero() {
            if self.limit < f64::INFINITY {
                self.clipped(&[0.0; MAX_STATES], u, tau, spend);
                return;
            }
            let mu = self.mu_at(u, tau);
            self.spend_with(&self.step(tau), u, &mu, spend);
        }
    }
    fn plan_peak(&self, x: &LtiState, goal: &Goal, horizon: f64) -> f64 {
        // The unconstrained plan's sampled peak (never clipped).
        let u = self.plan(x, goal, horizon);
        if u.failed {
            return f64::INFINITY;
        }
        if u.is_zero() {
            return 0.0;
        }
        // The peak of spend_with, without its energy.
        let mu = self.mu_at(&u, horizon);
        let rows = self.plan_peak_rows(horizon);
        let mut peak: f64 = 0.0;
        for (c, fc) in u.f[..self.inner.k].iter().enumerate() {
            for v in rows.input(c, &mu, *fc) {
                peak = peak.max(v.abs());
            }
        }
        peak
    }
    fn advance(
        &self,
        x: &mut LtiState,
        plan: &mut LtiSignal,
        factors: &Factors,
        coasting: bool,
        tau: f64,
        spend: &mut Spend,
    ) {
        if coasting || plan.lambda.iter().all(|m| *m == 0.0) {
            *x = self.free(tau).mul(x);
            plan.togo -= tau;
            return;
        }
        let u = self.applied(plan, factors);
        if self.limit < f64::INFINITY {
            *x = self.clipped(x, &u, tau, spend);
            plan.togo -= tau;
            return;
        }
        // One lookup of each cache for the flow and the spend.
        let s = self.step(tau);
        let mu = self.mu_at(&u, tau);
        self.spend_with(&s, &u, &mu, spend);
        *x = self.flow_with(&s, x, &mu, &u.f[..self.inner.k]);
        plan.togo -= tau;
    }
    fn shift(&self, u: &LtiSignal, tau: f64) -> LtiSignal {
        LtiSignal {
            togo: u.togo - tau,
            ..*u
        }
    }
    fn position(&self, x: &LtiState, axis: usize) -> f64 {
        x[self.inner.position[axis.min(MAX_AXES - 1)]]
    }
    fn velocity(&self, x: &LtiState, axis: usize) -> Option<f64> {
        self.inner
            .velocity
            .map(|v| x[v[axis.min(MAX_AXES - 1)]])
    }
    fn input(&self, u: &LtiSignal, axis: usize, tau: f64) -> f64 {
        // Input component `axis` (0 beyond the input's width).
        if axis >= self.inner.k || u.is_zero() {
            return 0.0;
        }
        let v = self.inputs_at(&self.mu_at(u, tau), &u.f[..self.inner.k])[axis];
        v.clamp(-self.limit, self.limit)
    }
    fn kinematics(&self, x: &LtiState, u: &LtiSignal, axis: usize, tau: f64) -> [f64; 3] {
        let p = &self.inner;
        let f = &u.f[..p.k];
        let mu = if u.is_zero() {
            [0.0; MAX_STATES]
        } else {
            self.mu_at(u, tau)
        };
        let i = p.position[axis.min(MAX_AXES - 1)];
        // ẋ = Ax + B clip(FBᵀμ), ẍ = Aẋ + B d/dt clip(FBᵀμ), where
        // d/dt FBᵀμ = FBᵀ(−Aᵀμ) and a clipped component's derivative is 0.
        let mut mudot = [0.0; MAX_STATES];
        for (j, o) in mudot.iter_mut().enumerate().take(p.m) {
            *o = -(0..p.m).map(|r| p.a[(r, j)] * mu[r]).sum::<f64>();
        }
        let mut uu = self.inputs_at(&mu, f);
        let mut du = self.inputs_at(&mudot, f);
        for (c, d) in uu.iter_mut().zip(du.iter_mut()).take(p.k) {
            if c.abs() > self.limit {
                *c = c.clamp(-self.limit, self.limit);
                *d = 0.0;
            }
        }
        let lin = |z: &LtiState, v: &[f64; MAX_INPUTS], i: usize| {
            (0..p.m).map(|j| p.a[(i, j)] * z[j]).sum::<f64>()
                + (0..p.k).map(|c| p.b[(i, c)] * v[c]).sum::<f64>()
        };
        let mut xdot = [0.0; MAX_STATES];
        for (r, o) in xdot.iter_mut().enumerate().take(p.m) {
            *o = lin(x, &uu, r);
        }
        [x[i], xdot[i], lin(&xdot, &du, i)]
    }
    fn position_poly(&self, _x: &LtiState, _u: &LtiSignal, _axis: usize) -> Option<Poly> {
        None
    }
    fn position_rate(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        tau: f64,
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        let f = &u.f[..self.inner.k];
        if u.is_zero() {
            return self.position_rate_at(&self.flow_unclipped(x, u, tau), &[0.0; MAX_STATES], f);
        }
        // μ(τ) once, for the flow and the rate (`flow` would compute it too).
        let mu = self.mu_at(u, tau);
        let xt = if tau > 0.0 {
            self.flow_with(&self.step(tau), x, &mu, f)
        } else {
            *x
        };
        self.position_rate_at(&xt, &mu, f)
    }
    fn bisect_path(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)> {
        // μ is kept at both ends and the midpoint's is moved back from the
        // upper end by e^{Aᵀ·width} (the stable direction, and a cached
        // exponential: every width is the last one halved).
        let f = &u.f[..self.inner.k];
        let zero = u.is_zero();
        let mu = |tau: f64| {
            if zero {
                [0.0; MAX_STATES]
            } else {
                self.mu_at(u, tau)
            }
        };
        let mut xl = self.flow_unclipped(x, u, lo);
        let mut mul = mu(lo);
        let mut muh = mu(hi);
        let (p, r) = self.position_rate_at(&xl, &mul, f);
        if !(sign(lo, &p, &r) <= 0.0) {
            return None;
        }
        let xh = self.flow_unclipped(&xl, &LtiSignal { togo: u.togo - lo, ..*u }, hi - lo);
        let (p, r) = self.position_rate_at(&xh, &muh, f);
        if !(sign(hi, &p, &r) >= 0.0) {
            return None;
        }
        Some(halve(lo, hi, eps, |lo, width| {
            let mid = lo + width;
            let mum = if zero {
                mul
            } else {
                self.free(width).mul_t(&muh)
            };
            let xm = self.flow_with(&self.step(width), &xl, &mum, f);
            let (p, r) = self.position_rate_at(&xm, &mum, f);
            let below = sign(mid, &p, &r) < 0.0;
            if below {
                xl = xm;
                mul = mum;
            } else {
                muh = mum;
            }
            below
        }))
    }
    fn sample_path(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    ) {
        if last < first {
            return;
        }
        let f = &u.f[..self.inner.k];
        let t0 = first as f64 * h;
        let x0 = self.flow_unclipped(x, u, t0);
        let step = self.step(h);
        // μ at every grid point, from the last one back with e^{Aᵀh}
        // (the stable direction: the costate is anchored at the plan's end).
        let n = last - first;
        let mut mus = vec![[0.0; MAX_STATES]; n + 1];
        if !u.is_zero() {
            let back = self.free(h);
            mus[n] = self.mu_at(u, last as f64 * h);
            for i in (0..n).rev() {
                mus[i] = back.mul_t(&mus[i + 1]);
            }
        }
        let mut xv = x0;
        for (i, mu) in mus.iter().enumerate() {
            if i > 0 {
                xv = self.flow_with(&step, &xv, mu, f);
            }
            let (p, r) = self.position_rate_at(&xv, mu, f);
            if !visit(first + i, &p, &r) {
                return;
            }
        }
    }
}
