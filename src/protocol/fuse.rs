//! `rendezvous fuse`: replays the fusion of protocol.md "Fusion" from recorded ETAs and
//! delays, through the same topology code the simulator runs.
//!
//! Input: `{"topology", "graph"?, "rule", "fallback", "decision"?,
//! "h_max", "initial_tf", "rounds": [{"eta": [N], "delay": [N] |
//! [[N×N]]}]}`; a `null` delay is a lost message; each round's messages
//! resolve before the next round. The graph topology takes a `ring` or an
//! `edges` graph and an N×N delay matrix (entries off the graph unused). Output: `{"rounds": [{"tf": [N]}]}`, the final time each
//! agent uses after each round. Agents never freeze or clamp here.

use super::{NetEvent, NetState, network_event};
use crate::input::Choice;
use crate::input::InputError;
use crate::kernel::{Queue, Slot};
use crate::network::delay::trace::Trace;
use crate::network::delay::{DelayModel, TraceRound};
use crate::network::fusion::{Fallback, Rule};
use crate::rng::{Purpose, stream};
use crate::time::Time;
use crate::topology::NetworkModel;
use crate::topology::central_unit::Decision;
use crate::topology::graph::GraphSpec;
use crate::topology::{AnyTopology, Fleet, TopologyKind};
use serde::{Deserialize, Serialize};

/// One recorded round.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoundIn {
    /// ETAs sent, one per agent.
    pub eta: Vec<f64>,
    /// Delays: per uplink, or `[sender][receiver]`.
    pub delay: TraceRound,
}

/// The `fuse` input file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuseInput {
    /// `central-unit`, `all-to-all` or `graph`.
    pub topology: TopologyKind,
    /// The graph of topology `graph`: `ring` or `edges`.
    #[serde(default)]
    pub graph: Option<GraphSpec>,
    /// Fusion rule, default min.
    #[serde(default)]
    pub rule: Rule,
    /// Fallback, default last-received.
    #[serde(default)]
    pub fallback: Fallback,
    /// Central-unit decision mode, default on-arrival.
    #[serde(default)]
    pub decision: Decision,
    /// Timeout (s), > 0.
    pub h_max: f64,
    /// Initial t_f of every table entry and agent.
    pub initial_tf: f64,
    /// Recorded rounds.
    pub rounds: Vec<RoundIn>,
}

/// The final times after one round.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RoundOut {
    /// t_f of each agent.
    pub tf: Vec<f64>,
}

/// The `fuse` output.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FuseOutput {
    /// One entry per input round.
    pub rounds: Vec<RoundOut>,
}

struct Replay {
    tf: Vec<f64>,
    eta: Vec<f64>,
}

impl Fleet for Replay {
    fn len(&self) -> usize {
        self.tf.len()
    }
    fn en_route(&self, _i: usize) -> bool {
        true
    }
    fn listening(&self, _i: usize, _t: Time) -> bool {
        true
    }
    fn tf(&self, i: usize) -> f64 {
        self.tf[i]
    }
    fn eta(&mut self, i: usize, _k: u32, _t: Time) -> f64 {
        self.eta[i]
    }
    fn propose(&mut self, i: usize, value: f64, _t: Time) {
        self.tf[i] = value;
    }
    /// Replays have no positions (and no links: their network model has
    /// none).
    fn position(&self, _i: usize, _t: Time) -> [f64; crate::plant::MAX_AXES] {
        [0.0; crate::plant::MAX_AXES]
    }
}

/// Reads, parses and checks a `fuse` input file.
pub fn read(path: &std::path::Path) -> Result<FuseInput, InputError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(&shown, "", format!("cannot read file: {e}")))?;
    parse(&text, &shown)
}

/// Parses and checks a `fuse` input document.
pub fn parse(text: &str, file: &str) -> Result<FuseInput, InputError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    let input: FuseInput = serde_path_to_error::deserialize(de).map_err(|e| {
        InputError::new(file, crate::input::dotted(e.path()), e.inner().to_string())
    })?;
    let err = |(p, m): (String, String)| InputError::new(file, p, m);
    check_topology(&input).map_err(err)?;
    check_settings(&input).map_err(err)?;
    let n = input.rounds.first().map_or(0, |r| r.eta.len());
    if n == 0 {
        return Err(err((
            "rounds".into(),
            "expected at least one round with at least one ETA".into(),
        )));
    }
    if let Some(GraphSpec::Edges { edges, .. }) = &input.graph
        && let Some((e, _)) = edges
            .iter()
            .enumerate()
            .find(|(_, [i, j])| *i >= n || *j >= n || i == j)
    {
        return Err(err((
            format!("graph.edges.{e}"),
            format!("expected two different agent indices below {n}"),
        )));
    }
    // Per-link delays (a matrix) for the topologies whose agents fuse.
    let all = input.topology.per_link_delays();
    for (k, r) in input.rounds.iter().enumerate() {
        check_round(k, r, n, all).map_err(err)?;
    }
    Ok(input)
}

/// A problem found in a `fuse` document: (JSON path, message).
type Problem = (String, String);

/// The topology and its graph: one that fuses, and a graph that needs no
/// positions or draws.
fn check_topology(input: &FuseInput) -> Result<(), Problem> {
    let problem = |p: &str, m: &str| Err((p.to_string(), m.to_string()));
    if input.topology == TopologyKind::None {
        return problem("topology", "expected central-unit, all-to-all or graph");
    }
    match (&input.graph, input.topology) {
        (None, TopologyKind::Graph) => problem(
            "graph",
            "missing: topology \"graph\" needs a graph, e.g. {\"kind\": \"ring\"}",
        ),
        (Some(GraphSpec::Ring | GraphSpec::Edges { .. }), TopologyKind::Graph) | (None, _) => {
            Ok(())
        }
        (Some(_), TopologyKind::Graph) => problem(
            "graph",
            "fuse replays a ring or an explicit edge list (it has no positions and no random draws)",
        ),
        (Some(_), _) => problem("graph", "only the graph topology has a graph"),
    }
}

/// The rule (one applied on arrival), h_max and the initial t_f.
fn check_settings(input: &FuseInput) -> Result<(), Problem> {
    let problem = |p: &str, m: &str| Err((p.to_string(), m.to_string()));
    if input.rule == Rule::Consensus {
        return problem(
            "rule",
            "fuse replays the rules applied on arrival (min, max, median, mean); consensus is applied at commit instants",
        );
    }
    if !(input.h_max.is_finite() && input.h_max > 0.0) {
        return problem("h_max", "expected a finite number > 0");
    }
    if !input.initial_tf.is_finite() {
        return problem("initial_tf", "expected a finite number");
    }
    Ok(())
}

/// Round `k`: `n` finite ETAs and delays shaped for the topology (a
/// vector of `n` per sender, or an `n`×`n` matrix when `all` links have
/// their own delay), each ≥ 0 or null.
fn check_round(k: usize, r: &RoundIn, n: usize, all: bool) -> Result<(), Problem> {
    if r.eta.len() != n {
        return Err((
            format!("rounds.{k}.eta"),
            format!("expected {n} values like round 0, got {}", r.eta.len()),
        ));
    }
    if let Some(i) = r.eta.iter().position(|v| !v.is_finite()) {
        return Err((
            format!("rounds.{k}.eta.{i}"),
            "expected a finite number".into(),
        ));
    }
    let bad = |h: &Option<f64>| h.is_some_and(|h| !(h.is_finite() && h >= 0.0));
    let bad_delay = |at: String| Err((at, "expected a delay ≥ 0 or null".to_string()));
    match (&r.delay, all) {
        (TraceRound::Vector(v), false) if v.len() == n => match v.iter().position(bad) {
            Some(i) => bad_delay(format!("rounds.{k}.delay.{i}")),
            None => Ok(()),
        },
        (TraceRound::Matrix(m), true) if m.len() == n && m.iter().all(|row| row.len() == n) => {
            for (i, row) in m.iter().enumerate() {
                if let Some(j) = row.iter().position(bad) {
                    return bad_delay(format!("rounds.{k}.delay.{i}.{j}"));
                }
            }
            Ok(())
        }
        (delay, _) => {
            // Delays shaped for another number of agents: the ETAs and
            // the delays disagree, and either may be the wrong one.
            let agents = match delay {
                TraceRound::Vector(v) if !all => Some(v.len()),
                TraceRound::Matrix(m) if all && m.iter().all(|row| row.len() == m.len()) => {
                    Some(m.len())
                }
                _ => None,
            };
            if let Some(m) = agents {
                return Err((
                    format!("rounds.{k}"),
                    format!(
                        "`eta` has {n} values but `delay` is shaped for {m} agents; give one ETA per agent and delays for the same agents"
                    ),
                ));
            }
            let want = if all {
                format!("a {n}×{n} matrix (one row per sender, {n} ETAs in `eta`)")
            } else {
                format!("{n} values (one per sender, as in `eta`)")
            };
            Err((format!("rounds.{k}.delay"), format!("expected {want}")))
        }
    }
}

/// Replays the rounds.
pub fn replay(input: &FuseInput) -> FuseOutput {
    let n = input.rounds.first().map_or(0, |r| r.eta.len());
    let model = NetworkModel {
        topology: Choice::Builtin(input.topology),
        delay: DelayModel::Trace(Trace {
            rounds: input.rounds.iter().map(|r| r.delay.clone()).collect(),
            file: None,
        }),
        h_max: Some(input.h_max),
        decision: (input.topology == TopologyKind::CentralUnit).then_some(input.decision),
        graph: input.graph.clone(),
        ..NetworkModel::default()
    };
    let setup = crate::topology::Setup::thesis(input.rule, input.fallback, input.h_max);
    let mut topo = AnyTopology::new(&model, &setup);
    topo.reset(n, input.initial_tf);
    let mut fleet = Replay {
        tf: vec![input.initial_tf; n],
        eta: vec![0.0; n],
    };
    let mut queue = Queue::new();
    let mut state = NetState::new(&model.loss, &Default::default(), 0.0);
    state.reset(stream(0, 0, Purpose::Network, 0), topo.links(n), n);
    // Rounds are spaced by more than h_max, so each resolves before the next.
    let period = 2.0 * input.h_max + 1.0;
    let mut out = Vec::with_capacity(input.rounds.len());
    for (k, r) in input.rounds.iter().enumerate() {
        fleet.eta.clone_from(&r.eta);
        let t = Time((k + 1) as f64 * period);
        let mut pending = Some((Slot::Round, t));
        loop {
            let (slot, at) = match pending.take() {
                Some(p) => p,
                None => match queue.pop() {
                    Some((s, key)) => (s, key.time()),
                    None => break,
                },
            };
            let mut net = state.net(&model.delay, input.h_max, at);
            let event = match slot {
                Slot::Round => Some(NetEvent::Round((k + 1) as u32, at)),
                Slot::Timer(id) => Some(NetEvent::Timer(id, at)),
                Slot::Stream(id) => net.streams.take(id, &mut queue).map(NetEvent::Message),
                _ => None,
            };
            if let Some(event) = event {
                network_event(event, &mut topo, &mut fleet, &mut net);
            }
            state.settle(&mut queue);
        }
        out.push(RoundOut {
            tf: fleet.tf.clone(),
        });
    }
    FuseOutput { rounds: out }
}
