//! Splitting off the factor of a small polynomial that holds the roots
//! nearest a hint (Newton on the factor's coefficients), for
//! [`super::complex_roots_near`].

use super::*;

/// Largest degree [`factor_near`] handles (the ETA polynomials of chains
/// of up to three integrators).
pub(super) const FACTOR_MAX: usize = 5;

/// The roots of `c` (degree 3 to [`FACTOR_MAX`]) by splitting off the
/// factor that holds the roots nearest `hint`: with q(s) = c(hint + s)/c_d,
/// Newton's method on the coefficients of the monic factor A of degree
/// m = min(3, d − 1) in q = A·Q + R (R = 0 at a factor: the Jacobian's
/// columns are s^j·Q mod A), started from q's low-order part
/// (q_0 + … + q_m s^m)/q_m, which holds a tight cluster at the hint to
/// rounding. A and Q (degree ≤ 2) are then solved in closed form, A about
/// its mean −a_{m−1}/m, so a cluster's mean is as accurate as the factor's
/// coefficients. `false` (nothing appended) unless Newton's steps converge
/// quadratically to a rounding-level last step and A's roots lie at least
/// [`FACTOR_SEPARATION`] from Q's: a factorization splitting a cluster, or
/// separating close roots, is ill-conditioned, and the caller takes the
/// QR iteration instead.
pub(super) fn factor_near(c: &[f64], hint: f64, out: &mut Vec<Complex<f64>>) -> bool {
    if !hint.is_finite() {
        return false;
    }
    // One copy per (m, k), so every loop has a constant trip count.
    match c.len() {
        4 => split_near::<2, 1>(c, hint, out),
        5 => split_near::<3, 1>(c, hint, out),
        6 => split_near::<3, 2>(c, hint, out),
        _ => false,
    }
}

/// [`factor_near`] for a near factor of degree `M` and a far one of
/// degree `K` (< M, ≤ 2), d = M + K.
#[inline(always)]
pub(super) fn split_near<const M: usize, const K: usize>(
    c: &[f64],
    hint: f64,
    out: &mut Vec<Complex<f64>>,
) -> bool {
    let d = M + K;
    if c[d] == 0.0 {
        return false;
    }
    // q(s) = c(hint + s) / c_d, monic, by Horner's shift.
    let mut q = [0.0f64; FACTOR_MAX + 1];
    let lead = 1.0 / c[d];
    for (qi, ci) in q.iter_mut().zip(&c[..d]) {
        *qi = ci * lead;
    }
    q[d] = 1.0;
    for i in 0..d {
        for j in (i..d).rev() {
            q[j] += hint * q[j + 1];
        }
    }
    if q[M] == 0.0 || q[..=d].iter().any(|v| !v.is_finite()) {
        return false;
    }
    // A = s^M + a_{M−1} s^{M−1} + … + a_0.
    let mut a = [0.0f64; M];
    let inv = 1.0 / q[M];
    for j in 0..M {
        a[j] = q[j] * inv;
    }
    // q = A·Q + R: Q monic of degree K, R of degree < M.
    let divide = |a: &[f64; M]| -> ([f64; K], [f64; M]) {
        let mut r = q;
        let mut quot = [0.0f64; K];
        for i in (0..=K).rev() {
            let t = r[i + M];
            if i < K {
                quot[i] = t;
            }
            for j in 0..M {
                r[i + j] -= t * a[j];
            }
        }
        (quot, std::array::from_fn(|j| r[j]))
    };
    let mut last = false;
    let mut done = false;
    for _ in 0..12 {
        let (quot, r) = divide(&a);
        // The Jacobian's columns s^j·Q mod A, j = 0..M (Q has degree < M).
        let mut jac = [[0.0f64; M]; M]; // jac[col][row]
        let mut t = [0.0f64; M];
        t[..K].copy_from_slice(&quot);
        t[K] = 1.0;
        jac[0] = t;
        for column in jac.iter_mut().skip(1) {
            let lead = t[M - 1];
            for row in (1..M).rev() {
                t[row] = t[row - 1] - lead * a[row];
            }
            t[0] = -lead * a[0];
            *column = t;
        }
        let Some(step) = solve_columns(&jac, &r) else {
            return false;
        };
        let mut size = 0.0f64;
        let mut scale = 1.0f64;
        for j in 0..M {
            a[j] += step[j];
            size = size.max(step[j].abs());
            scale = scale.max(a[j].abs());
        }
        if !(size.is_finite() && scale.is_finite()) {
            return false;
        }
        if last {
            done = size <= 1e-13 * scale;
            break;
        }
        // Quadratic convergence: one more step after this one reaches
        // rounding level.
        last = size <= 1e-8 * scale;
    }
    if !done {
        return false;
    }
    let (quot, _) = divide(&a);
    let mut found = [Complex::new(0.0, 0.0); FACTOR_MAX];
    if M == 3 {
        found[..3].copy_from_slice(&monic_cubic_roots(a[0], a[1], a[2 % M]));
    } else {
        found[..2].copy_from_slice(&monic_quadratic_roots(a[0], a[1 % M]));
    }
    if K == 1 {
        found[M] = Complex::new(-quot[0], 0.0);
    } else {
        found[M..M + 2].copy_from_slice(&monic_quadratic_roots(quot[0], quot[1 % K]));
    }
    let sep = FACTOR_SEPARATION * FACTOR_SEPARATION;
    for z in &found[..M] {
        for w in &found[M..d] {
            if (z - w).norm_sqr() < sep {
                return false;
            }
        }
    }
    // A root of A far from the hint relative to its distance from A's
    // other roots comes out of A's coefficients (in the shifted variable)
    // with an error amplified by that ratio; near the hint, or well apart
    // from the others, it is as accurate as from the QR iteration.
    let near = FACTOR_NEAR * FACTOR_NEAR * hint * hint;
    for (i, z) in found[..M].iter().enumerate() {
        let gap = found[..M]
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .fold(f64::INFINITY, |g, (_, w)| g.min((z - w).norm_sqr()));
        if !(z.norm_sqr() <= near.max(FACTOR_GAPS * FACTOR_GAPS * gap)) {
            return false;
        }
    }
    if found[..d]
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return false;
    }
    out.extend(found[..d].iter().map(|z| z + hint));
    true
}

/// A root of [`factor_near`]'s near factor within this fraction of |hint|
/// from the hint is accepted as it is (a cluster at the agent's t_f).
pub(super) const FACTOR_NEAR: f64 = 0.1;

/// … and one further away when within this many times its distance from
/// the factor's nearest other root.
pub(super) const FACTOR_GAPS: f64 = 4.0;

/// Least distance (in the polynomial's variable, s = τ/H for the root
/// rule) between the roots of the two factors [`factor_near`] accepts:
/// fifty cluster radii (protocol.md "ETA estimators"), so no cluster straddles the factors.
pub(super) const FACTOR_SEPARATION: f64 = 1e-2;

/// `x` with Σ_j x_j·col_j = b for M = 2 or 3 columns, by cofactors (one
/// division; a Newton step needs no more than a rough solve, its accuracy
/// comes from the residual); `None` for a singular or non-finite system.
#[inline(always)]
pub(super) fn solve_columns<const M: usize>(col: &[[f64; M]; M], b: &[f64; M]) -> Option<[f64; M]> {
    let mut x = [0.0f64; M];
    if M == 2 {
        let (p, q) = (col[0], col[1 % M]);
        let det = p[0] * q[1 % M] - q[0] * p[1 % M];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        x[0] = (b[0] * q[1 % M] - q[0] * b[1 % M]) * inv;
        x[1 % M] = (p[0] * b[1 % M] - b[0] * p[1 % M]) * inv;
    } else {
        let m = |c: usize, r: usize| col[c % M][r % M];
        // det = col0 · (col1 × col2), and Cramer's rule by triple products.
        let triple = |u: [f64; 3], v: [f64; 3], w: [f64; 3]| {
            u[0] * (v[1] * w[2] - v[2] * w[1]) - u[1] * (v[0] * w[2] - v[2] * w[0])
                + u[2] * (v[0] * w[1] - v[1] * w[0])
        };
        let c0 = [m(0, 0), m(0, 1), m(0, 2)];
        let c1 = [m(1, 0), m(1, 1), m(1, 2)];
        let c2 = [m(2, 0), m(2, 1), m(2, 2)];
        let bb = [b[0], b[1 % M], b[2 % M]];
        let det = triple(c0, c1, c2);
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let inv = 1.0 / det;
        x[0] = triple(bb, c1, c2) * inv;
        x[1 % M] = triple(c0, bb, c2) * inv;
        x[2 % M] = triple(c0, c1, bb) * inv;
    }
    Some(x)
}
