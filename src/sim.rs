//! One run of the reference protocol (SPEC §3): the event loop over the
//! kernel's queue, the agents' change rule, and the run's metrics.
//!
//! A [`Runner`] owns every buffer a run needs and is reused across runs of
//! one worker, so the hot loop allocates nothing after the first run.

use crate::agent::Agent;
use crate::disturbance::Disturbance;
use crate::estimate::{AxisView, Estimator, MAX_SAMPLES};
use crate::experiment::{MAX_AXES, Scenario};
use crate::kernel::{Kind, Queue, Slot, Streams};
use crate::metrics::RunMetrics;
use crate::network::topology::{AnyTopology, Fleet, Topology};
use crate::network::{Counters, Net};
use crate::rng::{Purpose, stream};
use crate::time::Time;
use crate::trace::Recorder;
use rand_chacha::ChaCha8Rng;

/// Reusable per-worker state for running one scenario many times.
pub struct Runner {
    agents: Vec<Agent>,
    queue: Queue,
    streams: Streams,
    topology: AnyTopology,
    estimator: Estimator,
    dist_rngs: Vec<ChaCha8Rng>,
    net_rng: ChaCha8Rng,
    bad: Vec<bool>,
    counters: Counters,
    factors: [f64; MAX_AXES],
    first_arrival: Option<f64>,
    miss: Vec<f64>,
}

/// The agents as the topology sees them during one handler.
struct FleetView<'a, 'r> {
    sc: &'a Scenario,
    agents: &'a mut [Agent],
    queue: &'a mut Queue,
    est: &'a mut Estimator,
    rec: Option<&'a mut &'r mut Recorder>,
}

impl Fleet for FleetView<'_, '_> {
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
        a.advance(&sc.chain, sc.d, t.0);
        let count = Estimator::samples_for(sc.n);
        let mut windows = [[0.0; MAX_SAMPLES]; MAX_AXES];
        let mut applied = [crate::poly::Poly::zero(); MAX_AXES];
        for ax in 0..sc.d {
            if sc.n >= 2 {
                a.velocity_window(ax, count, &mut windows[ax]);
            }
            applied[ax] = a.applied(ax);
        }
        let a = &self.agents[i];
        let views = (0..sc.d).map(|ax| AxisView {
            x: &a.x[ax],
            applied: &applied[ax],
            velocities: &windows[ax][..count.min(MAX_SAMPLES)],
            target_p: sc.target_at(ax, t.0),
            target_v: sc.target_v[ax],
        });
        let eta = self.est.eta(&sc.chain, t.0, a.tf, views);
        if let Some(rec) = self.rec.as_deref_mut() {
            rec.eta(i, eta);
        }
        eta
    }
    fn propose(&mut self, i: usize, value: f64, t: Time) {
        propose(
            self.sc,
            &mut self.agents[i],
            i,
            value,
            t.0,
            self.queue,
            self.rec.as_deref_mut(),
        );
    }
}

/// The change rule of SPEC §3 for agent `i` at `t`.
fn propose(
    sc: &Scenario,
    a: &mut Agent,
    i: usize,
    value: f64,
    t: f64,
    queue: &mut Queue,
    rec: Option<&mut &mut Recorder>,
) {
    if !a.listening(t, sc.t_freeze) || value == a.tf || !value.is_finite() {
        return;
    }
    let mut v = value;
    let mut clamped = false;
    if v < t + sc.t_min {
        v = t + sc.t_min;
        a.clamped += 1;
        clamped = true;
    }
    if v == a.tf {
        return;
    }
    let old = a.tf;
    a.tf = v;
    a.tf_updates += 1;
    a.advance(&sc.chain, sc.d, t);
    a.replan(sc);
    queue.schedule(Slot::Arrival(i as u32), Time(v), Kind::Arrival, i as u32);
    if let Some(rec) = rec {
        rec.tf_change(t, i, old, v, clamped);
    }
}

impl Runner {
    /// A runner for `sc` (buffers sized on first use).
    pub fn new(sc: &Scenario) -> Runner {
        Runner {
            agents: Vec::new(),
            queue: Queue::new(),
            streams: Streams::default(),
            topology: AnyTopology::new(&sc.network, sc.rule, sc.fallback),
            estimator: Estimator::new(sc.estimator, sc.n, sc.clock.du, sc.clock.t0, sc.t_max),
            dist_rngs: Vec::new(),
            net_rng: stream(0, 0, Purpose::Network, 0),
            bad: Vec::new(),
            counters: Counters::default(),
            factors: [1.0; MAX_AXES],
            first_arrival: None,
            miss: Vec::new(),
        }
    }

    /// The agents after the last run (for tests and traces).
    pub fn agents(&self) -> &[Agent] {
        &self.agents
    }

    /// The topology after the last run.
    pub fn topology(&self) -> &AnyTopology {
        &self.topology
    }

    /// miss\[i\] = ‖p_i(t*) − p_T(t*)‖ of the last run (0 when nobody arrived).
    pub fn miss(&self) -> &[f64] {
        &self.miss
    }

    /// Runs run `run` of `sc`; records traces into `rec` when given.
    pub fn run(&mut self, sc: &Scenario, run: u64, mut rec: Option<&mut Recorder>) -> RunMetrics {
        let n_agents = sc.agents();
        self.queue.clear();
        self.streams.clear();
        self.topology.reset(n_agents, sc.tf0);
        self.agents.resize_with(n_agents, Agent::default);
        self.dist_rngs.clear();
        for i in 0..n_agents {
            self.agents[i].reset(sc, i);
            if sc.disturbance != Disturbance::None {
                self.dist_rngs
                    .push(stream(sc.seed, run, Purpose::Disturbance, i as u64));
            }
        }
        self.net_rng = stream(sc.seed, run, Purpose::Network, 0);
        self.bad.clear();
        self.bad.resize(self.topology.links(n_agents), false);
        self.counters = Counters::default();
        self.first_arrival = None;
        self.miss.clear();
        self.miss.resize(n_agents, 0.0);
        if let Some(r) = rec.as_deref_mut() {
            r.clear();
        }

        let t_max = Time(sc.t_max);
        let clock = sc.clock;
        let mut control_j: u64 = 0;
        let mut round_k: u64 = 1;
        let mut trace_i: u64 = 0;
        self.queue
            .schedule(Slot::Control, clock.control(0), Kind::Control, 0);
        if let Some(t) = clock.round(1) {
            self.queue.schedule(Slot::Round, t, Kind::Round, 0);
        }
        for i in 0..n_agents {
            self.queue.schedule(
                Slot::Arrival(i as u32),
                Time(sc.tf0),
                Kind::Arrival,
                i as u32,
            );
        }
        if rec.is_some() {
            self.queue
                .schedule(Slot::Trace, Time(clock.t0), Kind::Trace, 0);
        }
        let mut events: u64 = 0;
        let mut arrived = 0usize;

        while let Some((_, key)) = self.queue.peek() {
            if key.time > t_max {
                break;
            }
            let Some((slot, key)) = self.queue.pop() else {
                break;
            };
            let t = key.time;
            if let Some(r) = rec
                .as_deref_mut()
                .filter(|r| slot != Slot::Trace && t.0 > clock.t0 && r.is_new_time(t.0))
            {
                r.sample(sc, &self.agents, t.0);
            }
            if slot != Slot::Trace {
                events += 1;
            }
            let mut net = Net {
                model: &sc.network,
                h_max: sc.h_max,
                rng: &mut self.net_rng,
                bad: &mut self.bad,
                counters: &mut self.counters,
                streams: &mut self.streams,
                deadline: None,
            };
            let mut fleet = FleetView {
                sc,
                agents: &mut self.agents,
                queue: &mut self.queue,
                est: &mut self.estimator,
                rec: rec.as_mut(),
            };
            match slot {
                Slot::Stream(id) => {
                    if let Some(msg) = net.streams.take(id, fleet.queue) {
                        self.topology.deliver(&msg, &mut fleet, &mut net);
                    }
                }
                Slot::Deadline => self.topology.deadline(t, &mut fleet, &mut net),
                Slot::Round => {
                    self.topology.round(round_k as u32, t, &mut fleet, &mut net);
                    if let Some(r) = fleet.rec.as_deref_mut() {
                        r.round_done(round_k as u32, t.0, fleet.agents);
                    }
                    round_k += 1;
                    if let Some(next) = clock.round(round_k).filter(|n| *n <= t_max) {
                        fleet.queue.schedule(Slot::Round, next, Kind::Round, 0);
                    }
                }
                Slot::Control => {
                    for (i, a) in fleet.agents.iter_mut().enumerate() {
                        if a.arrived || !(t.0 < a.tf) {
                            continue;
                        }
                        a.advance(&sc.chain, sc.d, t.0);
                        if sc.n >= 2 {
                            a.record_velocity(sc.d);
                        }
                        if a.tf - t.0 >= sc.t_min {
                            a.replan(sc);
                        }
                        if let Some(rng) = self.dist_rngs.get_mut(i) {
                            sc.disturbance.draw(rng, &mut self.factors[..sc.d]);
                            a.factor[..sc.d].copy_from_slice(&self.factors[..sc.d]);
                            if let Some(r) = fleet.rec.as_deref_mut() {
                                r.draws.push((i, control_j, a.factor));
                            }
                        }
                    }
                    control_j += 1;
                    let next = clock.control(control_j);
                    if next <= t_max {
                        fleet.queue.schedule(Slot::Control, next, Kind::Control, 0);
                    }
                }
                Slot::Arrival(i) => {
                    let i = i as usize;
                    let a = &mut fleet.agents[i];
                    a.advance(&sc.chain, sc.d, t.0);
                    let (mut e2, mut s2) = (0.0, 0.0);
                    for ax in 0..sc.d {
                        e2 += (a.x[ax][0] - sc.target_at(ax, t.0)).powi(2);
                        if sc.n >= 2 {
                            s2 += (a.x[ax][1] - sc.target_v[ax]).powi(2);
                        }
                    }
                    a.terminal_error = e2.sqrt();
                    a.terminal_speed_error = s2.sqrt();
                    a.arrived = true;
                    a.arrival_time = t.0;
                    arrived += 1;
                    if self.first_arrival.is_none() {
                        self.first_arrival = Some(t.0);
                        for (j, b) in fleet.agents.iter().enumerate() {
                            let mut m2 = 0.0;
                            for ax in 0..sc.d {
                                let p = b.state_at(&sc.chain, ax, t.0)[0];
                                m2 += (p - sc.target_at(ax, t.0)).powi(2);
                            }
                            self.miss[j] = m2.sqrt();
                        }
                    }
                }
                Slot::Trace => {
                    trace_i += 1;
                    let next = Time(clock.t0 + trace_i as f64 * sc.trace_dt);
                    if next <= t_max {
                        fleet.queue.schedule(Slot::Trace, next, Kind::Trace, 0);
                    }
                }
            }
            let deadline = net.deadline.take();
            net.streams.flush(fleet.queue);
            fleet.queue.request_deadline(deadline);
            if let Some(r) = rec.as_deref_mut() {
                r.sample(sc, &self.agents, t.0);
            }
            if arrived == n_agents {
                break;
            }
        }
        // Agents that never arrived spend input up to t_max.
        for a in self.agents.iter_mut().filter(|a| !a.arrived) {
            a.advance(&sc.chain, sc.d, sc.t_max);
        }
        if let Some(r) = rec.as_mut().filter(|_| arrived < n_agents) {
            r.sample(sc, &self.agents, sc.t_max);
        }
        RunMetrics::collect(
            sc,
            &self.agents,
            &self.miss,
            self.first_arrival,
            &self.counters,
            events,
        )
    }
}
