//! Collisions and obstacle hits (protocol.md "Collisions and obstacles"):
//! what `avoidance` counts, exactly for chains.

use crate::common::{inline_error, inline_points, points, run};
use serde_json::{Value, json};

/// Two undisturbed double integrators on the x axis of the plane, both
/// from rest, meeting the origin at t = 10 in a formation `offsets`, with
/// agents of radius 0.5 and `obstacles`.
fn pair(starts: [[f64; 2]; 2], offsets: [[f64; 2]; 2], obstacles: Value) -> Value {
    json!({
        "name": "avoid", "seed": 1, "runs": 1,
        "dynamics": {"order": 2, "axes": 2},
        "target": {"position": [0, 0]},
        "network": {"topology": "all-to-all", "delay": {"model": "none"}},
        "disturbance": {"model": "none"},
        "protocol": {"t0": 0, "tf0": 10, "control_period": 0.2, "comm_period": 2,
                     "estimator": "held-input",
                     "fusion": {"rule": "min", "fallback": "last-received"}},
        "avoidance": {"radius": 0.5, "obstacles": obstacles},
        "agents": [{"position": starts[0], "offset": offsets[0]},
                   {"position": starts[1], "offset": offsets[1]}]
    })
}

/// The paths are straight (from rest to rest, every axis with the same
/// time profile), so the closest approach to an obstacle is its distance
/// to the segment: a hit exactly when that is below r + R = 1.5, however
/// short the interval between events it falls in.
#[test]
fn an_obstacle_is_hit_exactly_when_a_path_passes_closer_than_r_plus_its_radius() {
    let starts = [[-10.0, 0.0], [-10.0, 6.0]];
    let offsets = [[0.0, 0.0], [0.0, 6.0]];
    for (y, hit) in [(1.4, true), (1.499, true), (1.501, false), (2.0, false)] {
        let obstacles = json!([{"center": [-5.0, y], "radius": 1.0}]);
        let m = &run(&inline_points(pair(starts, offsets, obstacles))[0], 1)[0];
        assert_eq!(m.get("obstacle_hits"), Some(f64::from(hit)), "y = {y}");
        assert_eq!(m.get("collisions"), Some(0.0), "6 apart");
        assert!(m.success, "nothing reacts: {m:?}");
    }
    // Beyond the goal (the agent stops at the origin) and beside the start.
    let obstacles = json!([{"center": [1.6, 0.0], "radius": 0.1},
                           {"center": [-11.0, 0.0], "radius": 0.6}]);
    let m = &run(&inline_points(pair(starts, offsets, obstacles))[0], 1)[0];
    assert_eq!(m.get("obstacle_hits"), Some(1.0), "{m:?}");
}

/// Two agents swapping sides cross at the centre at t = 5: a collision,
/// min_separation 0; offset apart by 1.2 (> 2r) they pass without one.
#[test]
fn two_agents_crossing_collide_and_min_separation_says_how_close_they_came() {
    let crossing = pair(
        [[-10.0, 0.0], [10.0, 0.0]],
        [[5.0, 0.0], [-5.0, 0.0]],
        json!([]),
    );
    let m = &run(&inline_points(crossing)[0], 1)[0];
    assert_eq!(m.get("collisions"), Some(1.0));
    // Zero up to the square root of a rounding of the squared distance.
    assert!(m.get("min_separation").unwrap() < 1e-6, "{m:?}");
    let passing = pair(
        [[-10.0, 0.0], [10.0, 1.2]],
        [[5.0, 0.0], [-5.0, 1.2]],
        json!([]),
    );
    let m = &run(&inline_points(passing)[0], 1)[0];
    assert_eq!(m.get("collisions"), Some(0.0));
    let sep = m.get("min_separation").unwrap();
    assert!((sep - 1.2).abs() < 1e-9, "{sep}");
}

/// The shipped antipodal case measures what it was built for: every path
/// crosses the centre at about the same instant, so without a strategy
/// (none exists yet) every run collides, and every run counts a collision
/// exactly when its min_separation is below 2r.
#[test]
fn the_antipodal_case_collides_in_every_run_without_avoidance() {
    let pts = points("experiments/avoidance-antipodal-16.json", &[]);
    let runs = run(&pts[0], 50);
    for m in &runs {
        let collided = m.get("collisions").unwrap() > 0.0;
        assert!(collided, "{m:?}");
        assert_eq!(collided, m.get("min_separation").unwrap() < 1.0);
        assert_eq!(m.get("obstacle_hits"), Some(0.0));
    }
    // Without avoidance (and without offsets' separation: drop them
    // both) nothing is defined.
    let plain = points(
        "experiments/thesis-3.1.2-all-to-all.json",
        &[("protocol.estimator", r#""held-input""#)],
    );
    let m = &run(&plain[0], 1)[0];
    assert_eq!(m.get("collisions"), None);
    assert_eq!(m.get("min_separation"), None);
}

/// Bad `avoidance` input is refused at its path.
#[test]
fn bad_avoidance_input_is_refused_at_its_path() {
    let starts = [[-10.0, 0.0], [-10.0, 6.0]];
    let offsets = [[0.0, 0.0], [0.0, 6.0]];
    for (patch, path) in [
        (json!({"radius": 0}), "avoidance.radius"),
        (json!({"radius": -1}), "avoidance.radius"),
        (
            json!({"radius": 0.5, "obstacles": [{"center": [1, 2, 3], "radius": 1}]}),
            "avoidance.obstacles.0.center",
        ),
        (
            json!({"radius": 0.5, "obstacles": [{"center": [1, 2], "radius": 0}]}),
            "avoidance.obstacles.0.radius",
        ),
        (json!({"radius": 0.5, "radiuss": 1}), "avoidance"),
    ] {
        let mut doc = pair(starts, offsets, json!([]));
        doc["avoidance"] = patch;
        let e = inline_error(doc);
        assert!(e.path.starts_with(path), "{path}: {e}");
    }
}

/// An LTI plant's pair distance is sampled between events and its sampled
/// minima refined (protocol.md "Collisions and obstacles"): the same two
/// agents as a 2-D double integrator written as an LTI plant cross
/// between samples, and min_separation still comes out 0 to 1e-9
/// (sampling alone gave half a sample step's travel); offset by 1.2 it is
/// 1.2 to 1e-9, and an obstacle passed at 1.499 is hit, at 1.501 not.
#[test]
fn an_lti_pair_crossing_between_samples_is_found_to_1e_9() {
    let lti = json!({
        "model": "lti",
        "A": [[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 1], [0, 0, 0, 0]],
        "B": [[0, 0], [1, 0], [0, 0], [0, 1]],
        "position": [0, 2], "velocity": [1, 3]
    });
    let measure = |starts, offsets, obstacles| {
        let mut doc = pair(starts, offsets, obstacles);
        doc["dynamics"] = lti.clone();
        run(&inline_points(doc)[0], 1).swap_remove(0)
    };
    // From 12 to −5 against −10 to 5 on one line: they meet where
    // 3s² − 2s³ = 22/32 (s = t/10), at t ≈ 6.28, between two control
    // instants and between samples.
    let m = measure(
        [[-10.0, 0.0], [12.0, 0.0]],
        [[5.0, 0.0], [-5.0, 0.0]],
        json!([]),
    );
    assert_eq!(m.get("collisions"), Some(1.0));
    let sep = m.get("min_separation").unwrap();
    assert!(sep < 1e-9, "{sep}");
    let m = measure(
        [[-10.0, 0.0], [10.0, 1.2]],
        [[5.0, 0.0], [-5.0, 1.2]],
        json!([]),
    );
    assert_eq!(m.get("collisions"), Some(0.0));
    let sep = m.get("min_separation").unwrap();
    assert!((sep - 1.2).abs() < 1e-9, "{sep}");
    for (y, hit) in [(1.499, 1.0), (1.501, 0.0)] {
        let obstacles = json!([{"center": [-5.0, y], "radius": 1.0}]);
        let m = measure(
            [[-10.0, 0.0], [-10.0, 6.0]],
            [[0.0, 0.0], [0.0, 6.0]],
            obstacles,
        );
        assert_eq!(m.get("obstacle_hits"), Some(hit), "obstacle at {y}");
    }
}
