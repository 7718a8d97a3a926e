//! Integration tests: one binary, one file per behaviour area.

mod actuation;
mod avoidance;
mod cli;
mod cluster;
mod common;
mod core;
mod csma;
mod delayed;
mod docs;
mod extending;
mod formation;
mod golden;
mod lti;
mod montecarlo;
mod network;
mod ns3;
mod protocol;
mod robustness;
mod roots;
mod schema;
mod sensing;
mod strategies;
mod sweeps;
