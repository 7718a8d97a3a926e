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
//! | [`Piecewise`] | `{"model": "piecewise", "position", "velocity", "segments": [{"from": t, "acceleration": […]} \| {"from": t, "turn_rate": ω}, …]}` | constant velocity until the first segment, then each segment's constant acceleration or coordinated turn until the next |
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
    /// See [`Piecewise`].
    Piecewise(Piecewise),
    /// A target a program registered.
    Registered(Registered<dyn Target + Send + Sync>),
}

impl Target for AnyTarget {
    // The constant-velocity target is evaluated in line at every replan;
    // the others out of line (their code would stop the callers from being
    // inlined).
    #[inline(always)]
    fn position(&self, axis: usize, t: f64) -> f64 {
        match self {
            AnyTarget::ConstantVelocity(m) => m.position(axis, t),
            other => other.manoeuvring().position(axis, t),
        }
    }
    #[inline(always)]
    fn velocity(&self, axis: usize, t: f64) -> f64 {
        match self {
            AnyTarget::ConstantVelocity(m) => m.velocity(axis, t),
            other => other.manoeuvring().velocity(axis, t),
        }
    }
    fn poly(&self, axis: usize, t: f64) -> Poly {
        match self {
            AnyTarget::ConstantVelocity(m) => m.poly(axis, t),
            other => other.manoeuvring().poly(axis, t),
        }
    }
    fn next_manoeuvre(&self, t: f64) -> Option<f64> {
        match self {
            AnyTarget::ConstantVelocity(m) => m.next_manoeuvre(t),
            other => other.manoeuvring().next_manoeuvre(t),
        }
    }
    fn validate(&self, c: &Check, path: &str, axes: usize) -> Result<(), InputError> {
        match self {
            AnyTarget::ConstantVelocity(m) => m.validate(c, path, axes),
            other => other.manoeuvring().validate(c, path, axes),
        }
    }
}

impl AnyTarget {
    /// Every target but the constant-velocity one, behind its trait.
    #[inline(never)]
    fn manoeuvring(&self) -> &dyn Target {
        match self {
            AnyTarget::ConstantVelocity(m) => m,
            AnyTarget::Piecewise(m) => m,
            AnyTarget::Registered(r) => &*r.model,
        }
    }

    /// Position at `t`, per axis.
    #[inline(always)]
    pub fn position_at(&self, t: f64) -> [f64; MAX_AXES] {
        std::array::from_fn(|ax| self.position(ax, t))
    }

    /// Velocity at `t`, per axis.
    #[inline(always)]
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

/// A target's position and velocity at t0 as a file gives them (`axes`
/// values each, or none: zero), checked at `path`.
fn start(
    c: &Check,
    path: &str,
    position: &[f64],
    velocity: &[f64],
    axes: usize,
) -> Result<([f64; MAX_AXES], [f64; MAX_AXES]), InputError> {
    let mut out = [[0.0; MAX_AXES]; 2];
    for ((key, given), o) in [("position", position), ("velocity", velocity)]
        .iter()
        .zip(&mut out)
    {
        if !given.is_empty() {
            c.vector(&format!("{path}.{key}"), given, axes)?;
            o[..axes].copy_from_slice(given);
        }
    }
    Ok((out[0], out[1]))
}

/// One manoeuvre of a [`PiecewiseModel`], from its start until the next.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SegmentModel {
    /// Start (s), after t0 and after the previous segment's.
    pub from: f64,
    /// Constant acceleration (D values, length units/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub acceleration: Option<Vec<f64>>,
    /// Coordinated turn in the plane of axes 0 and 1 at this rate (rad/s,
    /// positive counter-clockwise): the speed is kept, axis 2 (if any)
    /// keeps its velocity.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turn_rate: Option<f64>,
}

/// A manoeuvring target as a file gives it: at constant velocity from its
/// position at t0, then each segment's motion from its start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PiecewiseModel {
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Position at t0 (D values; empty: origin).
    #[serde(default)]
    pub position: Vec<f64>,
    /// Velocity until the first segment (D values; empty: at rest).
    #[serde(default)]
    pub velocity: Vec<f64>,
    /// The manoeuvres, in time order (each: `acceleration` or
    /// `turn_rate`).
    pub segments: Vec<SegmentModel>,
}

impl PiecewiseModel {
    /// The target of a scenario of `axes` axes starting at `t0`.
    fn build(&self, c: &Check, path: &str, axes: usize, t0: f64) -> Result<Piecewise, InputError> {
        let (p, v) = start(c, path, &self.position, &self.velocity, axes)?;
        let mut segments = vec![Segment {
            from: t0,
            motion: Motion::Accelerate([0.0; MAX_AXES]),
            p,
            v,
        }];
        for (k, s) in self.segments.iter().enumerate() {
            let at = format!("{path}.segments.{k}");
            let prev = *segments.last().expect("the segment from t0 is first");
            let from = c.finite(&format!("{at}.from"), s.from)?;
            if !(from > prev.from) {
                return Err(c.err(
                    &format!("{at}.from"),
                    format!(
                        "expected a start after {} s (t0, or the previous segment's)",
                        prev.from
                    ),
                ));
            }
            let motion = match (&s.acceleration, s.turn_rate) {
                (Some(a), None) => {
                    c.vector(&format!("{at}.acceleration"), a, axes)?;
                    let mut acc = [0.0; MAX_AXES];
                    acc[..axes].copy_from_slice(a);
                    Motion::Accelerate(acc)
                }
                (None, Some(w)) => {
                    let w = c.finite(&format!("{at}.turn_rate"), w)?;
                    if axes < 2 {
                        return Err(c.err(
                            &format!("{at}.turn_rate"),
                            "a turn needs a plane: at least 2 axes",
                        ));
                    }
                    Motion::Turn(w)
                }
                _ => {
                    return Err(c.err(
                        &at,
                        "expected exactly one of `acceleration` and `turn_rate`",
                    ));
                }
            };
            let tau = from - prev.from;
            let p = std::array::from_fn(|ax| prev.at(ax, 0, tau));
            let v = std::array::from_fn(|ax| prev.at(ax, 1, tau));
            segments.push(Segment { from, motion, p, v });
        }
        if segments
            .iter()
            .flat_map(|s| s.p.iter().chain(&s.v))
            .any(|x| !x.is_finite())
        {
            return Err(c.err(path, "the target's motion overflows"));
        }
        Ok(Piecewise { segments })
    }
}

/// How a [`Piecewise`] target moves during one segment.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Motion {
    /// Constant acceleration, per axis.
    Accelerate([f64; MAX_AXES]),
    /// A coordinated turn at this rate (rad/s) in the plane of axes 0, 1.
    Turn(f64),
}

/// One segment: its start, motion, and the target's state at its start.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Segment {
    from: f64,
    motion: Motion,
    p: [f64; MAX_AXES],
    v: [f64; MAX_AXES],
}

impl Segment {
    /// Position (`order` 0) or velocity (otherwise) on `axis`, `tau` into
    /// the segment.
    fn at(&self, axis: usize, order: usize, tau: f64) -> f64 {
        let (p, v) = (self.p, self.v);
        match self.motion {
            Motion::Accelerate(a) => match order {
                0 => p[axis] + (v[axis] + 0.5 * a[axis] * tau) * tau,
                _ => v[axis] + a[axis] * tau,
            },
            Motion::Turn(w) if axis < 2 && w != 0.0 => {
                // v(τ) = R(ωτ)·v, p(τ) = p + (sin ωτ · v + (1 − cos ωτ) · Jv)/ω
                // with J the rotation by +90° (Jv = (−v₁, v₀)).
                let jv = [-v[1], v[0]];
                let (s, co) = (w * tau).sin_cos();
                match order {
                    0 => p[axis] + (s * v[axis] + (1.0 - co) * jv[axis]) / w,
                    _ => co * v[axis] + s * jv[axis],
                }
            }
            Motion::Turn(_) => match order {
                0 => p[axis] + v[axis] * tau,
                _ => v[axis],
            },
        }
    }
}

/// A manoeuvring target (see [`PiecewiseModel`]): exact constant-
/// acceleration and coordinated-turn motion. Its [`Target::poly`] is exact
/// in a constant-acceleration segment; in a turn it is the position's
/// second-order Taylor polynomial at `t` — now's position, velocity and
/// centripetal acceleration, held — which is what the estimators look
/// ahead with (a higher degree would give the root rule spurious far
/// roots); goals use the exact position and velocity.
#[derive(Clone, Debug, PartialEq)]
pub struct Piecewise {
    /// The segment from t0 (constant velocity), then the manoeuvres.
    segments: Vec<Segment>,
}

impl Piecewise {
    /// The segment `t` falls in (the first one before t0).
    fn segment(&self, t: f64) -> &Segment {
        let k = self.segments.partition_point(|s| s.from <= t);
        &self.segments[k.saturating_sub(1)]
    }
}

impl Target for Piecewise {
    fn position(&self, axis: usize, t: f64) -> f64 {
        let s = self.segment(t);
        s.at(axis, 0, t - s.from)
    }
    fn velocity(&self, axis: usize, t: f64) -> f64 {
        let s = self.segment(t);
        s.at(axis, 1, t - s.from)
    }
    fn poly(&self, axis: usize, t: f64) -> Poly {
        let s = self.segment(t);
        let tau = t - s.from;
        let p = s.at(axis, 0, tau);
        let v = s.at(axis, 1, tau);
        match s.motion {
            Motion::Accelerate(a) => Poly::new(&[p, v, 0.5 * a[axis]]),
            Motion::Turn(w) if axis < 2 && w != 0.0 => {
                // The centripetal acceleration ω·J·v(τ), held.
                let jv = [-s.at(1, 1, tau), s.at(0, 1, tau)];
                Poly::new(&[p, v, 0.5 * w * jv[axis]])
            }
            Motion::Turn(_) => Poly::new(&[p, v]),
        }
    }
    fn next_manoeuvre(&self, t: f64) -> Option<f64> {
        self.segments.iter().map(|s| s.from).find(|&f| f > t)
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
/// without `model`, or with `"model": "constant-velocity"`), piecewise
/// (`"model": "piecewise"`), or a model a program registered
/// (`{"model": name, …}`).
#[derive(Clone, Debug, PartialEq)]
pub enum TargetModel {
    /// See [`ConstantVelocityModel`].
    ConstantVelocity(ConstantVelocityModel),
    /// See [`PiecewiseModel`].
    Piecewise(PiecewiseModel),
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
    pub const NAMES: &'static [&'static str] = &["constant-velocity", "piecewise"];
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
                let (p0, v) = start(c, path, &m.position, &m.velocity, axes)?;
                AnyTarget::ConstantVelocity(ConstantVelocity { p0, v, t0 })
            }
            TargetModel::Piecewise(m) => AnyTarget::Piecewise(m.build(c, path, axes, t0)?),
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
            TargetModel::Piecewise(m) => tagged::with_tag("piecewise", m, s),
            TargetModel::Registered(r) => r.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for TargetModel {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        tagged::tagged_or(
            d,
            "constant-velocity",
            Self::NAMES,
            Self::FAMILY,
            |tag, rest| match tag {
                "constant-velocity" => {
                    Some(tagged::params(rest).map(TargetModel::ConstantVelocity))
                }
                "piecewise" => Some(tagged::params(rest).map(TargetModel::Piecewise)),
                _ => registered::parse(Self::FAMILY, tag, rest)
                    .map(|r| r.map(TargetModel::Registered)),
            },
        )
    }
}

impl schemars::JsonSchema for TargetModel {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        Self::FAMILY.into()
    }
    fn json_schema(g: &mut schemars::SchemaGenerator) -> schemars::Schema {
        // Inline, so that a model file's `$schema` key can be allowed in it.
        let cv = tagged::named(
            ConstantVelocityModel::json_schema(g),
            "constant-velocity",
            false,
        );
        let pw = tagged::named(PiecewiseModel::json_schema(g), "piecewise", true);
        schemars::json_schema!({"anyOf": [cv, pw]})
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

    struct Here;
    impl crate::input::Provenance for Here {
        fn file_of(&self, _path: &str) -> String {
            "test".into()
        }
    }

    fn piecewise(json: serde_json::Value, axes: usize) -> Result<Piecewise, InputError> {
        let m: PiecewiseModel = serde_json::from_value(json).unwrap();
        m.build(&Check::new(&Here), "target", axes, 1.0)
    }

    /// A turn at ω then a braking segment: the motion is continuous, the
    /// velocity is the position's derivative, a turn keeps the speed and a
    /// full turn closes its circle; the polynomial is exact under constant
    /// acceleration and the held centripetal one in a turn.
    #[test]
    fn a_piecewise_target_is_continuous_and_its_parts_are_exact() {
        let w = 0.25;
        let full = 2.0 * std::f64::consts::PI / w;
        let t = piecewise(
            serde_json::json!({
                "position": [1.0, 2.0, 3.0], "velocity": [0.5, 0.0, 0.1],
                "segments": [
                    {"from": 3.0, "turn_rate": w},
                    {"from": 3.0 + full, "acceleration": [-0.05, 0.0, 0.0]}
                ]
            }),
            3,
        )
        .unwrap();
        // Constant velocity from t0 = 1 until 3.
        assert_eq!(t.position(0, 2.0), 1.5);
        assert_eq!(t.next_manoeuvre(2.0), Some(3.0));
        assert_eq!(t.next_manoeuvre(3.0), Some(3.0 + full));
        assert_eq!(t.next_manoeuvre(3.0 + full), None);
        for tb in [3.0, 3.0 + full] {
            for ax in 0..3 {
                let (l, r) = (t.position(ax, tb - 1e-9), t.position(ax, tb));
                assert!((l - r).abs() < 1e-8, "axis {ax} at {tb}: {l} vs {r}");
                let (l, r) = (t.velocity(ax, tb - 1e-9), t.velocity(ax, tb));
                assert!((l - r).abs() < 1e-8, "axis {ax} at {tb}: {l} vs {r}");
            }
        }
        for k in 0..200 {
            let at = 1.0 + 0.2 * k as f64;
            for ax in 0..3 {
                let h = 1e-6;
                let fd = (t.position(ax, at + h) - t.position(ax, at - h)) / (2.0 * h);
                assert!((fd - t.velocity(ax, at)).abs() < 1e-6, "axis {ax} at {at}");
            }
        }
        let speed = |at: f64| t.velocity(0, at).hypot(t.velocity(1, at));
        assert!((speed(3.0 + full / 3.0) - 0.5).abs() < 1e-12);
        assert!((t.position(0, 3.0 + full) - 2.0).abs() < 1e-9);
        assert!((t.position(1, 3.0 + full) - 2.0).abs() < 1e-9);
        assert!((t.position(2, 3.0 + full) - (3.0 + 0.1 * (2.0 + full))).abs() < 1e-9);
        let braking = 5.0 + full;
        let p = t.poly(0, braking);
        for tau in [0.0, 1.0, 4.0] {
            assert!((p.eval(tau) - t.position(0, braking + tau)).abs() < 1e-9);
        }
        // In the turn: position, velocity and ω·Jv at t.
        let at = 3.0 + full / 8.0;
        let q = t.poly(1, at);
        assert_eq!(q.eval(0.0), t.position(1, at));
        assert!((q.deriv().eval(0.0) - t.velocity(1, at)).abs() < 1e-15);
        assert!((q.coeffs()[2] - 0.5 * w * t.velocity(0, at)).abs() < 1e-15);
    }

    #[test]
    fn a_piecewise_target_refuses_what_it_cannot_follow() {
        let seg = |segments: serde_json::Value, axes| {
            piecewise(serde_json::json!({"segments": segments}), axes).unwrap_err()
        };
        let e = seg(
            serde_json::json!([{"from": 2.0, "turn_rate": 0.1}, {"from": 2.0, "turn_rate": 0.2}]),
            2,
        );
        assert_eq!(e.path, "target.segments.1.from", "{e}");
        let e = seg(serde_json::json!([{"from": 0.5, "turn_rate": 0.1}]), 2);
        assert_eq!(e.path, "target.segments.0.from", "{e}");
        let e = seg(
            serde_json::json!([{"from": 2.0, "turn_rate": 0.1, "acceleration": [0, 0]}]),
            2,
        );
        assert_eq!(e.path, "target.segments.0", "{e}");
        let e = seg(serde_json::json!([{"from": 2.0}]), 2);
        assert_eq!(e.path, "target.segments.0", "{e}");
        let e = seg(serde_json::json!([{"from": 2.0, "turn_rate": 0.1}]), 1);
        assert_eq!(e.path, "target.segments.0.turn_rate", "{e}");
        let e = seg(serde_json::json!([{"from": 2.0, "acceleration": [1.0]}]), 2);
        assert_eq!(e.path, "target.segments.0.acceleration", "{e}");
    }
}
