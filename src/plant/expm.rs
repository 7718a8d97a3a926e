//! The matrix exponential of small dense matrices (order ≤ [`N`]) on the
//! stack: scaling and squaring with the diagonal [7/7] Padé approximant
//! (Higham 2005; after scaling ‖X‖₁ ≤ ½, well inside the degree-7 bound
//! θ₇ ≈ 0.95 for a backward error below the unit roundoff). The LTI plant's
//! Van Loan blocks (order 2m), free flows and peak rows go through it: a
//! fixed degree needs no norm estimates and no allocation, where a general
//! exponential spent most of an LTI run choosing its degree.

/// Largest order: the Van Loan block of the largest LTI plant, 2·12
/// (`lti.rs` checks it against its `MAX_STATES` at compile time).
pub const N: usize = 24;

/// A square matrix of order ≤ [`N`], row-major. Its buffer comes from and
/// returns to a per-thread pool: the exponential of a Van Loan block is a
/// dozen products, and the allocator (a Van Loan block of a 6-state plant
/// is above glibc's per-thread cache size) was a quarter of an LTI run
/// under actuator limits.
pub struct Sq {
    n: usize,
    v: Vec<f64>,
}

/// Most buffers the pool keeps per thread (an exponential holds ~10 live).
const POOLED: usize = 32;

thread_local! {
    static POOL: std::cell::RefCell<Vec<Vec<f64>>> = const { std::cell::RefCell::new(Vec::new()) };
}

impl Drop for Sq {
    fn drop(&mut self) {
        let v = std::mem::take(&mut self.v);
        // During thread teardown the pool may be gone: the buffer is freed.
        let _ = POOL.try_with(|p| {
            if let Ok(mut p) = p.try_borrow_mut()
                && p.len() < POOLED
            {
                p.push(v);
            }
        });
    }
}

impl Clone for Sq {
    fn clone(&self) -> Sq {
        let mut c = Sq::zeros(self.n);
        c.v.copy_from_slice(&self.v);
        c
    }
}

impl Sq {
    /// The n×n zero matrix (n ≤ [`N`]; larger is clamped).
    pub fn zeros(n: usize) -> Sq {
        let n = n.min(N);
        let mut v = POOL
            .try_with(|p| p.try_borrow_mut().ok().and_then(|mut p| p.pop()))
            .ok()
            .flatten()
            .unwrap_or_default();
        v.clear();
        v.resize(n * n, 0.0);
        Sq { n, v }
    }

    /// Entry (i, j).
    #[inline]
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.v[i * self.n + j]
    }

    /// Sets entry (i, j).
    #[inline]
    pub fn set(&mut self, i: usize, j: usize, x: f64) {
        self.v[i * self.n + j] = x;
    }

    /// The n×n identity.
    pub fn identity(n: usize) -> Sq {
        Sq::combine(&[(0.0, &Sq::zeros(n))], 1.0)
    }

    /// Order.
    pub fn order(&self) -> usize {
        self.n
    }

    /// The r×r block at (i0, j0).
    pub fn block(&self, i0: usize, j0: usize, r: usize) -> Sq {
        let mut b = Sq::zeros(r);
        for i in 0..r {
            for j in 0..r {
                b.v[i * r + j] = self.get(i0 + i, j0 + j);
            }
        }
        b
    }

    /// self + o.
    pub fn add(&self, o: &Sq) -> Sq {
        Sq::combine(&[(1.0, self), (1.0, o)], 0.0)
    }

    /// self · oᵀ.
    pub fn mul_t(&self, o: &Sq) -> Sq {
        let n = self.n;
        let mut c = Sq::zeros(n);
        for (ci, ai) in c.v.chunks_exact_mut(n).zip(self.v.chunks_exact(n)) {
            for (x, bj) in ci.iter_mut().zip(o.v.chunks_exact(n)) {
                *x = ai.iter().zip(bj).map(|(a, b)| a * b).sum();
            }
        }
        c
    }

    fn row(&self, i: usize) -> &[f64] {
        &self.v[i * self.n..(i + 1) * self.n]
    }

    /// self · o.
    pub fn mul(&self, o: &Sq) -> Sq {
        let n = self.n;
        let mut c = Sq::zeros(n);
        for (ci, ai) in c.v.chunks_exact_mut(n).zip(self.v.chunks_exact(n)) {
            for (k, &a) in ai.iter().enumerate() {
                if a != 0.0 {
                    for (x, b) in ci.iter_mut().zip(o.row(k)) {
                        *x += a * b;
                    }
                }
            }
        }
        c
    }

    /// Σ_t c_t·M_t + d·I (same order).
    fn combine(terms: &[(f64, &Sq)], d: f64) -> Sq {
        let n = terms[0].1.n;
        let mut out = Sq::zeros(n);
        for (c, m) in terms {
            for (o, x) in out.v.iter_mut().zip(&m.v) {
                *o += c * x;
            }
        }
        for i in 0..n {
            out.v[i * n + i] += d;
        }
        out
    }

    /// ‖self‖₁ (largest column sum of absolute values).
    fn norm1(&self) -> f64 {
        let n = self.n;
        (0..n)
            .map(|j| (0..n).map(|i| self.v[i * n + j].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// Solves self · X = rhs by LU with partial pivoting (NaN when
    /// singular).
    fn solve(mut self, mut rhs: Sq) -> Sq {
        let n = self.n;
        for col in 0..n {
            let p = (col..n)
                .max_by(|&a, &b| self.get(a, col).abs().total_cmp(&self.get(b, col).abs()))
                .unwrap_or(col);
            if !(self.get(p, col) != 0.0) {
                return Sq::filled(n, f64::NAN);
            }
            if p != col {
                for j in 0..n {
                    self.v.swap(col * n + j, p * n + j);
                    rhs.v.swap(col * n + j, p * n + j);
                }
            }
            let d = self.get(col, col);
            for r in col + 1..n {
                let l = self.get(r, col) / d;
                if l != 0.0 {
                    let (top, bottom) = self.v.split_at_mut(r * n);
                    for (x, y) in bottom[col..n]
                        .iter_mut()
                        .zip(&top[col * n + col..col * n + n])
                    {
                        *x -= l * y;
                    }
                    let (top, bottom) = rhs.v.split_at_mut(r * n);
                    for (x, y) in bottom[..n].iter_mut().zip(&top[col * n..col * n + n]) {
                        *x -= l * y;
                    }
                }
            }
        }
        for col in (0..n).rev() {
            let d = self.get(col, col);
            for x in &mut rhs.v[col * n..col * n + n] {
                *x /= d;
            }
            let (top, bottom) = rhs.v.split_at_mut(col * n);
            for r in 0..col {
                let l = self.v[r * n + col];
                if l != 0.0 {
                    for (x, y) in top[r * n..r * n + n].iter_mut().zip(&bottom[..n]) {
                        *x -= l * y;
                    }
                }
            }
        }
        rhs
    }

    fn filled(n: usize, x: f64) -> Sq {
        let mut s = Sq::zeros(n);
        s.v.fill(x);
        s
    }
}

/// Padé [7/7] coefficients b₀…b₇.
const B: [f64; 8] = [
    17_297_280.0,
    8_648_640.0,
    1_995_840.0,
    277_200.0,
    25_200.0,
    1_512.0,
    56.0,
    1.0,
];

/// e^M by scaling and squaring with the [7/7] Padé approximant; a matrix of
/// NaN when M is not finite.
pub fn expm(m: &Sq) -> Sq {
    let n = m.n;
    if !m.v.iter().all(|x| x.is_finite()) {
        return Sq::filled(n, f64::NAN);
    }
    let norm = m.norm1();
    let mut s = 0i32;
    while s < 1100 && norm / 2f64.powi(s) > 0.5 {
        s += 1;
    }
    let x = Sq::combine(&[(2f64.powi(-s), m)], 0.0);
    let x2 = x.mul(&x);
    let x4 = x2.mul(&x2);
    let x6 = x4.mul(&x2);
    let odd = Sq::combine(&[(B[7], &x6), (B[5], &x4), (B[3], &x2)], B[1]);
    let u = x.mul(&odd);
    let v = Sq::combine(&[(B[6], &x6), (B[4], &x4), (B[2], &x2)], B[0]);
    let mut r =
        Sq::combine(&[(1.0, &v), (-1.0, &u)], 0.0).solve(Sq::combine(&[(1.0, &v), (1.0, &u)], 0.0));
    for _ in 0..s {
        r = r.mul(&r);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    /// e^M against its Taylor series summed to convergence in the test
    /// (after halving M until ‖M‖ ≤ 1/8, then squaring back), on rotations,
    /// a nilpotent block, a stiff decay and random matrices of order 1–24.
    #[test]
    fn exponentials_match_a_taylor_reference() {
        let taylor = |m: &Sq| {
            let mut s = 0;
            while m.norm1() / 2f64.powi(s) > 0.125 {
                s += 1;
            }
            let x = Sq::combine(&[(2f64.powi(-s), m)], 0.0);
            let mut term = Sq::identity(m.n);
            let mut sum = term.clone();
            for k in 1..30 {
                term = Sq::combine(&[(1.0 / k as f64, &term.mul(&x))], 0.0);
                sum = Sq::combine(&[(1.0, &sum), (1.0, &term)], 0.0);
            }
            for _ in 0..s {
                sum = sum.mul(&sum);
            }
            sum
        };
        let mut cases = Vec::new();
        let mut rot = Sq::zeros(2);
        rot.set(0, 1, 3.0);
        rot.set(1, 0, -3.0);
        cases.push(rot);
        let mut nil = Sq::zeros(4);
        for i in 0..3 {
            nil.set(i, i + 1, 2.5);
        }
        cases.push(nil);
        let mut stiff = Sq::zeros(2);
        stiff.set(0, 0, -50.0 * 0.6);
        stiff.set(0, 1, 1.0);
        stiff.set(1, 1, -0.1);
        cases.push(stiff);
        let mut draw = crate::rng::test_uniforms(7);
        for n in 1..=N {
            let mut m = Sq::zeros(n);
            let scale = 4.0 * draw();
            for i in 0..n {
                for j in 0..n {
                    m.set(i, j, scale * (2.0 * draw() - 1.0) / n as f64);
                }
            }
            cases.push(m);
        }
        for m in &cases {
            let (e, r) = (expm(m), taylor(m));
            let n = m.n;
            let big = (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| r.get(i, j).abs())
                .fold(0.0, f64::max);
            for i in 0..n {
                for j in 0..n {
                    let err = (e.get(i, j) - r.get(i, j)).abs();
                    assert!(
                        err <= 1e-12 * big.max(1.0),
                        "n {n} ({i},{j}): {} vs {}",
                        e.get(i, j),
                        r.get(i, j)
                    );
                }
            }
        }
        let mut bad = Sq::zeros(3);
        bad.set(1, 2, f64::INFINITY);
        assert!(expm(&bad).get(0, 0).is_nan());
    }
}
