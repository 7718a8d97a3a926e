//! Targets: the point the agents meet (protocol.md "Agents"), as a function
//! of time.
//!
//! A target implements [`Target`]: its position and velocity per axis at
//! any time, its motion as a polynomial over the interval up to its next
//! manoeuvre (a planner or an estimator that looks ahead needs no more),
//! and that instant. The agents know the target exactly; what they do with
//! a manoeuvre they cannot foresee is the estimators' business.
//!
//! | target | file form | motion |
//! |---|---|---|
//! | [`ConstantVelocity`] | `"target": {"position": […], "velocity": […]}` | p(t) = p₀ + v·(t − t0), never manoeuvres |

use crate::plant::MAX_AXES;
use crate::poly::Poly;

/// A target's motion.
pub trait Target {
    /// Position on `axis` at `t` (s); 0 beyond the scenario's axes.
    fn position(&self, axis: usize, t: f64) -> f64;
    /// Velocity on `axis` at `t`.
    fn velocity(&self, axis: usize, t: f64) -> f64;
    /// Position on `axis` as a polynomial in τ = t′ − t, exact from `t` to
    /// [`Target::next_manoeuvre`]`(t)`.
    fn poly(&self, axis: usize, t: f64) -> Poly;
    /// The first instant after `t` at which the motion stops being the
    /// polynomial of [`Target::poly`] (`None`: never).
    fn next_manoeuvre(&self, t: f64) -> Option<f64>;
}

/// A target at constant velocity: p(t) = p₀ + v·(t − t0).
#[derive(Clone, Debug, PartialEq)]
pub struct ConstantVelocity {
    /// Position at t0, per axis.
    pub p0: [f64; MAX_AXES],
    /// Velocity, per axis.
    pub v: [f64; MAX_AXES],
    /// t0 (s).
    pub t0: f64,
}

impl Target for ConstantVelocity {
    #[inline]
    fn position(&self, axis: usize, t: f64) -> f64 {
        self.p0[axis] + self.v[axis] * (t - self.t0)
    }
    #[inline]
    fn velocity(&self, axis: usize, _t: f64) -> f64 {
        self.v[axis]
    }
    fn poly(&self, axis: usize, t: f64) -> Poly {
        Poly::new(&[self.position(axis, t), self.v[axis]])
    }
    fn next_manoeuvre(&self, _t: f64) -> Option<f64> {
        None
    }
}

/// Every target model (enum dispatch: the goal is evaluated at every
/// replan).
#[derive(Clone, Debug, PartialEq)]
pub enum AnyTarget {
    /// See [`ConstantVelocity`].
    ConstantVelocity(ConstantVelocity),
}

impl AnyTarget {
    /// The target behind its trait.
    #[inline]
    pub fn get(&self) -> &impl Target {
        match self {
            AnyTarget::ConstantVelocity(t) => t,
        }
    }

    /// Position at `t`, per axis.
    #[inline]
    pub fn position_at(&self, t: f64) -> [f64; MAX_AXES] {
        std::array::from_fn(|ax| self.get().position(ax, t))
    }

    /// Velocity at `t`, per axis.
    #[inline]
    pub fn velocity_at(&self, t: f64) -> [f64; MAX_AXES] {
        std::array::from_fn(|ax| self.get().velocity(ax, t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_constant_velocity_target_is_its_line_and_its_polynomial() {
        let t = ConstantVelocity {
            p0: [1.0, -2.0, 0.0],
            v: [0.5, 0.25, 0.0],
            t0: 2.0,
        };
        assert_eq!(t.position(0, 6.0), 3.0);
        assert_eq!(t.position(1, 2.0), -2.0);
        assert_eq!(t.velocity(1, 100.0), 0.25);
        let p = t.poly(0, 4.0);
        for tau in [0.0, 1.5, 7.0] {
            assert!((p.eval(tau) - t.position(0, 4.0 + tau)).abs() < 1e-12);
        }
        assert_eq!(t.next_manoeuvre(0.0), None);
    }
}
