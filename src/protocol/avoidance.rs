//! Collisions and obstacle hits in transit (protocol.md "Collisions and
//! obstacles"): the agents' size and the static obstacles of `avoidance`,
//! and what a run counts against them. The detection itself is the
//! separation monitor's pass over every interval between events
//! ([`super::separation`]).

use crate::input::{Check, InputError};
use crate::metric::metric_group;
use crate::plant::MAX_AXES;
use serde::{Deserialize, Serialize};

/// A static obstacle as written: a sphere (a disc in 2-D, an interval in
/// 1-D).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ObstacleCfg {
    /// Centre (D values, length units).
    pub center: Vec<f64>,
    /// Radius R > 0 (length units).
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub radius: f64,
}

/// `avoidance` as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AvoidanceCfg {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Every agent's radius r > 0 (length units): two agents collide when
    /// their centres come closer than 2r.
    #[schemars(extend("exclusiveMinimum" = 0))]
    pub radius: f64,
    /// Static obstacles: an agent hits one when its centre comes closer
    /// than r + R to the obstacle's.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub obstacles: Vec<ObstacleCfg>,
}

/// A validated obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    /// Centre per axis (0 beyond D).
    pub center: [f64; MAX_AXES],
    /// Radius R.
    pub radius: f64,
}

/// The validated `avoidance` of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Avoidance {
    /// Agent radius r.
    pub radius: f64,
    /// The obstacles.
    pub obstacles: Vec<Obstacle>,
}

impl Avoidance {
    /// Checks `avoidance` for a scenario of `axes` axes.
    pub fn validate(cfg: &AvoidanceCfg, c: &Check, axes: usize) -> Result<Avoidance, InputError> {
        let radius = c.positive("avoidance.radius", cfg.radius)?;
        let obstacles = cfg
            .obstacles
            .iter()
            .enumerate()
            .map(|(k, o)| {
                let here = format!("avoidance.obstacles.{k}");
                c.vector(&format!("{here}.center"), &o.center, axes)?;
                let mut center = [0.0; MAX_AXES];
                center[..axes].copy_from_slice(&o.center);
                Ok(Obstacle {
                    center,
                    radius: c.positive(&format!("{here}.radius"), o.radius)?,
                })
            })
            .collect::<Result<_, InputError>>()?;
        Ok(Avoidance { radius, obstacles })
    }

    /// The squared distance under which two agents collide: (2r)².
    pub fn collision_sq(&self) -> f64 {
        4.0 * self.radius * self.radius
    }

    /// The squared distance under which an agent hits obstacle `o`:
    /// (r + R)².
    pub fn hit_sq(&self, o: &Obstacle) -> f64 {
        (self.radius + o.radius).powi(2)
    }
}

metric_group! {
    /// Collisions and obstacle hits (defined with `avoidance`).
    pub struct AvoidanceMetrics {
        /// Pairs of agents whose centres came closer than 2r at some
        /// instant from t0 to the last arrival or t_max.
        collisions: Option<u64> = "pairs",
        /// Pairs (agent, obstacle) whose centres came closer than r + R.
        obstacle_hits: Option<u64> = "pairs",
    }
}
