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
//! | a program's | `"target": {"model": name, …}` | what its [`Target`] says |
//!
//! A program's target is registered with `Registry::target`; its motion is
//! in absolute time (s), on the scenario's axes.

use crate::input::tagged;
use crate::input::{Check, InputError, Registered, registered};
use crate::plant::MAX_AXES;
use crate::poly::Poly;
use serde::{Deserialize, Serialize};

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
    /// Checks the parameters for a scenario of `axes` axes; `path` is the
    /// model's JSON path.
    fn validate(&self, _c: &Check, _path: &str, _axes: usize) -> Result<(), InputError> {
        Ok(())
    }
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
/// replan, so the built-in one is a direct call).
#[derive(Clone, Debug, PartialEq)]
pub enum AnyTarget {
    /// See [`ConstantVelocity`].
    ConstantVelocity(ConstantVelocity),
    /// A target a program registered.
    Registered(Registered<dyn Target + Send + Sync>),
}

impl Target for AnyTarget {
    #[inline]
    fn position(&self, axis: usize, t: f64) -> f64 {
        match self {
            AnyTarget::ConstantVelocity(m) => m.position(axis, t),
            AnyTarget::Registered(r) => r.model.position(axis, t),
        }
    }
    #[inline]
    fn velocity(&self, axis: usize, t: f64) -> f64 {
        match self {
            AnyTarget::ConstantVelocity(m) => m.velocity(axis, t),
            AnyTarget::Registered(r) => r.model.velocity(axis, t),
        }
    }
    fn poly(&self, axis: usize, t: f64) -> Poly {
        match self {
            AnyTarget::ConstantVelocity(m) => m.poly(axis, t),
            AnyTarget::Registered(r) => r.model.poly(axis, t),
        }
    }
    fn next_manoeuvre(&self, t: f64) -> Option<f64> {
        match self {
            AnyTarget::ConstantVelocity(m) => m.next_manoeuvre(t),
            AnyTarget::Registered(r) => r.model.next_manoeuvre(t),
        }
    }
    fn validate(&self, c: &Check, path: &str, axes: usize) -> Result<(), InputError> {
        match self {
            AnyTarget::ConstantVelocity(m) => m.validate(c, path, axes),
            AnyTarget::Registered(r) => r.model.validate(c, path, axes),
        }
    }
}

impl AnyTarget {
    /// Position at `t`, per axis.
    #[inline]
    pub fn position_at(&self, t: f64) -> [f64; MAX_AXES] {
        std::array::from_fn(|ax| self.position(ax, t))
    }

    /// Velocity at `t`, per axis.
    #[inline]
    pub fn velocity_at(&self, t: f64) -> [f64; MAX_AXES] {
        std::array::from_fn(|ax| self.velocity(ax, t))
    }

    /// Whether the target moves at constant velocity forever: what the
    /// chain plants' bound on a plan's peak input over a range of horizons
    /// assumes of the goal (protocol.md "Actuator limits").
    #[inline]
    pub fn is_linear(&self) -> bool {
        matches!(self, AnyTarget::ConstantVelocity(_))
    }
}

/// A constant-velocity target as a file gives it: p_T(t) = position +
/// velocity·(t − t0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ConstantVelocityModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Position at t0 (D values; empty: origin).
    #[serde(default)]
    pub position: Vec<f64>,
    /// Constant velocity (D values; empty: fixed target).
    #[serde(default)]
    pub velocity: Vec<f64>,
}

/// The `target` of an experiment file: at constant velocity (an object
/// without `model`, or with `"model": "constant-velocity"`), or a model a
/// program registered (`{"model": name, …}`).
#[derive(Clone, Debug, PartialEq)]
pub enum TargetModel {
    /// See [`ConstantVelocityModel`].
    ConstantVelocity(ConstantVelocityModel),
    /// A target a program registered.
    Registered(Registered<dyn Target + Send + Sync>),
}

impl Default for TargetModel {
    fn default() -> Self {
        TargetModel::ConstantVelocity(ConstantVelocityModel::default())
    }
}

impl TargetModel {
    /// The built-in `model` names.
    pub const NAMES: &'static [&'static str] = &["constant-velocity"];
    /// The family's name in the registry and the schema.
    const FAMILY: &'static str = "TargetModel";

    /// The target of a scenario of `axes` axes starting at `t0`, its
    /// parameters checked (`path`: the model's JSON path).
    pub fn build(
        &self,
        c: &Check,
        path: &str,
        axes: usize,
        t0: f64,
    ) -> Result<AnyTarget, InputError> {
        let target = match self {
            TargetModel::ConstantVelocity(m) => {
                let mut p0 = [0.0; MAX_AXES];
                let mut v = [0.0; MAX_AXES];
                if !m.position.is_empty() {
                    c.vector(&format!("{path}.position"), &m.position, axes)?;
                    p0[..axes].copy_from_slice(&m.position);
                }
                if !m.velocity.is_empty() {
                    c.vector(&format!("{path}.velocity"), &m.velocity, axes)?;
                    v[..axes].copy_from_slice(&m.velocity);
                }
                AnyTarget::ConstantVelocity(ConstantVelocity { p0, v, t0 })
            }
            TargetModel::Registered(r) => AnyTarget::Registered(r.clone()),
        };
        target.validate(c, path, axes)?;
        Ok(target)
    }
}

impl Serialize for TargetModel {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            TargetModel::ConstantVelocity(m) => m.serialize(s),
            TargetModel::Registered(r) => r.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for TargetModel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error as _;
        let map = <serde_json::Map<String, serde_json::Value>>::deserialize(d)?;
        if !map.contains_key("model") {
            return tagged::params(serde_json::Value::Object(map))
                .map(TargetModel::ConstantVelocity)
                .map_err(D::Error::custom);
        }
        tagged::tagged(
            serde_json::Value::Object(map),
            Self::NAMES,
            Some(Self::FAMILY),
            |tag, rest| match tag {
                "constant-velocity" => {
                    Some(tagged::params(rest).map(TargetModel::ConstantVelocity))
                }
                _ => registered::parse(Self::FAMILY, tag, rest)
                    .map(|r| r.map(TargetModel::Registered)),
            },
        )
        .map_err(|e| D::Error::custom(e.to_string()))
    }
}

impl schemars::JsonSchema for TargetModel {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        Self::FAMILY.into()
    }
    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        // Inline, so that a model file's `$schema` key can be allowed in it.
        let mut cv = ConstantVelocityModel::json_schema(g);
        if let Some(props) = cv.get_mut("properties").and_then(|p| p.as_object_mut()) {
            props.insert(
                "model".into(),
                serde_json::json!({"const": "constant-velocity"}),
            );
        }
        schemars::json_schema!({"anyOf": [cv]})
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
