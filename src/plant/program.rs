//! Plants a program registered (`Registry::plant`, docs/EXTENDING.md "A
//! plant").
//!
//! A program writes its plant as an ordinary [`Plant`] (its own state and
//! signal types) whose parameters are read from the `dynamics` object, and
//! adds what the library needs to build agents on it ([`PlantModel`]). The
//! library holds it type-erased: its state and its signal travel as fixed
//! arrays of f64 slots ([`ProgramState`], [`ProgramSignal`]), packed and
//! unpacked through [`Slots`] at every call, so a registered plant costs a
//! copy per call that a built-in one does not.

use super::{Factors, Goal, HorizonGrid, Horizons, Plant, ScanBound, Sign, Spend, Visit, MAX_AXES};
use crate::input::{Check, InputError};
use crate::poly::Poly;
use std::fmt::Debug;
use std::sync::Arc;

/// State slots of a registered plant (as many as an LTI plant's states).
pub const STATE_SLOTS: usize = super::lti::MAX_STATES;
/// Signal slots of a registered plant.
pub const SIGNAL_SLOTS: usize = 24;

// A registered plant must not grow the state or signal every agent holds.
const _: () = assert!(
    std::mem::size_of::<ProgramSignal>() <= std::mem::size_of::<super::chain::ChainSignal>()
);

/// A value that packs into f64 slots: a registered plant's state and
/// signal. `[f64; K]` is one (K slots).
pub trait Slots: Copy + Debug + Default + PartialEq {
    /// Slots it takes.
    const LEN: usize;
    /// Writes the value into `out` (`LEN` slots).
    fn pack(&self, out: &mut [f64]);
    /// The value from `slots` (`LEN` slots, as [`Slots::pack`] wrote them).
    fn unpack(slots: &[f64]) -> Self;
}

impl<const K: usize> Slots for [f64; K]
where
    [f64; K]: Default,
{
    const LEN: usize = K;
    fn pack(&self, out: &mut [f64]) {
        out[..K].copy_from_slice(self);
    }
    fn unpack(slots: &[f64]) -> Self {
        let mut v = [0.0; K];
        v.copy_from_slice(&slots[..K]);
        v
    }
}

/// What a registered plant adds to [`Plant`]: its parameters' checks and
/// the agents' initial states.
pub trait PlantModel: Plant<State: Slots, Signal: Slots> + Send + Sync + 'static {
    /// Checks the parameters (`path`: the `dynamics` object's JSON path);
    /// `horizons` are the shortest and the longest horizon a run plans over.
    fn validate(&self, _c: &Check, _path: &str, _horizons: Horizons) -> Result<(), InputError> {
        Ok(())
    }
    /// The state of an agent at `position` (one value per axis) with
    /// `velocity` (per axis, when given; only asked of a plant that
    /// [`Plant::has_velocity`]); every other component at rest.
    fn state_at(&self, position: &[f64], velocity: Option<&[f64]>) -> Self::State;
    /// This plant with every applied input component clipped to
    /// [−u_max, u_max] (`actuation.u_max`), its flow, spend and
    /// [`Plant::clips`] exact under the clipping; `None` (the default): the
    /// plant takes no actuator limits and a file giving it some is refused.
    fn limited(&self, _u_max: f64) -> Option<Self>
    where
        Self: Sized,
    {
        None
    }
}

/// A registered plant's state: [`STATE_SLOTS`] slots, the plant's own
/// state packed first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProgramState(pub [f64; STATE_SLOTS]);

/// A registered plant's input signal: [`SIGNAL_SLOTS`] slots, the plant's
/// own signal packed first.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ProgramSignal(pub [f64; SIGNAL_SLOTS]);

/// A registered plant behind its erased state and signal (what the
/// registry stores; implemented for every [`PlantModel`]).
#[allow(missing_docs)]
pub trait DynPlant: Debug + Send + Sync {
    fn validate(&self, c: &Check, path: &str, horizons: Horizons) -> Result<(), InputError>;
    /// Slots of the plant's own state (the length of an agent's `state`).
    fn state_len(&self) -> usize;
    fn state_at(&self, position: &[f64], velocity: Option<&[f64]>) -> ProgramState;
    /// The state from `state_len` values as a file wrote them.
    fn state_from(&self, values: &[f64]) -> ProgramState;
    fn limited(&self, u_max: f64) -> Option<Arc<dyn DynPlant>>;
    fn axes(&self) -> usize;
    fn inputs(&self) -> usize;
    fn has_velocity(&self) -> bool;
    fn zero_signal(&self) -> ProgramSignal;
    fn plan(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> ProgramSignal;
    fn plan_peak(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> f64;
    fn scan_bound(&self, x: &ProgramState, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>>;
    fn clips(&self, u: &ProgramSignal, tau: f64) -> bool;
    fn failed(&self, u: &ProgramSignal) -> bool;
    fn applied(&self, u: &ProgramSignal, factors: &Factors) -> ProgramSignal;
    fn flow(&self, x: &ProgramState, u: &ProgramSignal, tau: f64) -> ProgramState;
    fn spend(&self, u: &ProgramSignal, tau: f64, spend: &mut Spend);
    fn advance(
        &self,
        x: &mut ProgramState,
        plan: &mut ProgramSignal,
        factors: &Factors,
        coasting: bool,
        tau: f64,
        spend: &mut Spend,
    );
    fn shift(&self, u: &ProgramSignal, tau: f64) -> ProgramSignal;
    fn position(&self, x: &ProgramState, axis: usize) -> f64;
    fn velocity(&self, x: &ProgramState, axis: usize) -> Option<f64>;
    fn input(&self, u: &ProgramSignal, axis: usize, tau: f64) -> f64;
    fn kinematics(&self, x: &ProgramState, u: &ProgramSignal, axis: usize, tau: f64) -> [f64; 3];
    fn position_poly(&self, x: &ProgramState, u: &ProgramSignal, axis: usize) -> Option<Poly>;
    fn position_rate(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        tau: f64,
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]);
    #[allow(clippy::too_many_arguments)]
    fn sample_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    );
    fn bisect_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)>;
}

fn st<P: PlantModel>(x: &ProgramState) -> P::State {
    P::State::unpack(&x.0)
}

fn sg<P: PlantModel>(u: &ProgramSignal) -> P::Signal {
    P::Signal::unpack(&u.0)
}

fn pst<P: PlantModel>(x: &P::State) -> ProgramState {
    let mut out = ProgramState::default();
    x.pack(&mut out.0);
    out
}

fn psg<P: PlantModel>(u: &P::Signal) -> ProgramSignal {
    let mut out = ProgramSignal::default();
    u.pack(&mut out.0);
    out
}

impl<P: PlantModel> DynPlant for P {
    fn validate(&self, c: &Check, path: &str, horizons: Horizons) -> Result<(), InputError> {
        PlantModel::validate(self, c, path, horizons)
    }
    fn state_len(&self) -> usize {
        P::State::LEN
    }
    fn state_at(&self, position: &[f64], velocity: Option<&[f64]>) -> ProgramState {
        pst::<P>(&PlantModel::state_at(self, position, velocity))
    }
    fn state_from(&self, values: &[f64]) -> ProgramState {
        let mut out = ProgramState::default();
        out.0[..values.len()].copy_from_slice(values);
        pst::<P>(&st::<P>(&out))
    }
    fn limited(&self, u_max: f64) -> Option<Arc<dyn DynPlant>> {
        PlantModel::limited(self, u_max).map(|p| Arc::new(p) as Arc<dyn DynPlant>)
    }
    fn axes(&self) -> usize {
        Plant::axes(self)
    }
    fn inputs(&self) -> usize {
        Plant::inputs(self)
    }
    fn has_velocity(&self) -> bool {
        Plant::has_velocity(self)
    }
    fn zero_signal(&self) -> ProgramSignal {
        psg::<P>(&Plant::zero_signal(self))
    }
    fn plan(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> ProgramSignal {
        psg::<P>(&Plant::plan(self, &st::<P>(x), goal, horizon))
    }
    fn plan_peak(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> f64 {
        Plant::plan_peak(self, &st::<P>(x), goal, horizon)
    }
    fn scan_bound(&self, x: &ProgramState, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>> {
        Plant::scan_bound(self, &st::<P>(x), goal, grid)
    }
    fn clips(&self, u: &ProgramSignal, tau: f64) -> bool {
        Plant::clips(self, &sg::<P>(u), tau)
    }
    fn failed(&self, u: &ProgramSignal) -> bool {
        Plant::failed(self, &sg::<P>(u))
    }
    fn applied(&self, u: &ProgramSignal, factors: &Factors) -> ProgramSignal {
        psg::<P>(&Plant::applied(self, &sg::<P>(u), factors))
    }
    fn flow(&self, x: &ProgramState, u: &ProgramSignal, tau: f64) -> ProgramState {
        pst::<P>(&Plant::flow(self, &st::<P>(x), &sg::<P>(u), tau))
    }
    fn spend(&self, u: &ProgramSignal, tau: f64, spend: &mut Spend) {
        Plant::spend(self, &sg::<P>(u), tau, spend)
    }
    fn advance(
        &self,
        x: &mut ProgramState,
        plan: &mut ProgramSignal,
        factors: &Factors,
        coasting: bool,
        tau: f64,
        spend: &mut Spend,
    ) {
        let (mut xs, mut us) = (st::<P>(x), sg::<P>(plan));
        Plant::advance(self, &mut xs, &mut us, factors, coasting, tau, spend);
        *x = pst::<P>(&xs);
        *plan = psg::<P>(&us);
    }
    fn shift(&self, u: &ProgramSignal, tau: f64) -> ProgramSignal {
        psg::<P>(&Plant::shift(self, &sg::<P>(u), tau))
    }
    fn position(&self, x: &ProgramState, axis: usize) -> f64 {
        Plant::position(self, &st::<P>(x), axis)
    }
    fn velocity(&self, x: &ProgramState, axis: usize) -> Option<f64> {
        Plant::velocity(self, &st::<P>(x), axis)
    }
    fn input(&self, u: &ProgramSignal, axis: usize, tau: f64) -> f64 {
        Plant::input(self, &sg::<P>(u), axis, tau)
    }
    fn kinematics(&self, x: &ProgramState, u: &ProgramSignal, axis: usize, tau: f64) -> [f64; 3] {
        Plant::kinematics(self, &st::<P>(x), &sg::<P>(u), axis, tau)
    }
    fn position_poly(&self, x: &ProgramState, u: &ProgramSignal, axis: usize) -> Option<Poly> {
        Plant::position_poly(self, &st::<P>(x), &sg::<P>(u), axis)
    }
    fn position_rate(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        tau: f64,
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        Plant::position_rate(self, &st::<P>(x), &sg::<P>(u), tau)
    }
    fn sample_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    ) {
        Plant::sample_path(self, &st::<P>(x), &sg::<P>(u), h, first, last, visit)
    }
    fn bisect_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)> {
        Plant::bisect_path(self, &st::<P>(x), &sg::<P>(u), lo, hi, eps, sign)
    }
}

/// A registered plant as an agent's plant: its `model` name and the plant.
#[derive(Clone, Debug)]
pub struct ProgramPlant {
    /// The `model` name it was registered under.
    pub name: String,
    /// The plant.
    pub plant: Arc<dyn DynPlant>,
}

impl ProgramPlant {
    /// The same plant within actuator limits ±`u_max`, when it takes them.
    pub fn limited(&self, u_max: f64) -> Option<ProgramPlant> {
        Some(ProgramPlant {
            name: self.name.clone(),
            plant: self.plant.limited(u_max)?,
        })
    }
}

impl Plant for ProgramPlant {
    type State = ProgramState;
    type Signal = ProgramSignal;

    fn axes(&self) -> usize {
        self.plant.axes()
    }
    fn inputs(&self) -> usize {
        self.plant.inputs()
    }
    fn has_velocity(&self) -> bool {
        self.plant.has_velocity()
    }
    fn zero_signal(&self) -> ProgramSignal {
        self.plant.zero_signal()
    }
    fn plan(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> ProgramSignal {
        self.plant.plan(x, goal, horizon)
    }
    fn plan_peak(&self, x: &ProgramState, goal: &Goal, horizon: f64) -> f64 {
        self.plant.plan_peak(x, goal, horizon)
    }
    fn scan_bound(&self, x: &ProgramState, goal: &Goal, grid: &HorizonGrid) -> Option<ScanBound<'_>> {
        self.plant.scan_bound(x, goal, grid)
    }
    fn clips(&self, u: &ProgramSignal, tau: f64) -> bool {
        self.plant.clips(u, tau)
    }
    fn failed(&self, u: &ProgramSignal) -> bool {
        self.plant.failed(u)
    }
    fn applied(&self, u: &ProgramSignal, factors: &Factors) -> ProgramSignal {
        self.plant.applied(u, factors)
    }
    fn flow(&self, x: &ProgramState, u: &ProgramSignal, tau: f64) -> ProgramState {
        self.plant.flow(x, u, tau)
    }
    fn spend(&self, u: &ProgramSignal, tau: f64, spend: &mut Spend) {
        self.plant.spend(u, tau, spend)
    }
    fn advance(
        &self,
        x: &mut ProgramState,
        plan: &mut ProgramSignal,
        factors: &Factors,
        coasting: bool,
        tau: f64,
        spend: &mut Spend,
    ) {
        self.plant.advance(x, plan, factors, coasting, tau, spend)
    }
    fn shift(&self, u: &ProgramSignal, tau: f64) -> ProgramSignal {
        self.plant.shift(u, tau)
    }
    fn position(&self, x: &ProgramState, axis: usize) -> f64 {
        self.plant.position(x, axis)
    }
    fn velocity(&self, x: &ProgramState, axis: usize) -> Option<f64> {
        self.plant.velocity(x, axis)
    }
    fn input(&self, u: &ProgramSignal, axis: usize, tau: f64) -> f64 {
        self.plant.input(u, axis, tau)
    }
    fn kinematics(&self, x: &ProgramState, u: &ProgramSignal, axis: usize, tau: f64) -> [f64; 3] {
        self.plant.kinematics(x, u, axis, tau)
    }
    fn position_poly(&self, x: &ProgramState, u: &ProgramSignal, axis: usize) -> Option<Poly> {
        self.plant.position_poly(x, u, axis)
    }
    fn position_rate(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        tau: f64,
    ) -> ([f64; MAX_AXES], [f64; MAX_AXES]) {
        self.plant.position_rate(x, u, tau)
    }
    fn sample_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        h: f64,
        first: usize,
        last: usize,
        visit: &mut Visit,
    ) {
        self.plant.sample_path(x, u, h, first, last, visit)
    }
    fn bisect_path(
        &self,
        x: &ProgramState,
        u: &ProgramSignal,
        lo: f64,
        hi: f64,
        eps: f64,
        sign: &mut Sign,
    ) -> Option<(f64, f64)> {
        self.plant.bisect_path(x, u, lo, hi, eps, sign)
    }
}
