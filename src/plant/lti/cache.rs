//! What the LTI plant caches per thread, keyed by (plant, bits of a time):
//! the matrices of a segment length, the factorised Gramian of a horizon,
//! the peak-sample rows, the free flow; and the two-generation cache itself.

use super::*;

/// The matrices of one segment length τ.
#[derive(Debug)]
pub(super) struct Step {
    /// e^{Aτ}.
    pub(super) phi: Dense,
    /// W_k(τ) = ∫₀^τ e^{Aσ} b_k b_kᵀ e^{Aᵀσ} dσ per input column.
    pub(super) w: Vec<Dense>,
    /// b_cᵀ e^{Aᵀ(τ − s_j)} at the peak's sample points s_j = jτ/(SAMPLES+1),
    /// j = 0…SAMPLES+1, so u_c(s_j) = f_c·row·μ(τ); built on first use
    /// (flows for estimators never need it).
    pub(super) peak: std::cell::OnceCell<PeakRows>,
    /// τ.
    pub(super) tau: f64,
}

/// Points of the sampled peak per segment (both ends and the interior).
pub(super) const POINTS: usize = SAMPLES + 2;

/// The rows b_cᵀ e^{Aᵀ(τ − s_j)} of a step's peak samples, stored by
/// (input c, state i) with the samples j contiguous, so that evaluating
/// every sample is a few vector sweeps.
#[derive(Debug)]
pub(super) struct PeakRows {
    pub(super) m: usize,
    /// Entry (c, i) at c·m + i: the samples j of b_cᵀ e^{Aᵀ(τ − s_j)} e_i.
    pub(super) v: Vec<[f64; POINTS]>,
}

impl PeakRows {
    /// u_c(s_j) = f_c Σ_i (c, i, j) μ_i at every sample j (the sum in index
    /// order, as a row's dot product).
    #[inline]
    pub(super) fn input(&self, c: usize, mu: &LtiState, fc: f64) -> [f64; POINTS] {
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
pub(super) struct Horizon {
    /// e^{AT}.
    pub(super) phi: Dense,
    /// 1/√W_ii.
    pub(super) dinv: [f64; MAX_STATES],
    /// Lower Cholesky factor L of D⁻¹ W D⁻¹, row-major (None: not
    /// positive definite).
    pub(super) chol: Option<Dense>,
}

impl Horizon {
    /// W(T)⁻¹ r = D⁻¹ (L Lᵀ)⁻¹ D⁻¹ r by two triangular solves (the
    /// first `m` entries; never an explicit inverse), given the factor `l`
    /// of [`Horizon::chol`].
    #[inline]
    pub(super) fn solve(&self, l: &Dense, m: usize, r: &[f64]) -> [f64; MAX_STATES] {
        let mut y = [0.0; MAX_STATES];
        for i in 0..m {
            let row = &l.v[i * m..i * m + m];
            let s: f64 = (0..i).map(|j| row[j] * y[j]).sum();
            y[i] = (r[i] * self.dinv[i] - s) / row[i];
        }
        let mut out = [0.0; MAX_STATES];
        for i in (0..m).rev() {
            let s: f64 = (i + 1..m).map(|j| l.v[j * m + i] * out[j]).sum();
            out[i] = (y[i] - s) / l.v[i * m + i];
        }
        for (o, d) in out.iter_mut().zip(&self.dinv) {
            *o *= d;
        }
        out
    }
}

/// A map of one cache generation.
pub(super) type Map<T, K> = HashMap<K, Rc<T>, BuildHasherDefault<KeyHasher>>;

/// A per-thread cache keyed by (plant id, bits of a time), in two
/// generations (young, old): see [`cached`].
pub(super) type Cache<T, K = (u64, u64)> = RefCell<(Map<T, K>, Map<T, K>)>;

/// The caches' hasher: their keys are two integers, and the default
/// SipHash was a tenth of a limited run's profile (a scan looks up about
/// 1 500 horizons a round). Nothing reaches an output through the maps'
/// order.
#[derive(Default)]
pub(super) struct KeyHasher(u64);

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
    pub(super) static STEPS: Cache<Step> = RefCell::new(Default::default());
    pub(super) static FREE: Cache<Dense> = RefCell::new(Default::default());
    pub(super) static HORIZONS: Cache<Horizon> = RefCell::new(Default::default());
    pub(super) static SCAN_ROWS: Cache<Vec<f64>> = RefCell::new(Default::default());
}

pub(super) fn cached<T, K: std::hash::Hash + Eq + Copy>(
    map: &'static std::thread::LocalKey<Cache<T, K>>,
    key: K,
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
