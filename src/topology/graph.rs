//! `graph` (SPEC §16): agents exchange ETAs with their neighbours in a
//! communication graph. Each agent holds one table entry of its own and one
//! per in-neighbour (initialised to tf0), in agent-index order, so mean and
//! median run over the entries it holds. Rounds, fusion, fallbacks and
//! timeouts are those of all-to-all, which a complete graph reproduces
//! exactly (same sends in the same order, so the same streams).
//!
//! Graph kinds here: `ring`, explicit `edges` (directed or not),
//! `erdos-renyi`, and the
//! static position-dependent kinds `k-nearest` and `geometric`, which
//! validation resolves into an edge list from the initial positions
//! ([`GraphSpec::resolve`], through a grid of cells: 100 000 agents take
//! a fraction of a second); `erdos-renyi` is drawn at the start of every
//! run from the run's `graph` stream. Per-agent state is O(degree):
//! adjacency in compressed rows, one table per agent. Relaying and dynamic
//! geometric graphs are not implemented yet and are refused at validation.

use super::neighbours::CellGrid;
use super::peers::{Peers, Sends};
use super::{Fleet, Setup, Topology, reject_foreign_settings};
use crate::experiment::InputError;
use crate::experiment::check::Check;
use crate::network::fusion::Table;
use crate::network::{Msg, Net, NetworkModel, NodeId};
use crate::rng::{Purpose, Stream, stream};
use crate::time::Time;
use rand::RngExt;
use serde::{Deserialize, Serialize};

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
        k: usize,
    },
    /// An edge when two agents' initial distance is at most `range`.
    Geometric {
        /// The range r > 0 (length units).
        range: f64,
        /// Re-evaluate from the current positions at every round (not
        /// implemented yet: refused).
        #[serde(default)]
        dynamic: bool,
    },
    /// An Erdős–Rényi graph G(N, p), drawn per run from the run's `graph`
    /// stream: one uniform per pair (i < j) in lexicographic order, an
    /// undirected edge when it is below p.
    ErdosRenyi {
        /// Edge probability p ∈ [0, 1].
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
    /// in-neighbours (n for a random graph, which may be complete).
    pub fn max_held(&self, n: usize) -> usize {
        if matches!(self, GraphSpec::ErdosRenyi { .. }) {
            return n;
        }
        let mut held = vec![1usize; n];
        for (_, j) in self.arcs(n) {
            held[j] += 1;
        }
        held.into_iter().max().unwrap_or(1)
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
            // Resolved into edges at validation; drawn per run.
            GraphSpec::KNearest { .. } | GraphSpec::Geometric { .. } | GraphSpec::ErdosRenyi { .. } => {}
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
        &self.held[self.held_off[r]..self.held_off[r + 1]]
    }

    /// The slot of agent `j`'s entry in receiver `r`'s table.
    fn slot(&self, r: usize, j: usize) -> Option<usize> {
        self.held_by(r).binary_search(&j).ok()
    }

    /// Receiver r's table (for tests and traces).
    pub fn table(&self, r: usize) -> &Table {
        &self.peers.inboxes[r].table
    }
}

impl Topology for Graph {
    const PER_LINK_DELAYS: bool = true;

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
                Ok(())
            }
            Some(GraphSpec::Geometric { range, dynamic }) => {
                c.positive("network.graph.range", *range)?;
                if *dynamic {
                    return Err(c.err(
                        "network.graph.dynamic",
                        "dynamic geometric graphs (edges from the current positions at every round) are not implemented yet; use a static one",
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
        Graph {
            spec: model.graph.clone().unwrap_or(GraphSpec::Ring),
            out_off: Vec::new(),
            out: Vec::new(),
            held_off: Vec::new(),
            held: Vec::new(),
            peers: Peers::new(setup, model.link),
            n: usize::MAX,
            components: 0,
        }
    }

    fn links(&self, _n: usize) -> usize {
        self.out.len()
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
        self.peers.reset(n, tf0, |r| off[r + 1] - off[r]);
    }

    fn round<F: Fleet>(&mut self, k: u32, t: Time, fleet: &mut F, net: &mut Net) {
        let (out, out_off) = (&self.out, &self.out_off);
        let (held, held_off) = (&self.held, &self.held_off);
        // Every agent holds its own entry.
        let own = |i: usize| {
            held[held_off[i]..held_off[i + 1]]
                .binary_search(&i)
                .unwrap_or(0)
        };
        let send = |i: usize, mut o: crate::network::Out, sends: &Sends, net: &mut Net| {
            for (e, &j) in out.iter().enumerate().take(out_off[i + 1]).skip(out_off[i]) {
                sends.to(i, j, &mut o);
                net.send(t, k, i, NodeId::of_agent(j as u32), e, o);
            }
        };
        self.peers.round(k, t, fleet, net, own, send);
    }

    fn deliver<F: Fleet>(&mut self, msg: &Msg, fleet: &mut F, net: &mut Net) {
        let (Some(r), Some(from)) = (msg.to.agent(), msg.origin.agent()) else {
            return;
        };
        let slot = self.slot(r, from);
        self.peers.deliver(r, slot, msg, fleet, net);
    }

    fn timer<F: Fleet>(&mut self, id: u32, t: Time, fleet: &mut F, _net: &mut Net) {
        let r = id as usize;
        if r >= self.n {
            return;
        }
        let held = &self.held[self.held_off[r]..self.held_off[r + 1]];
        self.peers.timer(r, t, fleet, |s| held[s]);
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
    }
}
