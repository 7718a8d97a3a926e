//! ETA estimators (protocol.md "ETA estimators"), evaluated at communication instants.
//!
//! | estimator | file | ETA |
//! |---|---|---|
//! | `history-fit` | [`history_fit`] | thesis eq. 2.32–2.33: fit the last 2n−1 velocities, integrate, root rule |
//! | `held-input` | [`held_input`] | exact position under the input applied before t_k, continued; root rule |
//! | `plan` | [`plan`] | the agent's current t_f (the control group) |
//!
//! An estimator implements [`Estimate`]: it keeps whatever per-agent memory
//! it needs (history-fit: the velocity samples) and sees one agent at a time
//! through an [`AgentView`]. The root rule lives in [`root_rule`]. A new
//! built-in estimator is one file plus one line in the `estimators!` list.
//!
//! A program built on the library adds its own estimator without touching
//! the crate: its parameters type implements [`EstimatorModel`] (checks
//! them, builds the run-time part, an [`EstimateRun`]) and is registered
//! under a name ([`crate::registry::Registry::estimator`]); an experiment
//! file then names it like a built-in one, `"estimator": {"model":
//! "<name>", …parameters}` (docs/EXTENDING.md).

pub mod root_rule;

use crate::input::{Builtins, Check, InputError, Registered};
use crate::plant::{AnyPlant, AnySignal, AnyState, MAX_AXES};
use crate::poly::Poly;
use crate::target::{AnyTarget, Target};
use serde::{Deserialize, Serialize};

/// One agent at a communication or control instant, as an estimator sees it.
pub struct AgentView<'a> {
    /// The agent's plant.
    pub plant: &'a AnyPlant,
    /// Its true state now.
    pub x: &'a AnyState,
    /// The input it was applying just before now (disturbance included), in
    /// local time from now; `None` at control instants.
    pub applied: Option<&'a AnySignal>,
    /// Now (s).
    pub t: f64,
    /// Its current t_f (s).
    pub tf: f64,
    /// The agent's goal position now, per axis: the target's plus the
    /// agent's formation offset (zero beyond the plant's axes). At control
    /// instants NaN for a built-in estimator that does not read it
    /// ([`Estimate::GOAL_AT_CONTROL`]).
    pub target_p: [f64; MAX_AXES],
    /// Target velocity, per axis.
    pub target_v: [f64; MAX_AXES],
    /// The target, for an estimator that looks ahead ([`AgentView::goal_poly`]).
    pub target: &'a AnyTarget,
    /// With measured target knowledge (docs/reference/sensing.md): the
    /// agent's tracker; `target_p` and `target_v` are then its prediction,
    /// not the true target's. `None`: exact knowledge.
    pub tracked: Option<&'a crate::sensing::Track>,
}

impl AgentView<'_> {
    /// The goal's position on `axis` as a polynomial in τ = t′ − t: the
    /// target's motion from now ([`Target::poly`], exact up to its next
    /// manoeuvre, which no agent foresees) moved to the goal's position
    /// now, `target_p` (the formation offset). For a target at constant
    /// velocity: `target_p + target_v·τ`. A tracked target's is its
    /// tracker's prediction, `target_p + target_v·τ + a·τ²/2`.
    pub fn goal_poly(&self, axis: usize) -> Poly {
        if let Some(tr) = self.tracked {
            let a = tr.predict(self.t).acceleration[axis];
            return Poly::new(&[self.target_p[axis], self.target_v[axis], 0.5 * a]);
        }
        let mut p = self.target.poly(axis, self.t);
        match p.coeffs_mut().first_mut() {
            Some(c0) => *c0 = self.target_p[axis],
            None => p = Poly::new(&[self.target_p[axis]]),
        }
        p
    }
}

/// What an estimator is built from.
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    /// Chain length n, for chain plants.
    pub order: Option<usize>,
    /// Control period Δu (s).
    pub du: f64,
    /// Communication period in control periods (`None`: no rounds).
    pub m: Option<u64>,
    /// t0 (s).
    pub t0: f64,
    /// t_max (s).
    pub t_max: f64,
}

/// An ETA estimator with per-agent memory.
pub trait Estimate: Sized {
    /// Checks that the estimator can run in `setup`.
    fn validate(setup: &Setup, c: &Check) -> Result<(), InputError>;
    /// Builds the estimator.
    fn new(setup: &Setup) -> Self;
    /// Forgets every agent's memory for a run of `agents`.
    fn reset(&mut self, _agents: usize) {}
    /// Whether [`Estimate::on_control`] reads the goal (`target_p`): when
    /// not, the view at control instants carries NaN there and the runner
    /// saves computing it for every agent at every control instant.
    const GOAL_AT_CONTROL: bool = false;
    /// Agent `i` reached a control instant (before it replans).
    fn on_control(&mut self, _i: usize, _view: &AgentView) {}
    /// Agent `i`'s ETA at a communication instant.
    fn eta(&mut self, i: usize, view: &AgentView) -> f64;
}

/// An estimator a program supplies: its parameters, deserialised from the
/// experiment file (`protocol.estimator`), and what they build.
pub trait EstimatorModel: std::fmt::Debug + Send + Sync + 'static {
    /// Checks that the estimator can run in `setup` with these parameters;
    /// errors name a JSON path under `path` (`protocol.estimator`).
    fn validate(&self, _setup: &Setup, _c: &Check, _path: &str) -> Result<(), InputError> {
        Ok(())
    }
    /// The run-time estimator (one per worker thread, reset before every
    /// run).
    fn build(&self, setup: &Setup) -> Box<dyn EstimateRun>;
}

/// The run-time part of a program's estimator: [`Estimate`] without its
/// construction, behind a pointer.
pub trait EstimateRun: Send {
    /// Forgets every agent's memory for a run of `agents`.
    fn reset(&mut self, agents: usize);
    /// Agent `i` reached a control instant (before it replans).
    fn on_control(&mut self, _i: usize, _view: &AgentView) {}
    /// Agent `i`'s ETA at a communication instant (s).
    fn eta(&mut self, i: usize, view: &AgentView) -> f64;
}

/// The estimator of a scenario: built in, or registered by a program.
#[derive(Clone, Debug)]
pub enum Estimator {
    /// A built-in estimator.
    Builtin(EstimatorKind),
    /// A program's estimator.
    Custom(Registered<dyn EstimatorModel>),
}

impl From<EstimatorKind> for Estimator {
    fn from(k: EstimatorKind) -> Self {
        Estimator::Builtin(k)
    }
}

/// Generates [`EstimatorKind`] (the `protocol.estimator` field) and
/// [`AnyEstimator`] with its dispatch: one line per estimator.
macro_rules! estimators {
    ($($(#[$m:meta])* $name:ident($module:ident :: $tyname:ident) = $tag:literal),* $(,)?) => {
        $(pub mod $module;)*
        estimators!(@gen $($(#[$m])* $name($module::$tyname) = $tag),*);
    };
    (@gen $($(#[$m:meta])* $name:ident($ty:ty) = $tag:literal),*) => {
        /// Which ETA estimator agents use.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default, schemars::JsonSchema)]
        pub enum EstimatorKind {
            $($(#[$m])* #[serde(rename = $tag)] $name,)*
        }

        /// Every estimator, by value (one per runner, so variant sizes do
        /// not matter).
        #[allow(clippy::large_enum_variant)]
        pub enum AnyEstimator {
            $(#[doc = stringify!($ty)] $name($ty),)*
            /// A program's estimator.
            Custom(Box<dyn EstimateRun>),
        }

        impl Builtins for EstimatorKind {
            const FAMILY: &'static str = "estimator";
            const NAMES: &'static [&'static str] = &[$($tag),*];
        }

        impl EstimatorKind {
            /// Checks that this estimator can run in `setup`.
            pub fn validate(self, setup: &Setup, c: &Check) -> Result<(), InputError> {
                match self { $(Self::$name => <$ty>::validate(setup, c),)* }
            }
        }

        impl AnyEstimator {
            /// Builds `estimator`.
            pub fn new(estimator: &Estimator, setup: &Setup) -> AnyEstimator {
                match estimator {
                    $(Estimator::Builtin(EstimatorKind::$name) => Self::$name(<$ty>::new(setup)),)*
                    Estimator::Custom(c) => Self::Custom(c.model.build(setup)),
                }
            }
            /// See [`Estimate::GOAL_AT_CONTROL`] (a program's estimator is
            /// always given the goal).
            #[inline]
            pub fn goal_at_control(&self) -> bool {
                match self {
                    $(Self::$name(_) => <$ty>::GOAL_AT_CONTROL,)*
                    Self::Custom(_) => true,
                }
            }
            /// See [`Estimate::reset`].
            pub fn reset(&mut self, agents: usize) {
                match self {
                    $(Self::$name(e) => e.reset(agents),)*
                    Self::Custom(e) => e.reset(agents),
                }
            }
            /// See [`Estimate::on_control`].
            #[inline]
            pub fn on_control(&mut self, i: usize, view: &AgentView) {
                match self {
                    $(Self::$name(e) => e.on_control(i, view),)*
                    Self::Custom(e) => e.on_control(i, view),
                }
            }
            /// See [`Estimate::eta`].
            #[inline]
            pub fn eta(&mut self, i: usize, view: &AgentView) -> f64 {
                match self {
                    $(Self::$name(e) => e.eta(i, view),)*
                    Self::Custom(e) => e.eta(i, view),
                }
            }
        }
    };
}

estimators! {
    /// Velocity history fit (the thesis's estimator). Requires 2 ≤ n ≤ 3.
    #[default]
    HistoryFit(history_fit::HistoryFit) = "history-fit",
    /// Exact extrapolation of the held input.
    HeldInput(held_input::HeldInput) = "held-input",
    /// The agent's own current t_f (no estimation).
    Plan(plan::PlanEstimator) = "plan",
}
