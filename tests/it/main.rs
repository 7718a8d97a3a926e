//! Integration tests: one binary, one file per behaviour area.

mod common;
mod core;
mod montecarlo;
mod network;
mod protocol;
