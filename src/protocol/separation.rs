//! min_separation (protocol.md "Agents"): the smallest distance between any two agents
//! from t0 to the last arrival (or t_max).
//!
//! Between two consecutive events no agent changes its applied input, so
//! every pair's relative position is one exact flow over the interval.
//! For two chains it is a polynomial: the squared distance is a polynomial
//! whose minimum over [0, τ] is at an end or at a real root of its
//! derivative (exact). A pair with another plant, or with an agent whose
//! input is clipped inside the interval (actuator limits, protocol.md "Actuator limits"), is
//! sampled at both ends and [`SAMPLES`] interior points. The cost is one pass over the N(N−1)/2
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
                let plant = sc.plant(i);
                let (x, u) = &self.snaps[i];
                Some(
                    (0..SAMPLES + 2)
                        .map(|j| {
                            let s = tau * j as f64 / (SAMPLES + 1) as f64;
                            let xs = plant.flow(x, u, s);
                            let mut p = [0.0; MAX_AXES];
                            for (ax, v) in p.iter_mut().enumerate().take(d) {
                                *v = plant.position(&xs, ax);
                            }
                            p
                        })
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
                    _ => (0..SAMPLES + 2)
                        .map(|j| {
                            (0..d)
                                .map(|ax| (position(i, j, ax) - position(k, j, ax)).powi(2))
                                .sum::<f64>()
                        })
                        .fold(f64::INFINITY, f64::min),
                };
                self.min_d2 = self.min_d2.min(m);
                if watch && m < collision_sq {
                    self.collided[pair] = true;
                    self.collisions += 1;
                }
            }
        }
        if let Some(a) = avoidance {
            self.obstacles(a, tau, d, &sampled);
        }
        self.t_a = t;
    }

    /// Folds the open interval of length `tau` into the obstacle hits:
    /// each agent's distance to each obstacle it has not hit yet, exact for
    /// polynomial motion, else at the `sampled` positions.
    fn obstacles(
        &mut self,
        a: &Avoidance,
        tau: f64,
        d: usize,
        sampled: &[Option<Vec<[f64; MAX_AXES]>>],
    ) {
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
                    None => samples.iter().flatten().fold(f64::INFINITY, |m, p| {
                        let d2 = (0..d).map(|ax| (p[ax] - o.center[ax]).powi(2)).sum::<f64>();
                        m.min(d2)
                    }),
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
