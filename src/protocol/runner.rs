//! One run of the reference protocol (protocol.md "The events of a run"): the event loop over the
//! kernel's queue, the agents' change rule, and the run's metrics.
//!
//! A [`Runner`] borrows its scenario and owns every buffer a run needs; it
//! is reused across runs of one worker, so the hot loop allocates nothing
//! after the first run.

use super::Scenario;
use super::agent::Agent;
use super::fleet::{FleetView, Messages, begin_event, end_event};
use super::separation::Separation;
use super::{NetEvent, NetState, network_event};
use crate::estimate::AnyEstimator;
use crate::kernel::{Queue, Slot};
use crate::network::transport::{Motion, Shape};
use crate::plant::{Factors, MAX_INPUTS, Plant};
use crate::protocol::metrics::RunMetrics;
use crate::protocol::observe::Observer;
use crate::protocol::observe::trace::{Recorder, Trace};
use crate::rng::{Purpose, Stream, stream};
use crate::time::Time;
use crate::topology::AnyTopology;
use crate::topology::graph::GraphMetrics;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which run: the experiment seed and the run index (protocol.md "Randomness").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RunId {
    /// Experiment seed.
    pub seed: u64,
    /// Run index within the point.
    pub run: u64,
}

/// Reusable per-worker state for running one scenario many times.
pub struct Runner<'a> {
    sc: &'a Scenario,
    agents: Vec<Agent>,
    queue: Queue,
    net: NetState,
    topology: AnyTopology,
    estimator: AnyEstimator,
    dist_rngs: Vec<Stream>,
    factors: Factors,
    first_arrival: Option<f64>,
    miss: Vec<f64>,
    sep: Separation,
    /// The agents' motion for a transport that follows it.
    motions: Vec<Motion>,
    /// Where the current run stands.
    at: Progress,
}

/// Each agent's position and velocity at `t` (at most three axes), into `out`.
fn motions(sc: &Scenario, agents: &[Agent], t: f64, out: &mut Vec<Motion>) {
    out.clear();
    for (i, a) in agents.iter().enumerate() {
        let plant = sc.plant(i);
        let x = a.state_at(plant, t);
        let applied = a.applied(plant);
        let tau = (t - a.seg_start).max(0.0);
        let mut m = Motion::default();
        for ax in 0..sc.axes().min(3) {
            let [p, v, _] = plant.kinematics(&x, &applied, ax, tau);
            m.position[ax] = p;
            m.velocity[ax] = v;
        }
        out.push(m);
    }
}

/// Where a run stands between calls of [`Runner::step_until`]: the event
/// loop's counters (the next control, round and trace indices).
#[derive(Clone, Copy, Debug, Default)]
struct Progress {
    control_j: u64,
    round_k: u64,
    trace_i: u64,
    events: u64,
    arrived: usize,
    /// Simulated time reached (s): every event up to it is processed.
    now: f64,
    /// A run was started and has not been finished.
    started: bool,
}

impl<'a> Runner<'a> {
    /// A runner for `sc` (buffers sized on first use).
    pub fn new(sc: &'a Scenario) -> Runner<'a> {
        Runner {
            sc,
            agents: Vec::new(),
            queue: Queue::new(),
            net: NetState::new(
                &sc.network.loss,
                &sc.network.medium.clone().unwrap_or_default(),
                sc.clock.t0,
            )
            .with_transport(sc.network.transport.as_ref()),
            topology: AnyTopology::new(&sc.network, &sc.topology_setup()),
            estimator: AnyEstimator::new(&sc.estimator, &sc.estimator_setup()),
            dist_rngs: Vec::new(),
            factors: [1.0; MAX_INPUTS],
            first_arrival: None,
            miss: Vec::new(),
            sep: Separation::default(),
            motions: Vec::new(),
            at: Progress::default(),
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

    /// Runs run `id` of the scenario, reporting to `obs` (`&mut ()` for none).
    pub fn run<O: Observer>(&mut self, id: RunId, obs: &mut O) -> RunMetrics {
        match self.try_run(id, obs, None) {
            Some(m) => m,
            None => unreachable!("a run without an abort flag always finishes"),
        }
    }

    /// [`Self::run`], abandoned (`None`) when `abort` is set at a control
    /// instant: a batch interrupted by a signal does not wait for a long
    /// run to end (an 8-agent LTI run with actuator limits takes about a
    /// second). The check is one load per control instant.
    pub fn try_run<O: Observer>(
        &mut self,
        id: RunId,
        obs: &mut O,
        abort: Option<&AtomicBool>,
    ) -> Option<RunMetrics> {
        self.begin(id, obs);
        self.advance(Time(self.sc.t_max), obs, abort)?;
        Some(self.end(obs))
    }

    /// [`Self::try_run`] with a [`Recorder`]: the run's metrics and its
    /// [`Trace`] (the records and the agents as the run left them). The
    /// recorder only watches: the metrics are those of the run untraced.
    pub fn try_run_traced(
        &mut self,
        id: RunId,
        abort: Option<&AtomicBool>,
    ) -> Option<(RunMetrics, Trace)> {
        let mut records = Recorder::default();
        let m = self.try_run(id, &mut records, abort)?;
        let trace = Trace {
            records,
            agents: self.agents.clone(),
            miss: self.miss.clone(),
        };
        Some((m, trace))
    }

    /// Starts run `id` without running it: the agents at their initial
    /// states at t0, the first events scheduled. Then [`Self::step_until`]
    /// moves it on and [`Self::finish`] ends it; a run stepped this way is
    /// bit-identical to [`Self::run`] whatever the steps (co-simulation,
    /// notebooks: look at [`Self::agents`] or the topology between steps).
    pub fn start<O: Observer>(&mut self, id: RunId, obs: &mut O) {
        self.begin(id, obs);
    }

    /// Processes every event of the started run up to time `t` (s; at
    /// most t_max) and returns whether the run is over (every agent
    /// arrived, or nothing is left to do by t_max). Between calls each
    /// agent's state is the one of its last event
    /// ([`Agent::state_at`] gives it at any later time). A `t` before the
    /// time already reached does nothing.
    ///
    /// ```
    /// use rendezvous::experiment::ScenarioBuilder;
    /// use rendezvous::protocol::{RunId, Runner};
    ///
    /// let (batch, sc) = ScenarioBuilder::new("steps")
    ///     .chain(2, 1)
    ///     .timing(5.0, 0.1, None)
    ///     .agent(&[5.0])
    ///     .build()
    ///     .unwrap();
    /// let id = RunId { seed: batch.seed, run: 0 };
    /// let whole = Runner::new(&sc).run(id, &mut ());
    /// let mut r = Runner::new(&sc);
    /// r.start(id, &mut ());
    /// while !r.step_until(r.now() + 0.5, &mut ()) {
    ///     assert_eq!(r.agents()[0].tf(), 5.0); // one agent: t_f never moves
    /// }
    /// assert_eq!(r.finish(&mut ()), whole);
    /// ```
    ///
    /// # Panics
    /// Without a started run ([`Self::start`]).
    pub fn step_until<O: Observer>(&mut self, t: f64, obs: &mut O) -> bool {
        assert!(self.at.started, "step_until without a started run");
        if self.done() || !(t > self.at.now) {
            return self.done();
        }
        let stop = Time(t.min(self.sc.t_max));
        match self.advance(stop, obs, None) {
            Some(done) => done,
            None => unreachable!("a run without an abort flag always goes on"),
        }
    }

    /// Every event of the started run is processed: every agent arrived,
    /// or t_max is reached.
    fn done(&self) -> bool {
        self.at.arrived == self.sc.agents() || self.at.now >= self.sc.t_max
    }

    /// The simulated time the started run has reached (s).
    pub fn now(&self) -> f64 {
        self.at.now
    }

    /// Runs the started run to its end and returns its metrics.
    ///
    /// # Panics
    /// Without a started run ([`Self::start`]).
    pub fn finish<O: Observer>(&mut self, obs: &mut O) -> RunMetrics {
        self.step_until(self.sc.t_max, obs);
        self.end(obs)
    }

    /// Prepares run `id`: state, streams and the first events.
    fn begin<O: Observer>(&mut self, id: RunId, obs: &mut O) {
        let sc = self.sc;
        let n_agents = sc.agents();
        self.queue.clear();
        self.topology.draw(n_agents, id.seed, id.run);
        self.topology.reset(n_agents, sc.tf0);
        self.net.shape = Shape {
            reactive: self.topology.sends_on_delivery(),
            unit: self.topology.has_unit(),
        };
        self.estimator.reset(n_agents);
        self.agents.clear();
        self.dist_rngs.clear();
        let draws = sc.disturbance.get().draws();
        for (i, x) in sc.initial.iter().enumerate() {
            let mut a = Agent::start(sc.plant(i), *x, sc.tf0, sc.clock.t0);
            if sc.sensing.is_some() {
                let rng = stream(id.seed, id.run, Purpose::Sensing, i as u64);
                a.track = Some(Box::new(crate::sensing::Track::new(rng)));
            }
            self.agents.push(a);
            if draws {
                self.dist_rngs
                    .push(stream(id.seed, id.run, Purpose::Disturbance, i as u64));
            }
        }
        let links = self.topology.links(n_agents);
        self.net.reset(
            stream(id.seed, id.run, Purpose::Network, 0),
            links,
            n_agents,
        );
        self.first_arrival = None;
        self.miss.clear();
        self.miss.resize(n_agents, 0.0);
        obs.clear();
        self.sep.reset(sc.separation, sc.clock.t0, &self.agents, sc);

        let clock = sc.clock;
        self.queue.schedule(Slot::Control, clock.control(0), 0);
        if let Some(t) = clock.round(1) {
            self.queue.schedule(Slot::Round, t, 0);
        }
        for i in 0..n_agents {
            self.queue
                .schedule(Slot::Arrival(i as u32), Time(sc.tf0), i as u32);
        }
        if O::ACTIVE {
            self.queue.schedule(Slot::Trace, Time(clock.t0), 0);
        }
        self.at = Progress {
            round_k: 1,
            now: clock.t0,
            started: true,
            ..Progress::default()
        };
    }

    /// Processes the events up to `stop` (≤ t_max): `Some(true)` when the
    /// run is over, `Some(false)` when it stopped at `stop`, `None` when
    /// `abort` was set at a control instant.
    fn advance<O: Observer>(
        &mut self,
        stop: Time,
        obs: &mut O,
        abort: Option<&AtomicBool>,
    ) -> Option<bool> {
        let sc = self.sc;
        let n_agents = sc.agents();
        let t_max = Time(sc.t_max);
        let clock = sc.clock;
        // The loop's counters live in locals (registers) while it runs.
        let Progress {
            mut control_j,
            mut round_k,
            mut trace_i,
            mut events,
            mut arrived,
            ..
        } = self.at;
        let mut next = self.queue.pop_until(Some(stop));
        while let Some((slot, key)) = next {
            let t = key.time();
            begin_event(sc, obs, &self.agents, &mut self.sep, &mut events, slot, t);
            let mut net = self.net.net(&sc.network.delay, sc.h_max, t);
            let mut fleet = FleetView {
                sc,
                agents: &mut self.agents,
                queue: &mut self.queue,
                est: &mut self.estimator,
                obs,
            };
            match slot {
                Slot::Stream(id) => {
                    // A message never makes an agent arrive: the loop's
                    // arrival check has nothing to check after one.
                    next = self.topology.with(Messages {
                        fleet,
                        net,
                        sep: &mut self.sep,
                        events: &mut events,
                        t_max: stop,
                        first: (id, t),
                    });
                    continue;
                }
                Slot::Wake => {
                    let horizon = fleet
                        .queue
                        .peek()
                        .map_or(Time(f64::INFINITY), |(_, k)| k.time());
                    net.wake(horizon);
                }
                Slot::Timer(id) => {
                    let event = NetEvent::Timer(id, t);
                    network_event(event, &mut self.topology, &mut fleet, &mut net);
                }
                Slot::Round => {
                    let event = NetEvent::Round(round_k as u32, t);
                    network_event(event, &mut self.topology, &mut fleet, &mut net);
                    fleet.obs.round_done(round_k as u32, t.0, fleet.agents);
                    round_k += 1;
                    if let Some(next) = clock.round(round_k).filter(|n| *n <= t_max) {
                        fleet.queue.schedule(Slot::Round, next, 0);
                    }
                }
                Slot::Control => {
                    if abort.is_some_and(|f| f.load(Ordering::Relaxed)) {
                        self.at.started = false;
                        return None;
                    }
                    fleet.control(&mut self.dist_rngs, &mut self.factors, control_j, t);
                    if net.follows_motion() {
                        motions(sc, fleet.agents, t.0, &mut self.motions);
                        net.motion(&self.motions);
                    }
                    control_j += 1;
                    let next = clock.control(control_j);
                    if next <= t_max {
                        fleet.queue.schedule(Slot::Control, next, 0);
                    }
                }
                Slot::Arrival(i) => {
                    fleet.arrive(i as usize, t, &mut self.first_arrival, &mut self.miss);
                    arrived += 1;
                }
                Slot::Trace => {
                    trace_i += 1;
                    let next = Time(clock.t0 + trace_i as f64 * sc.trace_dt);
                    if next <= t_max {
                        fleet.queue.schedule(Slot::Trace, next, 0);
                    }
                }
            }
            self.net.settle(&mut self.queue);
            end_event(sc, obs, &self.agents, &mut self.sep, slot, t);
            if arrived == n_agents {
                break;
            }
            next = self.queue.pop_until(Some(stop));
        }
        self.at = Progress {
            control_j,
            round_k,
            trace_i,
            events,
            arrived,
            now: stop.0,
            started: true,
        };
        Some(self.done())
    }

    /// Ends the run processed to its end: spending up to t_max, the
    /// metrics.
    fn end<O: Observer>(&mut self, obs: &mut O) -> RunMetrics {
        let sc = self.sc;
        let n_agents = sc.agents();
        let Progress {
            events, arrived, ..
        } = self.at;
        self.at.started = false;
        // Agents that never arrived spend input up to t_max.
        for (i, a) in self.agents.iter_mut().enumerate() {
            if !a.arrived {
                a.advance(sc.plant(i), sc.t_max);
            }
        }
        if arrived < n_agents {
            self.sep.close(sc.t_max, sc);
        }
        if O::ACTIVE && arrived < n_agents {
            obs.sample(sc, &self.agents, sc.t_max);
        }
        RunMetrics::collect(
            sc,
            &self.agents,
            &self.miss,
            self.first_arrival,
            &self.net.counters,
            events,
            (self.sep.metrics(), self.sep.avoidance_metrics(sc)),
            GraphMetrics {
                graph_components: self.topology.components(),
            },
        )
    }
}
