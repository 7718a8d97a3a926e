//! Validation: a typed document becomes a [`Scenario`]. The protocol-level
//! rules live here; every model checks its own parameters in its own file
//! (`validate` of the delay, loss, disturbance, topology and estimator
//! traits), called from here with the model's JSON path.

use super::dynamics;
use super::model::{ExperimentDoc, ProtocolCfg};
use super::scenario::{Batch, Scenario};
use super::{Document, InputError, defaults};
use crate::actuation::limits::Limits;
use crate::estimate::Setup;
use crate::input::{Check, Choice, Registered};
use crate::network::delay::{DelayModel, LinkShape};
use crate::network::fusion::Rule;
use crate::network::loss::LossModel;
use crate::plant::{AnyPlant, AnyState, Horizons, MAX_AXES, Plant};
use crate::protocol::avoidance::Avoidance;
use crate::time::Clock;
use crate::topology::NetworkModel;
use crate::topology::TopologyKind;
use crate::topology::delayed::Delayed;
use crate::topology::program::TopologyModel;

/// Largest fleet.
pub const MAX_AGENTS: usize = 1_000_000;
/// Largest fleet for which min_separation (every pair) is computed.
pub const MAX_SEPARATION_AGENTS: usize = 1000;
/// Largest number of control instants in one run.
pub const MAX_CONTROL_INSTANTS: f64 = 1e7;

/// The batch settings of a typed document.
pub fn batch(e: &ExperimentDoc, doc: &Document) -> Result<Batch, InputError> {
    let c = Check::new(doc);
    if e.name.trim().is_empty() || e.name.contains(['/', '\\']) || e.name == "." || e.name == ".." {
        return Err(c.err(
            "name",
            "expected a non-empty name without path separators (it names the output folder)",
        ));
    }
    let (runs, stop) = super::runs::StopRule::validate(&e.runs, &c)?;
    Ok(Batch {
        name: e.name.clone(),
        seed: e.seed,
        runs,
        stop,
        plot_x: e.plot.x.clone(),
    })
}

/// Validates a typed document into a [`Scenario`]: each part in turn, in
/// the order their errors are reported (timing, plants, rounds, estimator
/// and fusion, timeout and protocol variants, agents, graph, target,
/// network models, disturbance, limits, success, formation, traces).
pub fn validate(e: &ExperimentDoc, doc: &Document) -> Result<Scenario, InputError> {
    let c = Check::new(doc);
    batch(e, doc)?;
    let p = &e.protocol;
    let net = &e.network;
    let tm = timing(p, &c)?;
    let Fleet {
        mut plants,
        plant_of,
        d,
        order,
    } = fleet_plants(e, &c, &tm)?;
    let m = rounds(p, net, &c, tm.du)?;
    let setup = tm.estimator_setup(order, m);
    let registry = crate::registry::installed();
    let estimator = registry.estimator_of(&p.estimator, &setup, &c, "protocol.estimator")?;
    let rule = registry.fusion_of(&p.fusion.rule, &c, "protocol.fusion.rule")?;
    let guidance = registry.guidance_of(&p.guidance, &c, "protocol.guidance")?;
    let dc = m.map(|m| m as f64 * tm.du).unwrap_or(tm.span);
    let h_max = timeout(net, &c, dc)?;
    let delayed = variants(e, &c, h_max, m.map(|m| m as f64 * tm.du), rule.builtin())?;
    let initial = agents(e, &c, &plants, &plant_of, d)?;
    let count = initial.len();
    let program_topology = topology(registry, net, &c, count)?;
    let network = resolved_graph(net, &c, &initial, &plants, &plant_of, d)?;
    if let Some(eps) = delayed.consensus {
        convex_consensus(&network, &c, eps, count)?;
    }
    let target = e.target.build(&c, "target", d, tm.t0)?;
    let sensing = match &e.sensing {
        Some(s) => s.validate(&c, "sensing")?,
        None => None,
    };
    network_models(net, &c, count, dc)?;
    e.disturbance.get().validate(&c, "disturbance")?;
    let limits = match &e.actuation {
        Some(cfg) => Some(Limits::validate(cfg, &c)?),
        None => None,
    };
    let (max_spread, max_miss, min_separation) = success(e, &c)?;
    let offsets = offsets(e, &c, d)?;
    let (separation, avoidance) =
        separation(e, &c, !offsets.is_empty(), min_separation, (d, count))?;
    if let Some(lim) = limits {
        plants = limited(plants, lim.u_max, &c)?;
    }
    let trace_dt = trace_step(e, &c, &tm)?;
    Ok(Scenario {
        plants,
        plant_of,
        order,
        offsets,
        separation,
        min_separation,
        avoidance,
        initial,
        target,
        sensing,
        clock: Clock {
            t0: tm.t0,
            du: tm.du,
            m,
        },
        tf0: tm.tf0,
        t_min: tm.t_min,
        t_freeze: tm.t_freeze,
        t_max: tm.t_max,
        estimator,
        guidance,
        program_topology,
        rule,
        fallback: p.fusion.fallback,
        network,
        h_max,
        delayed,
        disturbance: e.disturbance.clone(),
        limits,
        max_spread,
        max_miss,
        trace_dt,
    })
}

/// The protocol's times, checked.
struct Timing {
    t0: f64,
    tf0: f64,
    /// Δu (s).
    du: f64,
    /// tf0 − t0 (s).
    span: f64,
    t_max: f64,
    t_min: f64,
    t_freeze: f64,
}

impl Timing {
    /// What the estimator is built from, for chains of `order` and rounds
    /// every `m` control periods.
    fn estimator_setup(&self, order: Option<usize>, m: Option<u64>) -> Setup {
        Setup {
            order,
            du: self.du,
            m,
            t0: self.t0,
            t_max: self.t_max,
        }
    }
}

/// `protocol.t0`, `tf0`, `control_period`, `t_max`, `t_min`, `t_freeze`.
fn timing(p: &ProtocolCfg, c: &Check) -> Result<Timing, InputError> {
    let t0 = c.finite("protocol.t0", p.t0)?;
    let tf0 = c.finite("protocol.tf0", p.tf0)?;
    if !(tf0 > t0) {
        return Err(c.err(
            "protocol.tf0",
            format!("expected tf0 > t0 = {t0}, got {tf0}"),
        ));
    }
    let du = c.positive("protocol.control_period", p.control_period)?;
    let span = tf0 - t0;
    let t_max = match p.t_max {
        Some(v) => c.finite("protocol.t_max", v)?,
        None => defaults::t_max(t0, tf0),
    };
    if !t_max.is_finite() || !(t_max > tf0) {
        return Err(c.err(
            "protocol.t_max",
            format!("expected a finite t_max > tf0 = {tf0}, got {t_max}"),
        ));
    }
    if (t_max - t0) / du > MAX_CONTROL_INSTANTS {
        return Err(c.err(
            "protocol.control_period",
            format!("(t_max − t0)/Δu = {:.3e} control instants per run exceed the limit of {MAX_CONTROL_INSTANTS:e}", (t_max - t0) / du),
        ));
    }
    let t_min = match p.t_min {
        Some(v) => c.positive("protocol.t_min", v)?,
        None => defaults::t_min(du),
    };
    if t_min < 1e-9 * span || t_min > span {
        return Err(c.err(
            "protocol.t_min",
            format!("expected T_min in [1e-9·(tf0 − t0), tf0 − t0], got {t_min}"),
        ));
    }
    let t_freeze = match p.t_freeze {
        Some(v) => c.nonneg("protocol.t_freeze", v)?,
        None => defaults::t_freeze(t_min),
    };
    if t_freeze > span {
        return Err(c.err("protocol.t_freeze", "expected T_freeze ≤ tf0 − t0"));
    }
    Ok(Timing {
        t0,
        tf0,
        du,
        span,
        t_max,
        t_min,
        t_freeze,
    })
}

/// The fleet's distinct plants.
struct Fleet {
    plants: Vec<AnyPlant>,
    /// Agent i's plant index (empty: all `plants[0]`).
    plant_of: Vec<u32>,
    /// Axes D, shared by every agent.
    d: usize,
    /// Chain order n when every plant is a chain of that order.
    order: Option<usize>,
}

/// The experiment's plant, then each agent's own (one plant per distinct
/// model), all with the same axes.
fn fleet_plants(e: &ExperimentDoc, c: &Check, tm: &Timing) -> Result<Fleet, InputError> {
    let horizons = Horizons {
        t_min: tm.t_min,
        span: tm.t_max - tm.t0,
    };
    let mut plants = vec![dynamics::plant(&e.dynamics, c, "dynamics", horizons)?];
    let mut models = vec![&e.dynamics];
    let mut plant_of = Vec::new();
    if let Some(list) = &e.agents
        && list.iter().any(|a| a.dynamics.is_some())
    {
        for (i, a) in list.iter().enumerate() {
            let k = match &a.dynamics {
                None => 0,
                Some(dm) => match models.iter().position(|m| *m == dm) {
                    Some(k) => k,
                    None => {
                        let path = format!("agents.{i}.dynamics");
                        plants.push(dynamics::plant(dm, c, &path, horizons)?);
                        models.push(dm);
                        plants.len() - 1
                    }
                },
            };
            plant_of.push(k as u32);
        }
    }
    let d = plants[0].axes();
    for (i, &k) in plant_of.iter().enumerate() {
        let dk = plants[k as usize].axes();
        if dk != d {
            return Err(c.err(
                &format!("agents.{i}.dynamics"),
                format!("{dk} axes, but the experiment's dynamics has {d}: every agent shares D"),
            ));
        }
    }
    let mut orders = plants
        .iter()
        .map(|p| p.as_chain().map(|ch| ch.chain().order()));
    let first = orders.next().flatten();
    let order = if orders.all(|o| o == first) {
        first
    } else {
        None
    };
    Ok(Fleet {
        plants,
        plant_of,
        d,
        order,
    })
}

/// Every plant within actuator limits ±`u_max`; a registered plant that
/// takes none is refused.
fn limited(plants: Vec<AnyPlant>, u_max: f64, c: &Check) -> Result<Vec<AnyPlant>, InputError> {
    plants
        .into_iter()
        .map(|p| {
            let what = p.describe();
            p.limited(u_max).ok_or_else(|| {
                c.err(
                    "actuation",
                    format!("plant {what} takes no actuator limits (its `PlantModel::limited` is `None`)"),
                )
            })
        })
        .collect()
}

/// The communication period as a multiple m of Δu (`None`: a topology
/// without rounds).
fn rounds(
    p: &ProtocolCfg,
    net: &NetworkModel,
    c: &Check,
    du: f64,
) -> Result<Option<u64>, InputError> {
    if !net.has_rounds() {
        return Ok(None);
    }
    let dc = match p.comm_period {
        Some(v) => c.positive("protocol.comm_period", v)?,
        None => {
            return Err(c.err(
                "protocol.comm_period",
                "missing: a network topology needs a communication period Δc (or use topology \"none\")",
            ));
        }
    };
    let ratio = dc / du;
    let m = ratio.round();
    if m < 1.0 || (m - ratio).abs() > 1e-9 * ratio.max(1.0) {
        return Err(c.err(
            "protocol.comm_period",
            format!(
                "expected an integer multiple m ≥ 1 of the control period {du}, got Δc/Δu = {ratio}"
            ),
        ));
    }
    Ok(Some(m as u64))
}

/// The timeout h_max, 0 < h_max ≤ Δc (default Δc; `dc` the run's span
/// without rounds).
fn timeout(net: &NetworkModel, c: &Check, dc: f64) -> Result<f64, InputError> {
    match net.h_max {
        Some(h) => {
            let h = c.positive("network.h_max", h)?;
            if h > dc * (1.0 + 1e-12) {
                return Err(c.err(
                    "network.h_max",
                    format!("expected 0 < h_max ≤ Δc = {dc}, got {h}"),
                ));
            }
            Ok(h)
        }
        None => Ok(dc),
    }
}

/// `protocol.delayed` and consensus fusion, and the combinations the
/// protocol does not run.
fn variants(
    e: &ExperimentDoc,
    c: &Check,
    h_max: f64,
    dc: Option<f64>,
    rule: Option<Rule>,
) -> Result<Delayed, InputError> {
    let (p, net) = (&e.protocol, &e.network);
    let mut delayed = Delayed::validate(&p.delayed, c, h_max, dc)?;
    delayed.consensus = consensus(rule, p.fusion.epsilon, c, net, &delayed)?;
    if net.relay.is_some_and(|r| r.hops > 0) && !delayed.is_thesis() {
        return Err(c.err(
            "network.relay",
            "relaying runs the thesis message handling (newest entry per origin, applied on arrival): it cannot be combined with protocol.delayed variants or consensus fusion yet",
        ));
    }
    if delayed.commit.is_some() && net.decision.is_some() {
        return Err(c.err(
            "protocol.delayed.commit",
            "a commit delay fixes when the central unit decides (t_k + d); remove network.decision or the commit delay",
        ));
    }
    Ok(delayed)
}

/// The network with a position-dependent graph made an edge list from
/// the initial positions.
fn resolved_graph(
    net: &NetworkModel,
    c: &Check,
    initial: &[AnyState],
    plants: &[AnyPlant],
    plant_of: &[u32],
    d: usize,
) -> Result<NetworkModel, InputError> {
    let mut network = net.clone();
    if let Some(spec) = net.graph.as_ref().filter(|g| g.needs_positions()) {
        let positions: Vec<Vec<f64>> = initial
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let p = plant_for(plants, plant_of, i);
                (0..d).map(|ax| p.position(x, ax)).collect()
            })
            .collect();
        network.graph = Some(
            spec.resolve(&positions)
                .map_err(|e| c.err("network.graph", e))?,
        );
    }
    Ok(network)
}

/// ε·deg < 1 for consensus gain `eps`, deg the entries the best-connected
/// agent holds (itself and its in-neighbours).
fn convex_consensus(
    network: &NetworkModel,
    c: &Check,
    eps: f64,
    count: usize,
) -> Result<(), InputError> {
    let deg = match &network.graph {
        Some(g) => g.max_held(count),
        None => count,
    };
    if !(eps * (deg as f64) < 1.0) {
        return Err(c.err(
            "protocol.fusion.epsilon",
            format!("expected 0 < ε·deg < 1 (a convex update), with deg = {deg} entries at the best-connected agent: ε < {}", 1.0 / deg as f64),
        ));
    }
    Ok(())
}

/// Whether min_separation is computed (some formation offset,
/// `success.min_separation` or `avoidance` given), for a fleet small enough
/// to compare every pair, and the checked `avoidance`.
fn separation(
    e: &ExperimentDoc,
    c: &Check,
    offsets: bool,
    min_separation: Option<f64>,
    (d, count): (usize, usize),
) -> Result<(bool, Option<Avoidance>), InputError> {
    let avoidance = match &e.avoidance {
        Some(cfg) => Some(Avoidance::validate(cfg, c, d)?),
        None => None,
    };
    let separation = offsets || min_separation.is_some() || avoidance.is_some();
    if separation && count > MAX_SEPARATION_AGENTS {
        return Err(c.err(
            if min_separation.is_some() {
                "success.min_separation"
            } else if avoidance.is_some() {
                "avoidance"
            } else {
                "agents"
            },
            format!("min_separation compares every pair of agents: at most {MAX_SEPARATION_AGENTS} agents (this fleet has {count})"),
        ));
    }
    Ok((separation, avoidance))
}

/// The network's topology, checked: a built-in one checks its own settings;
/// a program's is resolved through the registry (its parameters checked at
/// `network.topology`) and has none of the built-in ones' settings.
fn topology(
    registry: &crate::registry::Registry,
    net: &NetworkModel,
    c: &Check,
    count: usize,
) -> Result<Option<Registered<dyn TopologyModel>>, InputError> {
    match &net.topology {
        Choice::Builtin(k) => k.validate(net, c, count).map(|_| None),
        Choice::Named { name, params } => {
            let program = registry.topology_of(name, params, c, "network.topology")?;
            program.model.validate(c, "network.topology", count)?;
            crate::topology::reject_foreign_settings(net, c)?;
            Ok(Some(program))
        }
    }
}

/// The network's delay, loss, link and medium models, each checking its
/// own parameters.
fn network_models(net: &NetworkModel, c: &Check, count: usize, dc: f64) -> Result<(), InputError> {
    let shape = LinkShape {
        agents: count,
        matrix: net.per_link_delays(),
    };
    net.delay.get().validate(c, "network.delay", shape)?;
    net.loss.get().validate(c, "network.loss")?;
    if let Some(link) = &net.link {
        link.validate(c, "network.link")?;
    }
    if let Some(medium) = &net.medium {
        let senders = crate::network::medium::Senders {
            agents: count,
            comm_period: dc,
        };
        medium.get().validate(c, "network.medium", &senders)?;
    }
    if let Some(tr) = &net.transport {
        tr.get().validate(c, "network.transport")?;
        // The transport carries every agent message: a delay, loss, link or
        // medium model beside it would be silently ignored.
        let beside = [
            ("delay", net.delay != DelayModel::default()),
            ("loss", net.loss != LossModel::default()),
            ("link", net.link.is_some()),
            ("medium", net.medium.is_some()),
        ];
        if let Some((key, _)) = beside.iter().find(|(_, set)| *set) {
            return Err(c.err(
                &format!("network.{key}"),
                format!("a network with a `transport` leaves delays, losses and the medium to it: remove `network.{key}` (or the transport)"),
            ));
        }
        if net.is(TopologyKind::None) {
            return Err(c.err(
                "network.transport",
                "topology `none` sends no messages: a transport has nothing to carry",
            ));
        }
    }
    Ok(())
}

/// The success tolerances: largest spread and miss, smallest separation.
fn success(e: &ExperimentDoc, c: &Check) -> Result<(f64, f64, Option<f64>), InputError> {
    let max_spread = c.nonneg("success.max_spread", e.success.max_spread)?;
    let max_miss = c.nonneg("success.max_miss", e.success.max_miss)?;
    let min_separation = match e.success.min_separation {
        Some(v) => Some(c.nonneg("success.min_separation", v)?),
        None => None,
    };
    Ok((max_spread, max_miss, min_separation))
}

/// Formation offsets (protocol.md "Agents"; empty: none given).
fn offsets(e: &ExperimentDoc, c: &Check, d: usize) -> Result<Vec<[f64; MAX_AXES]>, InputError> {
    let mut offsets = Vec::new();
    if let Some(list) = &e.agents
        && list.iter().any(|a| a.offset.is_some())
    {
        for (i, a) in list.iter().enumerate() {
            let mut o = [0.0; MAX_AXES];
            if let Some(v) = &a.offset {
                c.vector(&format!("agents.{i}.offset"), v, d)?;
                o[..d].copy_from_slice(v);
            }
            offsets.push(o);
        }
    }
    Ok(offsets)
}

/// The trace step (default Δu/4), at most 10⁶ samples a run.
fn trace_step(e: &ExperimentDoc, c: &Check, tm: &Timing) -> Result<f64, InputError> {
    let trace_dt = match e.trace.dt {
        Some(v) => c.positive("trace.dt", v)?,
        None => defaults::trace_dt(tm.du),
    };
    if (tm.t_max - tm.t0) / trace_dt > 1e6 {
        return Err(c.err("trace.dt", "more than 10⁶ trace samples per run"));
    }
    Ok(trace_dt)
}

/// Agent `i`'s plant (`plant_of` empty: every agent has `plants[0]`).
fn plant_for<'p>(plants: &'p [AnyPlant], plant_of: &[u32], i: usize) -> &'p AnyPlant {
    &plants[plant_of.get(i).map_or(0, |k| *k as usize)]
}

/// The initial states: an explicit `agents` list or a generated `fleet`.
fn agents(
    e: &ExperimentDoc,
    c: &Check,
    plants: &[AnyPlant],
    plant_of: &[u32],
    d: usize,
) -> Result<Vec<AnyState>, InputError> {
    match (&e.agents, &e.fleet) {
        (Some(_), Some(_)) => Err(c.err("fleet", "give either `agents` or `fleet`, not both")),
        (None, None) => Err(c.err("agents", "missing: give `agents` (a list) or `fleet`")),
        (Some(list), None) => {
            if list.is_empty() {
                return Err(c.err("agents", "expected at least one agent"));
            }
            if list.len() > MAX_AGENTS {
                return Err(c.err("agents", format!("more than {MAX_AGENTS} agents")));
            }
            let mut out = Vec::with_capacity(list.len());
            for (i, a) in list.iter().enumerate() {
                let k = plant_of.get(i).map_or(0, |k| *k as usize);
                out.push(dynamics::initial_state(c, i, a, &plants[k], d)?);
            }
            Ok(out)
        }
        (None, Some(f)) => {
            if f.count == 0 || f.count > MAX_AGENTS {
                return Err(c.err("fleet.count", format!("expected 1 to {MAX_AGENTS} agents")));
            }
            c.vector("fleet.from", &f.from, d)?;
            c.vector("fleet.to", &f.to, d)?;
            // Fraction of the way from `from` to `to` of position i among n.
            let frac = |i: usize, n: usize| {
                if n <= 1 {
                    0.0
                } else {
                    i as f64 / (n - 1) as f64
                }
            };
            let columns = match f.columns {
                None => None,
                Some(_) if d < 2 => {
                    return Err(c.err("fleet.columns", "a grid needs at least 2 axes (D ≥ 2)"));
                }
                Some(0) => return Err(c.err("fleet.columns", "expected at least 1 column")),
                Some(cols) => Some(cols.min(f.count)),
            };
            Ok((0..f.count)
                .map(|i| {
                    let mut p = [0.0; MAX_AXES];
                    for (ax, (p, (from, to))) in
                        p.iter_mut().zip(f.from.iter().zip(&f.to)).enumerate()
                    {
                        let a = match columns {
                            None => frac(i, f.count),
                            Some(cols) if ax == 0 => frac(i % cols, cols),
                            Some(cols) => frac(i / cols, f.count.div_ceil(cols)),
                        };
                        *p = from + a * (to - from);
                    }
                    plants[0].state_at(&p[..d])
                })
                .collect())
        }
    }
}

/// The consensus gain ε `epsilon` of `rule` (protocol.md "Topologies"; `rule` `None`: a
/// program's rule), `None` for the other rules; ε·deg < 1 is checked once
/// the graph is known.
fn consensus(
    rule: Option<Rule>,
    epsilon: Option<f64>,
    c: &Check,
    net: &NetworkModel,
    delayed: &Delayed,
) -> Result<Option<f64>, InputError> {
    match (rule, epsilon) {
        (Some(Rule::Consensus), None) => Err(c.err(
            "protocol.fusion.epsilon",
            "missing: the consensus rule needs its gain, e.g. \"epsilon\": 0.1",
        )),
        (Some(Rule::Consensus), Some(eps)) => {
            c.positive("protocol.fusion.epsilon", eps)?;
            if !net.is(TopologyKind::AllToAll) && !net.is(TopologyKind::Graph) {
                return Err(c.err(
                    "protocol.fusion.rule",
                    "consensus runs between peers: use the all-to-all or graph topology",
                ));
            }
            if delayed.predict {
                return Err(c.err(
                    "protocol.delayed.missing",
                    "consensus sums only the entries refreshed this round: predicting the others has no effect",
                ));
            }
            Ok(Some(eps))
        }
        (_, Some(_)) => Err(c.err(
            "protocol.fusion.epsilon",
            "only the consensus rule has a gain ε",
        )),
        (_, None) => Ok(None),
    }
}
