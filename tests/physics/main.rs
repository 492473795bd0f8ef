//! The physics and the analyses: beam theory, Friswell's example, the dual-rotor coupling,
//! the nonlinear integrator, sweeps and Campbell diagrams, scenario errors, the simulation
//! stream. One test binary (linking is what a 2-core build spends its time on).

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../common/mod.rs"]
mod common;

mod accuracy;
mod analyses;
mod friswell;
mod hysteresis;
mod linear_model;
mod scenario_errors;
mod scenario_fuzz;
mod sim;
mod supports;
mod tables;
mod transient;
mod unbalance;
