//! Guidance: what an agent steers for each time it plans (protocol.md
//! "Agents", "Guidance"), between its protocol state and its plant's
//! minimum-energy law.
//!
//! Every plan of a run — at a control instant, and after a change of t_f —
//! asks the scenario's [`Guidance`] for the goal to reach at the agent's
//! t_f, then the plant computes the minimum-energy input to that goal over
//! the horizon t_f − t. The horizon is the protocol's (the fleet's
//! simultaneous arrival is not the guidance's to change); the goal is the
//! guidance's.
//!
//! | guidance | file form | goal |
//! |---|---|---|
//! | `minimum-energy` (default) | `"guidance": "minimum-energy"` | the agent's own: the target's position and velocity at t_f plus its formation offset |
//! | a program's | `"guidance": {"model": name, …}` | what its [`GuidanceLaw::steer`] returns |
//!
//! A guidance law sees the agent alone ([`GuidanceView`]): what an agent
//! knows of the others is what messages tell it, and the messages carry
//! ETAs only today (plans shared over the network are issue 30's).

use crate::input::{Builtins, Check, InputError, Registered};
use crate::plant::{AnyPlant, AnyState, Goal, Plant};
use crate::target::AnyTarget;
use serde::{Deserialize, Serialize};

/// One agent as a guidance law sees it when it plans.
#[derive(Clone, Copy, Debug)]
pub struct GuidanceView<'a> {
    /// The agent's index.
    pub agent: usize,
    /// Its plant.
    pub plant: &'a AnyPlant,
    /// Its exact state at `t`.
    pub x: &'a AnyState,
    /// Now (s).
    pub t: f64,
    /// Its final time t_f (s): the plan ends there.
    pub tf: f64,
    /// Its own goal at t_f: the target's position (plus its formation
    /// offset) and velocity.
    pub goal: Goal,
    /// The target, for a law that looks at its motion.
    pub target: &'a AnyTarget,
}

/// A guidance law a program registers.
pub trait GuidanceLaw: Send + Sync {
    /// The goal agent `view.agent` plans to reach at `view.tf`. It must be
    /// finite on the plant's axes: a law that returns a NaN or an infinity
    /// there stops the program with a message naming it (a bug in the
    /// law, never followed silently).
    fn steer(&self, view: &GuidanceView) -> Goal;
    /// Checks the parameters; `path` is the model's JSON path.
    fn validate(&self, _c: &Check, _path: &str) -> Result<(), InputError> {
        Ok(())
    }
}

/// The built-in guidance laws.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema,
)]
pub enum GuidanceKind {
    /// Straight for the agent's own goal (the thesis).
    #[default]
    #[serde(rename = "minimum-energy")]
    MinimumEnergy,
}

impl Builtins for GuidanceKind {
    const FAMILY: &'static str = "guidance";
    const NAMES: &'static [&'static str] = &["minimum-energy"];
}

/// A scenario's guidance: built in or a program's.
#[derive(Clone, Debug, PartialEq)]
pub enum Guidance {
    /// A built-in law.
    Builtin(GuidanceKind),
    /// A registered law.
    Custom(Registered<dyn GuidanceLaw>),
}

impl Default for Guidance {
    fn default() -> Self {
        Guidance::Builtin(GuidanceKind::MinimumEnergy)
    }
}

impl Guidance {
    /// The goal of the agent in `view` (its own for the built-in law).
    #[inline]
    pub fn steer(&self, view: &GuidanceView) -> Goal {
        match self {
            Guidance::Builtin(GuidanceKind::MinimumEnergy) => view.goal,
            Guidance::Custom(r) => {
                let g = r.model.steer(view);
                let axes = view.plant.axes();
                let finite = g.position[..axes]
                    .iter()
                    .chain(&g.velocity[..axes])
                    .all(|v| v.is_finite());
                assert!(
                    finite,
                    "guidance `{}` steered agent {} to a non-finite goal at t = {}: {g:?}",
                    r.name, view.agent, view.t
                );
                g
            }
        }
    }

    /// Whether this is the default law (the agent's own goal): the runner
    /// then builds no view.
    #[inline]
    pub fn is_default(&self) -> bool {
        matches!(self, Guidance::Builtin(GuidanceKind::MinimumEnergy))
    }
}
