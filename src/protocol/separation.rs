//! min_separation (protocol.md "Agents"): the smallest distance between any two agents
//! from t0 to the last arrival (or t_max).
//!
//! Between two consecutive events no agent changes its applied input, so
//! every pair's relative position is one exact flow over the interval.
//! For two chains it is a polynomial: the squared distance is a polynomial
//! whose minimum over [0, τ] is at an end or at a real root of its
//! derivative (exact). A pair with another plant, or with an agent whose
//! input is clipped inside the interval (actuator limits, protocol.md "Actuator limits"), is
//! sampled at both ends and [`SAMPLES`] interior points, and every interior
//! local minimum of the sampled squared distances that could matter is
//! refined by parabolic interpolation between its neighbouring samples
//! (a private `refine`): two agents passing through each other between samples
//! give a distance near 0, not half a sample step's travel. The cost is one pass over the N(N−1)/2
//! pairs per event, so validation limits the feature to 1 000 agents.

use super::Scenario;
use super::agent::Agent;
use super::avoidance::{Avoidance, AvoidanceMetrics};
use crate::metric::metric_group;
use crate::plant::{AnySignal, AnyState, MAX_AXES, Plant};
use crate::poly::Poly;
use crate::poly::roots::complex_roots_reference;
use nalgebra::Complex;

/// Interior sample points per interval for pairs without polynomial motion.
pub const SAMPLES: usize = 32;

/// Most evaluations of [`refine`].
const REFINE_STEPS: usize = 40;

/// The smallest value of `f` found on [a, b] from the bracket's interior
/// point `x` (value `fx` ≤ f(a), f(b), given as `fa`, `fb`): successive
/// parabolic interpolation through the bracket and its best point — exact
/// in one step for a quadratic, which a squared distance is near its
/// minimum — with a golden-section step into the larger side whenever the
/// parabola's vertex is not strictly inside or its step is not under half
/// the step before the last (Brent's rule), until the step or the bracket
/// is below 10⁻¹³ of the interval or [`REFINE_STEPS`] evaluations.
fn refine(
    mut f: impl FnMut(f64) -> f64,
    (a, fa): (f64, f64),
    (x, fx): (f64, f64),
    (b, fb): (f64, f64),
) -> f64 {
    const G: f64 = 0.381_966_011_250_105_1; // (3 − √5)/2
    let (mut a, mut fa, mut x, mut fx, mut b, mut fb) = (a, fa, x, fx, b, fb);
    let tol = 1e-13 * (b - a);
    // The last two steps (Brent's rule: a parabolic step must be under half
    // the one before the last, else it creeps, as on a quartic's flat
    // minimum, and a golden step is taken).
    let (mut last, mut before) = (b - a, b - a);
    for _ in 0..REFINE_STEPS {
        if !(b - a > tol) {
            break;
        }
        // Vertex of the parabola through (a, fa), (x, fx), (b, fb).
        let (p, q) = ((x - a) * (fx - fb), (x - b) * (fx - fa));
        let den = 2.0 * (p - q);
        let mut u = x - ((x - a) * p - (x - b) * q) / den;
        let inside = u > a && u < b && u != x && den != 0.0 && (u - x).abs() < 0.5 * before;
        if !inside {
            u = if x - a > b - x {
                x - G * (x - a)
            } else {
                x + G * (b - x)
            };
        }
        let fu = f(u);
        let step = (u - x).abs();
        (before, last) = (last, step);
        if fu <= fx {
            if u < x {
                (b, fb) = (x, fx);
            } else {
                (a, fa) = (x, fx);
            }
            (x, fx) = (u, fu);
        } else if u < x {
            (a, fa) = (u, fu);
        } else {
            (b, fb) = (u, fu);
        }
        if inside && step <= tol {
            break;
        }
    }
    fx.min(fa).min(fb)
}

/// The minimum near sample `j` of squared distances `d2` sampled on an
/// interval of length `tau`, refined by [`refine`] with `at(s)` when `j`
/// is an interior strict local minimum that could come below `matters` (within
/// twice the larger distance step next to it); `d2[j]` otherwise.
fn refined(
    d2: &[f64; SAMPLES + 2],
    j: usize,
    tau: f64,
    matters: f64,
    at: impl FnMut(f64) -> f64,
) -> f64 {
    // A strict minimum on one side at least: on a plateau (agents at rest)
    // every sample would be one.
    let (g, gl, gn) = (d2[j], d2[j - 1], d2[j + 1]);
    if !(g <= gl && g <= gn && (g < gl || g < gn)) {
        return g;
    }
    let (r, l, n) = (g.sqrt(), gl.sqrt(), gn.sqrt());
    let reach = 2.0 * (l - r).max(n - r);
    if !(r - reach < matters.sqrt()) {
        return g;
    }
    let h = tau / (SAMPLES + 1) as f64;
    let s = |k: usize| h * k as f64;
    refine(at, (s(j - 1), gl), (s(j), g), (s(j + 1), gn))
}

/// Σ_{k≥1} |c_k| t^k: a bound on |p(τ) − p(0)| over τ ∈ [0, t] for the
/// polynomial with coefficients `c`.
fn reach(c: &[f64], t: f64) -> f64 {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(k, ck)| ck.abs() * t.powi(k as i32))
        .sum()
}

/// The smallest squared distance over τ ∈ [0, t] between two agents whose
/// per-axis position difference is the polynomial `e[axis]` (axes 0..d):
/// the squared distance at both ends and at every real root of its
/// derivative inside (a root's imaginary part up to 10⁻³·t is taken as
/// rounding; evaluating at a spurious point only adds a candidate).
pub fn min_sq_distance(e: &[Poly], t: f64, roots: &mut Vec<Complex<f64>>) -> f64 {
    let mut d2: Vec<f64> = Vec::new();
    for p in e {
        let c = p.coeffs();
        if d2.len() < 2 * c.len() {
            d2.resize(2 * c.len(), 0.0);
        }
        for (i, a) in c.iter().enumerate() {
            for (j, b) in c.iter().enumerate() {
                d2[i + j] += a * b;
            }
        }
    }
    let eval = |tau: f64| d2.iter().rev().fold(0.0, |acc, c| acc * tau + c);
    let mut best = eval(0.0).min(eval(t));
    let deriv: Vec<f64> = d2
        .iter()
        .enumerate()
        .skip(1)
        .map(|(k, c)| k as f64 * c)
        .collect();
    // Trim exact-zero leading coefficients (the root finder needs a
    // non-zero leading one).
    let len = deriv.iter().rposition(|c| *c != 0.0).map_or(0, |i| i + 1);
    // |D(τ) − D(0)| ≤ Σ_{k≥1} |d_k| τ^k: when that cannot reach |D(0)| the
    // derivative keeps its sign on [0, t] and the minimum is at an end (a
    // rigorous test that spares the roots of most short intervals).
    let d0 = deriv.first().copied().unwrap_or(0.0);
    if len >= 2 && !(d0.abs() > reach(&deriv, t) * (1.0 + 1e-12)) {
        roots.clear();
        complex_roots_reference(&deriv[..len], roots);
        for r in roots.iter() {
            if r.im.abs() <= 1e-3 * t.max(f64::MIN_POSITIVE) && r.re > 0.0 && r.re < t {
                best = best.min(eval(r.re));
            }
        }
    }
    best.max(0.0)
}

/// [`min_sq_distance`] of the difference `e` over [0, t] when it could be
/// below `below`; `None` when it cannot: |e(τ) − e(0)| ≤ Σ_{k≥1} |c_k| τ^k
/// per axis ([`reach`]) is a rigorous bound, so what it rules out changes
/// no result and needs no roots.
fn min_below(e: &[Poly], t: f64, below: f64, roots: &mut Vec<Complex<f64>>) -> Option<f64> {
    let (mut start, mut moved) = (0.0, 0.0);
    for p in e {
        let c = p.coeffs();
        let c0 = c.first().copied().unwrap_or(0.0);
        start += c0 * c0;
        let m = reach(c, t);
        moved += m * m;
    }
    let lower = start.sqrt() - moved.sqrt() * (1.0 + 1e-12);
    if lower > 0.0 && lower * lower > below {
        return None;
    }
    Some(min_sq_distance(e, t, roots))
}

/// The running minimum of one run, and its collisions and obstacle hits
/// (with `avoidance`, protocol.md "Collisions and obstacles").
#[derive(Debug, Default)]
pub(crate) struct Separation {
    on: bool,
    /// Start of the open interval.
    t_a: f64,
    /// Per agent: state at `t_a` and applied input from `t_a`.
    snaps: Vec<(AnyState, AnySignal)>,
    /// Per agent: position polynomials of the open interval (chains).
    polys: Vec<Option<[Poly; MAX_AXES]>>,
    min_d2: f64,
    roots: Vec<Complex<f64>>,
    /// Per pair i < k (row by row): whether it has collided.
    collided: Vec<bool>,
    /// Per agent and obstacle: whether it has hit it.
    hit: Vec<bool>,
    collisions: u64,
    obstacle_hits: u64,
}

impl Separation {
    /// Starts a run at `t0` (`on`: the metric is defined).
    pub(crate) fn reset(&mut self, on: bool, t0: f64, agents: &[Agent], sc: &Scenario) {
        self.on = on;
        self.min_d2 = f64::INFINITY;
        self.collisions = 0;
        self.obstacle_hits = 0;
        if let Some(a) = &sc.avoidance {
            let n = agents.len();
            self.collided.clear();
            self.collided.resize(n * n.saturating_sub(1) / 2, false);
            self.hit.clear();
            self.hit.resize(n * a.obstacles.len(), false);
        }
        if on {
            self.open(t0, agents, sc);
        }
    }

    /// Opens an interval at `t` from the agents' current inputs.
    #[inline]
    pub(crate) fn open(&mut self, t: f64, agents: &[Agent], sc: &Scenario) {
        if self.on {
            self.open_on(t, agents, sc);
        }
    }

    /// [`Separation::open`] when on.
    fn open_on(&mut self, t: f64, agents: &[Agent], sc: &Scenario) {
        self.t_a = t;
        self.snaps.clear();
        self.polys.clear();
        let d = sc.axes();
        for (i, a) in agents.iter().enumerate() {
            let plant = sc.plant(i);
            let x = a.state_at(plant, t);
            let u = plant.shift(&a.applied(plant), (t - a.seg_start).max(0.0));
            let mut polys = [Poly::zero(); MAX_AXES];
            let mut poly = true;
            for (ax, p) in polys.iter_mut().enumerate().take(d) {
                match plant.position_poly(&x, &u, ax) {
                    Some(q) => *p = q,
                    None => poly = false,
                }
            }
            self.polys.push(poly.then_some(polys));
            self.snaps.push((x, u));
        }
    }

    /// Closes the open interval at `t`, folding every pair's minimum in.
    #[inline]
    pub(crate) fn close(&mut self, t: f64, sc: &Scenario) {
        if self.on && t > self.t_a {
            self.close_on(t, sc);
        }
    }

    /// [`Separation::close`] when on and `t` is past the interval's start.
    fn close_on(&mut self, t: f64, sc: &Scenario) {
        let tau = t - self.t_a;
        let d = sc.axes();
        let n = self.snaps.len();
        // An input clipped inside the interval (protocol.md "Actuator limits") makes the motion
        // piecewise polynomial: that agent's pairs are sampled.
        for (i, (_, u)) in self.snaps.iter().enumerate() {
            if self.polys[i].is_some() && sc.plant(i).clips(u, tau) {
                self.polys[i] = None;
            }
        }
        // Sampled positions for agents without polynomial motion.
        let sampled: Vec<Option<Vec<[f64; MAX_AXES]>>> = (0..n)
            .map(|i| {
                if self.polys[i].is_some() {
                    return None;
                }
                Some(
                    (0..SAMPLES + 2)
                        .map(|j| self.position_at(sc, i, tau * j as f64 / (SAMPLES + 1) as f64))
                        .collect(),
                )
            })
            .collect();
        let position = |i: usize, j: usize, ax: usize| match (&sampled[i], &self.polys[i]) {
            (Some(s), _) => s[j][ax],
            (None, Some(p)) => p[ax].eval(tau * j as f64 / (SAMPLES + 1) as f64),
            (None, None) => 0.0,
        };
        let avoidance = sc.avoidance.as_ref();
        let collision_sq = avoidance.map_or(f64::NEG_INFINITY, Avoidance::collision_sq);
        for i in 0..n {
            for k in i + 1..n {
                let pair = i * (2 * n - i - 1) / 2 + (k - i - 1);
                let watch = avoidance.is_some() && !self.collided[pair];
                // The pair matters below the minimum so far, or below the
                // collision distance until it has collided.
                let matters = if watch {
                    self.min_d2.max(collision_sq)
                } else {
                    self.min_d2
                };
                let m = match (&self.polys[i], &self.polys[k]) {
                    (Some(p), Some(q)) => {
                        let e: [Poly; MAX_AXES] = std::array::from_fn(|ax| {
                            if ax < d {
                                p[ax].sub(&q[ax])
                            } else {
                                Poly::zero()
                            }
                        });
                        // A pair that cannot come closer than what matters
                        // needs no roots.
                        match min_below(&e[..d], tau, matters, &mut self.roots) {
                            Some(m) => m,
                            None => continue,
                        }
                    }
                    _ => {
                        let d2: [f64; SAMPLES + 2] = std::array::from_fn(|j| {
                            (0..d)
                                .map(|ax| (position(i, j, ax) - position(k, j, ax)).powi(2))
                                .sum::<f64>()
                        });
                        let mut m = d2.iter().copied().fold(f64::INFINITY, f64::min);
                        for j in 1..=SAMPLES {
                            let at = |s: f64| {
                                let (p, q) =
                                    (self.position_at(sc, i, s), self.position_at(sc, k, s));
                                (0..d).map(|ax| (p[ax] - q[ax]).powi(2)).sum()
                            };
                            m = m.min(refined(&d2, j, tau, matters, at));
                        }
                        m
                    }
                };
                self.min_d2 = self.min_d2.min(m);
                if watch && m < collision_sq {
                    self.collided[pair] = true;
                    self.collisions += 1;
                }
            }
        }
        if let Some(a) = avoidance {
            self.obstacles(a, tau, sc, &sampled);
        }
        self.t_a = t;
    }

    /// Agent `a`'s position at `s` into the open interval (its exact flow,
    /// or its position polynomials).
    fn position_at(&self, sc: &Scenario, a: usize, s: f64) -> [f64; MAX_AXES] {
        let d = sc.axes();
        let mut p = [0.0; MAX_AXES];
        match &self.polys[a] {
            Some(q) => {
                for (ax, v) in p.iter_mut().enumerate().take(d) {
                    *v = q[ax].eval(s);
                }
            }
            None => {
                let plant = sc.plant(a);
                let (x, u) = &self.snaps[a];
                let xs = plant.flow(x, u, s);
                for (ax, v) in p.iter_mut().enumerate().take(d) {
                    *v = plant.position(&xs, ax);
                }
            }
        }
        p
    }

    /// Folds the open interval of length `tau` into the obstacle hits:
    /// each agent's distance to each obstacle it has not hit yet, exact for
    /// polynomial motion, else at the `sampled` positions.
    fn obstacles(
        &mut self,
        a: &Avoidance,
        tau: f64,
        sc: &Scenario,
        sampled: &[Option<Vec<[f64; MAX_AXES]>>],
    ) {
        let d = sc.axes();
        let no = a.obstacles.len();
        for (i, samples) in sampled.iter().enumerate() {
            for (j, o) in a.obstacles.iter().enumerate() {
                if self.hit[i * no + j] {
                    continue;
                }
                let hit_sq = a.hit_sq(o);
                let m = match &self.polys[i] {
                    Some(p) => {
                        let e: [Poly; MAX_AXES] = std::array::from_fn(|ax| {
                            if ax < d {
                                p[ax].sub(&Poly::new(&[o.center[ax]]))
                            } else {
                                Poly::zero()
                            }
                        });
                        match min_below(&e[..d], tau, hit_sq, &mut self.roots) {
                            Some(m) => m,
                            None => continue,
                        }
                    }
                    None => {
                        let Some(samples) = samples else { continue };
                        let to = |p: &[f64; MAX_AXES]| -> f64 {
                            (0..d).map(|ax| (p[ax] - o.center[ax]).powi(2)).sum()
                        };
                        let d2: [f64; SAMPLES + 2] = std::array::from_fn(|j| to(&samples[j]));
                        let mut m = d2.iter().copied().fold(f64::INFINITY, f64::min);
                        for j in 1..=SAMPLES {
                            let at = |s: f64| to(&self.position_at(sc, i, s));
                            m = m.min(refined(&d2, j, tau, hit_sq, at));
                        }
                        m
                    }
                };
                if m < hit_sq {
                    self.hit[i * no + j] = true;
                    self.obstacle_hits += 1;
                }
            }
        }
    }

    /// The run's separation metrics: min_separation is undefined when off
    /// (and a single agent has none).
    pub(crate) fn metrics(&self) -> SeparationMetrics {
        SeparationMetrics {
            min_separation: (self.on && self.min_d2.is_finite()).then(|| self.min_d2.sqrt()),
        }
    }

    /// The run's collisions and obstacle hits (defined with `avoidance`).
    pub(crate) fn avoidance_metrics(&self, sc: &Scenario) -> AvoidanceMetrics {
        let on = sc.avoidance.is_some();
        AvoidanceMetrics {
            collisions: on.then_some(self.collisions),
            obstacle_hits: on.then_some(self.obstacle_hits),
        }
    }
}

metric_group! {
    /// Separation between agents.
    pub struct SeparationMetrics {
        /// Smallest distance between any two agents from t0 to the last
        /// arrival or t_max (protocol.md "Agents"; defined with offsets or
        /// `success.min_separation`).
        min_separation: Option<f64> = "L",
    }
}

#[cfg(test)]
mod tests {
    use super::refine;

    /// A squared distance of two points crossing at c (relative speed v,
    /// miss m): the minimum m² is found to 1e-18 for crossings anywhere in
    /// the bracket, and a quartic's (not a parabola) to 1e-13; the
    /// golden-section fallback keeps a flat-bottomed function's minimum.
    #[test]
    fn refinement_finds_the_minimum_between_samples() {
        let bracket =
            |f: &dyn Fn(f64) -> f64, x: f64| refine(f, (0.0, f(0.0)), (x, f(x)), (0.012, f(0.012)));
        for k in 1..40 {
            let c = 0.012 * k as f64 / 40.0;
            for (v, m) in [(4.0, 0.0), (4.0, 0.3), (0.01, 1e-3)] {
                let f = |s: f64| (v * (s - c)).powi(2) + m * m;
                let x = if c < 0.006 {
                    0.006 - 0.0002
                } else {
                    0.006 + 0.0002
                };
                let x = if f(x) <= f(0.0).min(f(0.012)) { x } else { c };
                let got = bracket(&f, x);
                assert!(
                    got >= m * m && got - m * m < 1e-18,
                    "c {c} v {v} m {m}: {got}"
                );
            }
            let quartic = |s: f64| ((s - c) * 1e2).powi(4) + 0.25;
            let got = bracket(&quartic, c + 1e-4);
            assert!(got >= 0.25 && got - 0.25 < 1e-13, "quartic at {c}: {got}");
        }
    }
}
