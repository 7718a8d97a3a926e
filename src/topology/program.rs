//! A topology of a program's own (`"topology": {"model": name, …}` in a
//! network model, registered with `Registry::topology`): who sends to
//! whom, who fuses, and when t_f changes, written outside the crate.
//!
//! Its parameters type implements [`TopologyModel`] (checks them, builds
//! the per-worker part); the part a run uses implements [`TopologyRun`]:
//! the same handlers as a built-in [`Topology`], behind trait objects (the
//! fleet as `dyn Fleet`). [`Program`] is the built-in side of the seam.
//!
//! A program's topology has communication rounds (Δc is required), gives
//! a trace delay model one delay per sender (no per-link matrix), and has
//! none of the built-in topologies' own settings (downlinks, a decision
//! mode, a graph, relaying, distance-dependent links): a file that gives
//! one beside it is refused.

use super::{Fleet, NetworkModel, Setup, Topology};
use crate::input::{Check, InputError, Registered};
use crate::network::{Msg, Net};
use crate::time::Time;

/// A topology's parameters, as a program registers them.
pub trait TopologyModel: Send + Sync {
    /// Checks the parameters for a fleet of `agents`; `path` is the
    /// model's JSON path (`network.topology`).
    fn validate(&self, _c: &Check, _path: &str, _agents: usize) -> Result<(), InputError> {
        Ok(())
    }
    /// The run-time part for one worker (called once per worker and
    /// scenario; [`TopologyRun::reset`] prepares it for every run).
    fn build(&self, setup: &Setup) -> Box<dyn TopologyRun>;
}

/// A program's topology during runs (one per worker).
pub trait TopologyRun: Send {
    /// Links it sends on (for per-link loss state): every `link` it passes
    /// to [`Net::send`] is below this.
    fn links(&self, agents: usize) -> usize;
    /// Prepares for a run of `agents` agents starting from t_f = `tf0`.
    fn reset(&mut self, agents: usize, tf0: f64);
    /// Communication round `k` ≥ 1 at `t`.
    fn round(&mut self, k: u32, t: Time, fleet: &mut dyn Fleet, net: &mut Net);
    /// A message reaches its receiver (in time, or flagged late when the
    /// topology asked for late ones).
    fn deliver(&mut self, msg: &Msg, fleet: &mut dyn Fleet, net: &mut Net);
    /// Timer `id` (set through [`Net::set_timer`]) fired at `t`.
    fn timer(&mut self, _id: u32, _t: Time, _fleet: &mut dyn Fleet, _net: &mut Net) {}
}

/// A registered topology's run-time part, as the kernel drives it.
pub struct Program {
    /// The model and setup it was built from (a clone builds afresh).
    from: (Registered<dyn TopologyModel>, Setup),
    run: Box<dyn TopologyRun>,
}

impl Program {
    fn of(model: &Registered<dyn TopologyModel>, setup: &Setup) -> Program {
        Program {
            from: (model.clone(), setup.clone()),
            run: model.model.build(setup),
        }
    }
}

impl Clone for Program {
    /// A fresh run-time part from the same model (no run state is shared).
    fn clone(&self) -> Self {
        Program::of(&self.from.0, &self.from.1)
    }
}

impl std::fmt::Debug for Program {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Program({:?})", self.from.0)
    }
}

impl Topology for Program {
    const PER_LINK_DELAYS: bool = false;
    fn validate(_model: &NetworkModel, _c: &Check, _agents: usize) -> Result<(), InputError> {
        Ok(())
    }
    /// # Panics
    /// Without `setup.program`: validation resolves a program's topology
    /// into it before any run is built.
    fn new(_model: &NetworkModel, setup: &Setup) -> Self {
        let model = setup
            .program
            .as_ref()
            .expect("a program's topology is resolved before it is built");
        Program::of(model, setup)
    }
    fn links(&self, n: usize) -> usize {
        self.run.links(n)
    }
    fn reset(&mut self, n: usize, tf0: f64) {
        self.run.reset(n, tf0);
    }
    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        self.run.round(k, t, fleet, net);
    }
    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        self.run.deliver(msg, fleet, net);
    }
    fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, net: &mut Net) {
        self.run.timer(id, t, fleet, net);
    }
}
