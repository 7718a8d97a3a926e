//! Observing a run without changing it: the [`Observer`] hooks the runner
//! calls, with a do-nothing impl for `()` (the Monte Carlo path, compiled
//! away) and the trace [`trace::Recorder`] behind `--trace`.

pub mod trace;

use crate::network::Msg;
use crate::plant::Factors;
use crate::protocol::Scenario;
use crate::protocol::agent::Agent;

/// Hooks into one run. Every method defaults to doing nothing.
pub trait Observer {
    /// False for observers that record nothing: the runner then schedules
    /// no trace samples and skips every state sample.
    const ACTIVE: bool = true;
    /// A new run starts.
    fn clear(&mut self) {}
    /// True when nothing has been recorded at `t` yet.
    fn is_new_time(&self, _t: f64) -> bool {
        false
    }
    /// Samples every agent's state at `t`.
    fn sample(&mut self, _sc: &Scenario, _agents: &[Agent], _t: f64) {}
    /// Agent `agent` computed (and sent) `eta` in the current round.
    fn eta(&mut self, _agent: usize, _eta: f64) {}
    /// Round `k` at `t` is over.
    fn round_done(&mut self, _k: u32, _t: f64, _agents: &[Agent]) {}
    /// Agent `agent`'s t_f changed at `t`.
    fn tf_change(&mut self, _t: f64, _agent: usize, _old: f64, _new: f64, _clamped: bool) {}
    /// Agent `agent` drew disturbance factors at control instant `j`.
    fn draw(&mut self, _agent: usize, _j: u64, _factors: Factors) {}
    /// A message reaches its receiver (delivered, or late and kept).
    fn message(&mut self, _msg: &Msg) {}
}

/// Observes nothing.
impl Observer for () {
    const ACTIVE: bool = false;
}
