//! `graph` (protocol.md "Topologies"): agents exchange ETAs with their neighbours in a
//! communication graph. Each agent holds one table entry of its own and one
//! per in-neighbour (initialised to tf0), in agent-index order, so mean and
//! median run over the entries it holds. Rounds, fusion, fallbacks and
//! timeouts are those of all-to-all, which a complete graph reproduces
//! exactly (same sends in the same order, so the same streams).
//!
//! Graph kinds here: `ring`, explicit `edges` (directed or not),
//! `erdos-renyi`, and the position-dependent kinds `k-nearest` and
//! (static) `geometric`, which validation resolves into an edge list from
//! the initial positions
//! ([`GraphSpec::resolve`], through a grid of cells: 100 000 agents take
//! a fraction of a second); `erdos-renyi` is drawn at the start of every
//! run from the run's `graph` stream. Per-agent state is O(degree):
//! adjacency in compressed rows, one table per agent. With `relay` (hops
//! H > 0) an agent also holds one entry per relayed origin from its first
//! accepted entry, keeps the newest entry per origin (origin round, then
//! origin send time) and forwards newer entries that have travelled at
//! most H hops to its other neighbours. A dynamic geometric graph
//! rebuilds its out-neighbours from the current positions at every round
//! and, like relaying, grows each agent's held origins from first accepted
//! entries.

use super::neighbours::CellGrid;
use super::peers::{Peers, Sends};
use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::input::InputError;
use crate::input::Check;
use crate::network::fusion::Table;
use super::NetworkModel;
use crate::network::{Msg, Net, NodeId};
use crate::rng::{Purpose, Stream, stream};
use crate::time::Time;
use rand::RngExt;
use serde::{Deserialize, Serialize};
use crate::metric::metric_group;

/// Which graph (the `graph` field of a network model).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum GraphSpec {
    /// Agent i talks to i − 1 and i + 1 (mod N).
    Ring,
    /// Each agent's K nearest others by initial position (ties to the
    /// lower index), symmetrised: an edge when either is among the other's
    /// K nearest.
    KNearest {
        /// K ≥ 1.
        #[schemars(range(min = 1))]
        k: usize,
    },
    /// An edge when two agents' initial distance is at most `range`.
    Geometric {
        /// The range r > 0 (length units).
        #[schemars(extend("exclusiveMinimum" = 0))]
        range: f64,
        /// Re-evaluate from the current positions at every round (fleets
        /// up to [`MAX_DYNAMIC_AGENTS`]).
        #[serde(default)]
        dynamic: bool,
        /// A dynamic graph's edges at t0 (filled at validation from the
        /// initial positions; not part of the file format).
        #[serde(skip)]
        #[schemars(skip)]
        initial: Vec<[usize; 2]>,
    },
    /// An Erdős–Rényi graph G(N, p), drawn per run from the run's `graph`
    /// stream: one uniform per pair (i < j) in lexicographic order, an
    /// undirected edge when it is below p.
    ErdosRenyi {
        /// Edge probability p ∈ [0, 1].
        #[schemars(range(min = 0, max = 1))]
        p: f64,
    },
    /// An explicit edge list.
    Edges {
        /// Pairs [i, j] of agent indices, i ≠ j.
        edges: Vec<[usize; 2]>,
        /// One-way edges i → j (default: both ways).
        #[serde(default)]
        directed: bool,
    },
}

/// Most undirected edges a position-dependent graph may have (its edge
/// list is built at validation; each edge costs two table entries).
pub const MAX_EDGES: usize = 20_000_000;

/// Largest fleet for Erdős–Rényi graphs (N(N − 1)/2 draws every run).
pub const MAX_RANDOM_AGENTS: usize = 10_000;

/// Largest fleet for dynamic geometric graphs (a link state per ordered
/// pair, as all-to-all).
pub const MAX_DYNAMIC_AGENTS: usize = 2_000;

impl GraphSpec {
    /// Whether the graph depends on the agents' positions (see
    /// [`GraphSpec::resolve`]).
    pub fn needs_positions(&self) -> bool {
        matches!(self, GraphSpec::KNearest { .. } | GraphSpec::Geometric { .. })
    }

    /// The graph as an explicit undirected edge list when it depends on
    /// positions (`positions[i]`: agent i's initial position, D axes);
    /// other kinds unchanged.
    pub fn resolve(&self, positions: &[Vec<f64>]) -> Result<GraphSpec, String> {
        let n = positions.len();
        let mut edges = Vec::new();
        let too_many = |edges: usize| {
            format!("the graph has more than {MAX_EDGES} edges ({edges} so far): choose a smaller k or range")
        };
        match self {
            GraphSpec::KNearest { k } => {
                if n.saturating_mul(*k) > 2 * MAX_EDGES {
                    return Err(too_many(n.saturating_mul(*k) / 2));
                }
                // About k points a cell: the search visits a few dozen cells.
                let grid = CellGrid::with_occupancy(positions, *k as f64);
                let (mut cand, mut near) = (Vec::new(), Vec::new());
                for i in 0..n {
                    grid.nearest(i, *k, &mut cand, &mut near);
                    edges.extend(near.iter().map(|&j| [i.min(j), i.max(j)]));
                }
            }
            GraphSpec::Geometric { range, dynamic: true, .. } => {
                let grid = CellGrid::new(positions, *range);
                let mut initial = Vec::new();
                for i in 0..n {
                    grid.within(i, *range, |j| {
                        if j > i {
                            initial.push([i, j]);
                        }
                    });
                }
                initial.sort_unstable();
                return Ok(GraphSpec::Geometric {
                    range: *range,
                    dynamic: true,
                    initial,
                });
            }
            GraphSpec::Geometric { range, .. } => {
                let grid = CellGrid::new(positions, *range);
                for i in 0..n {
                    grid.within(i, *range, |j| {
                        if j > i {
                            edges.push([i, j]);
                        }
                    });
                    if edges.len() > MAX_EDGES {
                        return Err(too_many(edges.len()));
                    }
                }
            }
            other => return Ok(other.clone()),
        }
        edges.sort_unstable();
        edges.dedup();
        Ok(GraphSpec::Edges {
            edges,
            directed: false,
        })
    }

    /// The most entries an agent of a fleet of `n` holds: itself and its
    /// in-neighbours (n for a random or dynamic graph, which may become
    /// complete).
    pub fn max_held(&self, n: usize) -> usize {
        if matches!(self, GraphSpec::ErdosRenyi { .. } | GraphSpec::Geometric { dynamic: true, .. }) {
            return n;
        }
        let mut held = vec![1usize; n];
        for (_, j) in self.arcs(n) {
            held[j] += 1;
        }
        held.into_iter().max().unwrap_or(1)
    }

    /// Connected components at t0 of a graph fixed before the run, edges
    /// taken both ways: what the `graph_components` metric reports, known
    /// at validation (k-nearest and geometric graphs are resolved into
    /// edges there; `None` for Erdős–Rényi, drawn per run, and for an
    /// unresolved k-nearest spec).
    pub fn components_at_t0(&self, n: usize) -> Option<u64> {
        let pairs = |edges: &[[usize; 2]]| {
            let arcs: Vec<(usize, usize)> = edges.iter().map(|&[i, j]| (i, j)).collect();
            components(n, &arcs)
        };
        match self {
            GraphSpec::ErdosRenyi { .. } | GraphSpec::KNearest { .. } => None,
            GraphSpec::Ring => Some(u64::from(n > 0)),
            GraphSpec::Edges { edges, .. } => Some(pairs(edges)),
            GraphSpec::Geometric {
                initial,
                dynamic: true,
                ..
            } => Some(pairs(initial)),
            GraphSpec::Geometric { .. } => None,
        }
    }

    /// Directed edges (sender, receiver), sorted and without duplicates.
    fn arcs(&self, n: usize) -> Vec<(usize, usize)> {
        let mut arcs = Vec::new();
        match self {
            GraphSpec::Ring => {
                for i in 0..n {
                    for j in [(i + n - 1) % n, (i + 1) % n] {
                        if j != i {
                            arcs.push((i, j));
                        }
                    }
                }
            }
            GraphSpec::Edges { edges, directed } => {
                for &[i, j] in edges {
                    arcs.push((i, j));
                    if !directed {
                        arcs.push((j, i));
                    }
                }
            }
            GraphSpec::Geometric { initial, .. } => {
                for &[i, j] in initial {
                    arcs.extend([(i, j), (j, i)]);
                }
            }
            // Resolved into edges at validation; drawn per run.
            GraphSpec::KNearest { .. } | GraphSpec::ErdosRenyi { .. } => {}
        }
        arcs.sort_unstable();
        arcs.dedup();
        arcs
    }
}

/// Graph topology state.
#[derive(Clone, Debug)]
pub struct Graph {
    spec: GraphSpec,
    /// Out-neighbours of i: `out[out_off[i]..out_off[i + 1]]`, ascending.
    out_off: Vec<usize>,
    out: Vec<usize>,
    /// Agents whose entries i holds (itself and its in-neighbours),
    /// ascending: `held[held_off[i]..held_off[i + 1]]`.
    held_off: Vec<usize>,
    held: Vec<usize>,
    peers: Peers,
    n: usize,
    /// Connected components at t0.
    components: u64,
    /// Multi-hop relaying or a dynamic graph (protocol.md "Topologies"): held origins that
    /// grow during a run.
    relay: Option<Relay>,
    /// A dynamic geometric graph's range: edges from the current positions
    /// at every round.
    dynamic: Option<f64>,
    /// Scratch: positions at the current round (dynamic graphs).
    positions: Vec<Vec<f64>>,
    /// `relay` is configured with hops 0 on a static graph: nothing is
    /// forwarded, and `max_hops` is 1 once an entry is accepted (every
    /// entry has travelled one hop).
    one_hop: bool,
}

/// Relaying (or dynamic-graph) state: each agent's held origins grow as
/// entries from new origins are first accepted, each with the (origin
/// round, origin send time) of the newest entry accepted for it.
#[derive(Clone, Debug, Default)]
struct Relay {
    /// Forward entries that have travelled at most this many hops.
    hops: u8,
    /// Per agent, the origins whose entries it holds, ascending.
    held: Vec<Vec<usize>>,
    /// Per agent, parallel to `held`: the newest entry's (round, send time).
    newest: Vec<Vec<(u32, f64)>>,
}

/// The origins agent `r` holds: the relaying lists when relaying, else the
/// static compressed rows.
#[inline]
fn held_of<'a>(relay: &'a Option<Relay>, held: &'a [usize], off: &'a [usize], r: usize) -> &'a [usize] {
    match relay {
        Some(rel) => &rel.held[r],
        None => &held[off[r]..off[r + 1]],
    }
}

/// Draws G(n, p) from `rng`: one uniform per pair (i < j) in
/// lexicographic order; both arcs of each edge, sorted.
fn erdos_renyi(n: usize, p: f64, rng: &mut Stream) -> Vec<(usize, usize)> {
    let mut arcs = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            if rng.random::<f64>() < p {
                arcs.push((i, j));
                arcs.push((j, i));
            }
        }
    }
    arcs.sort_unstable();
    arcs
}

/// Connected components of the graph on `n` nodes with arcs `arcs`, each
/// taken both ways (union–find).
fn components(n: usize, arcs: &[(usize, usize)]) -> u64 {
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut count = n as u64;
    for &(a, b) in arcs {
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
            count -= 1;
        }
    }
    count
}

impl Graph {
    fn build(&mut self, n: usize, arcs: Vec<(usize, usize)>) {
        self.n = n;
        self.components = components(n, &arcs);
        self.out_off.clear();
        self.out.clear();
        self.out_off.push(0);
        let mut held: Vec<Vec<usize>> = (0..n).map(|i| vec![i]).collect();
        let mut a = 0;
        for i in 0..n {
            while a < arcs.len() && arcs[a].0 == i {
                let j = arcs[a].1;
                self.out.push(j);
                held[j].push(i);
                a += 1;
            }
            self.out_off.push(self.out.len());
        }
        self.held_off.clear();
        self.held.clear();
        self.held_off.push(0);
        for mut h in held {
            h.sort_unstable();
            self.held.extend(h);
            self.held_off.push(self.held.len());
        }
    }

    fn held_by(&self, r: usize) -> &[usize] {
        held_of(&self.relay, &self.held, &self.held_off, r)
    }

    /// A dynamic graph's out-neighbours from the agents' positions at `t`:
    /// every other agent within `range` (the held entries stay).
    fn rewire<F: Fleet>(&mut self, range: f64, t: Time, fleet: &F) {
        let n = self.n;
        self.positions.resize_with(n, Vec::new);
        for (i, p) in self.positions.iter_mut().enumerate() {
            p.clear();
            p.extend_from_slice(&fleet.position(i, t));
        }
        let grid = CellGrid::new(&self.positions, range);
        self.out.clear();
        self.out_off.clear();
        self.out_off.push(0);
        for i in 0..n {
            let from = self.out.len();
            grid.within(i, range, |j| self.out.push(j));
            self.out[from..].sort_unstable();
            self.out_off.push(self.out.len());
        }
    }

    /// A relaying receiver `r` (listening) gets `msg`: entries about itself
    /// and entries not newer than the one held are ignored; a newer one is
    /// entered (its origin first held from now on), fused and applied, and
    /// forwarded to every out-neighbour but its sender while it has
    /// travelled at most H hops.
    fn relay_deliver<F: Fleet>(&mut self, r: usize, origin: usize, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let Some(rel) = self.relay.as_mut() else {
            return;
        };
        if origin == r || !fleet.listening(r, msg.time) {
            return;
        }
        let stamp = (msg.round, msg.sent_at.0);
        let (held, newest) = (&mut rel.held[r], &mut rel.newest[r]);
        let slot = match held.binary_search(&origin) {
            Ok(slot) => {
                if stamp <= newest[slot] {
                    return;
                }
                newest[slot] = stamp;
                slot
            }
            Err(slot) => {
                held.insert(slot, origin);
                newest.insert(slot, stamp);
                self.peers.inboxes[r].table.insert(slot, msg.value);
                slot
            }
        };
        let c = net.counters();
        c.max_hops = c.max_hops.max(u64::from(msg.hops));
        let table = &mut self.peers.inboxes[r].table;
        table.set_floor(slot, msg.earliest);
        let fused = table.set(slot, msg.value);
        fleet.propose(r, fused, msg.time);
        if msg.hops > rel.hops || !fleet.listening(r, msg.time) {
            return;
        }
        let from = msg.sender.agent();
        let out = crate::network::Out {
            value: msg.value,
            rho: msg.rho,
            timeout: net.h_max(),
            keep_late: false,
            observe: false,
            earliest: msg.earliest,
            link_loss: 0.0,
        };
        for e in self.out_off[r]..self.out_off[r + 1] {
            let j = self.out[e];
            if Some(j) == from {
                continue;
            }
            let mut out = out;
            out.link_loss = self.peers.link_loss(fleet, r, j, msg.time);
            let link = if self.dynamic.is_some() { r * self.n + j } else { e };
            net.relay(msg, r, NodeId::of_agent(j as u32), link, out);
        }
    }

    /// The slot of agent `j`'s entry in receiver `r`'s table.
    fn slot(&self, r: usize, j: usize) -> Option<usize> {
        let held = self.held_by(r);
        // An agent holding every origin holds j at slot j (dense graphs:
        // no search through a long list per message).
        if held.len() == self.n {
            return (j < self.n).then_some(j);
        }
        held.binary_search(&j).ok()
    }

    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.peers.inboxes[r].table
    }
}

impl Topology for Graph {
    const PER_LINK_DELAYS: bool = true;

    fn sends_on_delivery(&self) -> bool {
        self.relay.is_some()
    }

    fn has_unit(&self) -> bool {
        false
    }

    fn validate(model: &NetworkModel, c: &Check, agents: usize) -> Result<(), InputError> {
        reject_foreign_settings(model, c)?;
        match &model.graph {
            None => Err(c.err(
                "network.graph",
                "missing: topology \"graph\" needs a graph, e.g. {\"kind\": \"ring\"}",
            )),
            Some(GraphSpec::Ring) => Ok(()),
            Some(GraphSpec::KNearest { k }) => {
                if *k == 0 {
                    return Err(c.err("network.graph.k", "expected k ≥ 1"));
                }
                if *k >= agents {
                    return Err(c.err(
                        "network.graph.k",
                        format!(
                            "expected k < N = {agents} (an agent has N − 1 = {} others; k = N − 1 links every pair)",
                            agents.saturating_sub(1)
                        ),
                    ));
                }
                Ok(())
            }
            Some(GraphSpec::Geometric { range, dynamic, .. }) => {
                c.positive("network.graph.range", *range)?;
                if *dynamic && agents > MAX_DYNAMIC_AGENTS {
                    return Err(c.err(
                        "network.graph.dynamic",
                        format!("a dynamic graph keeps a link state per ordered pair: at most {MAX_DYNAMIC_AGENTS} agents (this fleet has {agents})"),
                    ));
                }
                Ok(())
            }
            Some(GraphSpec::ErdosRenyi { p }) => {
                c.prob("network.graph.p", *p)?;
                if agents > MAX_RANDOM_AGENTS {
                    return Err(c.err(
                        "network.graph",
                        format!("an Erdős–Rényi graph draws every pair each run: at most {MAX_RANDOM_AGENTS} agents (this fleet has {agents})"),
                    ));
                }
                Ok(())
            }
            Some(GraphSpec::Edges { edges, .. }) => {
                for (k, &[i, j]) in edges.iter().enumerate() {
                    let path = format!("network.graph.edges.{k}");
                    if i >= agents || j >= agents {
                        return Err(c.err(
                            &path,
                            format!("agent index out of range (the fleet has {agents} agents)"),
                        ));
                    }
                    if i == j {
                        return Err(c.err(&path, "an edge joins two different agents"));
                    }
                }
                Ok(())
            }
        }
    }

    fn new(model: &NetworkModel, setup: &Setup) -> Self {
        let relay_hops = model.relay.map_or(0, |r| r.hops);
        let dynamic = match &model.graph {
            Some(GraphSpec::Geometric { range, dynamic: true, .. }) => Some(*range),
            _ => None,
        };
        Graph {
            spec: model.graph.clone().unwrap_or(GraphSpec::Ring),
            out_off: Vec::new(),
            out: Vec::new(),
            held_off: Vec::new(),
            held: Vec::new(),
            peers: Peers::new(setup, model.link),
            n: usize::MAX,
            components: 0,
            relay: (relay_hops > 0 || dynamic.is_some()).then(|| Relay {
                hops: relay_hops,
                ..Relay::default()
            }),
            dynamic,
            positions: Vec::new(),
            one_hop: model.relay.is_some() && relay_hops == 0 && dynamic.is_none(),
        }
    }

    fn links(&self, n: usize) -> usize {
        // A dynamic graph's edges change: one link per ordered pair.
        if self.dynamic.is_some() { n * n } else { self.out.len() }
    }

    fn components(&self) -> Option<u64> {
        Some(self.components)
    }

    fn draw(&mut self, n: usize, seed: u64, run: u64) {
        if let GraphSpec::ErdosRenyi { p } = self.spec {
            let arcs = erdos_renyi(n, p, &mut stream(seed, run, Purpose::Graph, 0));
            self.build(n, arcs);
        }
    }

    fn reset(&mut self, n: usize, tf0: f64) {
        if self.n != n {
            let arcs = match self.spec {
                // Without a draw (a replay): no edges.
                GraphSpec::ErdosRenyi { .. } => Vec::new(),
                _ => self.spec.arcs(n),
            };
            self.build(n, arcs);
        }
        let off = &self.held_off;
        if let Some(rel) = self.relay.as_mut() {
            // Each run starts from the graph's own neighbourhoods.
            rel.held.resize_with(n, Vec::new);
            rel.newest.resize_with(n, Vec::new);
            for r in 0..n {
                rel.held[r].clear();
                rel.held[r].extend_from_slice(&self.held[off[r]..off[r + 1]]);
                rel.newest[r].clear();
                rel.newest[r].resize(off[r + 1] - off[r], (0, f64::NEG_INFINITY));
            }
        }
        self.peers.reset(n, tf0, |r| off[r + 1] - off[r]);
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        if let Some(range) = self.dynamic {
            self.rewire(range, t, fleet);
        }
        let n = self.n;
        let dynamic = self.dynamic.is_some();
        let (out, out_off) = (&self.out, &self.out_off);
        let (held, held_off, relay) = (&self.held, &self.held_off, &self.relay);
        // Every agent holds its own entry.
        let own = |i: usize| held_of(relay, held, held_off, i).binary_search(&i).unwrap_or(0);
        let send = |i: usize, mut o: crate::network::Out, sends: &Sends, net: &mut Net| {
            for (e, &j) in out.iter().enumerate().take(out_off[i + 1]).skip(out_off[i]) {
                sends.to(i, j, &mut o);
                let link = if dynamic { i * n + j } else { e };
                net.send(t, k, i, NodeId::of_agent(j as u32), link, o);
            }
        };
        self.peers.round(k, t, fleet, net, own, send);
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) else {
            return;
        };
        if self.relay.is_some() {
            return self.relay_deliver(r, from, msg, fleet, net);
        }
        let slot = self.slot(r, from);
        if self.peers.deliver(r, slot, msg, fleet, net) && self.one_hop {
            net.counters().max_hops = 1;
        }
    }

    #[inline]
    fn prefetch(&self, msg: &Msg) {
        if self.relay.is_none()
            && let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent())
            && let Some(slot) = self.slot(r, from)
        {
            self.peers.prefetch(r, slot);
        }
    }

    fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, _net: &mut Net) {
        let r = id as usize;
        if r >= self.n {
            return;
        }
        let held = held_of(&self.relay, &self.held, &self.held_off, r);
        self.peers.timer(r, t, fleet, |s| held[s]);
    }
}

metric_group! {
    /// The communication graph.
    pub struct GraphMetrics {
        /// Connected components of the communication graph at t0, edges taken
        /// both ways (graph topology, protocol.md "Topologies").
        graph_components: Option<u64> = "—",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::network::fusion::{Fallback, Rule};

    #[test]
    fn a_ring_holds_itself_and_its_two_neighbours() {
        let mut g = Graph::new(
            &NetworkModel {
                graph: Some(GraphSpec::Ring),
                ..NetworkModel::default()
            },
            &Setup::thesis(Rule::Min, Fallback::LastReceived, 1.0),
        );
        g.reset(5, 20.0);
        assert_eq!(g.held_by(0), &[0, 1, 4]);
        assert_eq!(g.held_by(2), &[1, 2, 3]);
        assert_eq!(g.links(5), 10);
        g.reset(2, 20.0);
        assert_eq!(g.held_by(0), &[0, 1]);
        g.reset(1, 20.0);
        assert_eq!(g.held_by(0), &[0]);
    }

    #[test]
    fn directed_edges_reach_only_their_heads() {
        let spec = GraphSpec::Edges {
            edges: vec![[0, 1], [2, 1]],
            directed: true,
        };
        assert_eq!(spec.arcs(3), vec![(0, 1), (2, 1)]);
        let undirected = GraphSpec::Edges {
            edges: vec![[0, 1], [1, 0]],
            directed: false,
        };
        assert_eq!(undirected.arcs(2), vec![(0, 1), (1, 0)]);
    }

    /// G(n, p) takes one uniform per pair (i < j) in lexicographic order
    /// from the run's `graph` stream; its edge count is binomial.
    #[test]
    fn erdos_renyi_draws_each_pair_once_in_order() {
        let mut rng = stream(3, 8, Purpose::Graph, 0);
        let arcs = erdos_renyi(200, 0.1, &mut rng);
        let mut again = stream(3, 8, Purpose::Graph, 0);
        let mut want = Vec::new();
        for i in 0..200 {
            for j in i + 1..200 {
                if again.random::<f64>() < 0.1 {
                    want.extend([(i, j), (j, i)]);
                }
            }
        }
        want.sort_unstable();
        assert_eq!(arcs, want);
        // 19 900 pairs: mean 1 990 edges, σ ≈ 42.
        let edges = arcs.len() / 2;
        assert!((edges as f64 - 1990.0).abs() < 5.0 * 42.3, "{edges}");
        assert_eq!(erdos_renyi(50, 0.0, &mut rng), Vec::new());
        assert_eq!(erdos_renyi(50, 1.0, &mut rng).len(), 50 * 49);
    }

    #[test]
    fn components_count_edges_both_ways() {
        assert_eq!(components(5, &[(0, 1), (3, 2)]), 3);
        assert_eq!(components(4, &[(0, 1), (1, 2), (3, 2)]), 1);
        assert_eq!(components(3, &[]), 3);
        let ring = GraphSpec::Ring.arcs(7);
        assert_eq!(components(7, &ring), 1);
        // The validation-time count agrees with the run's.
        let spec = GraphSpec::Edges {
            edges: vec![[0, 1], [3, 2]],
            directed: true,
        };
        assert_eq!(spec.components_at_t0(5), Some(3));
        assert_eq!(spec.components_at_t0(5), Some(components(5, &spec.arcs(5))));
        assert_eq!(GraphSpec::Ring.components_at_t0(4), Some(1));
    }

    mod relaying {
        use super::*;
        use crate::topology::RelayCfg;
        use crate::network::delay::DelayModel;
        use crate::protocol::NetState;
        use crate::topology::peers::tests::Fake;

        const ETAS: [f64; 8] = [20.0, 19.0, 22.0, 18.5, 21.0, 23.0, 19.5, 20.5];

        /// A ring of 8 relaying `hops` hops, one round at t = 4 under
        /// `delay` with timeout `h_max`, every message delivered by hand
        /// in arrival order until none is left (forwards included).
        fn ring_round(hops: u8, delay: &str, h_max: f64) -> (Graph, Fake, crate::network::Counters) {
            ring_rounds(hops, delay, h_max, &[ETAS], |_, _, _| {})
        }

        /// [`ring_round`] over one round per ETA set (round k at 4k),
        /// calling `check(k, graph, fleet)` after each round resolved.
        fn ring_rounds(
            hops: u8,
            delay: &str,
            h_max: f64,
            etas: &[[f64; 8]],
            mut check: impl FnMut(usize, &Graph, &Fake),
        ) -> (Graph, Fake, crate::network::Counters) {
            let model = NetworkModel {
                graph: Some(GraphSpec::Ring),
                relay: Some(RelayCfg { hops }),
                ..NetworkModel::default()
            };
            let mut g = Graph::new(&model, &Setup::thesis(Rule::Min, Fallback::LastReceived, h_max));
            g.reset(8, 30.0);
            let mut fleet = Fake {
                frozen: vec![false; 8],
                ..Fake::default()
            };
            let mut state = NetState::new(&model.loss, &Default::default(), 0.0);
            state.reset(stream(1, 0, Purpose::Network, 0), 16, 8);
            let delay: DelayModel = serde_json::from_str(delay).unwrap();
            let mut net = state.net(&delay, h_max, Time(0.0));
            for (k, set) in etas.iter().enumerate() {
                fleet.etas = set.to_vec();
                g.round(k as u32 + 1, Time(4.0 * (k + 1) as f64), &mut fleet, &mut net);
                loop {
                    let mut batch = net.streams.take_outbox();
                    if batch.is_empty() {
                        break;
                    }
                    batch.sort_by_key(|m| m.time);
                    for m in batch {
                        g.deliver(&m, &mut fleet, &mut net);
                    }
                }
                check(k, &g, &fleet);
            }
            let c = *net.counters();
            (g, fleet, c)
        }

        /// In every round (here three, the minimum moving from agent to
        /// agent and rising), every agent of the ring relaying N/2 hops
        /// applies that round's fleet minimum, the all-to-all value.
        #[test]
        fn a_ring_relaying_half_way_fuses_the_fleet_in_every_round() {
            let mut second = ETAS;
            second.reverse();
            let third = second.map(|v| v + 2.0);
            let sets = [ETAS, second, third];
            ring_rounds(4, r#"{"model": "none"}"#, 1.0, &sets, |k, g, fleet| {
                let min = sets[k].iter().copied().fold(f64::INFINITY, f64::min);
                for r in 0..8 {
                    assert_eq!(g.table(r).entries(), &sets[k], "round {k} agent {r}");
                    let last = fleet.proposed.iter().rev().find(|p| p.0 == r).unwrap();
                    assert_eq!(last.1, min, "round {k} agent {r}");
                }
            });
        }

        /// With hops ≥ N/2 and no delay every agent ends the round holding
        /// every origin, in index order, and applies the fleet's min (the
        /// all-to-all value); with hops 1 each sees two hops each way.
        #[test]
        fn a_ring_relaying_half_way_reaches_everyone() {
            let (g, fleet, c) = ring_round(4, r#"{"model": "none"}"#, 1.0);
            for r in 0..8 {
                assert_eq!(g.held_by(r), &[0, 1, 2, 3, 4, 5, 6, 7]);
                assert_eq!(g.table(r).entries(), &ETAS, "agent {r}");
                let last = fleet.proposed.iter().rev().find(|p| p.0 == r).unwrap();
                assert_eq!(last.1, 18.5, "agent {r}");
            }
            assert!(c.relayed > 0 && c.sent == c.delivered + c.late + c.lost);
            assert_eq!(c.max_hops, 4);
            let (g, _, c) = ring_round(1, r#"{"model": "none"}"#, 1.0);
            assert_eq!(g.held_by(0), &[0, 1, 2, 6, 7]);
            assert_eq!(c.max_hops, 2);
        }

        /// The timeout applies to the entry's age: with 0.3 s per hop and
        /// h_max 0.5 every forward arrives 0.6 s after its origin sent it,
        /// late although each hop was fast.
        #[test]
        fn a_relayed_entry_older_than_h_max_is_late() {
            let (g, _, c) = ring_round(3, r#"{"model": "constant", "value": 0.3}"#, 0.5);
            assert_eq!(c.delivered, 16, "the direct messages");
            assert_eq!(c.late, c.relayed);
            assert!(c.relayed > 0);
            assert_eq!(c.max_hops, 1);
            assert_eq!(g.held_by(0), &[0, 1, 7]);
        }

        /// An entry is never replaced by an older one (by origin round,
        /// then origin send time), and entries about oneself are ignored.
        #[test]
        fn an_older_entry_never_replaces_a_newer_one() {
            let (mut g, mut fleet, _) = ring_round(2, r#"{"model": "none"}"#, 1.0);
            let state_model = NetworkModel::default();
            let mut state = NetState::new(&state_model.loss, &Default::default(), 0.0);
            state.reset(stream(1, 0, Purpose::Network, 0), 16, 8);
            let delay = DelayModel::default();
            let mut net = state.net(&delay, 1.0, Time(0.0));
            let msg = |origin: u32, round: u32, sent: f64, value: f64| Msg {
                time: Time(sent + 0.1),
                to: NodeId::of_agent(0),
                sender: NodeId::of_agent(1),
                origin: NodeId::of_agent(origin),
                round,
                sent_at: Time(sent),
                rho: 0.0,
                hops: 2,
                late: false,
                stamp: 0,
                value,
                earliest: f64::NEG_INFINITY,
                delay: 0.0,
            };
            // Agent 0 holds origin 2 from round 1 (sent at 4).
            let slot = g.slot(0, 2).unwrap();
            g.deliver(&msg(2, 2, 8.0, 17.0), &mut fleet, &mut net);
            assert_eq!(g.table(0).entries()[slot], 17.0, "newer round: entered");
            g.deliver(&msg(2, 1, 4.0, 16.0), &mut fleet, &mut net);
            g.deliver(&msg(2, 2, 8.0, 15.0), &mut fleet, &mut net);
            assert_eq!(g.table(0).entries()[slot], 17.0, "older or same: ignored");
            g.deliver(&msg(0, 9, 30.0, 1.0), &mut fleet, &mut net);
            assert_eq!(g.table(0).entries()[0], 20.0, "about itself: ignored");
        }
    }
}
