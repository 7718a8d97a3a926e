//! [`Scenario`]: everything one run needs, validated and resolved (made by
//! `experiment::validate`, or by `experiment::ScenarioBuilder` from Rust).

use crate::actuation::Disturbance;
use crate::actuation::limits::Limits;
use crate::estimate::{Estimator, Setup};
use crate::guidance::Guidance;
use crate::input::Registered;
use crate::network::fusion::{Fallback, Fusion};
use crate::plant::{AnyPlant, AnyState, MAX_AXES, Plant};
use crate::target::{AnyTarget, Target};
use crate::time::Clock;
use crate::topology::NetworkModel;
use crate::topology::program::TopologyModel;

/// A validated, resolved scenario: everything one run needs.
#[derive(Clone, Debug)]
pub struct Scenario {
    /// The distinct plants of the fleet; `plants[0]` is the experiment's
    /// `dynamics`.
    pub plants: Vec<AnyPlant>,
    /// Agent i's plant is `plants[plant_of[i]]` (empty: every agent has
    /// `plants[0]`).
    pub plant_of: Vec<u32>,
    /// Chain length n, when every agent is a chain of that order.
    pub order: Option<usize>,
    /// Initial state per agent.
    pub initial: Vec<AnyState>,
    /// Formation offset per agent (protocol.md "Agents"; empty: none).
    pub offsets: Vec<[f64; MAX_AXES]>,
    /// Whether min_separation is computed (some offset or
    /// `success.min_separation` given).
    pub separation: bool,
    /// Success: smallest distance between two agents.
    pub min_separation: Option<f64>,
    /// Agent size and obstacles: collisions and hits are counted (protocol.md
    /// "Collisions and obstacles").
    pub avoidance: Option<super::avoidance::Avoidance>,
    /// The target.
    pub target: AnyTarget,
    /// What the agents measure of the target and how they track it
    /// (`None`: they know it exactly; docs/reference/sensing.md).
    pub sensing: Option<crate::sensing::Sensing>,
    /// Time grid.
    pub clock: Clock,
    /// tf0 (s).
    pub tf0: f64,
    /// T_min (s).
    pub t_min: f64,
    /// T_freeze (s).
    pub t_freeze: f64,
    /// t_max (s).
    pub t_max: f64,
    /// Estimator.
    pub estimator: Estimator,
    /// Guidance law (what each plan steers for).
    pub guidance: Guidance,
    /// Fusion rule.
    pub rule: Fusion,
    /// Fallback.
    pub fallback: Fallback,
    /// Network.
    pub network: NetworkModel,
    /// The topology of a program's that `network.topology` names, resolved
    /// (`None`: a built-in one).
    pub program_topology: Option<Registered<dyn TopologyModel>>,
    /// Timeout h_max (s).
    pub h_max: f64,
    /// The protocol variant for delayed and lost messages (protocol.md "Protocol variants").
    pub delayed: crate::topology::delayed::Delayed,
    /// Disturbance.
    pub disturbance: Disturbance,
    /// Actuator limits (protocol.md "Actuator limits"; `None`: unlimited).
    pub limits: Option<Limits>,
    /// Success: largest spread (s).
    pub max_spread: f64,
    /// Success: largest miss (length units).
    pub max_miss: f64,
    /// Trace step (s).
    pub trace_dt: f64,
}

impl Scenario {
    /// Number of agents.
    pub fn agents(&self) -> usize {
        self.initial.len()
    }

    /// Number of axes D (shared by every agent).
    pub fn axes(&self) -> usize {
        self.plants[0].axes()
    }

    /// Agent `i`'s plant.
    #[inline]
    pub fn plant(&self, i: usize) -> &AnyPlant {
        match self.plant_of.get(i) {
            Some(&k) => &self.plants[k as usize],
            None => &self.plants[0],
        }
    }

    /// Whether every agent's plant has a velocity.
    pub fn has_velocity(&self) -> bool {
        self.plants.iter().all(Plant::has_velocity)
    }

    /// Whether some agent has a general LTI plant.
    pub fn has_lti(&self) -> bool {
        self.plants.iter().any(|p| matches!(p, AnyPlant::Lti(_)))
    }

    /// Target position on `axis` at time `t`.
    #[inline]
    pub fn target_at(&self, axis: usize, t: f64) -> f64 {
        self.target.position(axis, t)
    }

    /// Agent `i`'s goal position on `axis` at time `t`: the target's plus
    /// its formation offset.
    #[inline]
    pub fn goal_at(&self, i: usize, axis: usize, t: f64) -> f64 {
        self.offset_goal(i, axis, self.target_at(axis, t))
    }

    /// Agent `i`'s goal on `axis` where the target is at `p`: `p` plus its
    /// formation offset.
    #[inline(always)]
    pub fn offset_goal(&self, i: usize, axis: usize, p: f64) -> f64 {
        match self.offsets.get(i) {
            Some(o) => p + o[axis],
            None => p,
        }
    }

    /// What the topology is built with.
    pub fn topology_setup(&self) -> crate::topology::Setup {
        crate::topology::Setup {
            rule: self.rule.clone(),
            fallback: self.fallback,
            delayed: self.delayed,
            h_max: self.h_max,
            comm_period: self.clock.m.map_or(0.0, |m| m as f64 * self.clock.du),
            t_freeze: self.t_freeze,
            limited: self.limits.is_some(),
            program: self.program_topology.clone(),
        }
    }

    /// What the estimator is built from.
    pub fn estimator_setup(&self) -> Setup {
        Setup {
            order: self.order,
            du: self.clock.du,
            m: self.clock.m,
            t0: self.clock.t0,
            t_max: self.t_max,
        }
    }
}
