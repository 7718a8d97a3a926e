//! The LTI plant under actuator limits (protocol.md "Actuator limits"): the
//! unclipped flow the estimators continue, and the exact flow of a clipped
//! segment.

use super::*;

impl LtiPlant {
    /// The exact flow under the unclipped input (the estimators continue
    /// it, protocol.md "Actuator limits").
    pub(super) fn flow_unclipped(&self, x: &LtiState, u: &LtiSignal, tau: f64) -> LtiState {
        if !(tau > 0.0) {
            return *x;
        }
        if u.is_zero() {
            return self.free(tau).mul(x);
        }
        let mu = self.mu_at(u, tau);
        self.flow_with(&self.step(tau), x, &mu, &u.f[..self.inner.k])
    }

    /// ∫₀^h e^{As} b_c ds: the state a constant unit input on column `c`
    /// adds over h (the top-right block of e^{[A b_c; 0 0]h}).
    pub(super) fn held_column(&self, c: usize, h: f64) -> LtiState {
        let p = &self.inner;
        let m = p.m;
        let mut aug = DMatrix::zeros(m + 1, m + 1);
        aug.view_mut((0, 0), (m, m)).copy_from(&(&p.a * h));
        for i in 0..m {
            aug[(i, m)] = p.b[(i, c)] * h;
        }
        let e = expm(&aug);
        let mut out = [0.0; MAX_STATES];
        for (i, o) in out.iter_mut().enumerate().take(m) {
            *o = e[(i, m)];
        }
        out
    }

    /// protocol.md "Actuator limits" for LTI plants: the state after `tau` under clip(u, ±U)
    /// (`u` the applied signal), adding its energy, peak and saturated time
    /// to `spend`. Breakpoints are bracketed on the peak's grid (both ends
    /// and SAMPLES interior points) and refined by bisection to 10⁻¹²·τ;
    /// between breakpoints the unclipped columns flow exactly through
    /// their Gramians and the clipped ones add ±U ∫e^{As}b_c ds.
    pub(super) fn clipped(&self, x: &LtiState, u: &LtiSignal, tau: f64, spend: &mut Spend) -> LtiState {
        let p = &self.inner;
        let k = p.k;
        let lim = self.limit;
        let f = &u.f[..k];
        let s = self.step(tau);
        let mu_end = self.mu_at(u, tau);
        let rows = self.peak_rows(&s);
        let mut samples = [[0.0; POINTS]; MAX_INPUTS];
        for (c, out) in samples.iter_mut().enumerate().take(k) {
            *out = rows.input(c, &mu_end, f[c]);
        }
        let grid = |j: usize, c: usize| samples[c][j];
        let n = POINTS;
        let over = (0..n).any(|j| (0..k).any(|c| grid(j, c).abs() > lim));
        if !over {
            self.spend_with(&s, u, &mu_end, spend);
            return self.flow_with(&s, x, &mu_end, f);
        }
        // Component c's input at local time t (exact).
        let at = |c: usize, t: f64| self.inputs_at(&self.mu_at(u, t), f)[c];
        let h = tau / (SAMPLES + 1) as f64;
        let mut breaks = vec![0.0];
        for c in 0..k {
            for j in 0..n - 1 {
                let (a, b) = (grid(j, c).abs() - lim, grid(j + 1, c).abs() - lim);
                if (a > 0.0) == (b > 0.0) {
                    continue;
                }
                let (mut lo, mut hi) = (j as f64 * h, (j + 1) as f64 * h);
                let lo_over = a > 0.0;
                while hi - lo > 1e-12 * tau {
                    let mid = 0.5 * (lo + hi);
                    if !(mid > lo && mid < hi) {
                        break;
                    }
                    if (at(c, mid).abs() > lim) == lo_over {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                breaks.push(0.5 * (lo + hi));
            }
        }
        breaks.push(tau);
        breaks.sort_unstable_by(f64::total_cmp);
        let mut xa = *x;
        for w in breaks.windows(2) {
            let (a, b) = (w[0], w[1]);
            let len = b - a;
            if !(len > 0.0) {
                continue;
            }
            let mid = self.inputs_at(&self.mu_at(u, 0.5 * (a + b)), f);
            let piece = self.step(len);
            let mu_b = self.mu_at(u, b);
            let mut nx = piece.phi.mul(&xa);
            let mut any = false;
            for c in 0..k {
                if mid[c].abs() > lim {
                    any = true;
                    let held = self.held_column(c, len);
                    let v = lim.copysign(mid[c]);
                    for (o, g) in nx.iter_mut().zip(&held).take(p.m) {
                        *o += v * g;
                    }
                    spend.energy += 0.5 * lim * lim * len;
                } else if f[c] != 0.0 {
                    piece.w[c].mul_add(&mu_b, f[c], &mut nx);
                    spend.energy += 0.5 * f[c] * f[c] * piece.w[c].quad(&mu_b);
                }
            }
            if any {
                spend.saturated += len;
            }
            xa = nx;
        }
        // Some grid value exceeds U: the clipped input reaches it.
        spend.peak = spend.peak.max(lim);
        xa
    }
}
