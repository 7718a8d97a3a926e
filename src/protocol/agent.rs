//! One agent's state between events: its exact state at the start of the
//! current segment, its nominal plan and disturbance factors, its final
//! time, and what it has spent. Advancing is exact (the plant's flow).

use crate::plant::{AnyPlant, AnySignal, AnyState, Factors, Goal, MAX_INPUTS, Plant, Spend};

/// An agent.
#[derive(Clone, Debug, Default)]
pub struct Agent {
    /// Current final time t_f^i.
    pub(crate) tf: f64,
    /// Arrived (plan ended; coasting with u = 0).
    pub(crate) arrived: bool,
    /// Arrival time, once arrived.
    pub(crate) arrival_time: f64,
    /// Start of the current segment.
    pub(crate) seg_start: f64,
    /// State at `seg_start`.
    pub(crate) x: AnyState,
    /// Nominal input, in local time from `seg_start`.
    pub(crate) plan: AnySignal,
    /// Disturbance factors 1 + w for the current control interval.
    pub(crate) factor: Factors,
    /// Energy and peak input so far.
    pub(crate) spend: Spend,
    /// Number of t_f changes.
    pub(crate) tf_updates: u64,
    /// Number of clamped proposals.
    pub(crate) clamped: u64,
    /// ‖p − p_T‖ at arrival.
    pub(crate) terminal_error: f64,
    /// ‖v − v_T‖ at arrival (plants with a velocity).
    pub(crate) terminal_speed_error: f64,
    /// The applied input just before the first replan at `left_at` (the
    /// input's left limit there), in local time from `left_at`.
    left: AnySignal,
    /// When `left` was kept (NaN: never).
    left_at: f64,
    /// Plans that could not be computed (protocol.md "Agents": the run fails).
    pub(crate) failures: u64,
    /// Latest earliest arrival L = t_k + T_feas (protocol.md "Actuator limits"; −∞ without
    /// actuator limits or before the first round).
    pub(crate) earliest: f64,
    /// Proposals raised to `earliest` (protocol.md "Actuator limits").
    pub(crate) infeasible: u64,
    /// The agent's tracker of the target, with measured knowledge
    /// (docs/reference/sensing.md; `None`: it knows the target exactly).
    pub(crate) track: Option<Box<crate::sensing::Track>>,
}

impl Agent {
    /// A fresh agent at `x` with final time `tf0` at `t0`.
    pub(crate) fn start(plant: &AnyPlant, x: AnyState, tf0: f64, t0: f64) -> Agent {
        Agent {
            tf: tf0,
            seg_start: t0,
            x,
            plan: plant.zero_signal(),
            factor: [1.0; MAX_INPUTS],
            left_at: f64::NAN,
            earliest: f64::NEG_INFINITY,
            ..Agent::default()
        }
    }

    /// Current final time t_f (s).
    pub fn tf(&self) -> f64 {
        self.tf
    }
    /// Whether the agent has arrived.
    pub fn arrived(&self) -> bool {
        self.arrived
    }
    /// Arrival time (s), once arrived.
    pub fn arrival_time(&self) -> f64 {
        self.arrival_time
    }
    /// ½∫‖u_applied‖² so far.
    pub fn energy(&self) -> f64 {
        self.spend.energy
    }
    /// The state at the start of the current segment (after a run: at
    /// arrival, or at t_max for an agent that never arrived).
    pub fn state(&self) -> &AnyState {
        &self.x
    }

    /// En route and not frozen at `t`: computes, sends and accepts values
    /// (frozen: fewer than `t_freeze` seconds left to t_f, protocol.md "The events of a run").
    #[inline]
    pub fn listening(&self, t: f64, t_freeze: f64) -> bool {
        !self.arrived && !(self.tf - t < t_freeze)
    }

    /// The applied input in local time from `seg_start`.
    #[inline]
    pub(crate) fn applied(&self, plant: &AnyPlant) -> AnySignal {
        if self.arrived {
            plant.zero_signal()
        } else {
            plant.applied(&self.plan, &self.factor)
        }
    }

    /// Moves the segment start to `t` (≥ seg_start), accumulating energy
    /// and peak input exactly and keeping the plan continuous.
    pub(crate) fn advance(&mut self, plant: &AnyPlant, t: f64) {
        let tau = t - self.seg_start;
        if !(tau > 0.0) {
            return;
        }
        plant.advance(
            &mut self.x,
            &mut self.plan,
            &self.factor,
            self.arrived,
            tau,
            &mut self.spend,
        );
        self.seg_start = t;
    }

    /// The exact state at `t` (≥ the agent's last event), without advancing
    /// (between [`crate::protocol::Runner::step_until`] calls: the state now).
    pub fn state_at(&self, plant: &AnyPlant, t: f64) -> AnyState {
        plant.flow(&self.x, &self.applied(plant), (t - self.seg_start).max(0.0))
    }

    /// Keeps the applied input at `t` (= seg_start) before a replan at `t`,
    /// unless one was already kept at `t` (the left limit is the input
    /// before the instant's first replan).
    pub(crate) fn keep_left_limit(&mut self, plant: &AnyPlant, t: f64) {
        if self.left_at != t {
            self.left = self.applied(plant);
            self.left_at = t;
        }
    }

    /// The input applied just before `t` (= seg_start), continued: the
    /// kept left limit when the agent replanned at `t`, else the current
    /// applied input.
    pub(crate) fn held_input(&self, plant: &AnyPlant, t: f64) -> AnySignal {
        if self.left_at == t {
            self.left
        } else {
            self.applied(plant)
        }
    }

    /// Replans from the current state (at `seg_start`) to `goal` at the
    /// current t_f.
    pub(crate) fn replan(&mut self, plant: &AnyPlant, goal: &Goal) {
        plant.plan_into(&self.x, goal, self.tf - self.seg_start, &mut self.plan);
        self.failures += u64::from(plant.failed(&self.plan));
    }
}
