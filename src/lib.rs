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
//! [`protocol::Scenario`] → [`protocol::Runner`] (the event loop over the
//! [`kernel`] queue) driving agents — their [`plant`], [`actuation`] and
//! [`estimate`] — and the [`network`] through a [`topology`] → [`metrics`]
//! → [`batch`] (Monte Carlo, sweeps, shards) → [`output`] (files, figures).
//! [`observe`] hooks into a run without changing it (traces). [`input`]
//! (input errors and the checks models validate their parameters with) is
//! the ground floor every layer may import.
//!
//! Every pluggable family is a trait with one file per model and one line in
//! its registry: plants ([`plant`]), disturbances ([`actuation`]),
//! estimators ([`estimate`]), topologies ([`topology`]), delay and loss
//! models ([`network::delay`], [`network::loss`]), output formats
//! ([`output`]). A program built on the library adds its own ETA
//! estimators, fusion rules, guidance laws, delay and loss models,
//! disturbances and output formats through
//! [`registry::Registry`] and runs them
//! with the same command line ([`cli::main_with`]); docs/EXTENDING.md in
//! the repository shows how, docs/ARCHITECTURE.md the layers.
//!
//! ```
//! use rendezvous::experiment::ScenarioBuilder;
//! use rendezvous::protocol::{RunId, Runner};
//!
//! // Thesis §2.2: one double integrator from x0 = [5, 0] to the origin at t_f = 5.
//! let (batch, sc) = ScenarioBuilder::new("golden")
//!     .chain(2, 1)
//!     .timing(5.0, 0.1, None)
//!     .agent(&[5.0])
//!     .build()
//!     .unwrap();
//! let metrics = Runner::new(&sc).run(RunId { seed: batch.seed, run: 0 }, &mut ());
//! // Minimum energy J* = 1.2 (thesis eq. 2.31).
//! assert!((metrics.arrival.energy_total.unwrap() - 1.2).abs() < 1e-9);
//! assert!(metrics.success);
//! ```

// `!(x > 0.0)` is deliberate throughout: it rejects NaN where `x <= 0.0` would not.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod actuation;
pub mod app;
pub mod batch;
pub mod cli;
pub mod estimate;
pub mod experiment;
pub mod guidance;
pub mod input;
pub mod kernel;
pub mod metric;
pub mod network;
pub mod output;
pub mod plant;
pub mod poly;
pub mod protocol;
pub mod registry;
pub mod rng;
pub mod sensing;
pub mod stats;
pub mod target;
pub mod time;
pub mod topology;

pub use protocol::{metrics, observe};
