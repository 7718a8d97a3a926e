//! Complex roots of small real polynomials (companion-matrix eigenvalues).
//!
//! Used by the ETA root rule ([`crate::estimate`]) and by exact peak
//! detection of high-degree inputs ([`super::Poly::max_abs_on`]).

use nalgebra::{Complex, SMatrix};

/// All complex roots of `c[0] + c[1] x + … + c[d] x^d` (`c[d]` ≠ 0, finite),
/// as eigenvalues of the companion matrix (backward stable). Degree 1 is
/// solved directly. Non-finite or degenerate input yields no roots.
pub fn complex_roots(c: &[f64], out: &mut Vec<Complex<f64>>) {
    out.clear();
    let d = c.len().saturating_sub(1);
    if d == 0 || c.iter().any(|v| !v.is_finite()) || c[d] == 0.0 {
        return;
    }
    macro_rules! companion {
        ($($deg:literal)*) => {
            match d {
                1 => out.push(Complex::new(-c[0] / c[1], 0.0)),
                $($deg => {
                    let mut m = SMatrix::<f64, $deg, $deg>::zeros();
                    for i in 1..$deg {
                        m[(i, i - 1)] = 1.0;
                    }
                    for i in 0..$deg {
                        m[(i, $deg - 1)] = -c[i] / c[$deg];
                    }
                    out.extend(m.complex_eigenvalues().iter().copied());
                })*
                _ => {
                    let mut m = nalgebra::DMatrix::<f64>::zeros(d, d);
                    for i in 1..d {
                        m[(i, i - 1)] = 1.0;
                    }
                    for i in 0..d {
                        m[(i, d - 1)] = -c[i] / c[d];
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
