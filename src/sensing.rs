//! What an agent knows of the target (docs/reference/sensing.md).
//!
//! By default an agent knows the target exactly: its goal at t_f is the
//! target's true state then (`"sensing"` absent, or `"target_knowledge":
//! "exact"`). With `"target_knowledge": "measured"` each agent measures the
//! target's position and velocity at every control instant it is in
//! transit, with Gaussian noise drawn from its own stream, and a tracker
//! turns the measurements into the predicted target its plan aims at and
//! its ETA estimator looks at:
//!
//! * `latest`: the latest measurement, extrapolated at its velocity;
//! * `kalman`: a Kalman filter per axis on a constant-velocity or
//!   constant-acceleration model with white process noise, its prediction
//!   at the plan's t_f.

use crate::input::{Check, InputError};
use crate::plant::MAX_AXES;
use crate::rng::Stream;
use crate::target::Target;
use nalgebra::{Matrix2, Matrix2x3, Matrix3, Matrix3x2, Vector2, Vector3};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// How an agent knows the target.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Knowledge {
    /// The target's true state at any time, future included (the thesis).
    #[default]
    Exact,
    /// Noisy measurements at control instants, through a tracker.
    Measured,
}

/// The motion model of a Kalman tracker.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// Position and velocity; white acceleration noise.
    #[default]
    ConstantVelocity,
    /// Position, velocity and acceleration; white jerk noise.
    ConstantAcceleration,
}

/// A tracker (file form).
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrackerCfg {
    /// The latest measurement, extrapolated at its velocity.
    #[default]
    Latest,
    /// A Kalman filter per axis.
    Kalman {
        /// Motion model, default `constant-velocity`.
        #[serde(default)]
        motion: Motion,
        /// Spectral density q of the white noise driving the model's
        /// highest derivative (acceleration, or jerk), > 0: length²/s³
        /// (constant velocity), length²/s⁵ (constant acceleration).
        #[schemars(extend("exclusiveMinimum" = 0))]
        process_noise: f64,
        /// Standard deviation of the acceleration at the first
        /// measurement (constant-acceleration model; length/s², > 0;
        /// default 0.1).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        #[schemars(extend("exclusiveMinimum" = 0))]
        acceleration_sd: Option<f64>,
    },
}

/// The `sensing` block of an experiment file.
#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SensingCfg {
    /// `exact` (default) or `measured`.
    #[serde(default)]
    pub target_knowledge: Knowledge,
    /// Standard deviation of each measured position component (length
    /// units, ≥ 0; default 0; `measured` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0))]
    pub position_noise: Option<f64>,
    /// Standard deviation of each measured velocity component (length
    /// units/s, ≥ 0; default 0; `measured` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(range(min = 0))]
    pub velocity_noise: Option<f64>,
    /// The tracker, default `{"model": "latest"}` (`measured` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracker: Option<TrackerCfg>,
}

/// Default standard deviation of the initial acceleration (length/s²).
const ACCELERATION_SD: f64 = 0.1;

/// Validated measured sensing (exact knowledge has none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensing {
    /// σ of a position component.
    pub position_sd: f64,
    /// σ of a velocity component.
    pub velocity_sd: f64,
    /// The tracker.
    pub tracker: Tracker,
}

/// A validated tracker.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tracker {
    /// The latest measurement.
    Latest,
    /// A Kalman filter: motion model, spectral density q, initial
    /// acceleration σ (0 for constant velocity).
    Kalman {
        /// Motion model.
        motion: Motion,
        /// Spectral density q.
        q: f64,
        /// σ of the initial acceleration.
        acceleration_sd: f64,
    },
}

impl Sensing {
    /// Whether the predicted target moves at constant velocity (the
    /// goal is linear in t_f).
    pub fn is_linear(&self) -> bool {
        !matches!(
            self.tracker,
            Tracker::Kalman {
                motion: Motion::ConstantAcceleration,
                ..
            }
        )
    }
}

impl SensingCfg {
    /// The measured sensing this block asks for (`None`: exact knowledge);
    /// `path` is the block's JSON path.
    pub fn validate(&self, c: &Check, path: &str) -> Result<Option<Sensing>, InputError> {
        if self.target_knowledge == Knowledge::Exact {
            let given = [
                ("position_noise", self.position_noise.is_some()),
                ("velocity_noise", self.velocity_noise.is_some()),
                ("tracker", self.tracker.is_some()),
            ];
            if let Some((key, _)) = given.iter().find(|g| g.1) {
                return Err(c.err(
                    &format!("{path}.{key}"),
                    "exact target knowledge has no noise and no tracker: set `target_knowledge` to `measured`",
                ));
            }
            return Ok(None);
        }
        let sd = |key: &str, v: Option<f64>| c.nonneg(&format!("{path}.{key}"), v.unwrap_or(0.0));
        let position_sd = sd("position_noise", self.position_noise)?;
        let velocity_sd = sd("velocity_noise", self.velocity_noise)?;
        let tracker = match self.tracker.clone().unwrap_or_default() {
            TrackerCfg::Latest => Tracker::Latest,
            TrackerCfg::Kalman {
                motion,
                process_noise,
                acceleration_sd,
            } => {
                let q = c.positive(&format!("{path}.tracker.process_noise"), process_noise)?;
                let a_path = format!("{path}.tracker.acceleration_sd");
                let acceleration_sd = match (motion, acceleration_sd) {
                    (Motion::ConstantVelocity, Some(_)) => {
                        return Err(c.err(
                            &a_path,
                            "a constant-velocity tracker has no acceleration: leave it out, or use `constant-acceleration`",
                        ));
                    }
                    (Motion::ConstantVelocity, None) => 0.0,
                    (Motion::ConstantAcceleration, a) => {
                        c.positive(&a_path, a.unwrap_or(ACCELERATION_SD))?
                    }
                };
                Tracker::Kalman {
                    motion,
                    q,
                    acceleration_sd,
                }
            }
        };
        Ok(Some(Sensing {
            position_sd,
            velocity_sd,
            tracker,
        }))
    }
}

/// The target as an agent's tracker estimates it: per axis (position,
/// velocity, acceleration) at `at`, and the filter's covariance.
#[derive(Clone, Debug)]
pub struct Track {
    rng: Stream,
    /// When the estimate holds (NaN before the first measurement).
    at: f64,
    x: [Vector3<f64>; MAX_AXES],
    p: [Matrix3<f64>; MAX_AXES],
}

/// The target predicted at some instant: per axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Predicted {
    /// Position.
    pub position: [f64; MAX_AXES],
    /// Velocity.
    pub velocity: [f64; MAX_AXES],
    /// Acceleration (0 but for a constant-acceleration filter).
    pub acceleration: [f64; MAX_AXES],
}

impl Track {
    /// A tracker with nothing measured, drawing its noise from `rng`.
    pub fn new(rng: Stream) -> Track {
        Track {
            rng,
            at: f64::NAN,
            x: [Vector3::zeros(); MAX_AXES],
            p: [Matrix3::zeros(); MAX_AXES],
        }
    }

    /// Measures `target` at `t` on `axes` axes (position then velocity of
    /// each axis, one standard normal each) and updates the estimate.
    pub fn measure<T: Target + ?Sized>(&mut self, s: &Sensing, target: &T, t: f64, axes: usize) {
        let first = self.at.is_nan();
        let tau = if first { 0.0 } else { t - self.at };
        for ax in 0..axes {
            let n_p: f64 = StandardNormal.sample(&mut self.rng);
            let n_v: f64 = StandardNormal.sample(&mut self.rng);
            let z = Vector2::new(
                target.position(ax, t) + s.position_sd * n_p,
                target.velocity(ax, t) + s.velocity_sd * n_v,
            );
            match s.tracker {
                Tracker::Latest => self.x[ax] = Vector3::new(z[0], z[1], 0.0),
                Tracker::Kalman {
                    q,
                    acceleration_sd,
                    motion,
                } => {
                    if first {
                        self.x[ax] = Vector3::new(z[0], z[1], 0.0);
                        self.p[ax] = Matrix3::from_diagonal(&Vector3::new(
                            s.position_sd.powi(2),
                            s.velocity_sd.powi(2),
                            acceleration_sd.powi(2),
                        ));
                    } else {
                        let (x, p) = kalman_step(self.x[ax], self.p[ax], z, s, motion, q, tau);
                        self.x[ax] = x;
                        self.p[ax] = p;
                    }
                }
            }
        }
        self.at = t;
    }

    /// The estimate predicted to `t` (every axis; before the first
    /// measurement, zero).
    pub fn predict(&self, t: f64) -> Predicted {
        let tau = if self.at.is_nan() { 0.0 } else { t - self.at };
        let mut out = Predicted {
            position: [0.0; MAX_AXES],
            velocity: [0.0; MAX_AXES],
            acceleration: [0.0; MAX_AXES],
        };
        for (ax, x) in self.x.iter().enumerate() {
            out.position[ax] = x[0] + tau * (x[1] + 0.5 * tau * x[2]);
            out.velocity[ax] = x[1] + tau * x[2];
            out.acceleration[ax] = x[2];
        }
        out
    }

    /// The covariance of axis `ax`'s estimate (position, velocity,
    /// acceleration) at its last measurement.
    pub fn covariance(&self, ax: usize) -> Matrix3<f64> {
        self.p[ax]
    }
}

/// One prediction over `tau` and update with the measurement `z` of
/// (position, velocity).
fn kalman_step(
    x: Vector3<f64>,
    p: Matrix3<f64>,
    z: Vector2<f64>,
    s: &Sensing,
    motion: Motion,
    q: f64,
    tau: f64,
) -> (Vector3<f64>, Matrix3<f64>) {
    let (t2, t3) = (tau * tau, tau * tau * tau);
    let f = Matrix3::new(1.0, tau, 0.5 * t2, 0.0, 1.0, tau, 0.0, 0.0, 1.0);
    let qm = match motion {
        // White acceleration of density q; the acceleration stays 0.
        Motion::ConstantVelocity => {
            q * Matrix3::new(t3 / 3.0, t2 / 2.0, 0.0, t2 / 2.0, tau, 0.0, 0.0, 0.0, 0.0)
        }
        // White jerk of density q.
        Motion::ConstantAcceleration => {
            let (t4, t5) = (t2 * t2, t2 * t3);
            q * Matrix3::new(
                t5 / 20.0,
                t4 / 8.0,
                t3 / 6.0,
                t4 / 8.0,
                t3 / 3.0,
                t2 / 2.0,
                t3 / 6.0,
                t2 / 2.0,
                tau,
            )
        }
    };
    let x = f * x;
    let p = f * p * f.transpose() + qm;
    let h = Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
    let r = Matrix2::from_diagonal(&Vector2::new(s.position_sd.powi(2), s.velocity_sd.powi(2)));
    let innovation = z - h * x;
    let sm = h * p * h.transpose() + r;
    // S is positive definite for q > 0 and tau > 0 (validated): the
    // predicted covariance of position and velocity is.
    let Some(si) = sm.try_inverse() else {
        return (x, p);
    };
    let k: Matrix3x2<f64> = p * h.transpose() * si;
    let x = x + k * innovation;
    // Joseph form: symmetric and positive semi-definite under rounding.
    let ikh = Matrix3::identity() - k * h;
    let p = ikh * p * ikh.transpose() + k * r * k.transpose();
    (x, p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::Poly;
    use crate::rng::{Purpose, stream};
    use crate::target::ConstantVelocity;

    fn cv_target() -> ConstantVelocity {
        ConstantVelocity {
            p0: [1.0, -2.0, 0.0],
            v: [0.5, 0.25, 0.0],
            t0: 0.0,
        }
    }

    /// A target on a circle of radius 1/ω at unit speed.
    struct Circle(f64);
    impl Target for Circle {
        fn position(&self, axis: usize, t: f64) -> f64 {
            let w = self.0;
            [(w * t).sin() / w, (1.0 - (w * t).cos()) / w, 0.0][axis]
        }
        fn velocity(&self, axis: usize, t: f64) -> f64 {
            [(self.0 * t).cos(), (self.0 * t).sin(), 0.0][axis]
        }
        fn poly(&self, axis: usize, t: f64) -> Poly {
            Poly::new(&[self.position(axis, t)])
        }
        fn next_manoeuvre(&self, _t: f64) -> Option<f64> {
            None
        }
    }

    fn kalman(motion: Motion, q: f64) -> Sensing {
        Sensing {
            position_sd: 0.2,
            velocity_sd: 0.05,
            tracker: Tracker::Kalman {
                motion,
                q,
                acceleration_sd: if motion == Motion::ConstantVelocity {
                    0.0
                } else {
                    0.1
                },
            },
        }
    }

    /// Without noise, both trackers predict a constant-velocity target
    /// exactly (to rounding), at any horizon.
    #[test]
    fn noiseless_measurements_of_a_constant_velocity_target_are_exact() {
        let target = cv_target();
        for tracker in [
            Tracker::Latest,
            Tracker::Kalman {
                motion: Motion::ConstantAcceleration,
                q: 1e-3,
                acceleration_sd: 0.1,
            },
        ] {
            let s = Sensing {
                position_sd: 0.0,
                velocity_sd: 0.0,
                tracker,
            };
            let mut tr = Track::new(stream(1, 2, Purpose::Sensing, 0));
            for k in 0..20 {
                tr.measure(&s, &target, 0.2 * k as f64, 2);
            }
            let p = tr.predict(10.0);
            for ax in 0..2 {
                assert!(
                    (p.position[ax] - target.position(ax, 10.0)).abs() < 1e-9,
                    "{p:?}"
                );
                assert!(
                    (p.velocity[ax] - target.velocity(ax, 10.0)).abs() < 1e-9,
                    "{p:?}"
                );
            }
        }
    }

    /// The filter averages the noise out: after 50 measurements of a
    /// constant-velocity target, its position error over 400 seeds has a
    /// root mean square well below the measurement's σ (and the
    /// covariance it reports agrees with the error it makes, within 30 %).
    #[test]
    fn the_kalman_filter_beats_the_latest_measurement() {
        let target = cv_target();
        let (mut e_latest, mut e_kalman, mut reported) = (0.0, 0.0, 0.0);
        let seeds = 400;
        for seed in 0..seeds {
            for (s, e) in [
                (
                    Sensing {
                        tracker: Tracker::Latest,
                        ..kalman(Motion::ConstantVelocity, 1e-4)
                    },
                    &mut e_latest,
                ),
                (kalman(Motion::ConstantVelocity, 1e-4), &mut e_kalman),
            ] {
                let mut tr = Track::new(stream(seed, 0, Purpose::Sensing, 0));
                for k in 0..50 {
                    tr.measure(&s, &target, 0.2 * k as f64, 1);
                }
                let t = 0.2 * 49.0;
                *e += (tr.predict(t).position[0] - target.position(0, t)).powi(2);
                if matches!(s.tracker, Tracker::Kalman { .. }) {
                    reported += tr.covariance(0)[(0, 0)];
                }
            }
        }
        let rms = |e: f64| (e / seeds as f64).sqrt();
        let (latest, filtered) = (rms(e_latest), rms(e_kalman));
        assert!((latest - 0.2).abs() < 0.03, "{latest}");
        assert!(filtered < 0.5 * latest, "{filtered} vs {latest}");
        let sd = rms(reported);
        assert!((sd / filtered - 1.0).abs() < 0.3, "{sd} vs {filtered}");
    }

    /// A turning target: the constant-acceleration filter's prediction 2 s
    /// ahead is better than the constant-velocity filter's.
    #[test]
    fn a_constant_acceleration_filter_follows_a_turn() {
        let target = Circle(0.3);
        let mut err = [0.0; 2];
        for seed in 0..100 {
            for (k, motion) in [Motion::ConstantVelocity, Motion::ConstantAcceleration]
                .into_iter()
                .enumerate()
            {
                let s = Sensing {
                    position_sd: 0.01,
                    velocity_sd: 0.01,
                    ..kalman(motion, 1e-3)
                };
                let mut tr = Track::new(stream(seed, 0, Purpose::Sensing, 0));
                for j in 0..30 {
                    tr.measure(&s, &target, 0.2 * j as f64, 2);
                }
                let (t, ahead) = (0.2 * 29.0, 2.0);
                let p = tr.predict(t + ahead);
                err[k] += (0..2)
                    .map(|ax| (p.position[ax] - target.position(ax, t + ahead)).powi(2))
                    .sum::<f64>();
            }
        }
        assert!(err[1] < 0.2 * err[0], "{err:?}");
    }
}
