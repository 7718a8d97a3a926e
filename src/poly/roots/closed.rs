//! Closed forms: the roots of monic quadratics and cubics, and the
//! eigenvalues of a 3×3 matrix about its mean (Cardano without
//! cancellation, or the trigonometric form).

use super::*;

/// Eigenvalues of a real 3×3 matrix from its characteristic polynomial
/// about the mean μ = trace/3: λ = μ + y with y³ + p y + q = 0 (the
/// depressed cubic, solved by Cardano's formula in its cancellation-free
/// form when it has one real root, by the trigonometric form when three).
/// The roots' sum is 3μ to rounding however tight they cluster.
pub(super) fn eigenvalues_3x3(b: &[[f64; 3]; 3]) -> [Complex<f64>; 3] {
    let mu = (b[0][0] + b[1][1] + b[2][2]) / 3.0;
    let (a0, a1, a2) = (b[0][0] - mu, b[1][1] - mu, b[2][2] - mu);
    // p: the sum of the principal 2×2 minors of B − μI; q: −det(B − μI).
    let p = a0 * a1 - b[0][1] * b[1][0] + a0 * a2 - b[0][2] * b[2][0] + a1 * a2 - b[1][2] * b[2][1];
    let det = a0 * (a1 * a2 - b[1][2] * b[2][1]) - b[0][1] * (b[1][0] * a2 - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - a1 * b[2][0]);
    depressed_cubic_roots(mu, p, -det)
}

/// μ + y for the roots y of y³ + p y + q (Cardano's formula in its
/// cancellation-free form when there is one real root, the trigonometric
/// form when three; a triple root at μ when p = q = 0 to rounding).
pub(super) fn depressed_cubic_roots(mu: f64, p: f64, q: f64) -> [Complex<f64>; 3] {
    let real = |y: f64| Complex::new(mu + y, 0.0);
    let half_q = 0.5 * q;
    let third_p = p / 3.0;
    let disc = half_q * half_q + third_p * third_p * third_p;
    if disc > 0.0 {
        // One real root and a complex pair.
        let a = -(half_q.abs() + disc.sqrt()).cbrt().copysign(half_q);
        let bb = if a != 0.0 { -third_p / a } else { 0.0 };
        let re = -0.5 * (a + bb);
        let im = 0.5 * 3f64.sqrt() * (a - bb);
        [
            real(a + bb),
            Complex::new(mu + re, im),
            Complex::new(mu + re, -im),
        ]
    } else if third_p < 0.0 {
        // Three real roots.
        let r = 2.0 * (-third_p).sqrt();
        let cos3 = (half_q / (third_p * (-third_p).sqrt())).clamp(-1.0, 1.0);
        let phi = cos3.acos() / 3.0;
        let step = 2.0 * std::f64::consts::PI / 3.0;
        [
            real(r * phi.cos()),
            real(r * (phi - step).cos()),
            real(r * (phi + step).cos()),
        ]
    } else {
        // p = q = 0 (to rounding): a triple root at μ.
        [real(0.0), real(0.0), real(0.0)]
    }
}

/// Roots of s² + a1 s + a0: a real pair without cancellation (the larger
/// one first, the other from the product), or a conjugate pair.
pub(super) fn monic_quadratic_roots(a0: f64, a1: f64) -> [Complex<f64>; 2] {
    let p = -0.5 * a1;
    let disc = p * p - a0;
    if disc >= 0.0 {
        let z = p + disc.sqrt().copysign(p);
        let other = if z != 0.0 { a0 / z } else { p };
        [Complex::new(z, 0.0), Complex::new(other, 0.0)]
    } else {
        let w = (-disc).sqrt();
        [Complex::new(p, w), Complex::new(p, -w)]
    }
}

/// Roots of s³ + a2 s² + a1 s + a0 about their mean μ = −a2/3.
pub(super) fn monic_cubic_roots(a0: f64, a1: f64, a2: f64) -> [Complex<f64>; 3] {
    let mu = -a2 / 3.0;
    // s = μ + y: y³ + p y + q with p = a1 − a2²/3, q = a0 − a1 a2/3 + 2 a2³/27.
    let p = a1 + a2 * mu;
    let q = a0 + mu * (a1 + 2.0 * a2 * mu / 3.0);
    depressed_cubic_roots(mu, p, q)
}
