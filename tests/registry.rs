//! A program's own delay model, disturbance and output format, registered in this process
//! (a test binary of its own: a registry is installed once per process and
//! the other tests expect the built-in models alone).

use rendezvous::actuation::Disturb;
use rendezvous::experiment::{Document, parse_value};
use rendezvous::guidance::{GuidanceLaw, GuidanceView};
use rendezvous::input::{Check, InputError};
use rendezvous::network::delay::{Delay, Link, LinkShape};
use rendezvous::network::loss::Loss;
use rendezvous::network::medium::{Medium, Senders};
use rendezvous::network::transport::{Packet, Transport, Wire};
use rendezvous::network::{Msg, Net, NodeId, Out};
use rendezvous::output::{Context, Exporter, Finished};
use rendezvous::plant::chain::{ChainPlant, ChainSignal, ChainState};
use rendezvous::plant::program::PlantModel;
use rendezvous::plant::{
    Factors, Goal, HorizonGrid, Horizons, Plant, ScanBound, Sign, Spend, Visit,
};
use rendezvous::poly::Poly;
use rendezvous::protocol::metrics::RunMetrics;
use rendezvous::protocol::observe::trace::Trace;
use rendezvous::protocol::{RunId, Runner};
use rendezvous::registry::Registry;
use rendezvous::rng::Stream;
use rendezvous::target::Target;
use rendezvous::time::Time;
use rendezvous::topology::program::{TopologyModel, TopologyRun};
use rendezvous::topology::{Fleet, Setup};
use std::io::Write;
use std::path::Path;
use std::sync::Once;

/// Every message takes `value` seconds (the built-in `constant`, again).
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Fixed {
    value: f64,
}

impl Delay for Fixed {
    fn sample(&self, _rng: &mut Stream, _link: Link) -> Option<f64> {
        Some(self.value)
    }
    fn mean(&self) -> Option<f64> {
        Some(self.value)
    }
    fn validate(&self, c: &Check, path: &str, _shape: LinkShape) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.value"), self.value).map(|_| ())
    }
}

/// Every input is off by the same relative `bias`: factor 1 + bias.
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Biased {
    bias: f64,
}

impl Disturb for Biased {
    fn draws(&self) -> bool {
        true
    }
    fn draw(&self, _rng: &mut Stream, out: &mut [f64]) {
        out.iter_mut().for_each(|f| *f = 1.0 + self.bias);
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if self.bias <= -1.0 || !self.bias.is_finite() {
            return Err(c.err(&format!("{path}.bias"), "expected a finite bias > −1"));
        }
        Ok(())
    }
}

/// Every `every`-th message on each link is lost: a loss model with state
/// of its own (a counter per link), reset before every run.
#[derive(Clone, Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct EveryKth {
    every: u32,
    #[serde(skip)]
    #[schemars(skip)]
    count: Vec<u32>,
}

impl Loss for EveryKth {
    fn reset(&mut self, links: usize) {
        self.count.clear();
        self.count.resize(links, 0);
    }
    fn step(&mut self, _rng: &mut Stream, link: usize) -> f64 {
        let c = &mut self.count[link];
        *c += 1;
        if *c == self.every {
            *c = 0;
            1.0
        } else {
            0.0
        }
    }
    fn mean_loss(&self) -> f64 {
        1.0 / f64::from(self.every)
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if self.every == 0 {
            return Err(c.err(&format!("{path}.every"), "expected at least 1"));
        }
        Ok(())
    }
}

/// Aims `dx` beyond the agent's own goal on the first axis.
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Overshoot {
    dx: f64,
}

impl GuidanceLaw for Overshoot {
    fn steer(&self, view: &GuidanceView) -> Goal {
        let mut g = view.goal;
        g.position[0] += self.dx;
        g
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        if !self.dx.is_finite() {
            return Err(c.err(&format!("{path}.dx"), "expected a finite number"));
        }
        Ok(())
    }
}

/// Every message arrives `delay` seconds after it is sent, reported when
/// the transport is woken then (a stand-in for a packet-level simulator
/// that delivers later, asynchronously).
#[derive(Clone, Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Deferred {
    delay: f64,
    /// Drop every message of this round (none when absent).
    #[serde(default)]
    drop_round: Option<u32>,
    #[serde(skip)]
    #[schemars(skip)]
    in_flight: std::collections::VecDeque<(Packet, Time)>,
}

impl Transport for Deferred {
    fn reset(&mut self, _links: usize, _agents: usize) {
        self.in_flight.clear();
    }
    fn send(&mut self, p: Packet, wire: &mut Wire) {
        if self.drop_round == Some(p.round()) {
            return wire.lose(&p);
        }
        let at = Time(p.sent.0 + self.delay);
        self.in_flight.push_back((p, at));
        wire.wake_at(at);
    }
    fn wake(&mut self, wire: &mut Wire) {
        while let Some(&(p, at)) = self.in_flight.front() {
            if at.0 > wire.now().0 {
                wire.wake_at(at);
                break;
            }
            self.in_flight.pop_front();
            wire.deliver(&p, at);
        }
    }
    fn validate(&self, c: &Check, path: &str) -> Result<(), InputError> {
        c.nonneg(&format!("{path}.delay"), self.delay).map(|_| ())
    }
}

/// An output format of a program's own: `arrivals.txt`, one line per run
/// (point, run, rendezvous time) and one per traced run (its first agent's
/// arrival, read from the trace the batch hands over).
#[derive(Default)]
struct Arrivals {
    lines: Vec<String>,
}

impl Exporter for Arrivals {
    fn owns(&self) -> &'static [&'static str] {
        &["arrivals.txt"]
    }
    fn run(&mut self, point: usize, run: u64, m: &RunMetrics) -> std::io::Result<()> {
        let t = m
            .arrival
            .rendezvous_time
            .map_or(String::new(), |t| t.to_string());
        self.lines.push(format!("{point} {run} {t}"));
        Ok(())
    }
    fn trace(&mut self, _ctx: &Context, point: usize, run: u64, t: &Trace) -> std::io::Result<()> {
        let first = t.agents[0].arrival_time();
        self.lines.push(format!(
            "traced {point} {run} {first} {}",
            t.records.samples.len()
        ));
        Ok(())
    }
    fn finish(&mut self, ctx: &Context, _done: &Finished) -> std::io::Result<()> {
        let mut f = std::fs::File::create(ctx.dir.join("arrivals.txt"))?;
        for l in &self.lines {
            writeln!(f, "{l}")?;
        }
        Ok(())
    }
}

/// Owns what runs_csv owns.
#[derive(Default)]
struct Clash;

impl Exporter for Clash {
    fn owns(&self) -> &'static [&'static str] {
        &["runs.csv"]
    }
    fn finish(&mut self, _ctx: &Context, _done: &Finished) -> std::io::Result<()> {
        Ok(())
    }
}

/// One channel for everybody, `rate` messages a second, in send order
/// (the built-in `shared`, again, with its busy period kept as the
/// instant the channel is next free).
#[derive(Clone, Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Fifo {
    rate: f64,
    #[serde(skip)]
    busy: (f64, u64),
}

impl Medium for Fifo {
    fn reset(&mut self, _agents: usize, _t0: f64) {
        self.busy = (f64::NEG_INFINITY, 0);
    }
    fn wait(&mut self, t: f64, _from: usize) -> f64 {
        let (from, count) = &mut self.busy;
        if *from + *count as f64 / self.rate <= t {
            (*from, *count) = (t, 0);
        }
        *count += 1;
        (*from - t) + *count as f64 / self.rate
    }
    fn validate(&self, c: &Check, path: &str, _senders: &Senders) -> Result<(), InputError> {
        c.positive(&format!("{path}.rate"), self.rate).map(|_| ())
    }
}

/// A target at constant acceleration on one axis: p(t) = p + v·t + a·t²/2.
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Accelerating {
    position: f64,
    velocity: f64,
    acceleration: f64,
}

impl Target for Accelerating {
    fn position(&self, axis: usize, t: f64) -> f64 {
        self.poly(axis, 0.0).eval(t)
    }
    fn velocity(&self, axis: usize, t: f64) -> f64 {
        self.poly(axis, 0.0).deriv().eval(t)
    }
    fn poly(&self, axis: usize, t: f64) -> Poly {
        if axis > 0 {
            return Poly::new(&[0.0]);
        }
        // In τ = t′ − t.
        let v = self.velocity + self.acceleration * t;
        Poly::new(&[
            self.position + (self.velocity + 0.5 * self.acceleration * t) * t,
            v,
            0.5 * self.acceleration,
        ])
    }
    fn next_manoeuvre(&self, _t: f64) -> Option<f64> {
        None
    }
    fn validate(&self, c: &Check, path: &str, axes: usize) -> Result<(), InputError> {
        if axes != 1 {
            return Err(c.err(path, "a target on one axis"));
        }
        if self.acceleration.abs() > 1.0 {
            return Err(c.err(&format!("{path}.acceleration"), "expected |a| ≤ 1"));
        }
        Ok(())
    }
}

/// A protocol of the program's own: every round each follower sends its
/// ETA to agent 0, the leader; `wait` seconds later the leader takes the
/// latest of its own ETA and those that reached it (plus `margin`), adopts
/// it and sends it to every follower, which adopts it on arrival.
#[derive(Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct LeaderModel {
    wait: f64,
    #[serde(default)]
    margin: f64,
}

impl TopologyModel for LeaderModel {
    fn validate(&self, c: &Check, path: &str, agents: usize) -> Result<(), InputError> {
        c.positive(&format!("{path}.wait"), self.wait)?;
        if agents < 2 {
            return Err(c.err(path, "a leader needs a follower"));
        }
        Ok(())
    }
    fn build(&self, setup: &Setup) -> Box<dyn TopologyRun> {
        Box::new(Leader {
            wait: self.wait,
            margin: self.margin,
            h_max: setup.h_max,
            best: f64::NEG_INFINITY,
            round: 0,
        })
    }
}

struct Leader {
    wait: f64,
    margin: f64,
    h_max: f64,
    best: f64,
    round: u32,
}

impl Leader {
    fn out(&self, value: f64) -> Out {
        Out {
            value,
            rho: 0.0,
            timeout: self.h_max,
            keep_late: false,
            observe: false,
            earliest: f64::NEG_INFINITY,
            link_loss: 0.0,
        }
    }
}

impl TopologyRun for Leader {
    /// Uplinks 0..n−1 (follower i on i − 1), downlinks n−1..2(n−1).
    fn links(&self, agents: usize) -> usize {
        2 * (agents - 1)
    }
    fn reset(&mut self, _agents: usize, _tf0: f64) {
        self.best = f64::NEG_INFINITY;
        self.round = 0;
    }
    fn round(&mut self, k: u32, t: Time, fleet: &mut dyn Fleet, net: &mut Net) {
        self.round = k;
        self.best = if fleet.listening(0, t) {
            fleet.eta(0, k, t)
        } else {
            f64::NEG_INFINITY
        };
        for i in 1..fleet.len() {
            if fleet.listening(i, t) {
                let eta = fleet.eta(i, k, t);
                net.send(t, k, i, NodeId::of_agent(0), i - 1, self.out(eta));
            }
        }
        net.set_timer(0, 0, Time(t.0 + self.wait));
    }
    fn deliver(&mut self, msg: &Msg, fleet: &mut dyn Fleet, _net: &mut Net) {
        match msg.to.agent() {
            Some(0) => self.best = self.best.max(msg.value),
            Some(i) => fleet.propose(i, msg.value, msg.time),
            None => {}
        }
    }
    fn timer(&mut self, _id: u32, t: Time, fleet: &mut dyn Fleet, net: &mut Net) {
        if self.best == f64::NEG_INFINITY {
            return;
        }
        let decision = self.best + self.margin;
        if fleet.listening(0, t) {
            fleet.propose(0, decision, t);
        }
        let n = fleet.len();
        for i in 1..n {
            let out = self.out(decision);
            net.send(t, self.round, 0, NodeId::of_agent(i as u32), n - 2 + i, out);
        }
    }
}

/// The built-in chain of `order` integrators on one axis, behind a
/// program's plant: what the erased seam must reproduce bit for bit (state
/// [p, v, a, j], signal [len, c₀ … c₇]).
#[derive(Clone, Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Integrators {
    order: usize,
    #[serde(skip)]
    #[schemars(skip)]
    plant: std::sync::OnceLock<ChainPlant>,
}

type OneAxis = [f64; 4];
type OneInput = [f64; 9];

impl Integrators {
    fn chain(&self) -> &ChainPlant {
        self.plant.get_or_init(|| ChainPlant::new(self.order, 1))
    }
}

fn chain_state(x: &OneAxis) -> ChainState {
    [*x, [0.0; 4], [0.0; 4]]
}

fn chain_signal(u: &OneInput) -> ChainSignal {
    let len = u[0] as usize;
    [Poly::new(&u[1..1 + len]), Poly::zero(), Poly::zero()]
}

fn one_input(u: &ChainSignal) -> OneInput {
    let mut out = [0.0; 9];
    out[0] = u[0].len() as f64;
    out[1..1 + u[0].len()].copy_from_slice(u[0].coeffs());
    out
}

impl Plant for Integrators {
    type State = OneAxis;
    type Signal = OneInput;
    fn axes(&self) -> usize {
        1
    }
    fn inputs(&self) -> usize {
        1
    }
    fn has_velocity(&self) -> bool {
        self.chain().has_velocity()
    }
    fn zero_signal(&self) -> OneInput {
        one_input(&self.chain().zero_signal())
    }
    fn plan(&self, x: &OneAxis, goal: &Goal, horizon: f64) -> OneInput {
        one_input(&self.chain().plan(&chain_state(x), goal, horizon))
    }
    fn plan_peak(&self, x: &OneAxis, goal: &Goal, horizon: f64) -> f64 {
        self.chain().plan_peak(&chain_state(x), goal, horizon)
    }
    fn scan_bound(&self, x: &OneAxis, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>> {
        self.chain().scan_bound(&chain_state(x), goal, grid)
    }
    fn clips(&self, u: &OneInput, tau: f64) -> bool {
        self.chain().clips(&chain_signal(u), tau)
    }
    fn applied(&self, u: &OneInput, f: &Factors) -> OneInput {
        one_input(&self.chain().applied(&chain_signal(u), f))
    }
    fn flow(&self, x: &OneAxis, u: &OneInput, tau: f64) -> OneAxis {
        self.chain().flow(&chain_state(x), &chain_signal(u), tau)[0]
    }
    fn advance(
        &self,
        x: &mut OneAxis,
        plan: &mut OneInput,
        f: &Factors,
        coasting: bool,
        tau: f64,
        s: &mut Spend,
    ) {
        let (mut cx, mut cu) = (chain_state(x), chain_signal(plan));
        self.chain().advance(&mut cx, &mut cu, f, coasting, tau, s);
        *x = cx[0];
        *plan = one_input(&cu);
    }
    fn spend(&self, u: &OneInput, tau: f64, s: &mut Spend) {
        self.chain().spend(&chain_signal(u), tau, s)
    }
    fn shift(&self, u: &OneInput, tau: f64) -> OneInput {
        one_input(&self.chain().shift(&chain_signal(u), tau))
    }
    fn position(&self, x: &OneAxis, axis: usize) -> f64 {
        self.chain().position(&chain_state(x), axis)
    }
    fn velocity(&self, x: &OneAxis, axis: usize) -> Option<f64> {
        self.chain().velocity(&chain_state(x), axis)
    }
    fn input(&self, u: &OneInput, axis: usize, tau: f64) -> f64 {
        self.chain().input(&chain_signal(u), axis, tau)
    }
    fn kinematics(&self, x: &OneAxis, u: &OneInput, axis: usize, tau: f64) -> [f64; 3] {
        self.chain()
            .kinematics(&chain_state(x), &chain_signal(u), axis, tau)
    }
    fn position_poly(&self, x: &OneAxis, u: &OneInput, axis: usize) -> Option<Poly> {
        self.chain()
            .position_poly(&chain_state(x), &chain_signal(u), axis)
    }
    fn sample_path(
        &self,
        x: &OneAxis,
        u: &OneInput,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    ) {
        self.chain()
            .sample_path(&chain_state(x), &chain_signal(u), h, first, last, visit)
    }
    fn bisect_path(
        &self,
        x: &OneAxis,
        u: &OneInput,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)> {
        self.chain()
            .bisect_path(&chain_state(x), &chain_signal(u), lo, hi, eps, sign)
    }
}

impl PlantModel for Integrators {
    fn validate(&self, c: &Check, path: &str, _h: Horizons) -> Result<(), InputError> {
        if !(1..=4).contains(&self.order) {
            return Err(c.err(&format!("{path}.order"), "expected 1 to 4"));
        }
        Ok(())
    }
    fn state_at(&self, position: &[f64], velocity: Option<&[f64]>) -> OneAxis {
        [position[0], velocity.map_or(0.0, |v| v[0]), 0.0, 0.0]
    }
    fn limited(&self, u_max: f64) -> Option<Self> {
        let plant = std::sync::OnceLock::new();
        let _ = plant.set(ChainPlant::new(self.order, 1).limited(u_max));
        Some(Integrators {
            order: self.order,
            plant,
        })
    }
}

/// A single integrator p' = u on one axis, written out: the constant input
/// (g − p)/T reaches the goal at T with the least energy. Takes no
/// actuator limits.
#[derive(Clone, Debug, serde::Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
struct Single {}

impl Plant for Single {
    type State = [f64; 1];
    /// [u].
    type Signal = [f64; 1];
    fn axes(&self) -> usize {
        1
    }
    fn inputs(&self) -> usize {
        1
    }
    fn has_velocity(&self) -> bool {
        false
    }
    fn zero_signal(&self) -> [f64; 1] {
        [0.0]
    }
    fn plan(&self, x: &[f64; 1], goal: &Goal, horizon: f64) -> [f64; 1] {
        [(goal.position[0] - x[0]) / horizon]
    }
    fn applied(&self, u: &[f64; 1], f: &Factors) -> [f64; 1] {
        [u[0] * f[0]]
    }
    fn flow(&self, x: &[f64; 1], u: &[f64; 1], tau: f64) -> [f64; 1] {
        [x[0] + u[0] * tau]
    }
    fn spend(&self, u: &[f64; 1], tau: f64, s: &mut Spend) {
        s.energy += 0.5 * u[0] * u[0] * tau;
        s.peak = s.peak.max(u[0].abs());
    }
    fn shift(&self, u: &[f64; 1], _tau: f64) -> [f64; 1] {
        *u
    }
    fn position(&self, x: &[f64; 1], _axis: usize) -> f64 {
        x[0]
    }
    fn velocity(&self, _x: &[f64; 1], _axis: usize) -> Option<f64> {
        None
    }
    fn input(&self, u: &[f64; 1], _axis: usize, _tau: f64) -> f64 {
        u[0]
    }
    fn kinematics(&self, x: &[f64; 1], u: &[f64; 1], _axis: usize, _tau: f64) -> [f64; 3] {
        [x[0], u[0], 0.0]
    }
    fn position_poly(&self, x: &[f64; 1], u: &[f64; 1], _axis: usize) -> Option<Poly> {
        Some(Poly::new(&[x[0], u[0]]))
    }
}

impl PlantModel for Single {
    fn state_at(&self, position: &[f64], _velocity: Option<&[f64]>) -> [f64; 1] {
        [position[0]]
    }
}

fn install() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        Registry::default()
            .delay::<Fixed>("fixed")
            .disturbance::<Biased>("biased")
            .loss::<EveryKth>("every-kth")
            .medium::<Fifo>("fifo")
            .target::<Accelerating>("accelerating")
            .plant::<Integrators>("integrators")
            .plant::<Single>("single")
            .topology::<LeaderModel>("leader")
            .guidance::<Overshoot>("overshoot")
            .transport::<Deferred>("deferred")
            .exporter::<Arrivals>()
            .install()
            .unwrap();
    });
}

/// runs.csv-like rows: every metric of `runs` runs of the thesis §3.1.2
/// all-to-all scenario with `patches`.
fn runs(patches: &[(&str, &str)], runs: u64) -> Result<Vec<String>, InputError> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json"))?;
    for (p, v) in patches {
        doc.patch(p, parse_value(v), "test")?;
    }
    let points = doc.points()?;
    let mut r = Runner::new(&points[0].scenario);
    Ok((0..runs)
        .map(|run| {
            let id = RunId {
                seed: points[0].seed,
                run,
            };
            format!("{:?}", r.run(id, &mut ()))
        })
        .collect())
}

/// [`runs`], as the metrics themselves.
fn typed_runs(patches: &[(&str, &str)], runs: u64) -> Vec<rendezvous::metrics::RunMetrics> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json")).unwrap();
    for (p, v) in patches {
        doc.patch(p, parse_value(v), "test").unwrap();
    }
    let points = doc.points().unwrap();
    let mut r = Runner::new(&points[0].scenario);
    (0..runs)
        .map(|run| {
            let seed = points[0].seed;
            r.run(RunId { seed, run }, &mut ())
        })
        .collect()
}

#[test]
fn a_registered_delay_model_and_disturbance_run_like_built_in_ones() {
    install();
    let fixed = runs(
        &[("network.delay", r#"{"model": "fixed", "value": 0.3}"#)],
        200,
    )
    .unwrap();
    let constant = runs(
        &[("network.delay", r#"{"model": "constant", "value": 0.3}"#)],
        200,
    )
    .unwrap();
    assert_eq!(fixed, constant);
    // A bias of 0 is no disturbance; a bias of 2 % is not.
    let none = runs(&[("disturbance", r#"{"model": "none"}"#)], 50).unwrap();
    let zero = runs(&[("disturbance", r#"{"model": "biased", "bias": 0}"#)], 50).unwrap();
    let two = runs(
        &[("disturbance", r#"{"model": "biased", "bias": 0.02}"#)],
        50,
    )
    .unwrap();
    assert_eq!(none, zero);
    assert_ne!(none, two);
}

#[test]
fn a_registered_models_bad_parameters_are_reported_at_their_path() {
    install();
    let e = runs(&[("disturbance", r#"{"model": "biased", "bias": -2}"#)], 1).unwrap_err();
    assert_eq!(e.path, "disturbance.bias", "{e}");
    let e = runs(
        &[("network.delay", r#"{"model": "fixed", "value": "x"}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.delay.value", "{e}");
    let e = runs(&[("network.delay", r#"{"model": "fixd", "value": 1}"#)], 1).unwrap_err();
    assert!(
        e.msg.contains("`fixed`") && e.msg.contains("`constant`"),
        "{e}"
    );
}

#[test]
fn a_registered_model_is_written_back_and_in_the_schema() {
    install();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json")).unwrap();
    doc.patch(
        "network.delay",
        parse_value(r#"{"model": "fixed", "value": 0.25}"#),
        "test",
    )
    .unwrap();
    let resolved = doc.resolved(&doc.points().unwrap()).unwrap();
    assert_eq!(
        resolved["network"]["delay"],
        serde_json::json!({"model": "fixed", "value": 0.25})
    );
    let schema = rendezvous::experiment::schema::experiment_schema();
    let delays = schema["$defs"]["DelayModel"]["oneOf"].as_array().unwrap();
    assert!(
        delays
            .iter()
            .any(|d| d["properties"]["model"]["const"] == "fixed"
                && d["properties"]["value"].is_object()),
        "{delays:?}"
    );
    let losses = schema["$defs"]["LossModel"]["oneOf"].as_array().unwrap();
    assert!(
        losses
            .iter()
            .any(|d| d["properties"]["model"]["const"] == "every-kth"
                && d["properties"]["every"].is_object()
                && d["properties"]["count"].is_null()),
        "{losses:?}"
    );
    // A plant: beside chain and lti, its parameters and no skipped field.
    let plants = schema["$defs"]["DynamicsModel"]["anyOf"]
        .as_array()
        .unwrap();
    let own = plants
        .iter()
        .find(|d| d["properties"]["model"]["const"] == "integrators")
        .expect("the registered plant");
    assert!(own["properties"]["order"].is_object(), "{own}");
    assert!(own["properties"]["plant"].is_null(), "{own}");
    assert_eq!(plants.len(), 4, "chain, lti and the two registered plants");
    doc.patch(
        "dynamics",
        parse_value(r#"{"model": "integrators", "order": 3}"#),
        "test",
    )
    .unwrap();
    doc.patch("protocol.estimator", parse_value(r#""held-input""#), "test")
        .unwrap();
    let resolved = doc.resolved(&doc.points().unwrap()).unwrap();
    assert_eq!(
        resolved["dynamics"],
        serde_json::json!({"model": "integrators", "order": 3})
    );
}

#[test]
fn a_registered_exporter_writes_every_run_and_the_traces_it_is_handed() {
    install();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json")).unwrap();
    let doc = rendezvous::app::load(doc, &[], Some(20), None, "test").unwrap();
    let request = rendezvous::app::Request {
        threads: Some(2),
        trace: 2,
        ..Default::default()
    };
    let inv = rendezvous::app::prepare(doc, request).unwrap();
    let dir = std::env::temp_dir().join(format!("rendezvous-exporter-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let written = rendezvous::app::write(&inv, &dir, &[], None, None).unwrap();
    assert!(written.result.complete);
    let text = std::fs::read_to_string(dir.join("arrivals.txt")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    // 20 runs, the first two traced (each after its own run's line).
    assert_eq!(lines.len(), 22, "{text}");
    assert!(lines[0].starts_with("0 0 "), "{text}");
    assert!(lines[1].starts_with("traced 0 0 "), "{text}");
    assert!(lines[3].starts_with("traced 0 1 "), "{text}");
    assert!(lines[4].starts_with("0 2 "), "{text}");
    // The trace is the run's: agent 0 arrives at the rendezvous time or
    // later, and the built-in traces exporter wrote the same run.
    let t_run: f64 = lines[0].split(' ').nth(2).unwrap().parse().unwrap();
    let t_agent: f64 = lines[1].split(' ').nth(3).unwrap().parse().unwrap();
    assert!(t_agent >= t_run, "{t_agent} < {t_run}");
    assert!(dir.join("traces/point0-run1-agents.csv").exists());
    assert!(rendezvous::output::owned().contains(&"arrivals.txt"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[should_panic(expected = "an exporter owning `runs.csv` exists already")]
fn an_exporter_owning_a_built_in_file_is_refused() {
    let _ = Registry::default().exporter::<Clash>();
}

#[test]
fn a_registered_stateful_loss_model_keeps_its_state_per_worker_and_run() {
    install();
    let patch = [("network.loss", r#"{"model": "every-kth", "every": 3}"#)];
    // One runner doing 30 runs in a row (state reset per run) ...
    let one = runs(&patch, 30).unwrap();
    // ... equals the same runs in reverse order split between two
    // runners (two workers' copies): no state is carried from one run to
    // the next.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut doc = Document::load(&root.join("experiments/thesis-3.1.2-all-to-all.json")).unwrap();
    doc.patch(patch[0].0, parse_value(patch[0].1), "test")
        .unwrap();
    let points = doc.points().unwrap();
    let sc = &points[0].scenario;
    let mut a = Runner::new(sc);
    let mut b = Runner::new(sc);
    let mut lost = 0;
    for run in (0..30).rev() {
        let id = RunId {
            seed: points[0].seed,
            run,
        };
        // Two workers' runners interleaved: each has its own copy.
        let r = if run % 2 == 0 { &mut a } else { &mut b };
        let m = r.run(id, &mut ());
        assert_eq!(format!("{m:?}"), one[run as usize], "run {run}");
        // Exactly ⌊n/3⌋ of the n messages sent on each of the six links
        // of three agents all-to-all (ordered pairs) are lost.
        lost += m.messages.messages_lost;
        assert!(
            m.messages.messages_lost * 3 <= m.messages.messages_sent,
            "{m:?}"
        );
        assert!(
            m.messages.messages_lost * 3 + 2 * 6 >= m.messages.messages_sent,
            "{m:?}"
        );
    }
    assert!(lost > 30, "{lost}");
    let e = runs(
        &[("network.loss", r#"{"model": "every-kth", "every": 0}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.loss.every", "{e}");
}

#[test]
fn a_registered_guidance_law_decides_what_every_plan_steers_for() {
    install();
    let metrics = |patches: &[(&str, &str)]| typed_runs(patches, 20);
    let own = metrics(&[]);
    // No overshoot is the built-in law, run for run.
    let zero = metrics(&[("protocol.guidance", r#"{"model": "overshoot", "dx": 0}"#)]);
    assert_eq!(own, zero);
    let named = metrics(&[("protocol.guidance", r#""minimum-energy""#)]);
    assert_eq!(own, named);
    // Every plan aims 0.5 beyond the goal: the agents end 0.5 from it (the
    // last plan, made at the last control instant or change of t_f, is
    // followed exactly up to the disturbance of one interval).
    let over = metrics(&[("protocol.guidance", r#"{"model": "overshoot", "dx": 0.5}"#)]);
    for m in &over {
        let e = m.agents.max_terminal_error.unwrap();
        assert!((e - 0.5).abs() < 0.05, "{m:?}");
        assert!(!m.success, "0.5 off the target is a miss: {m:?}");
    }
    for m in &own {
        assert!(m.agents.max_terminal_error.unwrap() < 0.05, "{m:?}");
    }
    let e = runs(
        &[("protocol.guidance", r#"{"model": "overshoot", "dx": "x"}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "protocol.guidance.dx", "{e}");
    let e = runs(&[("protocol.guidance", r#"{"model": "overshot"}"#)], 1).unwrap_err();
    assert!(
        e.msg.contains("`overshoot`") && e.msg.contains("`minimum-energy`"),
        "{e}"
    );
}

#[test]
fn a_transport_that_delivers_later_gives_the_runs_of_the_built_in_one() {
    install();
    let metrics = |patches: &[(&str, &str)]| typed_runs(patches, 40);
    // A constant delay of 0.3 s decided at send time, and the same delay
    // reported 0.3 s later by the transport's own wake-ups.
    let built_in = metrics(&[
        ("network.delay", r#"{"model": "constant", "value": 0.3}"#),
        ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
    ]);
    let deferred = metrics(&[
        ("network.delay", r#"{"model": "none"}"#),
        ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
        (
            "network.transport",
            r#"{"model": "deferred", "delay": 0.3}"#,
        ),
    ]);
    for (run, (a, b)) in built_in.iter().zip(&deferred).enumerate() {
        // A message still in flight when the run ends is not counted as
        // delivered (the built-in transport counts it when it is sent);
        // everything else is equal, the event count too (wake-ups are not
        // events of the run).
        let mut b2 = *b;
        b2.messages.messages_delivered = a.messages.messages_delivered;
        assert_eq!(*a, b2, "run {run}");
        assert!(b.messages.messages_delivered <= a.messages.messages_delivered);
        assert!(b.messages.messages_delivered > 0);
    }
    // Losses come back through the transport too.
    let dropped = metrics(&[
        ("network.delay", r#"{"model": "none"}"#),
        ("network.loss", r#"{"model": "bernoulli", "p": 0}"#),
        (
            "network.transport",
            r#"{"model": "deferred", "delay": 0.3, "drop_round": 1}"#,
        ),
    ]);
    for m in &dropped {
        assert!(m.messages.messages_lost > 0, "{m:?}");
        assert!(
            m.messages.messages_sent
                >= m.messages.messages_delivered
                    + m.messages.messages_late
                    + m.messages.messages_lost
        );
    }
    // A delay model beside a transport would be ignored: refused.
    let e = runs(
        &[
            ("network.delay", r#"{"model": "constant", "value": 0.3}"#),
            (
                "network.transport",
                r#"{"model": "deferred", "delay": 0.3}"#,
            ),
        ],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.delay", "{e}");
    let e = runs(
        &[
            ("network.delay", r#"{"model": "none"}"#),
            ("network.transport", r#"{"model": "deferred", "delay": -1}"#),
        ],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.transport.delay", "{e}");
}

#[test]
fn a_registered_medium_queues_messages_like_the_built_in_one_it_copies() {
    install();
    // A slow channel: three agents' six messages a round take 0.6 s, so
    // late messages appear and the runs differ from the ideal medium's.
    let fifo = runs(
        &[("network.medium", r#"{"model": "fifo", "rate": 10}"#)],
        20,
    )
    .unwrap();
    let shared = runs(
        &[("network.medium", r#"{"model": "shared", "rate": 10}"#)],
        20,
    )
    .unwrap();
    let ideal = runs(&[], 20).unwrap();
    assert_eq!(fifo, shared);
    assert_ne!(fifo, ideal);
    let e = runs(&[("network.medium", r#"{"model": "fifo", "rate": 0}"#)], 1).unwrap_err();
    assert_eq!(e.path, "network.medium.rate", "{e}");
    let e = runs(&[("network.medium", r#"{"model": "fifo", "rat": 1}"#)], 1).unwrap_err();
    assert_eq!(e.path, "network.medium.rat", "{e}");
}

#[test]
fn a_registered_target_is_what_the_agents_meet_and_what_their_etas_aim_at() {
    install();
    let target = |a: f64| {
        format!(
            r#"{{"model": "accelerating", "position": 0.5, "velocity": 0.02, "acceleration": {a}}}"#
        )
    };
    let cv = r#"{"position": [0.5], "velocity": [0.02]}"#;
    // Without acceleration the program's target is the built-in one: the
    // same runs, the ETAs' root rule included (history-fit, then
    // held-input).
    for est in [r#""history-fit""#, r#""held-input""#] {
        let own = runs(&[("target", &target(0.0)), ("protocol.estimator", est)], 10).unwrap();
        let builtin = runs(&[("target", cv), ("protocol.estimator", est)], 10).unwrap();
        assert_eq!(own, builtin, "{est}");
    }
    // Accelerating (it moves a·t²/2 ≈ 0.7 more than at constant velocity
    // by t = 19 s), every agent still meets it where it is at its arrival.
    let accelerating = target(0.004);
    let held = r#""held-input""#;
    let moving = typed_runs(
        &[("target", &accelerating), ("protocol.estimator", held)],
        20,
    );
    for m in &moving {
        assert!(m.agents.max_terminal_error.unwrap() < 1e-3, "{m:?}");
    }
    // Undisturbed, an agent on its plan reaches the goal exactly at t_f, so
    // its ETA is t_f and no t_f ever changes — only if the root rule
    // subtracts the target's own polynomial (with its acceleration) from
    // the predicted position; a straight-line extrapolation of the target
    // would move every ETA.
    let quiet = ("disturbance", r#"{"model": "none"}"#);
    for m in typed_runs(
        &[
            ("target", &accelerating),
            ("protocol.estimator", held),
            quiet,
        ],
        5,
    ) {
        assert_eq!(m.agents.tf_updates, 0, "{m:?}");
        assert!(m.success, "{m:?}");
    }
    let e = runs(&[("target", &target(5.0))], 1).unwrap_err();
    assert_eq!(e.path, "target.acceleration", "{e}");
}

#[test]
fn a_registered_topology_runs_its_own_protocol_over_the_network() {
    install();
    let leader = r#"{"model": "leader", "wait": 0.5}"#;
    let typed = typed_runs(&[("network.topology", leader)], 30);
    let mut changed = 0;
    for m in &typed {
        // Uplinks and downlinks are the network's messages: each one sent
        // is delivered, late or lost.
        let c = &m.messages;
        assert_eq!(
            c.messages_sent,
            c.messages_delivered + c.messages_late + c.messages_lost,
            "{m:?}"
        );
        assert!(c.messages_sent > 0);
        changed += m.agents.tf_updates;
    }
    // The leader's decisions move t_f, and the followers adopt them: the
    // fleet arrives together in most runs.
    assert!(changed > 30, "{changed}");
    let mut spreads: Vec<f64> = typed
        .iter()
        .filter(|m| m.agents.tf_updates > 0)
        .filter_map(|m| m.arrival.arrival_spread)
        .collect();
    spreads.sort_by(f64::total_cmp);
    assert!(spreads.len() >= 10, "{spreads:?}");
    assert!(spreads[spreads.len() / 2] < 1e-6, "{spreads:?}");
    // A margin moves every decision, so the runs differ; the same file
    // gives the same runs again (a fresh protocol state per run).
    let again = runs(&[("network.topology", leader)], 30).unwrap();
    assert_eq!(
        again,
        typed.iter().map(|m| format!("{m:?}")).collect::<Vec<_>>()
    );
    let later = runs(
        &[(
            "network.topology",
            r#"{"model": "leader", "wait": 0.5, "margin": 0.3}"#,
        )],
        30,
    )
    .unwrap();
    assert_ne!(later, again);
    // Its parameters, and the built-in topologies' settings beside it.
    let e = runs(
        &[("network.topology", r#"{"model": "leader", "wait": 0}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.topology.wait", "{e}");
    let e = runs(&[("network.topology", r#"{"model": "leader"}"#)], 1).unwrap_err();
    assert_eq!(e.path, "network.topology", "{e}");
    let e = runs(
        &[
            ("network.topology", leader),
            ("network.decision", r#""deadline""#),
        ],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "network.decision", "{e}");
    let e = runs(&[("network.topology", r#"{"model": "leaderr"}"#)], 1).unwrap_err();
    assert!(e.to_string().contains("`leader`"), "{e}");
}

#[test]
fn a_registered_plant_flies_the_runs_of_the_built_in_one_it_wraps() {
    install();
    // The seam packs and unpacks the state and the signal at every call:
    // the built-in chain behind it gives the same runs bit for bit, plain
    // and within actuator limits (T_feas scans call plan_peak and the peak
    // bound through the seam).
    let held = ("protocol.estimator", r#""held-input""#);
    let limits = ("actuation", r#"{"u_max": 0.6}"#);
    for extra in [vec![held], vec![held, limits]] {
        let own = [
            vec![("dynamics", r#"{"model": "integrators", "order": 3}"#)],
            extra.clone(),
        ]
        .concat();
        let builtin = [
            vec![("dynamics", r#"{"order": 3, "axes": 1}"#)],
            extra.clone(),
        ]
        .concat();
        // A registered plant's plan may fail, so its runs count failures
        // (none here); a chain's cannot.
        let a: Vec<String> = runs(&own, 20)
            .unwrap()
            .iter()
            .map(|r| r.replace("numerical_failures: Some(0)", "numerical_failures: None"))
            .collect();
        assert_eq!(a, runs(&builtin, 20).unwrap(), "{extra:?}");
        if extra.len() == 2 {
            assert_ne!(runs(&own, 20), runs(&[own[0], held], 20), "the limits bind");
        }
    }
    // A plant written out (a single integrator) against the built-in chain
    // of order 1: the same arithmetic up to rounding.
    let single = typed_runs(&[("dynamics", r#"{"model": "single"}"#), held], 20);
    let chain = typed_runs(&[("dynamics", r#"{"order": 1, "axes": 1}"#), held], 20);
    for (s, c) in single.iter().zip(&chain) {
        assert_eq!(s.success, c.success);
        let (a, b) = (
            s.arrival.energy_total.unwrap(),
            c.arrival.energy_total.unwrap(),
        );
        assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
    }
    // Its parameters are checked at their path; a plant without limits
    // refuses them; an agent's state has the plant's own length.
    let e = runs(
        &[("dynamics", r#"{"model": "integrators", "order": 7}"#)],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "dynamics.order", "{e}");
    let e = runs(&[("dynamics", r#"{"model": "integrators", "ordr": 3}"#)], 1).unwrap_err();
    assert_eq!(e.path, "dynamics.ordr", "{e}");
    let e = runs(&[("dynamics", r#"{"model": "single"}"#), held, limits], 1).unwrap_err();
    assert_eq!(e.path, "actuation", "{e}");
    assert!(e.to_string().contains("no actuator limits"), "{e}");
    let e = runs(
        &[
            ("dynamics", r#"{"model": "single"}"#),
            held,
            ("agents", r#"[{"state": [1, 2]}, {"position": [3]}]"#),
        ],
        1,
    )
    .unwrap_err();
    assert_eq!(e.path, "agents.0.state", "{e}");
}
