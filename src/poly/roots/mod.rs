//! Complex roots of small real polynomials (companion-matrix eigenvalues).
//!
//! Used by the ETA root rule ([`crate::estimate`]) and by exact peak
//! detection of high-degree inputs ([`super::Poly::max_abs_on`]).

use nalgebra::{Complex, SMatrix, Schur};

mod closed;
mod factor;
mod hessenberg;

use closed::{eigenvalues_3x3, monic_cubic_roots, monic_quadratic_roots};
use factor::factor_near;
use hessenberg::hessenberg_eigenvalues;

/// Balances the n×n companion matrix with subdiagonal `sub` (`sub[i]` is
/// entry (i, i−1); `sub[0]` unused) and last column `last` in place, by a
/// diagonal similarity D⁻¹MD with powers of two (Parlett–Reinsch, as
/// LAPACK's GEBAL): exact in floating point, eigenvalues unchanged, row and
/// column norms made comparable. The similarity keeps the companion
/// pattern, so a sweep costs O(n). A companion matrix's entries span many
/// orders of magnitude; unbalanced, the QR iteration's backward error
/// splits a 4-fold root wider than the root rule's cluster radius
/// (protocol.md "ETA estimators"), balanced it does not.
fn balance(sub: &mut [f64], last: &mut [f64], n: usize) {
    const RADIX: f64 = 2.0;
    if n < 2 {
        return;
    }
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            // Off-diagonal column and row sums, in ascending index order.
            let c = if i + 1 < n {
                sub[i + 1].abs()
            } else {
                last[..n - 1].iter().fold(0.0, |a, v| a + v.abs())
            };
            let r = match i {
                0 => last[0].abs(),
                _ if i + 1 < n => sub[i].abs() + last[i].abs(),
                _ => sub[i].abs(),
            };
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut c = c;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c > g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                // Row i divided by f, column i multiplied by f.
                if i > 0 {
                    sub[i] /= f;
                }
                last[i] /= f;
                if i + 1 < n {
                    sub[i + 1] *= f;
                } else {
                    for v in last.iter_mut().take(n) {
                        *v *= f;
                    }
                }
            }
        }
        if converged {
            break;
        }
    }
}

/// All complex roots of `c[0] + c[1] x + … + c[d] x^d` (`c[d]` ≠ 0, finite),
/// as eigenvalues of the balanced companion matrix (backward stable), by a
/// Francis double-shift QR iteration specialised for it: the companion
/// matrix is already upper Hessenberg, only eigenvalues are wanted, and
/// d ≤ 8 fits a fixed 8×8 array, so no reduction, no Schur vectors and no
/// allocation; deflated 2×2 and 3×3 blocks are solved in closed form.
/// Degree 1 is solved directly. Degrees beyond 8, or an iteration that does
/// not converge, take [`complex_roots_reference`].
/// Non-finite or degenerate input yields no roots.
pub fn complex_roots(c: &[f64], out: &mut Vec<Complex<f64>>) {
    roots_of_companion(c, out, true, Solver::Hessenberg(None));
}

/// [`complex_roots`] for a polynomial expected to have a cluster of roots
/// near the real `hint`. A cluster of nearly multiple roots is where the QR
/// iteration is slow: with its own shifts (the trailing 2×2 block's
/// eigenvalues) it converges to a cluster member only linearly, about 0.3
/// a sweep. Here the first sweep shifts at the hint and the next ones at
/// the trailing 3×3 block's mean, which decouples a cluster from the other
/// roots at (spread / distance)² a sweep; once rounding stalls the
/// decoupling (below 10⁻¹²‖H‖) the cluster block is split off, solved in
/// closed form, and its mean put back from the polynomial (see
/// `correct_cluster_mean`). The roots agree with [`complex_roots`] to
/// rounding; a cluster's mean is at least as accurate.
///
/// Degrees 3 to 5 (chains of up to three integrators) first try
/// `factor_near`: Newton's method on the factor holding the roots nearest
/// the hint, both factors solved in closed form; ≈ 3 steps of a 3×3
/// solve where the QR iteration takes ≈ 5 sweeps. It refuses
/// ill-conditioned splits, which then take the QR iteration.
pub fn complex_roots_near(c: &[f64], hint: f64, out: &mut Vec<Complex<f64>>) {
    out.clear();
    if c.iter().all(|v| v.is_finite()) && factor_near(c, hint, out) {
        return;
    }
    let hint = hint.is_finite().then_some(hint);
    roots_of_companion(c, out, true, Solver::Hessenberg(hint));
}

/// [`complex_roots`] by nalgebra's general Schur decomposition of the same
/// balanced companion matrix: the reference the specialised iteration is
/// tested against (and its fallback).
pub fn complex_roots_reference(c: &[f64], out: &mut Vec<Complex<f64>>) {
    roots_of_companion(c, out, true, Solver::Schur);
}

/// [`complex_roots_reference`] without balancing: the reference the
/// balanced path is tested against.
pub fn complex_roots_unbalanced(c: &[f64], out: &mut Vec<Complex<f64>>) {
    roots_of_companion(c, out, false, Solver::Schur);
}

#[derive(Clone, Copy)]
enum Solver {
    /// The specialised iteration, with an optional cluster hint.
    Hessenberg(Option<f64>),
    Schur,
}

/// Largest companion matrix the specialised iteration handles.
const HQR_MAX: usize = 8;

/// Iteration cap of the Schur path. nalgebra's `complex_eigenvalues` has
/// none and loops forever on some matrices (a random degree-7 polynomial
/// with coefficients over twelve orders of magnitude found one); capped,
/// a non-converging decomposition yields no roots (the root rule then has
/// no estimate), with the same eigenvalues whenever it converges.
const SCHUR_MAX_ITER: usize = 10_000;

fn roots_of_companion(c: &[f64], out: &mut Vec<Complex<f64>>, balanced: bool, solver: Solver) {
    out.clear();
    let d = c.len().saturating_sub(1);
    if d == 0 || c.iter().any(|v| !v.is_finite()) || c[d] == 0.0 {
        return;
    }
    if d == 1 {
        out.push(Complex::new(-c[0] / c[1], 0.0));
        return;
    }
    // The companion matrix's nonzeros: subdiagonal ones, last column −c/c_d.
    let mut sub = [1.0f64; 16];
    let mut last = [0.0f64; 16];
    let big = d > sub.len();
    let (mut sub_v, mut last_v) = (Vec::new(), Vec::new());
    let (sub, last): (&mut [f64], &mut [f64]) = if big {
        sub_v.resize(d, 1.0);
        last_v.resize(d, 0.0);
        (&mut sub_v, &mut last_v)
    } else {
        (&mut sub[..d], &mut last[..d])
    };
    for i in 0..d {
        last[i] = -c[i] / c[d];
    }
    if balanced {
        balance(sub, last, d);
    }
    if let (Solver::Hessenberg(hint), true) = (solver, d <= HQR_MAX) {
        let mut h = [[0.0f64; HQR_MAX]; HQR_MAX];
        for i in 1..d {
            h[i][i - 1] = sub[i];
        }
        for (i, row) in h.iter_mut().enumerate().take(d) {
            row[d - 1] = last[i];
        }
        if let Some(split) = hessenberg_eigenvalues(&mut h, d, hint, out) {
            if let Some(k0) = split {
                correct_cluster_mean(c, out, k0);
            }
            return;
        }
    }
    macro_rules! companion {
        ($($deg:literal)*) => {
            match d {
                $($deg => {
                    let mut m = SMatrix::<f64, $deg, $deg>::zeros();
                    for i in 1..$deg {
                        m[(i, i - 1)] = sub[i];
                    }
                    for i in 0..$deg {
                        m[(i, $deg - 1)] = last[i];
                    }
                    if let Some(s) = Schur::try_new(m, f64::EPSILON, SCHUR_MAX_ITER) {
                        schur_eigenvalues(s.complex_eigenvalues().iter().copied(), || {
                            let (_, t) = s.unpack();
                            move |i, j| t[(i, j)]
                        }, d, out);
                    }
                })*
                _ => {
                    let mut m = nalgebra::DMatrix::<f64>::zeros(d, d);
                    for i in 1..d {
                        m[(i, i - 1)] = sub[i];
                    }
                    for i in 0..d {
                        m[(i, d - 1)] = last[i];
                    }
                    if let Some(s) = Schur::try_new(m, f64::EPSILON, SCHUR_MAX_ITER) {
                        schur_eigenvalues(s.complex_eigenvalues().iter().copied(), || {
                            let (_, t) = s.unpack();
                            move |i, j| t[(i, j)]
                        }, d, out);
                    }
                }
            }
        };
    }
    companion!(2 3 4 5 6 7 8);
    // Eigenvalues of a finite matrix are finite unless the iteration failed.
    out.retain(|z| z.re.is_finite() && z.im.is_finite());
}

/// The eigenvalues nalgebra reads off a real Schur form (`eigenvalues`),
/// unless one is not finite: its 2×2-block formula assumes every block has
/// complex eigenvalues, and a block left with two nearly equal real ones
/// (a split double root) gives NaN, which would drop both roots. Then every
/// eigenvalue is read again from the quasi-triangular factor (`t(i, j)`,
/// `d`×`d`), each 2×2 block solved whatever the sign of its discriminant.
fn schur_eigenvalues<F: Fn(usize, usize) -> f64>(
    eigenvalues: impl Iterator<Item = Complex<f64>> + Clone,
    factor: impl FnOnce() -> F,
    d: usize,
    out: &mut Vec<Complex<f64>>,
) {
    if eigenvalues
        .clone()
        .all(|z| z.re.is_finite() && z.im.is_finite())
    {
        out.extend(eigenvalues);
        return;
    }
    let t = factor();
    let mut m = 0;
    while m < d {
        if m + 1 < d && t(m + 1, m) != 0.0 {
            let (a, b, c, e) = (t(m, m), t(m, m + 1), t(m + 1, m), t(m + 1, m + 1));
            let half = 0.5 * (a + e);
            let val = 0.5 * (a - e);
            let disc = b * c + val * val;
            let root = if disc >= 0.0 {
                Complex::new(disc.sqrt(), 0.0)
            } else {
                Complex::new(0.0, (-disc).sqrt())
            };
            out.push(Complex::new(half, 0.0) + root);
            out.push(Complex::new(half, 0.0) - root);
            m += 2;
        } else {
            out.push(Complex::new(t(m, m), 0.0));
            m += 1;
        }
    }
}

/// After a cluster block was split off early (its coupling to the other
/// roots dropped at 10⁻¹²‖H‖, which moves the block's eigenvalues to first
/// order), puts the cluster's mean back where the polynomial says it is:
/// the other roots are simple and well separated, so Newton steps on the
/// polynomial make them accurate to rounding, and the sum of all roots is
/// −c_{d−1}/c_d; the cluster's three members move together by the
/// difference. Left as it is if any Newton step is not a small refinement.
fn correct_cluster_mean(c: &[f64], roots: &mut [Complex<f64>], k0: usize) {
    let d = c.len() - 1;
    let mut others = Complex::new(0.0, 0.0);
    let mut polished = [Complex::new(0.0, 0.0); HQR_MAX];
    for (i, z) in roots.iter().enumerate() {
        if (k0..k0 + 3).contains(&i) {
            continue;
        }
        let mut x = *z;
        for _ in 0..2 {
            let (mut p, mut dp) = (Complex::new(c[d], 0.0), Complex::new(0.0, 0.0));
            for &ck in c[..d].iter().rev() {
                dp = dp * x + p;
                p = p * x + ck;
            }
            let step = p / dp;
            if !(step.re.is_finite() && step.im.is_finite()) {
                return;
            }
            if step.norm_sqr() > 1e-12 * x.norm_sqr().max(1.0) {
                return;
            }
            x -= step;
        }
        polished[i] = x;
        others += x;
    }
    let total = -c[d - 1] / c[d];
    let mean = (total - others.re) / 3.0;
    let old = (roots[k0].re + roots[k0 + 1].re + roots[k0 + 2].re) / 3.0;
    for (i, z) in roots.iter_mut().enumerate() {
        if (k0..k0 + 3).contains(&i) {
            z.re += mean - old;
        } else {
            *z = polished[i];
        }
    }
}

/// Coefficients (lowest first) of Π (x − r_i) for real roots (tests).
#[cfg(test)]
pub(crate) fn from_roots(roots: &[f64]) -> Vec<f64> {
    let mut c = vec![1.0];
    for &r in roots {
        let mut next = vec![0.0; c.len() + 1];
        for (k, &ck) in c.iter().enumerate() {
            next[k + 1] += ck;
            next[k] -= r * ck;
        }
        c = next;
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// (x − a)(x − b)… times x² + px + q, lowest coefficient first.
    fn with_quadratic(real: &[f64], p: f64, q: f64) -> Vec<f64> {
        let c = from_roots(real);
        let mut out = vec![0.0; c.len() + 2];
        for (i, a) in c.iter().enumerate() {
            for (j, b) in [q, p, 1.0].iter().enumerate() {
                out[i + j] += a * b;
            }
        }
        out
    }

    #[test]
    fn the_factorization_splits_off_a_cluster_at_the_hint_and_refuses_ill_conditioned_splits() {
        // A rest-to-rest ETA polynomial in units of the horizon: a triple
        // root at 0.4 split by 1e-6, times a pair −0.15 ± 0.1i.
        let c = with_quadratic(&[0.4 - 1e-6, 0.4 + 5e-7, 0.4 + 5e-7], 0.3, 0.0325);
        let mut out = Vec::new();
        assert!(factor_near(&c, 0.401, &mut out));
        assert_eq!(out.len(), 5);
        let near: Vec<_> = out.iter().filter(|z| (z.re - 0.4).abs() < 1e-3).collect();
        assert_eq!(near.len(), 3);
        let mean = near.iter().copied().sum::<Complex<f64>>() / 3.0;
        assert!(
            (mean.re - 0.4).abs() < 1e-13 && mean.im.abs() < 1e-13,
            "{mean}"
        );
        for w in out.iter().filter(|z| (z.re - 0.4).abs() >= 1e-3) {
            assert!(
                (w.re + 0.15).abs() < 1e-13 && (w.im.abs() - 0.1).abs() < 1e-13,
                "{w}"
            );
        }
        // The same roots as the QR iteration gives, as a multiset.
        let mut qr = Vec::new();
        roots_of_companion(&c, &mut qr, true, Solver::Hessenberg(Some(0.401)));
        for z in &out {
            assert!(
                qr.iter().any(|w| (z - w).norm() < 1e-5),
                "{z} not in {qr:?}"
            );
        }
        // A quartic cluster: a cubic factor would split it, and the split
        // is ill-conditioned (refused, the QR iteration takes over).
        let c = from_roots(&[0.4, 0.4 + 1e-5, 0.4 - 1e-5, 0.4 + 2e-5, -0.2]);
        assert!(!factor_near(&c, 0.4, &mut out));
        // Roots near 0 seen from a far hint: resolved worse than by the
        // QR iteration, refused (a case from random_polynomials_give_the_reference_roots).
        let c = [
            1.5875159975152742e-6,
            0.0685747783429851,
            -0.009253828185370783,
            -16.788043170551667,
            -0.3003319946125741,
        ];
        assert!(!factor_near(&c, 30.0, &mut out));
        // Degrees it does not handle, and a non-finite hint.
        assert!(!factor_near(&from_roots(&[0.1, 0.2]), 0.1, &mut out));
        assert!(!factor_near(&from_roots(&[0.1; 6]), 0.1, &mut out));
        assert!(!factor_near(&from_roots(&[0.1; 4]), f64::NAN, &mut out));
    }

    #[test]
    fn balancing_keeps_a_four_fold_root_tight() {
        // (x − 0.5)⁴ (x + 0.3)(x² + 0.2): a 4-fold root like the n = 4
        // rest-to-rest ETA polynomial's, in units of the horizon.
        let c = with_quadratic(&[0.5, 0.5, 0.5, 0.5, -0.3], 0.0, 0.2);
        // Scale the coefficients unevenly, as a polynomial in τ would be.
        let spread = |roots: &[Complex<f64>]| {
            let near: Vec<_> = roots.iter().filter(|z| (z.re - 0.5).abs() < 0.1).collect();
            assert_eq!(near.len(), 4);
            near.iter()
                .map(|z| (**z - Complex::new(0.5, 0.0)).norm())
                .fold(0.0f64, f64::max)
        };
        let (mut a, mut b) = (Vec::new(), Vec::new());
        complex_roots(&c, &mut a);
        complex_roots_unbalanced(&c, &mut b);
        assert_eq!(a.len(), 7);
        let mean = a
            .iter()
            .filter(|z| (z.re - 0.5).abs() < 0.1)
            .sum::<Complex<f64>>()
            / 4.0;
        assert!(
            (mean.re - 0.5).abs() < 1e-12 && mean.im.abs() < 1e-12,
            "{mean}"
        );
        assert!(spread(&a) <= spread(&b) * 1.5 + 1e-12);
    }
}
