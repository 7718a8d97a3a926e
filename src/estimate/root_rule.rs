//! The root rule shared by the polynomial ETA estimators (protocol.md "ETA estimators"): trim,
//! complex roots, single-linkage clusters, the largest kept real part.
//! The roots themselves come from [`crate::poly::roots`].

use crate::poly::Poly;
use crate::poly::roots::{complex_roots, complex_roots_near, complex_roots_reference};
use nalgebra::Complex;
use std::cell::RefCell;

/// Tolerances of the root rule, all from protocol.md "ETA estimators".
pub mod rule {
    /// Leading coefficients with |c_k|·H^k ≤ TRIM·max_j |c_j|·H^j are rounding noise.
    pub const TRIM: f64 = 1e-9;
    /// An axis whose every |c_k|·H^k ≤ ZERO·max(1, |p|, |p_T|) is identically zero.
    pub const ZERO: f64 = 1e-12;
    /// Roots closer than CLUSTER·H belong to one cluster (single linkage).
    pub const CLUSTER: f64 = 2e-4;
    /// A cluster mean with |Im| ≤ IMAG is real.
    pub const IMAG: f64 = 1e-3;
}

/// Scratch space for [`largest_real_cluster`], reused across calls.
#[derive(Default, Debug, Clone)]
pub struct RootScratch {
    scaled: Vec<f64>,
    roots: Vec<Complex<f64>>,
    parent: Vec<usize>,
    sums: Vec<(Complex<f64>, usize)>,
}

/// What the root rule concluded for one axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisRoot {
    /// The axis is identically zero (already on the target's track).
    Zero,
    /// No kept cluster.
    None,
    /// Largest kept cluster mean (local time τ > 0).
    At(f64),
}

/// The root rule of protocol.md "ETA estimators" for `r(τ) = Σ c_k τ^k`: trim rounding-level
/// leading coefficients, find complex roots, merge clusters closer than
/// 2·10⁻⁴·H by single linkage into their complex mean, keep means with
/// |Im| ≤ 10⁻³ and Re > 0, return the largest kept real part.
/// `zero_scale` is max(1, |p(t_k)|, |p_T(t_k)|).
pub fn largest_real_cluster(c: &[f64], h: f64, zero_scale: f64, s: &mut RootScratch) -> AxisRoot {
    cluster_rule(c, h, zero_scale, s, Roots::Plain(complex_roots))
}

/// [`largest_real_cluster`] for a polynomial whose roots are expected to
/// cluster near τ = `hint` (the agent's t_f: a rest-to-rest plan puts an
/// n-fold root there). The hint only speeds the root step up
/// ([`complex_roots_near`]); the outcome is the same to rounding.
pub fn largest_real_cluster_near(
    c: &[f64],
    h: f64,
    zero_scale: f64,
    hint: f64,
    s: &mut RootScratch,
) -> AxisRoot {
    probe::see(c, h, zero_scale, hint);
    cluster_rule(c, h, zero_scale, s, Roots::Near(hint / h))
}

/// [`largest_real_cluster`] with the roots from the general Schur
/// decomposition ([`complex_roots_reference`]): the reference the
/// specialised root step is tested against.
pub fn largest_real_cluster_reference(
    c: &[f64],
    h: f64,
    zero_scale: f64,
    s: &mut RootScratch,
) -> AxisRoot {
    cluster_rule(c, h, zero_scale, s, Roots::Plain(complex_roots_reference))
}

/// Where [`cluster_rule`] takes its roots from.
#[derive(Clone, Copy)]
enum Roots {
    Plain(fn(&[f64], &mut Vec<Complex<f64>>)),
    /// [`complex_roots_near`] with the hint in s = τ/H units.
    Near(f64),
}

/// Test support: records the inputs of every [`largest_real_cluster_near`] call
/// made on this thread while recording is on, so that a test can replay
/// the polynomials real runs produce through another root step. Off, it
/// costs one thread-local `RefCell` borrow per call.
#[doc(hidden)]
pub mod probe {
    use super::RefCell;

    /// One recorded call: the coefficients, H and the zero scale.
    #[derive(Clone, Debug)]
    pub struct Call {
        /// Coefficients of r(τ), lowest first.
        pub c: Vec<f64>,
        /// The horizon H.
        pub h: f64,
        /// max(1, |p|, |p_T|).
        pub zero_scale: f64,
        /// Where the roots were expected to cluster (τ).
        pub hint: f64,
    }

    thread_local! {
        static CALLS: RefCell<Option<Vec<Call>>> = const { RefCell::new(None) };
    }

    /// Starts recording on this thread (dropping anything recorded).
    pub fn start() {
        CALLS.with(|c| *c.borrow_mut() = Some(Vec::new()));
    }

    /// Stops recording and returns what was recorded.
    pub fn stop() -> Vec<Call> {
        CALLS.with(|c| c.borrow_mut().take()).unwrap_or_default()
    }

    /// The calls recorded so far (recording goes on).
    pub fn count() -> usize {
        CALLS.with(|c| c.borrow().as_ref().map_or(0, Vec::len))
    }

    #[inline]
    pub(super) fn see(c: &[f64], h: f64, zero_scale: f64, hint: f64) {
        CALLS.with(|calls| {
            if let Some(v) = calls.borrow_mut().as_mut() {
                v.push(Call {
                    c: c.to_vec(),
                    h,
                    zero_scale,
                    hint,
                });
            }
        });
    }
}

fn cluster_rule(c: &[f64], h: f64, zero_scale: f64, s: &mut RootScratch, roots: Roots) -> AxisRoot {
    if c.iter().any(|v| !v.is_finite()) || !(h > 0.0) {
        return AxisRoot::None;
    }
    // Work in s = τ/H: coefficient k becomes c_k H^k (the trimming measure).
    s.scaled.clear();
    let mut pw = 1.0;
    for &ck in c {
        s.scaled.push(ck * pw);
        pw *= h;
    }
    let max = s.scaled.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !max.is_finite() {
        return AxisRoot::None;
    }
    if max <= rule::ZERO * zero_scale.max(1.0) {
        return AxisRoot::Zero;
    }
    while let Some(&last) = s.scaled.last() {
        if last.abs() <= rule::TRIM * max {
            s.scaled.pop();
        } else {
            break;
        }
    }
    match roots {
        Roots::Plain(f) => f(&s.scaled, &mut s.roots),
        Roots::Near(hint) => complex_roots_near(&s.scaled, hint, &mut s.roots),
    }
    let n = s.roots.len();
    if n == 0 {
        return AxisRoot::None;
    }
    // Single linkage: union-find over pairs closer than δ (in s units, δ/H).
    s.parent.clear();
    s.parent.extend(0..n);
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    for i in 0..n {
        for j in i + 1..n {
            if (s.roots[i] - s.roots[j]).norm_sqr() < rule::CLUSTER * rule::CLUSTER {
                let (a, b) = (find(&mut s.parent, i), find(&mut s.parent, j));
                if a != b {
                    s.parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    s.sums.clear();
    s.sums.resize(n, (Complex::new(0.0, 0.0), 0));
    for i in 0..n {
        let r = find(&mut s.parent, i);
        s.sums[r].0 += s.roots[i];
        s.sums[r].1 += 1;
    }
    // The largest kept mean, in s units, with the size of its cluster.
    let mut best: Option<(f64, usize)> = None;
    for &(sum, count) in &s.sums {
        if count == 0 {
            continue;
        }
        let mean = sum / count as f64;
        if mean.im.abs() * h <= rule::IMAG && mean.re > 0.0 && best.is_none_or(|b| mean.re > b.0) {
            best = Some((mean.re, count));
        }
    }
    match best {
        None => AxisRoot::None,
        // A lone real root near a cluster it does not join (a nearly
        // multiple root, as a disturbed rest-to-rest plan gives) comes out
        // of any eigenvalue method only to about ε^(1/3) relative; Newton
        // steps with compensated evaluation make it accurate to rounding.
        Some((x, 1)) => AxisRoot::At(polish(&s.scaled, x) * h),
        Some((x, _)) => AxisRoot::At(x * h),
    }
}

/// Newton steps on `Σ c_k x^k` from the simple real root estimate `x0`,
/// with the value by compensated Horner (as accurate as if computed in
/// twice the working precision): at most four steps, each kept only while
/// it reduces |value|, and never further than 10⁻⁶ from `x0` in all (the
/// step refines a root, it never jumps to another one).
fn polish(c: &[f64], x0: f64) -> f64 {
    let mut x = x0;
    let (mut fx, _) = value_and_slope(c, x);
    for _ in 0..4 {
        let (f, d) = (fx, value_and_slope(c, x).1);
        if f == 0.0 || d == 0.0 || !d.is_finite() {
            break;
        }
        let next = x - f / d;
        let (fn_, _) = value_and_slope(c, next);
        if !(fn_.abs() < f.abs()) || (next - x0).abs() > 1e-6 * x0.abs().max(1.0) {
            break;
        }
        let step = (next - x).abs();
        x = next;
        fx = fn_;
        if step <= 4.0 * f64::EPSILON * x.abs() {
            break;
        }
    }
    x
}

/// The value of `Σ c_k x^k` by compensated Horner (error-free transforms:
/// Knuth's two-sum, Dekker's two-product) and its derivative by plain
/// Horner.
fn value_and_slope(c: &[f64], x: f64) -> (f64, f64) {
    fn two_sum(a: f64, b: f64) -> (f64, f64) {
        let s = a + b;
        let z = s - a;
        (s, (a - (s - z)) + (b - z))
    }
    fn split(a: f64) -> (f64, f64) {
        let t = 134_217_729.0 * a; // 2^27 + 1
        let hi = t - (t - a);
        (hi, a - hi)
    }
    fn two_product(a: f64, b: f64) -> (f64, f64) {
        let p = a * b;
        let ((ah, al), (bh, bl)) = (split(a), split(b));
        (p, al * bl - (((p - ah * bh) - al * bh) - ah * bl))
    }
    let Some((&last, rest)) = c.split_last() else {
        return (0.0, 0.0);
    };
    let (mut s, mut err, mut d) = (last, 0.0, 0.0);
    for &ck in rest.iter().rev() {
        d = d * x + s;
        let (p, pe) = two_product(s, x);
        let (sum, se) = two_sum(p, ck);
        s = sum;
        err = err * x + (pe + se);
    }
    (s + err, d)
}

/// The root rule with its horizon and scratch space: what a polynomial
/// estimator calls once per axis.
#[derive(Clone, Debug)]
pub struct RootRule {
    /// H = t_max − t0.
    horizon: f64,
    t_max: f64,
    scratch: RootScratch,
}

impl RootRule {
    /// The rule for a run from `t0` to `t_max`.
    pub fn new(t0: f64, t_max: f64) -> RootRule {
        RootRule {
            horizon: t_max - t0,
            t_max,
            scratch: RootScratch::default(),
        }
    }

    /// The axis ETA (absolute time) from the position model `p` of one axis
    /// at `tk`, against the goal's motion `goal` (both polynomials in
    /// τ = t − t_k, [`super::AgentView::goal_poly`]); `None`
    /// when the axis gives no estimate (identically zero, no kept root, or
    /// beyond t_max). `p0` is the agent's position at t_k; `tf` its
    /// current final time, where the roots are looked for first.
    pub fn axis_eta(&mut self, tk: f64, tf: f64, p: &Poly, p0: f64, goal: &Poly) -> Option<f64> {
        let r = p.sub(goal);
        let goal_now = goal.coeffs().first().copied().unwrap_or(0.0);
        let zero_scale = 1f64.max(p0.abs()).max(goal_now.abs());
        let found = largest_real_cluster_near(
            r.coeffs(),
            self.horizon,
            zero_scale,
            tf - tk,
            &mut self.scratch,
        );
        match found {
            AxisRoot::At(tau) => {
                let eta = tk + tau;
                (eta <= self.t_max).then_some(eta)
            }
            AxisRoot::Zero | AxisRoot::None => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::roots::from_roots;

    fn sorted_real(c: &[f64]) -> Vec<f64> {
        let mut out = Vec::new();
        complex_roots(c, &mut out);
        let mut re: Vec<f64> = out.iter().map(|z| z.re).collect();
        re.sort_by(f64::total_cmp);
        re
    }

    #[test]
    fn simple_real_roots() {
        let r = sorted_real(&from_roots(&[1.0, 2.5, -3.0, 7.0]));
        for (a, b) in r.iter().zip([-3.0, 1.0, 2.5, 7.0]) {
            assert!((a - b).abs() < 1e-10);
        }
    }

    #[test]
    fn complex_pair_and_real_root() {
        // (x² + 2x + 5)(x − 3): roots −1 ± 2i and 3.
        let c = [-15.0, -1.0, -1.0, 1.0];
        let mut out = Vec::new();
        complex_roots(&c, &mut out);
        assert_eq!(out.len(), 3);
        let pair: Vec<_> = out.iter().filter(|z| z.im.abs() > 1.0).collect();
        assert_eq!(pair.len(), 2);
        for z in pair {
            assert!((z.re + 1.0).abs() < 1e-10 && (z.im.abs() - 2.0).abs() < 1e-10);
        }
        let mut s = RootScratch::default();
        assert_root(largest_real_cluster(&c, 10.0, 1.0, &mut s), 3.0);
    }

    fn assert_root(r: AxisRoot, x: f64) {
        match r {
            AxisRoot::At(t) => assert!((t - x).abs() < 1e-9, "{t} vs {x}"),
            other => panic!("expected a root at {x}, got {other:?}"),
        }
    }

    #[test]
    fn double_and_triple_roots_come_back_as_their_centre() {
        let mut s = RootScratch::default();
        // Double root at 4, simple root at 1.
        let c = from_roots(&[4.0, 4.0, 1.0]);
        assert_root(largest_real_cluster(&c, 60.0, 1.0, &mut s), 4.0);
        // Triple root at 16.0275 times a quadratic with complex roots.
        let mut c = from_roots(&[16.0275, 16.0275, 16.0275]);
        let q = [5.0, 2.0, 1.0];
        let mut prod = vec![0.0; c.len() + 2];
        for (i, a) in c.iter().enumerate() {
            for (j, b) in q.iter().enumerate() {
                prod[i + j] += a * b;
            }
        }
        c = prod;
        assert_root(largest_real_cluster(&c, 60.0, 1.0, &mut s), 16.0275);
    }

    #[test]
    fn numerically_split_triple_root_is_its_centre() {
        // Roots 20 − 1e-3, 20 + 5e-4 ± 8.7e-4 i: a triple root split the way
        // rounding splits it (one real, a complex pair), ~2e-3 apart.
        let e = 1e-3;
        let (a, b, w) = (20.0 - e, 20.0 + e / 2.0, e * 0.866);
        // (x − a)((x − b)² + w²)
        let q = [b * b + w * w, -2.0 * b, 1.0];
        let c = [-a * q[0], q[0] - a * q[1], q[1] - a * q[2], 1.0];
        let mut s = RootScratch::default();
        assert_root(largest_real_cluster(&c, 60.0, 1.0, &mut s), 20.0);
        // The thesis's plain "largest real root" would have returned a − or
        // dropped the pair: the rule must differ from that here.
        assert!((a - 20.0).abs() > 1e-4);
    }

    #[test]
    fn separated_roots_stay_separate_and_negative_or_complex_are_dropped() {
        let mut s = RootScratch::default();
        // Roots −2, 3, 3.5 (separated by far more than 2e-4·H = 0.002).
        let c = from_roots(&[-2.0, 3.0, 3.5]);
        assert_root(largest_real_cluster(&c, 10.0, 1.0, &mut s), 3.5);
        // Only negative and complex roots: no estimate.
        let c = [5.0 * 2.0, 2.0 * 2.0 + 5.0, 2.0 + 2.0, 1.0]; // (x+2)(x²+2x+5)
        assert_eq!(largest_real_cluster(&c, 10.0, 1.0, &mut s), AxisRoot::None);
        // Identically zero.
        assert_eq!(
            largest_real_cluster(&[1e-14, 0.0, 1e-16], 10.0, 1.0, &mut s),
            AxisRoot::Zero
        );
        // Rounding-level leading coefficient is trimmed: 1e-20 x³ + (x − 2).
        assert_root(
            largest_real_cluster(&[-2.0, 1.0, 0.0, 1e-20], 10.0, 1.0, &mut s),
            2.0,
        );
    }
}
