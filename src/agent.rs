//! One agent's state between events: its exact state at the start of the
//! current segment, its nominal plan and disturbance factor per axis, its
//! final time, and what it has spent. Advancing is exact (polynomial flow).

use crate::dynamics::{AxisState, Chain, MAX_ORDER};
use crate::estimate::MAX_SAMPLES;
use crate::experiment::{MAX_AXES, Scenario};
use crate::poly::Poly;

/// An agent.
#[derive(Clone, Debug, Default)]
pub struct Agent {
    /// Current final time t_f^i.
    pub tf: f64,
    /// Arrived (plan ended; coasting with u = 0).
    pub arrived: bool,
    /// Arrival time, once arrived.
    pub arrival_time: f64,
    /// Start of the current segment.
    pub seg_start: f64,
    /// State at `seg_start`, per axis.
    pub x: [AxisState; MAX_AXES],
    /// Nominal input per axis, in local time from `seg_start`.
    pub plan: [Poly; MAX_AXES],
    /// Disturbance factor 1 + w per axis for the current control interval.
    pub factor: [f64; MAX_AXES],
    /// ½∫‖u_applied‖² so far.
    pub energy: f64,
    /// max |u_applied| so far.
    pub peak: f64,
    /// Velocities at the last control instants (ring buffer per axis).
    vel: [[f64; MAX_SAMPLES]; MAX_AXES],
    vel_len: usize,
    vel_head: usize,
    /// Number of t_f changes.
    pub tf_updates: u64,
    /// Number of clamped proposals.
    pub clamped: u64,
    /// ‖p − p_T‖ at arrival.
    pub terminal_error: f64,
    /// ‖v − v_T‖ at arrival (n ≥ 2).
    pub terminal_speed_error: f64,
}

impl Agent {
    /// Resets to the initial state of agent `i` of `sc`.
    pub fn reset(&mut self, sc: &Scenario, i: usize) {
        *self = Agent {
            tf: sc.tf0,
            seg_start: sc.clock.t0,
            x: sc.initial[i],
            factor: [1.0; MAX_AXES],
            ..Agent::default()
        };
    }

    /// En route and not frozen at `t`: computes, sends and accepts values
    /// (frozen: fewer than `t_freeze` seconds left to t_f, SPEC §3).
    #[inline]
    pub fn listening(&self, t: f64, t_freeze: f64) -> bool {
        !self.arrived && !(self.tf - t < t_freeze)
    }

    /// Applied input on `axis` in local time from `seg_start`.
    #[inline]
    pub fn applied(&self, axis: usize) -> Poly {
        if self.arrived {
            Poly::zero()
        } else {
            self.plan[axis].scale(self.factor[axis])
        }
    }

    /// Moves the segment start to `t` (≥ seg_start), accumulating energy
    /// and peak input exactly and keeping the plan continuous.
    pub fn advance(&mut self, chain: &Chain, d: usize, t: f64) {
        let tau = t - self.seg_start;
        if !(tau > 0.0) {
            return;
        }
        for ax in 0..d {
            let u = self.applied(ax);
            if !self.arrived {
                self.energy += 0.5 * u.integral_of_square(tau);
                self.peak = self.peak.max(u.max_abs_on(tau));
                self.plan[ax] = self.plan[ax].shift(tau);
            }
            self.x[ax] = chain.flow(&self.x[ax], &u, tau);
        }
        self.seg_start = t;
    }

    /// The exact state on `axis` at `t` ≥ seg_start, without advancing.
    pub fn state_at(&self, chain: &Chain, axis: usize, t: f64) -> AxisState {
        chain.flow(
            &self.x[axis],
            &self.applied(axis),
            (t - self.seg_start).max(0.0),
        )
    }

    /// Replans every axis from the current state (at `seg_start`) to the
    /// goal at the current t_f: the target's position then, its velocity,
    /// higher derivatives zero.
    pub fn replan(&mut self, sc: &Scenario) {
        let horizon = self.tf - self.seg_start;
        for ax in 0..sc.d {
            let mut goal = [0.0; MAX_ORDER];
            goal[0] = sc.target_at(ax, self.tf);
            if sc.n >= 2 {
                goal[1] = sc.target_v[ax];
            }
            self.plan[ax] = sc.chain.plan(&self.x[ax], &goal, horizon).0;
        }
    }

    /// Records the velocities at a control instant (the current state).
    pub fn record_velocity(&mut self, d: usize) {
        for ax in 0..d {
            self.vel[ax][self.vel_head] = self.x[ax][1];
        }
        self.vel_head = (self.vel_head + 1) % MAX_SAMPLES;
        self.vel_len = (self.vel_len + 1).min(MAX_SAMPLES);
    }

    /// The last `count − 1` recorded velocities on `axis` followed by the
    /// current one, oldest first, into `out` (missing history is padded
    /// with the oldest available sample).
    pub fn velocity_window(&self, axis: usize, count: usize, out: &mut [f64; MAX_SAMPLES]) {
        let past = count.saturating_sub(1).min(MAX_SAMPLES);
        for (slot, o) in out.iter_mut().enumerate().take(past) {
            // slot 0 is the oldest: (past − slot) samples back.
            let back = (past - slot).min(self.vel_len.max(1));
            let idx = (self.vel_head + MAX_SAMPLES - back) % MAX_SAMPLES;
            *o = if self.vel_len == 0 {
                self.x[axis][1]
            } else {
                self.vel[axis][idx]
            };
        }
        if past < MAX_SAMPLES {
            out[past] = self.x[axis][1];
        }
    }
}
