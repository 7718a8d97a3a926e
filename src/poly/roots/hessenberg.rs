//! The shifted QR iteration on an upper Hessenberg matrix (eigenvalues
//! only), with the closed-form deflation of 2×2 and 3×3 blocks and the
//! cluster shifts and split of [`super::complex_roots_near`].

use super::*;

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
pub(super) fn hessenberg_eigenvalues<const N: usize>(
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
