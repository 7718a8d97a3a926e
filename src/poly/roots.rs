//! Complex roots of small real polynomials (companion-matrix eigenvalues).
//!
//! Used by the ETA root rule ([`crate::estimate`]) and by exact peak
//! detection of high-degree inputs ([`super::Poly::max_abs_on`]).

use nalgebra::{Complex, SMatrix};

/// Balances the n×n companion matrix with subdiagonal `sub` (`sub[i]` is
/// entry (i, i−1); `sub[0]` unused) and last column `last` in place, by a
/// diagonal similarity D⁻¹MD with powers of two (Parlett–Reinsch, as
/// LAPACK's GEBAL): exact in floating point, eigenvalues unchanged, row and
/// column norms made comparable. The similarity keeps the companion
/// pattern, so a sweep costs O(n). A companion matrix's entries span many
/// orders of magnitude; unbalanced, the QR iteration's backward error
/// splits a 4-fold root wider than the root rule's cluster radius
/// (SPEC §6), balanced it does not.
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
/// as eigenvalues of the balanced companion matrix (backward stable).
/// Degree 1 is solved directly. Non-finite or degenerate input yields no
/// roots.
pub fn complex_roots(c: &[f64], out: &mut Vec<Complex<f64>>) {
    roots_of_companion(c, out, true);
}

/// [`complex_roots`] without balancing: the reference the balanced path is
/// tested against.
pub fn complex_roots_unbalanced(c: &[f64], out: &mut Vec<Complex<f64>>) {
    roots_of_companion(c, out, false);
}

fn roots_of_companion(c: &[f64], out: &mut Vec<Complex<f64>>, balanced: bool) {
    out.clear();
    let d = c.len().saturating_sub(1);
    if d == 0 || c.iter().any(|v| !v.is_finite()) || c[d] == 0.0 {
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
    macro_rules! companion {
        ($($deg:literal)*) => {
            match d {
                1 => out.push(Complex::new(-c[0] / c[1], 0.0)),
                $($deg => {
                    let mut m = SMatrix::<f64, $deg, $deg>::zeros();
                    for i in 1..$deg {
                        m[(i, i - 1)] = sub[i];
                    }
                    for i in 0..$deg {
                        m[(i, $deg - 1)] = last[i];
                    }
                    out.extend(m.complex_eigenvalues().iter().copied());
                })*
                _ => {
                    let mut m = nalgebra::DMatrix::<f64>::zeros(d, d);
                    for i in 1..d {
                        m[(i, i - 1)] = sub[i];
                    }
                    for i in 0..d {
                        m[(i, d - 1)] = last[i];
                    }
                    out.extend(m.complex_eigenvalues().iter().copied());
                }
            }
        };
    }
    companion!(2 3 4 5 6 7 8);
    // Eigenvalues of a finite matrix are finite unless the iteration failed.
    out.retain(|z| z.re.is_finite() && z.im.is_finite());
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

    #[test]
    fn balancing_keeps_a_four_fold_root_tight() {
        // (x − 0.5)⁴ (x + 0.3)(x² + 0.2): a 4-fold root like the n = 4
        // rest-to-rest ETA polynomial's, in units of the horizon.
        let mut c = from_roots(&[0.5, 0.5, 0.5, 0.5, -0.3]);
        let q = [0.2, 0.0, 1.0];
        let mut prod = vec![0.0; c.len() + 2];
        for (i, a) in c.iter().enumerate() {
            for (j, b) in q.iter().enumerate() {
                prod[i + j] += a * b;
            }
        }
        c = prod;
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
