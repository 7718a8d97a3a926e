//! Fuzz target: arbitrary bytes as an experiment document (parse, compose,
//! validate, a short run) and as a `fuse` rounds file (parse, replay).
//! Any panic is a bug: bad input must come back as an `InputError`.

#![no_main]

use libfuzzer_sys::fuzz_target;
use rendezvous::experiment::Document;
use rendezvous::protocol::{RunId, Runner};
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(input) = rendezvous::protocol::fuse::parse(text, "fuzz") {
        if input.rounds.len() <= 64 && input.rounds[0].eta.len() <= 64 {
            let _ = rendezvous::protocol::fuse::replay(&input);
        }
    }
    let Ok(value) = serde_json::from_str::<serde_json::Value>(text) else { return };
    // Model paths resolve against the shipped experiments folder.
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    let Ok(doc) = Document::from_value(value, "fuzz", &base) else { return };
    let Ok(points) = doc.points() else { return };
    for p in points.iter().take(2) {
        let sc = &p.scenario;
        let instants = (sc.t_max - sc.clock.t0) / sc.clock.du;
        if instants <= 5_000.0 && sc.agents() <= 16 {
            let m = Runner::new(sc).run(RunId { seed: p.seed, run: 0 }, &mut ());
            assert!(m.values().iter().flatten().all(|v| v.is_finite()));
        }
    }
});
