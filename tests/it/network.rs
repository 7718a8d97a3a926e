//! The network: delays, losses, timeouts, fusion, topologies, `fuse`.

use crate::common::*;
use rendezvous::protocol::fuse::{self, FuseInput};
use rendezvous::topology::AnyTopology;
use serde_json::json;

fn replay(doc: serde_json::Value) -> Vec<Vec<f64>> {
    let input: FuseInput = fuse::parse(&doc.to_string(), "test").unwrap();
    fuse::replay(&input)
        .rounds
        .into_iter()
        .map(|r| r.tf)
        .collect()
}

/// protocol.md "Fusion" replay check (thesis Tables 3.1, 3.3, 3.4): central unit, min,
/// previous-final-time, h_max = 1, tf0 = 20 → 20.0000, 16.0275, 16.0275.
#[test]
fn central_unit_replay_matches_thesis_tables_3_1_to_3_4() {
    let tf = replay(json!({
        "topology": "central-unit", "rule": "min", "fallback": "previous-final-time",
        "h_max": 1.0, "initial_tf": 20.0,
        "rounds": [
            {"eta": [19.9982, 14.0863, 20.0015], "delay": [1.7243, 2.3702, 1.4989]},
            {"eta": [16.0275, 19.9977, 37.8605], "delay": [0.0321, 1.0971, 0.6383]},
            {"eta": [16.0283, 16.0280, 16.0277], "delay": [0.2711, 0.4884, 1.4527]}
        ]
    }));
    let expect = [20.0, 16.0275, 16.0275];
    for (k, round) in tf.iter().enumerate() {
        for v in round {
            assert!(
                (v - expect[k]).abs() < 5e-5,
                "round {k}: {v} vs {}",
                expect[k]
            );
        }
    }
}

/// All-to-all with every delay ≤ h_max and min fusion: after each round
/// every agent holds the same t_f, the minimum of that round's ETAs (every
/// entry of every table was overwritten).
#[test]
fn all_to_all_timely_delivery_gives_every_agent_the_same_tf() {
    let mut s = 7u64;
    for n in [2usize, 3, 5, 9] {
        for fallback in ["last-received", "previous-final-time"] {
            let rounds: Vec<serde_json::Value> = (0..4)
                .map(|_| {
                    let eta: Vec<f64> = (0..n).map(|_| 10.0 + 10.0 * lcg(&mut s)).collect();
                    let delay: Vec<Vec<f64>> = (0..n)
                        .map(|_| (0..n).map(|_| lcg(&mut s)).collect())
                        .collect();
                    json!({"eta": eta, "delay": delay})
                })
                .collect();
            let tf = replay(json!({
                "topology": "all-to-all", "rule": "min", "fallback": fallback,
                "h_max": 1.0, "initial_tf": 20.0, "rounds": rounds
            }));
            for (k, round) in tf.iter().enumerate() {
                let etas: Vec<f64> = rounds[k]["eta"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect();
                let min = etas.iter().copied().fold(f64::INFINITY, f64::min);
                assert!(
                    round.iter().all(|v| *v == round[0]),
                    "n={n} {fallback} round {k}: {round:?}"
                );
                assert_eq!(round[0], min, "n={n} {fallback} round {k}");
            }
        }
    }
}

/// Every delay > h_max (or lost): nothing is delivered and each agent fuses
/// only its own estimates — its table holds its own latest ETA among the
/// initial values (last-received: its own entry is overwritten each round).
#[test]
fn all_late_messages_leave_each_agent_with_its_own_estimate() {
    let tf = replay(json!({
        "topology": "all-to-all", "rule": "min", "fallback": "last-received",
        "h_max": 0.5, "initial_tf": 20.0,
        "rounds": [
            {"eta": [18.0, 19.0, 21.0], "delay": [[0, 0.6, 0.7], [0.8, 0, 2.0], [0.51, 0.9, 0]]},
            {"eta": [17.0, 22.0, 19.5], "delay": [[0, null, 0.7], [0.8, 0, 2.0], [0.51, null, 0]]}
        ]
    }));
    assert_eq!(tf[0], vec![18.0, 19.0, 20.0]);
    assert_eq!(tf[1], vec![17.0, 20.0, 19.5]);
}

/// Loss = 1 in a full simulation: every message is sent and counted lost,
/// none delivered or late, and no t_f ever changes through the network.
#[test]
fn total_loss_delivers_nothing() {
    for file in [
        "experiments/thesis-3.1.2-all-to-all.json",
        "experiments/thesis-3.1.2-central.json",
    ] {
        let p = points(
            file,
            &[("network.loss", r#"{"model": "bernoulli", "p": 1}"#)],
        );
        for m in run(&p[0], 20) {
            let sent = m.get("messages_sent").unwrap();
            assert!(sent > 0.0);
            assert_eq!(m.get("messages_lost"), Some(sent), "{file}");
            assert_eq!(m.get("messages_delivered"), Some(0.0));
            assert_eq!(m.get("messages_late"), Some(0.0));
        }
        // Central unit: nothing arrives, so t_f never moves.
        if file.contains("central") {
            for m in run(&p[0], 20) {
                assert_eq!(m.get("tf_updates"), Some(0.0));
            }
        }
    }
}

/// sent = delivered + late + lost, and delays above h_max are late.
#[test]
fn message_accounting_adds_up() {
    let p = points(
        "experiments/thesis-3.1.2-all-to-all.json",
        &[("network.loss", r#"{"model": "bernoulli", "p": 0.2}"#)],
    );
    let mut late = 0.0;
    for m in run(&p[0], 50) {
        let parts = m.get("messages_delivered").unwrap()
            + m.get("messages_late").unwrap()
            + m.get("messages_lost").unwrap();
        assert_eq!(m.get("messages_sent"), Some(parts));
        late += m.get("messages_late").unwrap();
    }
    // |N(0, 0.9²)| > 1 has probability ≈ 0.27: late messages must occur.
    assert!(late > 0.0);
}

/// Central unit: on-arrival and deadline give the same fused value after
/// a round, but the decision happens at different instants.
#[test]
fn central_unit_decision_modes_agree_on_value_but_not_on_time() {
    let base = "experiments/thesis-3.1.2-central.json";
    let mut compared = 0;
    for run_index in 0..40 {
        let on = points(base, &[("network.decision", "\"on-arrival\"")]);
        let dl = points(base, &[("network.decision", "\"deadline\"")]);
        let (_, _, ron) = traced(&on[0], run_index);
        let (_, _, rdl) = traced(&dl[0], run_index);
        let (AnyTopology::CentralUnit(a), AnyTopology::CentralUnit(b)) =
            (ron.topology(), rdl.topology())
        else {
            panic!("central unit expected");
        };
        // Round 1 (t_1 = 4, h_max = 1): identical ETAs and draws in both modes.
        let in_round1 = |d: &&(f64, f64)| d.0 > 4.0 && d.0 <= 5.0;
        let a1: Vec<_> = a.decisions.iter().filter(in_round1).collect();
        let b1: Vec<_> = b.decisions.iter().filter(in_round1).collect();
        if let (Some(last_on), Some(dec)) = (a1.last(), b1.first()) {
            assert_eq!(b1.len(), 1, "deadline mode decides once per round");
            assert_eq!(last_on.1, dec.1, "run {run_index}: same fused value");
            assert!(
                dec.0 >= last_on.0,
                "the deadline decision is not earlier than the last arrival"
            );
            if a1.iter().any(|d| d.0 != dec.0) {
                compared += 1;
            }
        }
    }
    assert!(
        compared > 0,
        "some round must show different decision instants"
    );
}

/// A trace delay model read from a file next to the network model replays
/// the recorded delays: every message of round 1 late, of round 2 on time.
#[test]
fn trace_delays_from_a_file_drive_a_simulation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::create_dir_all(dir.join("models")).unwrap();
    // Central unit, 3 agents: round 1 all late (h_max = 1), round 2 timely, one lost.
    std::fs::write(
        dir.join("models/delays.json"),
        json!({"rounds": [[1.5, 2.0, 1.2], [0.1, null, 0.3]]}).to_string(),
    )
    .unwrap();
    std::fs::write(
        dir.join("models/net.json"),
        json!({"topology": "central-unit", "delay": {"model": "trace", "file": "delays.json"}, "h_max": 1.0}).to_string(),
    )
    .unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("experiments/thesis-3.1.2-central.json")).unwrap(),
    )
    .unwrap();
    for key in ["dynamics", "target", "disturbance"] {
        let rel = doc[key].as_str().unwrap().to_string();
        doc[key] = serde_json::from_str(
            &std::fs::read_to_string(root().join("experiments").join(rel)).unwrap(),
        )
        .unwrap();
    }
    doc["network"] = json!("models/net.json");
    let file = dir.join("e.json");
    std::fs::write(&file, doc.to_string()).unwrap();
    let d = rendezvous::experiment::Document::load(&file).unwrap();
    let p = d.points().unwrap();
    let (m, _, runner) = traced(&p[0], 0);
    let AnyTopology::CentralUnit(cu) = runner.topology() else {
        panic!()
    };
    // Round 1 at t = 4: nothing timely; round 2 at t = 8: arrivals at 8.1 and 8.3.
    assert!(cu.decisions.iter().all(|d| d.0 > 8.0));
    assert!(cu.decisions.iter().any(|d| (d.0 - 8.1).abs() < 1e-12));
    assert!(m.get("messages_late").unwrap() >= 3.0);
    assert!(m.get("messages_lost").unwrap() >= 1.0);
}

/// Replayed through `fuse`, on-arrival and deadline decisions leave every
/// agent with the same t_f after every round (only the instants differ).
#[test]
fn central_unit_decision_modes_agree_after_every_replayed_round() {
    let mut s = 11u64;
    for fallback in ["last-received", "previous-final-time"] {
        let rounds: Vec<serde_json::Value> = (0..6)
            .map(|_| {
                let eta: Vec<f64> = (0..5).map(|_| 10.0 + 10.0 * lcg(&mut s)).collect();
                let delay: Vec<serde_json::Value> = (0..5)
                    .map(|_| {
                        let u = lcg(&mut s);
                        if u < 0.1 {
                            serde_json::Value::Null
                        } else {
                            json!(1.6 * u)
                        }
                    })
                    .collect();
                json!({"eta": eta, "delay": delay})
            })
            .collect();
        let run = |decision: &str| {
            replay(
                json!({"topology": "central-unit", "rule": "min", "fallback": fallback, "decision": decision,
                          "h_max": 1.0, "initial_tf": 20.0, "rounds": rounds}),
            )
        };
        assert_eq!(run("on-arrival"), run("deadline"), "{fallback}");
    }
}

/// A complete graph (no relaying) is the all-to-all topology: the same
/// sends in the same order draw the same streams, so every metric of every
/// run is equal, with delays, losses (bursty too) and every fusion rule.
#[test]
fn a_complete_graph_reproduces_all_to_all_exactly() {
    let edges: Vec<[usize; 2]> = (0..3)
        .flat_map(|i| (i + 1..3).map(move |j| [i, j]))
        .collect();
    let graph = format!(r#"{{"kind": "edges", "edges": {}}}"#, json!(edges));
    for (rule, fallback, loss) in [
        (
            "min",
            "last-received",
            r#"{"model": "bernoulli", "p": 0.1}"#,
        ),
        (
            "median",
            "previous-final-time",
            r#"{"model": "bernoulli", "p": 0}"#,
        ),
        (
            "mean",
            "last-received",
            r#"{"model": "gilbert-elliott", "p_good_bad": 0.2, "p_bad_good": 0.3, "loss_bad": 0.8}"#,
        ),
    ] {
        let rule = format!("\"{rule}\"");
        let fallback = format!("\"{fallback}\"");
        let common = [
            ("protocol.fusion.rule", rule.as_str()),
            ("protocol.fusion.fallback", fallback.as_str()),
            ("network.loss", loss),
        ];
        let a2a = points("experiments/thesis-3.1.2-all-to-all.json", &common);
        let mut with_graph = common.to_vec();
        with_graph.push(("network.topology", "\"graph\""));
        with_graph.push(("network.graph", &graph));
        let g = points("experiments/thesis-3.1.2-all-to-all.json", &with_graph);
        let (ra, rg) = (run(&a2a[0], 60), crate::common::connected(run(&g[0], 60)));
        assert_eq!(ra, rg, "{rule} {fallback} {loss}");
        assert!(
            ra.iter()
                .any(|m| m.messages.messages_late > 0 && m.agents.tf_updates > 0)
        );
    }
}

/// On a ring each agent hears only its two neighbours: with zero delay and
/// min fusion, an agent's t_f after its own turn in round 2 is the minimum
/// of its round-2 ETA and its two neighbours' round-1 ETAs (last-received
/// entries), where all-to-all takes every agent's round-1 ETA.
#[test]
fn a_ring_agent_fuses_only_its_neighbours() {
    let rounds = |topology: &str| {
        let mut patches = vec![
            ("network.delay", r#"{"model": "none"}"#),
            ("protocol.estimator", "\"held-input\""),
            (
                "disturbance",
                r#"{"model": "sporadic-multiplicative", "probability": 1, "sigma": 0.05}"#,
            ),
            ("network.topology", topology),
        ];
        if topology.contains("graph") {
            patches.push(("network.graph", r#"{"kind": "ring"}"#));
        }
        let p = points("experiments/scale-all-to-all-10.json", &patches);
        traced(&p[0], 0).1.rounds
    };
    for (topology, ring) in [("\"graph\"", true), ("\"all-to-all\"", false)] {
        let log = rounds(topology);
        let eta = |k: u32, i: usize| {
            log.iter()
                .find(|r| r.round == k && r.agent == i)
                .and_then(|r| r.eta)
                .unwrap()
        };
        let n = 10;
        for r in log.iter().filter(|r| r.round == 2) {
            let i = r.agent;
            let heard: Vec<usize> = if ring {
                vec![(i + 1) % n, (i + n - 1) % n]
            } else {
                (0..n).filter(|j| *j != i).collect()
            };
            let expect = heard.iter().map(|j| eta(1, *j)).fold(eta(2, i), f64::min);
            assert_eq!(r.tf, expect, "{topology} agent {i}");
        }
    }
}

/// protocol.md "Fusion" (issue 11 item 1): with delayed downlinks an older
/// decision can land after a newer one; agents ignore it (counted in
/// downlinks_stale), so each agent adopts the unit's decisions in the order
/// they were made, and on-arrival keeps the success rate of the deadline
/// mode (before: 0.58 vs 0.92 at downlink mean 0.1, 1000 runs).
#[test]
fn stale_downlinks_never_undo_a_newer_decision() {
    let file = "experiments/central-downlink-delay.json";
    let at = |m: &'static str, decision: &'static str| {
        points(
            file,
            &[
                ("network.downlink_delay", m),
                ("network.decision", decision),
            ],
        )
        .remove(0)
    };
    let slow = r#"{"model": "exponential", "mean": 0.3}"#;
    let fast = r#"{"model": "exponential", "mean": 0.1}"#;
    let on = at(slow, "\"on-arrival\"");
    let mut stale = 0.0;
    for run_index in 0..40 {
        let (m, rec, runner) = traced(&on, run_index);
        stale += m.get("downlinks_stale").unwrap();
        let AnyTopology::CentralUnit(cu) = runner.topology() else {
            panic!("central unit expected")
        };
        for agent in 0..on.scenario.agents() {
            let mut last: Option<usize> = None;
            for c in rec
                .changes
                .iter()
                .filter(|c| c.agent == agent && !c.clamped)
            {
                let from = last.map_or(0, |j| j + 1);
                let j = cu.decisions[from..]
                    .iter()
                    .position(|d| d.1 == c.new)
                    .map(|j| j + from);
                assert!(
                    j.is_some(),
                    "run {run_index} agent {agent}: t_f {} at {} is not a decision newer than #{last:?}",
                    c.new,
                    c.t
                );
                last = j;
            }
        }
    }
    assert!(stale > 0.0, "no downlink overtaken in 40 runs");
    // The success rates of the two decision modes stay close.
    let rate = |p: &rendezvous::experiment::Point| {
        run(p, 1000).iter().filter(|m| m.success).count() as f64 / 1000.0
    };
    for dl in [fast, slow] {
        let a = rate(&at(dl, "\"on-arrival\""));
        let b = rate(&at(dl, "\"deadline\""));
        assert!(
            (a - b).abs() < 0.06,
            "downlink {dl}: on-arrival {a}, deadline {b}"
        );
    }
}

/// Downlink loss: every lost downlink is counted, and a unit whose
/// downlinks are all lost leaves each agent on tf0 (no decision applied).
#[test]
fn lost_downlinks_are_counted_and_never_applied() {
    let p = points(
        "experiments/central-downlink-delay.json",
        &[("network.downlink_loss", r#"{"model": "bernoulli", "p": 1}"#)],
    );
    for run_index in 0..20 {
        let (m, rec, runner) = traced(&p[0], run_index);
        let AnyTopology::CentralUnit(cu) = runner.topology() else {
            panic!()
        };
        assert!(rec.changes.is_empty(), "run {run_index}: {:?}", rec.changes);
        assert_eq!(m.get("downlinks_stale"), Some(0.0));
        let lost = m.get("downlinks_lost").unwrap();
        assert!(lost >= cu.decisions.len() as f64, "run {run_index}");
    }
    // Off by default: undefined, not 0 (metrics.md).
    let plain = points("experiments/central-downlink-delay.json", &[]);
    assert_eq!(run(&plain[0], 1)[0].get("downlinks_lost"), None);
    let a2a = points("experiments/thesis-3.1.1.json", &[]);
    assert_eq!(run(&a2a[0], 1)[0].get("downlinks_stale"), None);
}

/// `shifted-exponential` (the delay seam's demo model): h = offset + Exp,
/// so an offset beyond h_max makes every uplink late and a negligible one
/// makes none late.
#[test]
fn shifted_exponential_delays_are_at_least_their_offset() {
    let with = |offset: f64, mean: f64| {
        points(
            "experiments/thesis-3.1.2-central.json",
            &[(
                "network.delay",
                &format!(
                    r#"{{"model": "shifted-exponential", "offset": {offset}, "mean": {mean}}}"#
                ),
            )],
        )
        .remove(0)
    };
    for m in run(&with(1.05, 0.5), 20) {
        let sent = m.get("messages_sent").unwrap();
        assert!(sent > 0.0);
        assert_eq!(m.get("messages_late"), Some(sent));
    }
    for m in run(&with(0.0, 1e-6), 20) {
        assert_eq!(m.get("messages_late"), Some(0.0));
    }
}

/// The position-dependent graph kinds (protocol.md "Topologies", static): k-nearest with
/// k ≥ N − 1 and a geometric graph whose range covers the fleet are the
/// complete graph, so they reproduce all-to-all exactly; a geometric range
/// below every distance leaves each agent alone (every message a no-op:
/// none is sent), and k-nearest edges are each agent's k nearest,
/// symmetrised.
#[test]
fn k_nearest_and_geometric_graphs_are_built_from_initial_positions() {
    let a2a = points(
        "experiments/thesis-3.1.2-all-to-all.json",
        &[("network.loss", r#"{"model": "bernoulli", "p": 0.1}"#)],
    );
    let ra = run(&a2a[0], 40);
    for graph in [
        // k = N − 1 links every pair (k ≥ N is refused).
        r#"{"kind": "k-nearest", "k": 2}"#,
        r#"{"kind": "geometric", "range": 1000}"#,
    ] {
        let g = points(
            "experiments/thesis-3.1.2-all-to-all.json",
            &[
                ("network.loss", r#"{"model": "bernoulli", "p": 0.1}"#),
                ("network.topology", "\"graph\""),
                ("network.graph", graph),
            ],
        );
        assert_eq!(ra, crate::common::connected(run(&g[0], 40)), "{graph}");
    }
    let alone = points(
        "experiments/thesis-3.1.2-all-to-all.json",
        &[
            ("network.topology", "\"graph\""),
            ("network.graph", r#"{"kind": "geometric", "range": 0.5}"#),
        ],
    );
    assert!(
        run(&alone[0], 5)
            .iter()
            .all(|m| m.messages.messages_sent == 0)
    );
    // Six agents on a line at 0, 1, 3, 6, 10, 15: with k = 1 each links to
    // its nearest (ties to the lower index): 0–1, 1–0, 2–1, 3–2, 4–3, 5–4.
    let mut doc = relocatable("experiments/thesis-3.1.2-all-to-all.json");
    doc["agents"] = json!([0, 1, 3, 6, 10, 15].map(|p| json!({"position": [p]})));
    doc["network"] = json!({"topology": "graph", "graph": {"kind": "k-nearest", "k": 1}});
    let pts = inline_points(doc.clone());
    let edges = match &pts[0].scenario.network.graph {
        Some(rendezvous::topology::graph::GraphSpec::Edges { edges, directed }) => {
            assert!(!directed);
            edges.clone()
        }
        other => panic!("{other:?}"),
    };
    assert_eq!(edges, vec![[0, 1], [1, 2], [2, 3], [3, 4], [4, 5]]);
    // Bad parameters name their path.
    for (graph, path) in [
        (json!({"kind": "k-nearest", "k": 0}), "network.graph.k"),
        (
            json!({"kind": "geometric", "range": -1}),
            "network.graph.range",
        ),
    ] {
        let mut d = doc.clone();
        d["network"]["graph"] = graph;
        let err = inline_error(d);
        assert_eq!(err.path, path, "{err:?}");
    }
    // A graph too large for memory is refused before it is built.
    let mut d = doc.clone();
    d.as_object_mut().unwrap().remove("agents");
    d["fleet"] = json!({"count": 100_000, "from": [0], "to": [1]});
    d["network"]["graph"] = json!({"kind": "k-nearest", "k": 500});
    let err = inline_error(d);
    assert_eq!(err.path, "network.graph", "{err:?}");
    assert!(err.to_string().contains("edges"), "{err}");
}

/// `fleet.columns` lays a generated fleet on a grid row by row (axis 0
/// over the columns, the other axes over the rows), and the grid's
/// k-nearest graph links lattice neighbours; bad grids name their path.
#[test]
fn a_generated_fleet_fills_a_grid_row_by_row() {
    let mut doc = relocatable("experiments/thesis-3.2.2.json");
    doc.as_object_mut().unwrap().remove("agents");
    // 7 agents in 3 columns: rows 0, 1 full, row 2 holds one; R = 3.
    doc["fleet"] = json!({"count": 7, "from": [0, 10], "to": [4, 20], "columns": 3});
    doc["network"] = json!({"topology": "graph", "graph": {"kind": "k-nearest", "k": 1},
        "delay": {"model": "none"}, "loss": {"model": "bernoulli", "p": 0}});
    let pts = inline_points(doc.clone());
    let sc = &pts[0].scenario;
    let at: Vec<[f64; 2]> = (0..7)
        .map(|i| {
            [0, 1].map(|ax| rendezvous::plant::Plant::position(sc.plant(i), &sc.initial[i], ax))
        })
        .collect();
    let want = [
        [0.0, 10.0],
        [2.0, 10.0],
        [4.0, 10.0],
        [0.0, 15.0],
        [2.0, 15.0],
        [4.0, 15.0],
        [0.0, 20.0],
    ];
    assert_eq!(at, want);
    // Nearest: along the rows (2 apart) before across them (5 apart).
    match &sc.network.graph {
        Some(rendezvous::topology::graph::GraphSpec::Edges { edges, .. }) => {
            assert_eq!(edges, &vec![[0, 1], [1, 2], [3, 4], [3, 6], [4, 5]]);
        }
        other => panic!("{other:?}"),
    }
    for (fleet, path) in [
        (
            json!({"count": 7, "from": [0, 0], "to": [1, 1], "columns": 0}),
            "fleet.columns",
        ),
        (
            json!({"count": 7, "from": [0, 0], "to": [1, 1], "columns": 2.5}),
            "fleet.columns",
        ),
    ] {
        let mut d = doc.clone();
        d["fleet"] = fleet;
        let err = inline_error(d);
        assert_eq!(err.path, path, "{err:?}");
    }
    let mut d = relocatable("experiments/scale-all-to-all-10.json");
    d["fleet"]["columns"] = json!(2);
    let err = inline_error(d);
    assert_eq!(err.path, "fleet.columns", "{err:?}");
}

/// protocol.md "Topologies" links end to end: a range covering the fleet and a distance
/// loss that is 0 at every distance reproduce the run without links
/// exactly; a range below the initial spacing cuts the messages of the
/// far pair while they are apart (counted as lost; that the other links'
/// draws are unchanged is the all-to-all unit test's); links
/// are refused with the central unit, which has no position.
#[test]
fn links_by_distance_end_to_end() {
    let base = "experiments/thesis-3.1.2-all-to-all.json";
    let plain = run(&points(base, &[])[0], 40);
    for link in [
        r#"{"range": 10}"#,
        r#"{"loss_by_distance": {"d50": 1e6, "width": 1}}"#,
    ] {
        assert_eq!(
            plain,
            run(&points(base, &[("network.link", link)])[0], 40),
            "{link}"
        );
    }
    // Agents start at 10, 15, 20: with range 7 the pair (10, 20) is out of
    // range until they close in.
    let cut = run(&points(base, &[("network.link", r#"{"range": 7}"#)])[0], 40);
    let total = |m: &[rendezvous::metrics::RunMetrics],
                 f: fn(&rendezvous::metrics::RunMetrics) -> u64|
     -> u64 { m.iter().map(f).sum() };
    assert!(
        total(&cut, |m| m.messages.messages_lost)
            > total(&plain, |m| m.messages.messages_lost) + 40
    );
    for m in &cut {
        assert_eq!(
            m.messages.messages_sent,
            m.messages.messages_delivered + m.messages.messages_late + m.messages.messages_lost
        );
    }
    let err = inline_error({
        let mut d = relocatable("experiments/thesis-3.1.2-central.json");
        d["network"] = json!({"topology": "central-unit", "link": {"range": 5}});
        d
    });
    assert_eq!(err.path, "network.link", "{err:?}");
}

/// protocol.md "Topologies" media end to end: a shared channel of 10³⁰⁰ messages/s is
/// the ideal medium bit for bit; in the shipped sweeps success falls from
/// the ample end to the saturated end; a TDMA frame longer than Δc is
/// refused.
#[test]
fn media_end_to_end() {
    let base = "experiments/thesis-3.1.2-all-to-all.json";
    let plain = run(&points(base, &[])[0], 40);
    let fast = points(
        base,
        &[("network.medium", r#"{"model": "shared", "rate": 1e300}"#)],
    );
    assert_eq!(plain, run(&fast[0], 40));
    for file in [
        "experiments/medium-shared-all-to-all-30.json",
        "experiments/medium-tdma-all-to-all-30.json",
    ] {
        let p = points(file, &[]);
        let success =
            |m: Vec<rendezvous::metrics::RunMetrics>| m.iter().filter(|m| m.success).count();
        let (ample, saturated) = (success(run(&p[0], 60)), success(run(&p[p.len() - 1], 60)));
        assert!(
            ample >= 45 && saturated <= 15,
            "{file}: {ample} vs {saturated} of 60"
        );
    }
    let err = inline_error({
        let mut d = relocatable(base);
        d["network"] = json!({"topology": "all-to-all", "medium": {"model": "tdma", "slot": 1.5}});
        d
    });
    assert_eq!(err.path, "network.medium.slot", "{err:?}");
    assert!(err.to_string().contains("Δc"), "{err}");
}

/// protocol.md "Topologies" consensus end to end: without disturbance every ETA equals
/// t_f, so consensus changes nothing (no t_f update at all); on the
/// shipped comparison a small gain narrows the arrival spread below min
/// fusion's; validation refuses a missing gain, a gain on another rule, a
/// non-convex gain (ε·deg ≥ 1) and the central unit.
#[test]
fn consensus_fusion_end_to_end() {
    let base = "experiments/fusion-consensus-vs-min-k-nearest.json";
    let mut quiet = relocatable(base);
    quiet.as_object_mut().unwrap().remove("sweep");
    quiet["disturbance"] = json!({"model": "none"});
    quiet["protocol"]["fusion"] = json!({"rule": "consensus", "epsilon": 0.1});
    quiet["protocol"]["estimator"] = json!("plan");
    for m in run(&inline_points(quiet)[0], 5) {
        assert_eq!(m.agents.tf_updates, 0, "{m:?}");
        assert!(m.success, "{m:?}");
    }
    let p = points(base, &[]);
    let label = |i: usize| format!("{:?}", p[i].params);
    let spread = |i: usize| {
        let mut s: Vec<f64> = run(&p[i], 100)
            .iter()
            .map(|m| m.arrival.arrival_spread.unwrap_or(f64::INFINITY))
            .collect();
        s.sort_by(f64::total_cmp);
        s[50]
    };
    // Point 0: min at μ = 0.1; point 10: consensus ε = 0.05 at μ = 0.1.
    assert!(
        label(0).contains("min") && label(10).contains("consensus-0.05"),
        "{} {}",
        label(0),
        label(10)
    );
    let (min, cons) = (spread(0), spread(10));
    assert!(
        cons < 0.5 * min,
        "median spread: consensus {cons} vs min {min}"
    );
    for (fusion, path) in [
        (r#"{"rule": "consensus"}"#, "protocol.fusion.epsilon"),
        (
            r#"{"rule": "min", "epsilon": 0.1}"#,
            "protocol.fusion.epsilon",
        ),
        (
            r#"{"rule": "consensus", "epsilon": 0.3}"#,
            "protocol.fusion.epsilon",
        ),
        (
            r#"{"rule": "consensus", "epsilon": -0.1}"#,
            "protocol.fusion.epsilon",
        ),
    ] {
        let mut d = relocatable(base);
        d.as_object_mut().unwrap().remove("sweep");
        d["protocol"]["fusion"] = serde_json::from_str(fusion).unwrap();
        let err = inline_error(d);
        assert_eq!(err.path, path, "{fusion}: {err:?}");
    }
    let mut d = relocatable("experiments/thesis-3.1.2-central.json");
    d["protocol"]["fusion"] = json!({"rule": "consensus", "epsilon": 0.1});
    let err = inline_error(d);
    assert_eq!(err.path, "protocol.fusion.rule", "{err:?}");
}

/// protocol.md "Topologies" Erdős–Rényi graphs, drawn per run from the `graph` stream: p = 1
/// is the complete graph, so all-to-all exactly (the network stream is
/// untouched by the draw); p = 0 leaves every agent alone (N components, no
/// message); in between the graph changes from run to run and the run's
/// graph_components reports it; static graphs report theirs too.
#[test]
fn erdos_renyi_graphs_are_drawn_per_run() {
    let base = "experiments/thesis-3.1.2-all-to-all.json";
    let lossy = ("network.loss", r#"{"model": "bernoulli", "p": 0.1}"#);
    let a2a = run(&points(base, &[lossy])[0], 30);
    let graph = |p: &str| {
        let g = format!(r#"{{"kind": "erdos-renyi", "p": {p}}}"#);
        run(
            &points(
                base,
                &[
                    lossy,
                    ("network.topology", "\"graph\""),
                    ("network.graph", &g),
                ],
            )[0],
            30,
        )
    };
    assert_eq!(a2a, crate::common::connected(graph("1")));
    for m in graph("0") {
        assert_eq!(
            (m.graph.graph_components, m.messages.messages_sent),
            (Some(3), 0)
        );
    }
    let half = graph("0.5");
    let comps: std::collections::BTreeSet<_> = half
        .iter()
        .map(|m| m.graph.graph_components.unwrap())
        .collect();
    assert!(comps.len() >= 2, "the graph is drawn per run: {comps:?}");
    assert_eq!(half, graph("0.5"), "and reproducibly");
    let two = points(
        base,
        &[
            ("network.topology", "\"graph\""),
            ("network.graph", r#"{"kind": "edges", "edges": [[0, 1]]}"#),
        ],
    );
    assert_eq!(run(&two[0], 1)[0].graph.graph_components, Some(2));
    assert_eq!(a2a[0].graph.graph_components, None);
}

/// The shipped geometric range sweep goes from disconnected (12
/// components: nobody sends) to complete, and success rises with it.
#[test]
fn the_geometric_range_sweep_connects_the_fleet() {
    let p = points("experiments/graph-geometric-range-sweep.json", &[]);
    let first = run(&p[0], 20);
    assert!(
        first
            .iter()
            .all(|m| m.graph.graph_components == Some(12) && m.messages.messages_sent == 0)
    );
    let success = |i: usize| run(&p[i], 80).iter().filter(|m| m.success).count();
    for m in run(&p[1], 5) {
        assert_eq!(m.graph.graph_components, Some(1), "range 8 is a ring");
    }
    let (ring, complete) = (success(1), success(p.len() - 1));
    assert!(
        complete > ring + 20,
        "complete {complete} vs ring {ring} of 80"
    );
}

/// protocol.md "Topologies" relaying end to end: hops 0 is the graph without relaying,
/// exactly; a ring of 12 relaying 6 hops with no delay fuses the whole
/// fleet every round, so it meets as all-to-all does (the same arrivals
/// to rounding: only the order of equal-time proposals differs); in the
/// shipped sweeps success rises with the hop budget; relaying is refused
/// outside the graph topology and with protocol variants.
#[test]
fn relaying_end_to_end() {
    let ring = "experiments/graph-relay-ring-12.json";
    let p = points(ring, &[]);
    let plain = points(ring, &[("network.relay", "null")]);
    // With relay configured at hops 0 the two relay metrics are defined
    // (nothing relayed, every accepted entry one hop); without relay they
    // are not: everything else is equal.
    let strip = |mut m: Vec<rendezvous::metrics::RunMetrics>| {
        for m in &mut m {
            assert_eq!(
                (m.relay.messages_relayed, m.relay.max_hops),
                (Some(0), Some(1))
            );
            (m.relay.messages_relayed, m.relay.max_hops) = (None, None);
        }
        m
    };
    assert_eq!(strip(run(&p[0], 30)), run(&plain[0], 30));
    let mut doc = relocatable(ring);
    doc.as_object_mut().unwrap().remove("sweep");
    doc["network"]["delay"] = json!({"model": "none"});
    doc["network"]["relay"] = json!({"hops": 6});
    let relayed = run(&inline_points(doc.clone())[0], 30);
    doc["network"] = json!({"topology": "all-to-all", "delay": {"model": "none"}, "h_max": 0.5});
    let a2a = run(&inline_points(doc)[0], 30);
    for (r, a) in relayed.iter().zip(&a2a) {
        assert!(r.relay.messages_relayed.unwrap() > 0);
        assert_eq!(r.success, a.success);
        let close = |x: Option<f64>, y: Option<f64>| {
            (x.unwrap() - y.unwrap()).abs() <= 1e-6 * y.unwrap().abs().max(1.0)
        };
        assert!(
            close(r.arrival.rendezvous_time, a.arrival.rendezvous_time),
            "{r:?} vs {a:?}"
        );
        assert!(
            close(r.arrival.arrival_spread, a.arrival.arrival_spread),
            "{r:?} vs {a:?}"
        );
    }
    for (file, min_gain) in [
        (ring, 50),
        ("experiments/graph-relay-k-nearest-12.json", 60),
    ] {
        let p = points(file, &[]);
        let success = |i: usize| run(&p[i], 150).iter().filter(|m| m.success).count();
        let (none, most) = (success(0), success(p.len() - 1));
        assert!(
            most > none + min_gain * 150 / 300,
            "{file}: {none} → {most} of 150"
        );
    }
    for (network, path) in [
        (
            json!({"topology": "all-to-all", "relay": {"hops": 2}}),
            "network.relay",
        ),
        (
            json!({"topology": "graph", "graph": {"kind": "ring"}, "relay": {"hops": 300}}),
            "network.relay.hops",
        ),
    ] {
        let mut d = relocatable(ring);
        d.as_object_mut().unwrap().remove("sweep");
        d["network"] = network;
        let err = inline_error(d);
        assert_eq!(err.path, path, "{err:?}");
    }
    let mut d = relocatable(ring);
    d.as_object_mut().unwrap().remove("sweep");
    d["network"]["relay"] = json!({"hops": 2});
    d["protocol"]["delayed"] = json!({"late": "accept"});
    let err = inline_error(d);
    assert_eq!(err.path, "network.relay", "{err:?}");
}

/// protocol.md "Topologies" dynamic geometric graphs: with a range covering the fleet at
/// every round the graph is complete throughout, so the run is
/// all-to-all's exactly (bursty per-link losses included: a dynamic graph
/// keys link states by ordered pair, as all-to-all); with a range below
/// the initial spacing the graph starts disconnected and gains edges as
/// the agents close in on the target, so it carries more messages than
/// the static graph of the same range.
#[test]
fn dynamic_geometric_graphs_follow_the_agents() {
    let base = "experiments/thesis-3.1.2-all-to-all.json";
    let ge = (
        "network.loss",
        r#"{"model": "gilbert-elliott", "p_good_bad": 0.1, "p_bad_good": 0.3, "loss_bad": 0.5}"#,
    );
    let a2a = run(&points(base, &[ge])[0], 30);
    let wide = points(
        base,
        &[
            ge,
            ("network.topology", "\"graph\""),
            (
                "network.graph",
                r#"{"kind": "geometric", "range": 100, "dynamic": true}"#,
            ),
        ],
    );
    assert_eq!(a2a, crate::common::connected(run(&wide[0], 30)));
    // Agents at 10, 15, 20: range 4 links nobody at t0.
    let graph = |dynamic: bool| {
        let g = format!(r#"{{"kind": "geometric", "range": 4, "dynamic": {dynamic}}}"#);
        run(
            &points(
                base,
                &[("network.topology", "\"graph\""), ("network.graph", &g)],
            )[0],
            30,
        )
    };
    let (fixed, moving) = (graph(false), graph(true));
    for (f, m) in fixed.iter().zip(&moving) {
        assert_eq!(
            (f.graph.graph_components, m.graph.graph_components),
            (Some(3), Some(3))
        );
        assert_eq!(f.messages.messages_sent, 0);
        assert!(
            m.messages.messages_sent > 0,
            "edges appear as the agents converge: {m:?}"
        );
    }
    let mut d = relocatable("experiments/scale-all-to-all-1000.json");
    d["fleet"]["count"] = json!(3000);
    d["network"] =
        json!({"topology": "graph", "graph": {"kind": "geometric", "range": 1, "dynamic": true}});
    let err = inline_error(d);
    assert_eq!(err.path, "network.graph.dynamic", "{err:?}");
}

/// `fuse` replays graph topologies through the same code (protocol.md "Topologies"): on a
/// ring of 5 with no delay each agent fuses only itself and its two
/// neighbours; a complete edge list replays as all-to-all; a position- or
/// draw-dependent graph is refused.
#[test]
fn fuse_replays_graphs() {
    use rendezvous::protocol::fuse::{parse, replay};
    let zeros = json!(vec![vec![0.0; 5]; 5]);
    let doc = |topology: &str, graph: serde_json::Value| {
        let mut d = json!({"topology": topology, "rule": "min", "h_max": 1.0, "initial_tf": 25.0,
            "rounds": [{"eta": [20.0, 18.0, 22.0, 19.0, 21.0], "delay": zeros},
                       {"eta": [17.0, 24.0, 24.0, 24.0, 24.0], "delay": zeros}]});
        if !graph.is_null() {
            d["graph"] = graph;
        }
        d.to_string()
    };
    let ring = replay(&parse(&doc("graph", json!({"kind": "ring"})), "ring").unwrap());
    assert_eq!(ring.rounds[0].tf, [18.0, 18.0, 18.0, 19.0, 19.0]);
    // Round 2: every entry refreshed; only 0's neighbours see its 17.
    assert_eq!(ring.rounds[1].tf, [17.0, 17.0, 24.0, 24.0, 17.0]);
    let pairs: Vec<[usize; 2]> = (0..5)
        .flat_map(|i| (i + 1..5).map(move |j| [i, j]))
        .collect();
    let complete = replay(
        &parse(
            &doc("graph", json!({"kind": "edges", "edges": pairs})),
            "complete",
        )
        .unwrap(),
    );
    let a2a = replay(&parse(&doc("all-to-all", serde_json::Value::Null), "a2a").unwrap());
    assert_eq!(complete, a2a);
    for (graph, path) in [
        (json!({"kind": "k-nearest", "k": 2}), "graph"),
        (json!({"kind": "edges", "edges": [[0, 7]]}), "graph.edges.0"),
    ] {
        let err = parse(&doc("graph", graph), "bad").unwrap_err();
        assert_eq!(err.path, path, "{err:?}");
    }
    assert_eq!(
        parse(&doc("graph", serde_json::Value::Null), "none")
            .unwrap_err()
            .path,
        "graph"
    );
    assert_eq!(
        parse(&doc("all-to-all", json!({"kind": "ring"})), "a2a")
            .unwrap_err()
            .path,
        "graph"
    );
}

/// `max_hops` and `messages_relayed` are defined whenever `relay` is
/// configured: with hops 0 nothing is relayed and every accepted entry has
/// travelled one hop, so max_hops is 1 (issue 34 item 12: it was empty).
/// Without `relay` both stay undefined.
#[test]
fn relay_with_hops_0_defines_max_hops_as_one() {
    let pts = points("experiments/graph-relay-ring-12.json", &[]);
    assert_eq!(pts[0].params[0].1, json!(0), "point 0 is hops 0");
    for m in run(&pts[0], 20) {
        let v = m.values();
        let at = |name: &str| {
            let i = rendezvous::metrics::RunMetrics::NAMES
                .iter()
                .position(|n| *n == name)
                .unwrap();
            v[i]
        };
        assert_eq!(at("messages_relayed"), Some(0.0));
        let accepted = m.messages.messages_delivered > 0;
        assert_eq!(at("max_hops"), Some(if accepted { 1.0 } else { 0.0 }));
        assert!(accepted);
    }
    let none = points("experiments/graph-geometric-range-sweep.json", &[]);
    let m = &run(&none[0], 1)[0];
    let i = rendezvous::metrics::RunMetrics::NAMES
        .iter()
        .position(|n| *n == "max_hops")
        .unwrap();
    assert_eq!(m.values()[i], None);
}
