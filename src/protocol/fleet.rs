//! The agents and the network as one handler of a run sees them: the
//! [`Fleet`] the topologies call (ETAs, proposals, earliest arrivals), the
//! change rule of t_f, the back-to-back delivery of a stream of messages,
//! and what every event begins and ends with (separation, observers).

use super::Scenario;
use super::agent::Agent;
use super::separation::Separation;
use super::settle;
use crate::actuation::limits::feasible_horizon;
use crate::estimate::{AgentView, AnyEstimator};
use crate::guidance::GuidanceView;
use crate::kernel::{Key, Queue, Slot};
use crate::network::Net;
use crate::plant::{AnyPlant, AnySignal, AnyState, Factors, Goal, HorizonGrid, MAX_AXES, Plant};
use crate::protocol::observe::Observer;
use crate::rng::Stream;
use crate::sensing::Track;
use crate::target::{AnyTarget, Target};
use crate::time::{Time, tf_tolerance};
use crate::topology::{Fleet, Topology, WithTopology};

/// How many messages ahead of a delivery its topology gets a prefetch hint
/// (a stream's next messages are delivered in order unless another event
/// comes between).
pub(super) const PREFETCH_AHEAD: usize = 4;

/// Agent `i`'s goal position at `t`, per axis (zero beyond the axes).
#[inline]
pub(super) fn goal_now(sc: &Scenario, i: usize, t: f64) -> [f64; MAX_AXES] {
    let mut g = [0.0; MAX_AXES];
    for (ax, p) in g.iter_mut().enumerate().take(sc.axes()) {
        *p = sc.goal_at(i, ax, t);
    }
    g
}

/// The agents as the topology sees them during one handler.
pub(super) struct FleetView<'a, O> {
    pub(super) sc: &'a Scenario,
    pub(super) agents: &'a mut [Agent],
    pub(super) queue: &'a mut Queue,
    pub(super) est: &'a mut AnyEstimator,
    pub(super) obs: &'a mut O,
}

impl<O: Observer> FleetView<'_, O> {
    /// Control instant `j` at `t` (protocol.md "The events of a run"):
    /// every agent in transit before its t_f advances to `t`, its
    /// estimator sees it, it replans towards its goal unless within T_min
    /// of t_f, and it draws its disturbance factors for the interval.
    #[inline]
    pub(super) fn control(&mut self, dist: &mut [Stream], factors: &mut Factors, j: u64, t: Time) {
        let sc = self.sc;
        let with_goal = self.est.goal_at_control();
        for (i, a) in self.agents.iter_mut().enumerate() {
            if a.arrived || !(t.0 < a.tf) {
                continue;
            }
            let plant = sc.plant(i);
            a.advance(plant, t.0);
            if let Some(tr) = a.track.as_deref_mut()
                && let Some(s) = &sc.sensing
            {
                tr.measure(s, &sc.target, t.0, sc.axes());
            }
            let view = match a.track.as_deref() {
                None => AgentView {
                    plant,
                    x: &a.x,
                    applied: None,
                    t: t.0,
                    tf: a.tf,
                    target_p: if with_goal {
                        goal_now(sc, i, t.0)
                    } else {
                        [f64::NAN; MAX_AXES]
                    },
                    target_v: sc.target.velocity_at(t.0),
                    target: &sc.target,
                    tracked: None,
                },
                Some(tr) => tracked_view(sc, i, tr, plant, &a.x, None, (t.0, a.tf), with_goal),
            };
            self.est.on_control(i, &view);
            if a.tf - t.0 >= sc.t_min {
                replan(sc, i, a, t.0);
            }
            if let Some(rng) = dist.get_mut(i) {
                let k = plant.inputs();
                sc.disturbance.get().draw(rng, &mut factors[..k]);
                a.factor[..k].copy_from_slice(&factors[..k]);
                self.obs.draw(i, j, a.factor);
            }
        }
    }

    /// Agent `i` arrives at `t`: its terminal errors, and at the first
    /// arrival every agent's miss distance.
    #[inline]
    pub(super) fn arrive(&mut self, i: usize, t: Time, first: &mut Option<f64>, miss: &mut [f64]) {
        let sc = self.sc;
        let d = sc.axes();
        let a = &mut self.agents[i];
        let plant = sc.plant(i);
        a.advance(plant, t.0);
        let (mut e2, mut s2) = (0.0, 0.0);
        for ax in 0..d {
            e2 += (plant.position(&a.x, ax) - sc.goal_at(i, ax, t.0)).powi(2);
            if let Some(v) = plant.velocity(&a.x, ax) {
                s2 += (v - sc.target.velocity(ax, t.0)).powi(2);
            }
        }
        a.terminal_error = e2.sqrt();
        a.terminal_speed_error = s2.sqrt();
        a.arrived = true;
        a.arrival_time = t.0;
        if first.is_none() {
            *first = Some(t.0);
            for (j, b) in self.agents.iter().enumerate() {
                let plant = sc.plant(j);
                let x = b.state_at(plant, t.0);
                let mut m2 = 0.0;
                for ax in 0..d {
                    m2 += (plant.position(&x, ax) - sc.goal_at(j, ax, t.0)).powi(2);
                }
                miss[j] = m2.sqrt();
            }
        }
    }
}

/// The messages of a run delivered back to back, from the head of stream
/// `first.0` (due at `first.1`) on, while the next event is a message: an
/// all-to-all round at N = 1 000 delivers a million of them, and here the
/// topology is dispatched once and the handler views are built once for
/// all. Each message is one event, begun and ended as the run loop begins
/// and ends every event ([`begin_event`], [`end_event`]); the run goes on with `next`, the first event that is not a
/// message (popped) or `None` when nothing is due by t_max.
pub(super) struct Messages<'r, O> {
    pub(super) fleet: FleetView<'r, O>,
    pub(super) net: Net<'r>,
    pub(super) sep: &'r mut Separation,
    pub(super) events: &'r mut u64,
    pub(super) t_max: Time,
    pub(super) first: (u32, Time),
}

impl<O: Observer> WithTopology for Messages<'_, O> {
    type Out = Option<(Slot, Key)>;

    #[inline]
    fn run<T: Topology>(mut self, topology: &mut T) -> Self::Out {
        let sc = self.fleet.sc;
        let (mut id, mut t) = self.first;
        loop {
            let net = &mut self.net;
            if let Some(msg) = net.streams.take(id, self.fleet.queue) {
                if let Some(soon) = net.streams.peek(id, PREFETCH_AHEAD) {
                    topology.prefetch(&soon);
                }
                if O::ACTIVE {
                    self.fleet.obs.message(&msg);
                }
                topology.deliver(&msg, &mut self.fleet, net);
            }
            settle(net.streams, net.timers, net.wake, self.fleet.queue);
            let f = &mut self.fleet;
            end_event(sc, f.obs, f.agents, self.sep, Slot::Stream(id), t);
            let next = f.queue.pop_until(Some(self.t_max));
            let Some((slot @ Slot::Stream(next_id), key)) = next else {
                return next;
            };
            (id, t) = (next_id, key.time());
            self.net.now = t;
            begin_event(sc, f.obs, f.agents, self.sep, self.events, slot, t);
        }
    }
}

/// What every event but a trace sample begins with, before its handler:
/// the observer samples the state before a new instant, the event is
/// counted, and the separation monitor closes its interval (every input is
/// unchanged since the last event).
#[inline(always)]
pub(super) fn begin_event<O: Observer>(
    sc: &Scenario,
    obs: &mut O,
    agents: &[Agent],
    sep: &mut Separation,
    events: &mut u64,
    slot: Slot,
    t: Time,
) {
    // A trace sample and a transport's wake-up change no agent: neither is
    // counted, nor does either split the separation monitor's interval.
    if matches!(slot, Slot::Trace | Slot::Wake) {
        return;
    }
    if O::ACTIVE && t.0 > sc.clock.t0 && obs.is_new_time(t.0) {
        obs.sample(sc, agents, t.0);
    }
    *events += 1;
    sep.close(t.0, sc);
}

/// What every event ends with, after its handler and the network's settle:
/// the separation monitor opens the next interval (not after a trace
/// sample), and the observer samples the state after it (neither after a
/// transport's wake-up).
#[inline(always)]
pub(super) fn end_event<O: Observer>(
    sc: &Scenario,
    obs: &mut O,
    agents: &[Agent],
    sep: &mut Separation,
    slot: Slot,
    t: Time,
) {
    if slot == Slot::Wake {
        return;
    }
    if slot != Slot::Trace {
        sep.open(t.0, agents, sc);
    }
    if O::ACTIVE {
        obs.sample(sc, agents, t.0);
    }
}

/// Agent `i`'s goal at t_f: the target's position then plus the agent's
/// formation offset (protocol.md "Agents"), and the target's velocity.
#[inline]
/// The agents for which no horizon up to t_max is feasible under the
/// scenario's actuator limits from their initial state (the unconstrained
/// plan over the whole horizon t_max − t0 already peaks above
/// (1 − margin)·u_max): the T_feas of protocol.md "Actuator limits" is t_max − t0 for them, and only
/// clipped replanning can still bring them in. Empty without limits.
pub fn agents_beyond_limits(sc: &Scenario) -> Vec<usize> {
    let Some(limits) = sc.limits else {
        return Vec::new();
    };
    let span = sc.t_max - sc.clock.t0;
    (0..sc.agents())
        .filter(|&i| {
            let x = sc.initial[i];
            let peak = sc.plant(i).plan_peak(&x, &goal(sc, i, sc.t_max), span);
            !(peak <= limits.bound())
        })
        .collect()
}

/// Agent `i`'s plan from `t` (its state is at `t`) to its t_f, towards
/// what the scenario's guidance steers for.
#[inline(always)]
fn replan(sc: &Scenario, i: usize, a: &mut Agent, t: f64) {
    let plant = sc.plant(i);
    let own = aim(sc, i, a.track.as_deref(), a.tf);
    if sc.guidance.is_default() {
        a.replan(plant, &own);
    } else {
        steered(sc, i, a, t, own);
    }
}

/// [`replan`] under a guidance law of a program's: the goal is the law's.
#[inline(never)]
fn steered(sc: &Scenario, i: usize, a: &mut Agent, t: f64, own: Goal) {
    let plant = sc.plant(i);
    let view = GuidanceView {
        agent: i,
        plant,
        x: &a.x,
        t,
        tf: a.tf,
        goal: own,
        target: &sc.target,
    };
    let g = sc.guidance.steer(&view);
    a.replan(plant, &g);
}

/// Agent `i`'s goal at `tf` as it knows the target: exactly ([`goal`]), or
/// its tracker's prediction (docs/reference/sensing.md).
#[inline(always)]
pub(super) fn aim(sc: &Scenario, i: usize, track: Option<&Track>, tf: f64) -> Goal {
    let Some(tr) = track else {
        return goal(sc, i, tf);
    };
    let p = tr.predict(tf);
    Goal {
        position: std::array::from_fn(|ax| sc.offset_goal(i, ax, p.position[ax])),
        velocity: p.velocity,
    }
}

/// Agent `i`'s estimator view at `t` (with `tf` its t_f) when it tracks
/// the target with `tr`: the goal's position now (NaN unless `with_goal`)
/// and the target's velocity are the tracker's prediction.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn tracked_view<'a>(
    sc: &'a Scenario,
    i: usize,
    tr: &'a Track,
    plant: &'a AnyPlant,
    x: &'a AnyState,
    applied: Option<&'a AnySignal>,
    (t, tf): (f64, f64),
    with_goal: bool,
) -> AgentView<'a> {
    let g = aim(sc, i, Some(tr), t);
    let mut target_p = [f64::NAN; MAX_AXES];
    if with_goal {
        target_p[..sc.axes()].copy_from_slice(&g.position[..sc.axes()]);
        target_p[sc.axes()..].fill(0.0);
    }
    AgentView {
        plant,
        x,
        applied,
        t,
        tf,
        target_p,
        target_v: g.velocity,
        target: &sc.target,
        tracked: Some(tr),
    }
}

#[inline(always)]
pub(super) fn goal(sc: &Scenario, i: usize, tf: f64) -> Goal {
    /// The goal for target `t` (one dispatch per goal, not per axis).
    #[inline(always)]
    fn of<T: Target + ?Sized>(t: &T, sc: &Scenario, i: usize, tf: f64) -> Goal {
        Goal {
            position: std::array::from_fn(|ax| sc.offset_goal(i, ax, t.position(ax, tf))),
            velocity: std::array::from_fn(|ax| t.velocity(ax, tf)),
        }
    }
    match &sc.target {
        AnyTarget::ConstantVelocity(t) => of(t, sc, i, tf),
        other => of(other, sc, i, tf),
    }
}

impl<O: Observer> Fleet for FleetView<'_, O> {
    fn len(&self) -> usize {
        self.agents.len()
    }
    fn en_route(&self, i: usize) -> bool {
        !self.agents[i].arrived
    }
    fn listening(&self, i: usize, t: Time) -> bool {
        self.agents[i].listening(t.0, self.sc.t_freeze)
    }
    fn tf(&self, i: usize) -> f64 {
        self.agents[i].tf
    }
    fn eta(&mut self, i: usize, _round: u32, t: Time) -> f64 {
        let sc = self.sc;
        let a = &mut self.agents[i];
        let plant = sc.plant(i);
        a.advance(plant, t.0);
        // The input applied just before t_k (protocol.md "ETA estimators"), even when a message
        // at t_k replanned first.
        let applied = a.held_input(plant, t.0);
        let view = match a.track.as_deref() {
            None => AgentView {
                plant,
                x: &a.x,
                applied: Some(&applied),
                t: t.0,
                tf: a.tf,
                target_p: goal_now(sc, i, t.0),
                target_v: sc.target.velocity_at(t.0),
                target: &sc.target,
                tracked: None,
            },
            Some(tr) => tracked_view(sc, i, tr, plant, &a.x, Some(&applied), (t.0, a.tf), true),
        };
        let eta = self.est.eta(i, &view);
        self.obs.eta(i, eta);
        eta
    }
    fn earliest(&mut self, i: usize, t: Time) -> f64 {
        let sc = self.sc;
        let Some(limits) = sc.limits else {
            return f64::NEG_INFINITY;
        };
        let a = &mut self.agents[i];
        let plant = sc.plant(i);
        a.advance(plant, t.0);
        let x = a.x;
        // The plants' bound assumes a goal at constant velocity; another
        // target's horizons are all scanned.
        let grid = HorizonGrid::new(sc.t_max - t.0, sc.clock.du / 8.0, sc.t_min);
        let track = a.track.as_deref();
        let linear = match &sc.sensing {
            None => sc.target.is_linear(),
            Some(s) => s.is_linear(),
        };
        let mut bound = if linear {
            plant.scan_bound(&x, &aim(sc, i, track, t.0), &grid)
        } else {
            None
        };
        let horizon = feasible_horizon(
            |h| plant.plan_peak(&x, &aim(sc, i, track, t.0 + h), h),
            |first, last, target| {
                bound
                    .as_mut()
                    .is_some_and(|b| b.proves(first, last, target))
            },
            limits.bound(),
            &grid,
            0.5 * tf_tolerance(a.tf),
        );
        // An earliest arrival of t + T_min adds nothing to every agent's
        // own clamp to t + T_min (protocol.md "The events of a run"): it is not sent, so a limit
        // that never binds changes nothing, counters included.
        a.earliest = if horizon > sc.t_min {
            t.0 + horizon
        } else {
            f64::NEG_INFINITY
        };
        a.earliest
    }
    fn position(&self, i: usize, t: Time) -> [f64; MAX_AXES] {
        let plant = self.sc.plant(i);
        let x = self.agents[i].state_at(plant, t.0);
        let mut p = [0.0; MAX_AXES];
        for (ax, p) in p.iter_mut().enumerate().take(self.sc.axes()) {
            *p = plant.position(&x, ax);
        }
        p
    }
    #[inline(always)]
    fn propose(&mut self, i: usize, value: f64, t: Time) {
        propose(
            self.sc,
            &mut self.agents[i],
            i,
            value,
            t.0,
            self.queue,
            self.obs,
        );
    }
}

/// The change rule of protocol.md "The events of a run" for agent `i` at `t`: a proposal within ε_tf
/// of t_f changes nothing, before and after the raise to the agent's own
/// earliest arrival (protocol.md "Actuator limits") and the clamp to t + T_min; a change
/// replans at once, keeping the control interval's factor.
#[inline(always)]
pub(super) fn propose<O: Observer>(
    sc: &Scenario,
    a: &mut Agent,
    i: usize,
    value: f64,
    t: f64,
    queue: &mut Queue,
    obs: &mut O,
) {
    // Most proposals of a large fleet change nothing: decided in line.
    if !a.listening(t, sc.t_freeze)
        || !value.is_finite()
        || (value - a.tf).abs() <= tf_tolerance(a.tf)
    {
        return;
    }
    change(sc, a, i, value, t, queue, obs);
}

/// [`propose`] once the proposal is a change.
pub(super) fn change<O: Observer>(
    sc: &Scenario,
    a: &mut Agent,
    i: usize,
    value: f64,
    t: f64,
    queue: &mut Queue,
    obs: &mut O,
) {
    let eps = tf_tolerance(a.tf);
    let mut v = value;
    let raised = v < a.earliest;
    if raised {
        v = a.earliest;
    }
    let mut clamped = false;
    if v < t + sc.t_min {
        v = t + sc.t_min;
        clamped = true;
    }
    if (v - a.tf).abs() <= eps {
        return;
    }
    a.clamped += u64::from(clamped);
    a.infeasible += u64::from(raised);
    let old = a.tf;
    a.tf = v;
    a.tf_updates += 1;
    let plant = sc.plant(i);
    a.advance(plant, t);
    a.keep_left_limit(plant, t);
    replan(sc, i, a, t);
    queue.schedule(Slot::Arrival(i as u32), Time(v), i as u32);
    obs.tf_change(t, i, old, v, clamped);
}
