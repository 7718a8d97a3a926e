//! Small dense polynomials in local time, stored inline (no allocation).
//!
//! Everything the simulator moves along is polynomial between events: the
//! minimum-energy input (degree n−1), the state under it (degree ≤ 2n−1) and
//! the ETA estimators' position models. [`CAP`] coefficients cover n ≤ 4.

pub mod roots;

/// Maximum number of coefficients (degree + 1).
pub const CAP: usize = 8;

/// `RECIPROCALS[k]` = 1/(k+1): the antiderivative's factors as
/// multiplications (a division costs several multiplications' time on the
/// hot path; the products differ from the quotients by at most an ulp).
pub const RECIPROCALS: [f64; CAP] = {
    let mut r = [0.0; CAP];
    let mut k = 0;
    while k < CAP {
        r[k] = 1.0 / (k + 1) as f64;
        k += 1;
    }
    r
};

/// ∫₀^len (Σ_k c_k τ^k)² dτ, exactly: Σ_m s_m len^(m+1)/(m+1) with s the
/// square's coefficients, by Horner, without intermediate polynomials.
/// Always inlined, so coefficients of constant length give loops of
/// constant trip count. Panics beyond [`CAP`] coefficients of the square
/// (a programming error, as [`Poly::mul`]'s).
#[inline(always)]
pub fn integral_of_square_of(c: &[f64], len: f64) -> f64 {
    let n = c.len();
    if n == 0 {
        return 0.0;
    }
    assert!(2 * n - 1 <= CAP, "polynomial degree beyond capacity");
    let mut sq = [0.0; CAP];
    for i in 0..n {
        for j in 0..n {
            sq[i + j] += c[i] * c[j];
        }
    }
    let mut acc = 0.0;
    for m in (0..2 * n - 1).rev() {
        acc = acc * len + sq[m] * RECIPROCALS[m];
    }
    acc * len
}

/// `c[0] + c[1] τ + … + c[len-1] τ^(len-1)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Poly {
    c: [f64; CAP],
    len: usize,
}

impl Default for Poly {
    fn default() -> Self {
        Self::zero()
    }
}

impl Poly {
    /// The zero polynomial.
    pub const fn zero() -> Self {
        Poly {
            c: [0.0; CAP],
            len: 0,
        }
    }

    /// From coefficients, lowest degree first. Panics if more than [`CAP`]
    /// (a programming error: every caller's degree is bounded by n ≤ 4).
    pub fn new(coeffs: &[f64]) -> Self {
        assert!(coeffs.len() <= CAP, "polynomial degree beyond capacity");
        let mut c = [0.0; CAP];
        c[..coeffs.len()].copy_from_slice(coeffs);
        Poly {
            c,
            len: coeffs.len(),
        }
    }

    /// Replaces the coefficients by `c[..len]` (`c[len..]` must be zero;
    /// `len` is clamped to [`CAP`]).
    #[inline]
    pub(crate) fn set(&mut self, c: [f64; CAP], len: usize) {
        self.c = c;
        self.len = len.min(CAP);
    }

    /// Coefficients, lowest degree first.
    pub fn coeffs(&self) -> &[f64] {
        &self.c[..self.len]
    }

    /// Mutable coefficients.
    pub fn coeffs_mut(&mut self) -> &mut [f64] {
        &mut self.c[..self.len]
    }

    /// Number of stored coefficients.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True for the empty (zero) polynomial.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Value at `t` (Horner).
    #[inline]
    pub fn eval(&self, t: f64) -> f64 {
        self.coeffs().iter().rev().fold(0.0, |acc, &c| acc * t + c)
    }

    /// Derivative.
    pub fn deriv(&self) -> Poly {
        let mut out = Poly::zero();
        if self.len > 1 {
            out.len = self.len - 1;
            for k in 1..self.len {
                out.c[k - 1] = self.c[k] * k as f64;
            }
        }
        out
    }

    /// Antiderivative with constant term `c0`.
    pub fn integral(&self, c0: f64) -> Poly {
        assert!(self.len < CAP, "polynomial degree beyond capacity");
        let mut out = Poly::zero();
        out.len = self.len + 1;
        out.c[0] = c0;
        for k in 0..self.len {
            out.c[k + 1] = self.c[k] / (k + 1) as f64;
        }
        out
    }

    /// `self(τ + s)` as a polynomial in τ (Taylor shift).
    pub fn shift(&self, s: f64) -> Poly {
        let mut out = *self;
        out.shift_in_place(s);
        out
    }

    /// [`Poly::shift`] in place (no copy of the whole polynomial, whose
    /// coefficients were just stored one by one: reading them back as a
    /// block stalls on store forwarding).
    #[inline]
    pub fn shift_in_place(&mut self, s: f64) {
        if s == 0.0 {
            return;
        }
        // Repeated synthetic division (Horner's shift), O(len²).
        let n = self.len;
        for i in 0..n {
            for k in (i..n - 1).rev() {
                self.c[k] += s * self.c[k + 1];
            }
        }
    }

    /// `k · self`.
    #[inline]
    pub fn scale(&self, k: f64) -> Poly {
        // Over the whole array at once (vector multiplies; the unused
        // coefficients stay zero), not coefficient by coefficient.
        let len = self.len;
        Poly {
            c: std::array::from_fn(|i| if i < len { self.c[i] * k } else { 0.0 }),
            len,
        }
    }

    /// `self + other`.
    pub fn add(&self, other: &Poly) -> Poly {
        self.sub(&other.scale(-1.0))
    }

    /// `self − other`.
    pub fn sub(&self, other: &Poly) -> Poly {
        let mut out = Poly::zero();
        out.len = self.len.max(other.len);
        for k in 0..out.len {
            out.c[k] = self.c[k] - other.c[k];
        }
        out
    }

    /// `self · other`.
    #[inline]
    pub fn mul(&self, other: &Poly) -> Poly {
        if self.len == 0 || other.len == 0 {
            return Poly::zero();
        }
        let len = self.len + other.len - 1;
        assert!(len <= CAP, "polynomial degree beyond capacity");
        let mut out = Poly::zero();
        out.len = len;
        for i in 0..self.len {
            for j in 0..other.len {
                out.c[i + j] += self.c[i] * other.c[j];
            }
        }
        out
    }

    /// ∫₀^len self(τ)² dτ, exactly.
    #[inline]
    pub fn integral_of_square(&self, len: f64) -> f64 {
        integral_of_square_of(self.coeffs(), len)
    }

    /// max |self(τ)| over τ ∈ [0, len], exactly for degree ≤ 3 (endpoints and
    /// the real critical points inside); higher degrees also check the
    /// critical points found numerically.
    #[inline]
    pub fn max_abs_on(&self, len: f64) -> f64 {
        let mut best = self.eval(0.0).abs().max(self.eval(len).abs());
        self.critical_points(len, |t| best = best.max(self.eval(t).abs()));
        best
    }

    /// Calls `visit(τ)` at each real critical point (root of the
    /// derivative) strictly inside (0, len): closed form up to degree 3,
    /// numerical roots beyond.
    #[inline]
    fn critical_points(&self, len: f64, mut visit: impl FnMut(f64)) {
        let d = self.deriv();
        let mut consider = |t: f64| {
            if t > 0.0 && t < len {
                visit(t);
            }
        };
        match d.coeffs() {
            [] | [_] => {}
            [b, a] => {
                if *a != 0.0 {
                    consider(-b / a);
                }
            }
            [c, b, a] => {
                if *a == 0.0 {
                    if *b != 0.0 {
                        consider(-c / b);
                    }
                } else {
                    let disc = b * b - 4.0 * a * c;
                    if disc >= 0.0 {
                        // Numerically stable quadratic roots.
                        let q = -0.5 * (b + b.signum() * disc.sqrt());
                        if q != 0.0 {
                            consider(q / a);
                            consider(c / q);
                        } else {
                            consider(0.0);
                        }
                    }
                }
            }
            _ => {
                let mut roots = Vec::new();
                roots::complex_roots(d.coeffs(), &mut roots);
                for r in roots {
                    if r.im.abs() < 1e-9 * (1.0 + r.re.abs()) {
                        consider(r.re);
                    }
                }
            }
        }
    }

    /// The instants in (0, len) where the polynomial crosses `level`, in
    /// increasing order, into `out`; returns how many (at most
    /// [`CAP`] − 1). Between consecutive critical points the polynomial is
    /// monotone, so each such piece holds at most one crossing, found by
    /// bisection to the last bit. A touch without a sign change is not a
    /// crossing.
    pub fn crossings(&self, level: f64, len: f64, out: &mut [f64; CAP]) -> usize {
        let mut ends = [0.0; CAP + 1];
        let mut m = 1;
        self.critical_points(len, |t| {
            if m < CAP {
                ends[m] = t;
                m += 1;
            }
        });
        ends[1..m].sort_unstable_by(f64::total_cmp);
        ends[m] = len;
        let f = |t: f64| self.eval(t) - level;
        let mut count = 0;
        for w in ends[..=m].windows(2) {
            let (mut lo, mut hi) = (w[0], w[1]);
            let (flo, fhi) = (f(lo), f(hi));
            if !(flo * fhi < 0.0) || count == out.len() {
                continue;
            }
            let below = flo < 0.0;
            loop {
                let mid = 0.5 * (lo + hi);
                if !(mid > lo && mid < hi) {
                    break;
                }
                if (f(mid) < 0.0) == below {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            out[count] = 0.5 * (lo + hi);
            count += 1;
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_matches_evaluation() {
        let p = Poly::new(&[1.0, -2.0, 0.5, 3.0]);
        let q = p.shift(0.7);
        for &t in &[0.0, 0.3, -1.2, 2.0] {
            assert!((q.eval(t) - p.eval(t + 0.7)).abs() < 1e-12);
        }
    }

    #[test]
    fn integral_of_square_is_exact() {
        // ∫₀² (1 + τ)² dτ = (27 − 1)/3.
        let p = Poly::new(&[1.0, 1.0]);
        assert!((p.integral_of_square(2.0) - 26.0 / 3.0).abs() < 1e-14);
    }

    #[test]
    fn crossings_of_a_cubic_are_its_roots_minus_the_level() {
        // (τ − 1)(τ − 2)(τ − 4) + 3 crosses 3 at 1, 2 and 4.
        let p = Poly::new(&[-8.0 + 3.0, 14.0, -7.0, 1.0]);
        let mut out = [0.0; CAP];
        let n = p.crossings(3.0, 5.0, &mut out);
        assert_eq!(n, 3);
        for (got, want) in out[..n].iter().zip([1.0, 2.0, 4.0]) {
            assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        }
        // Outside [0, len] nothing; a tangent touch is no crossing.
        assert_eq!(p.crossings(3.0, 0.5, &mut out), 0);
        let sq = Poly::new(&[1.0, -2.0, 1.0]); // (τ − 1)² touches 0 at 1
        assert_eq!(sq.crossings(0.0, 3.0, &mut out), 0);
        assert_eq!(sq.crossings(0.25, 3.0, &mut out), 2);
        assert!((out[0] - 0.5).abs() < 1e-15 && (out[1] - 1.5).abs() < 1e-15);
    }

    #[test]
    fn max_abs_finds_interior_extremum() {
        // (τ − 1)² − 2 has |min| = 2 at τ = 1; endpoints give 1 and 1.
        let p = Poly::new(&[-1.0, -2.0, 1.0]);
        assert!((p.max_abs_on(2.0) - 2.0).abs() < 1e-15);
        // Cubic τ³ − 3τ on [0, 1.5]: min −2 at τ = 1.
        let c = Poly::new(&[0.0, -3.0, 0.0, 1.0]);
        assert!((c.max_abs_on(1.5) - 2.0).abs() < 1e-14);
    }
}
