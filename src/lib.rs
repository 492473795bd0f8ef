//! rotorscope: simulator of the nonlinear dynamics of a bolted-joint dual-rotor system (the
//! two-spool rotor of an aeroengine), after Wen et al., Shock and Vibration 2025, 4046202.
//!
//! Layers, from the bottom up; each depends only on those below it:
//! - [`model`]: scenario files, presets, elements (SI units throughout);
//! - [`solver`]: assembly of the sparse system matrices and (later) time integration;
//! - [`analysis`]: modes and the analyses built on the solver;
//! - [`sim`]: the simulation thread streaming state frames through a bounded ring buffer;
//! - [`scene`]: what a picture shows, as plain geometry (polylines, orbit traces, spectra);
//! - `render` (feature `render`): the wgpu renderer and the headless PNG/GIF export;
//! - `ui` (feature `gui`): the interactive viewer (winit + egui).
//!
//! The physics (everything up to [`scene`]) never imports a GUI or GPU crate, and builds
//! and tests without the default features.

pub mod analysis;
pub mod model;
#[cfg(feature = "render")]
pub mod render;
pub mod scene;
pub mod sim;
pub mod solver;
#[cfg(feature = "gui")]
pub mod ui;

/// Converts rpm to rad/s.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    rpm * std::f64::consts::TAU / 60.0
}

/// Converts rad/s to rpm.
pub fn rad_s_to_rpm(w: f64) -> f64 {
    w * 60.0 / std::f64::consts::TAU
}
