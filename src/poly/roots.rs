//! Complex roots of small real polynomials (companion-matrix eigenvalues).
//!
//! Used by the ETA root rule ([`crate::estimate`]) and by exact peak
//! detection of high-degree inputs ([`super::Poly::max_abs_on`]).

use nalgebra::{Complex, SMatrix, Schur};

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
                        out.extend(s.complex_eigenvalues().iter().copied());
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
                        out.extend(s.complex_eigenvalues().iter().copied());
                    }
                }
            }
        };
    }
    companion!(2 3 4 5 6 7 8);
    // Eigenvalues of a finite matrix are finite unless the iteration failed.
    out.retain(|z| z.re.is_finite() && z.im.is_finite());
}

/// Eigenvalues of the upper Hessenberg matrix `h[..n][..n]` (destroyed),
/// appended to `out`: the Francis double-shift QR iteration with the
/// classical small-subdiagonal deflation test, exceptional shifts after 10
/// and 20 iterations without deflation, and updates restricted to the
/// active block (eigenvalues only). A deflated 2×2 or 3×3 block is solved
/// in closed form (the 3×3 one about its trace, so a cluster's mean is
/// exact to rounding). `hint` is the shift of the first sweep, and turns on
/// the cluster shifts and split of [`complex_roots_near`]. `None` (and
/// nothing appended) when an eigenvalue takes more than 30 iterations or a
/// value is not finite; else where in `out` the three eigenvalues of a
/// cluster block split off early start, if one was.
fn hessenberg_eigenvalues<const N: usize>(
    h: &mut [[f64; N]; N],
    n: usize,
    hint: Option<f64>,
    out: &mut Vec<Complex<f64>>,
) -> Option<Option<usize>> {
    const EPS: f64 = f64::EPSILON;
    // A trailing cluster block is split off below this subdiagonal (·‖H‖).
    const CLUSTER_SPLIT: f64 = 1e-12;
    let mut norm = 0.0;
    for (i, row) in h.iter().enumerate().take(n) {
        norm += row[i.saturating_sub(1)..n]
            .iter()
            .fold(0.0, |a, v| a + v.abs());
    }
    if !norm.is_finite() {
        return None;
    }
    let mut found = [Complex::new(0.0, 0.0); N];
    // The active block is rows and columns l..=nn with nn = hi − 1.
    let mut hi = n;
    // Accumulated exceptional shifts.
    let mut shift = 0.0;
    let mut split = None;
    let mut its = 0;
    while hi > 0 {
        let nn = hi - 1;
        // The lowest l with a negligible h[l][l−1]: the block l..=nn is
        // unreduced.
        let mut l = nn;
        while l >= 1 {
            let mut s = h[l - 1][l - 1].abs() + h[l][l].abs();
            if s == 0.0 {
                s = norm;
            }
            if h[l][l - 1].abs() <= EPS * s {
                h[l][l - 1] = 0.0;
                break;
            }
            l -= 1;
        }
        // Whether the trailing 3×3 block holds a cluster the hinted shifts
        // have turned there: its own subdiagonals already small.
        let clustered = hint.is_some()
            && hi == n
            && nn >= 3
            && its >= 1
            && h[nn][nn - 1].abs() + h[nn - 1][nn - 2].abs() <= 1e-2 * norm;
        if clustered && l + 3 < nn && h[nn - 2][nn - 3].abs() <= CLUSTER_SPLIT * norm {
            // The cluster is decoupled from the other roots as far as
            // rounding lets it be (a nearly defective block stalls there):
            // split it off and solve it in closed form.
            h[nn - 2][nn - 3] = 0.0;
            l = nn - 2;
            split = Some(l);
        }
        let mut x = h[nn][nn];
        if l == nn {
            // One real eigenvalue deflates.
            found[nn] = Complex::new(x + shift, 0.0);
            hi -= 1;
            its = 0;
            continue;
        }
        let mut y = h[nn - 1][nn - 1];
        let mut w = h[nn][nn - 1] * h[nn - 1][nn];
        if l == nn - 1 {
            // A 2×2 block deflates: a real pair or a complex conjugate pair.
            let p = 0.5 * (y - x);
            let q = p * p + w;
            let z = q.abs().sqrt();
            let x = x + shift;
            if q >= 0.0 {
                let z = p + z.copysign(p);
                found[nn - 1] = Complex::new(x + z, 0.0);
                found[nn] = Complex::new(if z != 0.0 { x - w / z } else { x + z }, 0.0);
            } else {
                found[nn - 1] = Complex::new(x + p, z);
                found[nn] = Complex::new(x + p, -z);
            }
            hi -= 2;
            its = 0;
            continue;
        }
        if l + 2 == nn {
            // A 3×3 block deflates.
            let b = [
                [h[l][l], h[l][l + 1], h[l][l + 2]],
                [h[l + 1][l], h[l + 1][l + 1], h[l + 1][l + 2]],
                [0.0, h[l + 2][l + 1], h[l + 2][l + 2]],
            ];
            let z = eigenvalues_3x3(&b);
            for (k, v) in z.into_iter().enumerate() {
                found[l + k] = v + shift;
            }
            hi -= 3;
            its = 0;
            continue;
        }
        if its == 30 {
            return None;
        }
        if its == 10 || its == 20 {
            // Exceptional shift.
            shift += x;
            for (i, row) in h.iter_mut().enumerate().take(nn + 1) {
                row[i] -= x;
            }
            let s = h[nn][nn - 1].abs() + h[nn - 1][nn - 2].abs();
            x = 0.75 * s;
            y = x;
            w = -0.4375 * s * s;
        }
        if let Some(c0) = hint.filter(|_| hi == n && its == 0 && nn >= 3) {
            // Both shifts at the expected cluster.
            x = c0 - shift;
            y = x;
            w = 0.0;
        } else if clustered && its < 6 {
            // Both shifts at the trailing block's mean (trace / 3): a
            // cluster decouples from the other roots at a rate
            // (spread / distance)² a sweep, where the trailing 2×2 block's
            // own shifts chase single members of it only linearly.
            x = (h[nn - 2][nn - 2] + h[nn - 1][nn - 1] + h[nn][nn]) / 3.0;
            y = x;
            w = 0.0;
        }
        its += 1;
        // The double shift's first column, started at the highest m ≥ l
        // whose two consecutive subdiagonals make the bulge negligible above.
        let mut m = nn - 2;
        let (mut p, mut q, mut r);
        loop {
            let z = h[m][m];
            let r0 = x - z;
            let s0 = y - z;
            p = (r0 * s0 - w) / h[m + 1][m] + h[m][m + 1];
            q = h[m + 1][m + 1] - z - r0 - s0;
            r = h[m + 2][m + 1];
            let s = p.abs() + q.abs() + r.abs();
            p /= s;
            q /= s;
            r /= s;
            if m == l {
                break;
            }
            let u = h[m][m - 1].abs() * (q.abs() + r.abs());
            let v = p.abs() * (h[m - 1][m - 1].abs() + z.abs() + h[m + 1][m + 1].abs());
            if u <= EPS * v {
                break;
            }
            m -= 1;
        }
        for i in m + 2..=nn {
            h[i][i - 2] = 0.0;
            if i != m + 2 {
                h[i][i - 3] = 0.0;
            }
        }
        // Chase the bulge down with 3×3 Householder reflections.
        for k in m..nn {
            let mut scale = 0.0;
            if k != m {
                p = h[k][k - 1];
                q = h[k + 1][k - 1];
                r = if k + 1 != nn { h[k + 2][k - 1] } else { 0.0 };
                scale = p.abs() + q.abs() + r.abs();
                if scale != 0.0 {
                    p /= scale;
                    q /= scale;
                    r /= scale;
                }
            }
            let s = (p * p + q * q + r * r).sqrt().copysign(p);
            if s == 0.0 {
                continue;
            }
            if k == m {
                if l != m {
                    h[k][k - 1] = -h[k][k - 1];
                }
            } else {
                h[k][k - 1] = -s * scale;
            }
            p += s;
            let (vx, vy, vz) = (p / s, q / s, r / s);
            q /= p;
            r /= p;
            if k + 1 != nn {
                // Rows k, k+1, k+2 over columns k..=nn, then columns k,
                // k+1, k+2 over rows l..=min(k+3, nn).
                let (upper, lower) = h.split_at_mut(k + 1);
                let (mid, low) = lower.split_at_mut(1);
                let (r0, r1, r2) = (
                    &mut upper[k][k..=nn],
                    &mut mid[0][k..=nn],
                    &mut low[0][k..=nn],
                );
                for ((a, b), c) in r0.iter_mut().zip(r1.iter_mut()).zip(r2.iter_mut()) {
                    let t = *a + q * *b + r * *c;
                    *c -= t * vz;
                    *b -= t * vy;
                    *a -= t * vx;
                }
                for row in h.iter_mut().take(nn.min(k + 3) + 1).skip(l) {
                    let w3 = &mut row[k..k + 3];
                    let t = vx * w3[0] + vy * w3[1] + vz * w3[2];
                    w3[2] -= t * r;
                    w3[1] -= t * q;
                    w3[0] -= t;
                }
            } else {
                // The last reflection acts on two rows and columns.
                let (upper, lower) = h.split_at_mut(k + 1);
                let (r0, r1) = (&mut upper[k][k..=nn], &mut lower[0][k..=nn]);
                for (a, b) in r0.iter_mut().zip(r1.iter_mut()) {
                    let t = *a + q * *b;
                    *b -= t * vy;
                    *a -= t * vx;
                }
                for row in h.iter_mut().take(nn + 1).skip(l) {
                    let w2 = &mut row[k..k + 2];
                    let t = vx * w2[0] + vy * w2[1];
                    w2[1] -= t * q;
                    w2[0] -= t;
                }
            }
        }
    }
    if found[..n]
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return None;
    }
    out.extend_from_slice(&found[..n]);
    Some(split)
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

/// Eigenvalues of a real 3×3 matrix from its characteristic polynomial
/// about the mean μ = trace/3: λ = μ + y with y³ + p y + q = 0 (the
/// depressed cubic, solved by Cardano's formula in its cancellation-free
/// form when it has one real root, by the trigonometric form when three).
/// The roots' sum is 3μ to rounding however tight they cluster.
fn eigenvalues_3x3(b: &[[f64; 3]; 3]) -> [Complex<f64>; 3] {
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
fn depressed_cubic_roots(mu: f64, p: f64, q: f64) -> [Complex<f64>; 3] {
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

/// Largest degree [`factor_near`] handles (the ETA polynomials of chains
/// of up to three integrators).
const FACTOR_MAX: usize = 5;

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
fn factor_near(c: &[f64], hint: f64, out: &mut Vec<Complex<f64>>) -> bool {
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
fn split_near<const M: usize, const K: usize>(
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
const FACTOR_NEAR: f64 = 0.1;

/// … and one further away when within this many times its distance from
/// the factor's nearest other root.
const FACTOR_GAPS: f64 = 4.0;

/// Least distance (in the polynomial's variable, s = τ/H for the root
/// rule) between the roots of the two factors [`factor_near`] accepts:
/// fifty cluster radii (protocol.md "ETA estimators"), so no cluster straddles the factors.
const FACTOR_SEPARATION: f64 = 1e-2;

/// `x` with Σ_j x_j·col_j = b for M = 2 or 3 columns, by cofactors (one
/// division; a Newton step needs no more than a rough solve, its accuracy
/// comes from the residual); `None` for a singular or non-finite system.
#[inline(always)]
fn solve_columns<const M: usize>(col: &[[f64; M]; M], b: &[f64; M]) -> Option<[f64; M]> {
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

/// Roots of s² + a1 s + a0: a real pair without cancellation (the larger
/// one first, the other from the product), or a conjugate pair.
fn monic_quadratic_roots(a0: f64, a1: f64) -> [Complex<f64>; 2] {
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
fn monic_cubic_roots(a0: f64, a1: f64, a2: f64) -> [Complex<f64>; 3] {
    let mu = -a2 / 3.0;
    // s = μ + y: y³ + p y + q with p = a1 − a2²/3, q = a0 − a1 a2/3 + 2 a2³/27.
    let p = a1 + a2 * mu;
    let q = a0 + mu * (a1 + 2.0 * a2 * mu / 3.0);
    depressed_cubic_roots(mu, p, q)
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
