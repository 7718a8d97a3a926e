//! # rendezvous
//!
//! A discrete-event network-and-control co-simulator for cooperative
//! multi-agent rendezvous: N agents steered by closed-form minimum-energy
//! control agree on a common arrival time t_f by exchanging ETAs over a
//! network with random delays, timeouts and losses.
//!
//! The flow of one experiment, module by module:
//!
//! experiment file → [`experiment`] (compose, patch, validate) →
//! [`experiment::Scenario`] → [`sim::Runner`] (the event loop over the
//! [`kernel`] queue) driving [`agent`]s ([`dynamics`], [`estimate`],
//! [`disturbance`]) and the [`network`] → [`metrics`] → [`batch`]
//! (Monte Carlo, sweeps, shards) → [`output`] (files, [`plot`]s).
//!
//! ```
//! use rendezvous::experiment::Document;
//! use rendezvous::sim::Runner;
//! use serde_json::json;
//!
//! // Thesis §2.2: one double integrator from x0 = [5, 0] to the origin at t_f = 5.
//! let doc = Document::from_value(json!({
//!     "name": "golden",
//!     "dynamics": {"order": 2, "axes": 1},
//!     "network": {"topology": "none"},
//!     "protocol": {"tf0": 5.0, "control_period": 0.1, "estimator": "plan"},
//!     "agents": [{"position": [5.0]}]
//! }), "inline", std::path::Path::new(".")).unwrap();
//! let point = &doc.points().unwrap()[0];
//! let metrics = Runner::new(&point.scenario).run(&point.scenario, 0, None);
//! // Minimum energy J* = 1.2 (thesis eq. 2.31).
//! assert!((metrics.get("energy_total").unwrap() - 1.2).abs() < 1e-9);
//! assert!(metrics.success);
//! ```

// `!(x > 0.0)` is deliberate throughout: it rejects NaN where `x <= 0.0` would not.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod agent;
pub mod batch;
pub mod cli;
pub mod disturbance;
pub mod dynamics;
pub mod estimate;
pub mod experiment;
pub mod fuse;
pub mod kernel;
pub mod metrics;
pub mod network;
pub mod output;
pub mod plot;
pub mod poly;
pub mod rng;
pub mod sim;
pub mod stats;
pub mod time;
pub mod trace;
