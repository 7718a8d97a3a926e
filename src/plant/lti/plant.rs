//! [`Plant`] for [`LtiPlant`]: planning, flow, spending, sampling.

use super::*;

impl Plant for LtiPlant {
    type State = LtiState;
    type Signal = LtiSignal;

    fn axes(&self) -> usize {
        self.inner.d
    }
    fn inputs(&self) -> usize {
        self.inner.k
    }
    fn has_velocity(&self) -> bool {
        self.inner.velocity.is_some()
    }
    fn zero_signal(&self) -> LtiSignal {
        LtiSignal::default()
    }
    fn plan(&self, x: &LtiState, goal: &Goal, horizon: f64) -> LtiSignal {
        let m = self.inner.m;
        let h = self.horizon(horizon);
        let failed = LtiSignal {
            failed: true,
            ..LtiSignal::default()
        };
        let Some(l) = &h.chol else {
            return failed;
        };
        // λ = D⁻¹ (L Lᵀ)⁻¹ D⁻¹ (x_g − e^{AT} x), by two triangular solves.
        let free = h.phi.mul(x);
        let g = self.goal_state(goal);
        let mut d = [0.0; MAX_STATES];
        for ((di, gi), fi) in d.iter_mut().zip(&g).zip(&free).take(m) {
            *di = gi - fi;
        }
        let lambda = h.solve(l, m, &d);
        if lambda.iter().any(|v| !v.is_finite()) {
            return failed;
        }
        let mut f = [0.0; MAX_INPUTS];
        f[..self.inner.k].fill(1.0);
        LtiSignal {
            lambda,
            togo: horizon,
            f,
            failed: false,
        }
    }
    fn failed(&self, u: &LtiSignal) -> bool {
        u.failed
    }
    fn applied(&self, u: &LtiSignal, factors: &Factors) -> LtiSignal {
        let mut out = *u;
        for (o, f) in out.f.iter_mut().zip(factors).take(self.inner.k) {
            *o *= f;
        }
        out
    }
    fn flow(&self, x: &LtiState, u: &LtiSignal, tau: f64) -> LtiState {
        if self.limit < f64::INFINITY && tau > 0.0 && !u.is_zero() {
            return self.clipped(x, u, tau, &mut Spend::default());
        }
        self.flow_unclipped(x, u, tau)
    }
    fn spend(&self, u: &LtiSignal, tau: f64, spend: &mut Spend) {
        if tau > 0.0 && !u.is_zero() {
            if self.limit < f64::INFINITY {
                self.clipped(&[0.0; MAX_STATES], u, tau, spend);
                return;
            }
            let mu = self.mu_at(u, tau);
            self.spend_with(&self.step(tau), u, &mu, spend);
        }
    }
    fn plan_peak(&self, x: &LtiState, goal: &Goal, horizon: f64) -> f64 {
        // The unconstrained plan's sampled peak (never clipped).
        let u = self.plan(x, goal, horizon);
        if u.failed {
            return f64::INFINITY;
        }
        if u.is_zero() {
            return 0.0;
        }
        // The samples of spend_with over the whole plan, from its end.
        let rows = self.scan_rows(horizon);
        let mu = self.mu_at(&u, horizon);
        let m = self.inner.m;
        let mut peak: f64 = 0.0;
        for (c, fc) in u.f[..self.inner.k].iter().enumerate() {
            for row in rows[c * POINTS * m..(c + 1) * POINTS * m].chunks_exact(m) {
                let v: f64 = row.iter().zip(&mu).map(|(r, x)| r * x).sum();
                peak = peak.max((fc * v).abs());
            }
        }
        peak
    }
    fn scan_bound(&self, x: &LtiState, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>> {
        Some(ScanBound::Lti(self.grid_bound(x, goal, grid)))
    }
    fn advance(
        &self,
        x: &mut LtiState,
        plan: &mut LtiSignal,
        factors: &Factors,
        coasting: bool,
        tau: f64,
        spend: &mut Spend,
    ) {
        if coasting || plan.lambda.iter().all(|m| *m == 0.0) {
            *x = self.free(tau).mul(x);
            plan.togo -= tau;
            return;
        }
        let u = self.applied(plan, factors);
        if self.limit < f64::INFINITY {
            *x = self.clipped(x, &u, tau, spend);
            plan.togo -= tau;
            return;
        }
        // One lookup of each cache for the flow and the spend.
        let s = self.step(tau);
        let mu = self.mu_at(&u, tau);
        self.spend_with(&s, &u, &mu, spend);
        *x = self.flow_with(&s, x, &mu, &u.f[..self.inner.k]);
        plan.togo -= tau;
    }
    fn shift(&self, u: &LtiSignal, tau: f64) -> LtiSignal {
        LtiSignal {
            togo: u.togo - tau,
            ..*u
        }
    }
    fn position(&self, x: &LtiState, axis: usize) -> f64 {
        x[self.inner.position[axis.min(MAX_AXES - 1)]]
    }
    fn velocity(&self, x: &LtiState, axis: usize) -> Option<f64> {
        self.inner
            .velocity
            .map(|v| x[v[axis.min(MAX_AXES - 1)]])
    }
    fn input(&self, u: &LtiSignal, axis: usize, tau: f64) -> f64 {
        // Input component `axis` (0 beyond the input's width).
        if axis >= self.inner.k || u.is_zero() {
            return 0.0;
        }
        let v = self.inputs_at(&self.mu_at(u, tau), &u.f[..self.inner.k])[axis];
        v.clamp(-self.limit, self.limit)
    }
    fn kinematics(&self, x: &LtiState, u: &LtiSignal, axis: usize, tau: f64) -> [f64; 3] {
        let p = &self.inner;
        let f = &u.f[..p.k];
        let mu = if u.is_zero() {
            [0.0; MAX_STATES]
        } else {
            self.mu_at(u, tau)
        };
        let i = p.position[axis.min(MAX_AXES - 1)];
        // ẋ = Ax + B clip(FBᵀμ), ẍ = Aẋ + B d/dt clip(FBᵀμ), where
        // d/dt FBᵀμ = FBᵀ(−Aᵀμ) and a clipped component's derivative is 0.
        let mut mudot = [0.0; MAX_STATES];
        for (j, o) in mudot.iter_mut().enumerate().take(p.m) {
            *o = -(0..p.m).map(|r| p.a[(r, j)] * mu[r]).sum::<f64>();
        }
        let mut uu = self.inputs_at(&mu, f);
        let mut du = self.inputs_at(&mudot, f);
        for (c, d) in uu.iter_mut().zip(du.iter_mut()).take(p.k) {
            if c.abs() > self.limit {
                *c = c.clamp(-self.limit, self.limit);
                *d = 0.0;
            }
        }
        let lin = |z: &LtiState, v: &[f64; MAX_INPUTS], i: usize| {
            (0..p.m).map(|j| p.a[(i, j)] * z[j]).sum::<f64>()
                + (0..p.k).map(|c| p.b[(i, c)] * v[c]).sum::<f64>()
        };
        let mut xdot = [0.0; MAX_STATES];
        for (r, o) in xdot.iter_mut().enumerate().take(p.m) {
            *o = lin(x, &uu, r);
        }
        [x[i], xdot[i], lin(&xdot, &du, i)]
    }
    fn position_poly(&self, _x: &LtiState, _u: &LtiSignal, _axis: usize) -> Option<Poly> {
        None
    }
    fn position_rate(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        tau: f64,
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        let f = &u.f[..self.inner.k];
        if u.is_zero() {
            return self.position_rate_at(&self.flow_unclipped(x, u, tau), &[0.0; MAX_STATES], f);
        }
        // μ(τ) once, for the flow and the rate (`flow` would compute it too).
        let mu = self.mu_at(u, tau);
        let xt = if tau > 0.0 {
            self.flow_with(&self.step(tau), x, &mu, f)
        } else {
            *x
        };
        self.position_rate_at(&xt, &mu, f)
    }
    fn bisect_path(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)> {
        // μ is kept at both ends and the midpoint's is moved back from the
        // upper end by e^{Aᵀ·width} (the stable direction, and a cached
        // exponential: every width is the last one halved).
        let f = &u.f[..self.inner.k];
        let zero = u.is_zero();
        let mu = |tau: f64| {
            if zero {
                [0.0; MAX_STATES]
            } else {
                self.mu_at(u, tau)
            }
        };
        let mut xl = self.flow_unclipped(x, u, lo);
        let mut mul = mu(lo);
        let mut muh = mu(hi);
        let (p, r) = self.position_rate_at(&xl, &mul, f);
        if !(sign(lo, &p, &r) <= 0.0) {
            return None;
        }
        let xh = self.flow_unclipped(&xl, &LtiSignal { togo: u.togo - lo, ..*u }, hi - lo);
        let (p, r) = self.position_rate_at(&xh, &muh, f);
        if !(sign(hi, &p, &r) >= 0.0) {
            return None;
        }
        Some(halve(lo, hi, eps, |lo, width| {
            let mid = lo + width;
            let mum = if zero {
                mul
            } else {
                self.free(width).mul_t(&muh)
            };
            let xm = self.flow_with(&self.step(width), &xl, &mum, f);
            let (p, r) = self.position_rate_at(&xm, &mum, f);
            let below = sign(mid, &p, &r) < 0.0;
            if below {
                xl = xm;
                mul = mum;
            } else {
                muh = mum;
            }
            below
        }))
    }
    fn sample_path(
        &self,
        x: &LtiState,
        u: &LtiSignal,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    ) {
        if last < first {
            return;
        }
        let f = &u.f[..self.inner.k];
        let t0 = first as f64 * h;
        let x0 = self.flow_unclipped(x, u, t0);
        let step = self.step(h);
        // μ at every grid point, from the last one back with e^{Aᵀh}
        // (the stable direction: the costate is anchored at the plan's end).
        let n = last - first;
        let mut mus = vec![[0.0; MAX_STATES]; n + 1];
        if !u.is_zero() {
            let back = self.free(h);
            mus[n] = self.mu_at(u, last as f64 * h);
            for i in (0..n).rev() {
                mus[i] = back.mul_t(&mus[i + 1]);
            }
        }
        let mut xv = x0;
        for (i, mu) in mus.iter().enumerate() {
            if i > 0 {
                xv = self.flow_with(&step, &xv, mu, f);
            }
            let (p, r) = self.position_rate_at(&xv, mu, f);
            if !visit(first + i, &p, &r) {
                return;
            }
        }
    }
}
