//! rotorscope: simulator of the nonlinear dynamics of a bolted-joint dual-rotor system (the
//! two-spool rotor of an aeroengine), after Wen et al., Shock and Vibration 2025, 4046202.
//!
//! Layers, from the bottom up; each depends only on those below it (ARCHITECTURE.md draws
//! them, with the data flow of a frame and of a sweep):
//! - [`model`]: scenario files, presets, elements (SI units throughout);
//! - [`solver`]: assembly of the sparse system matrices, the nonlinear elements, the speed
//!   profile and forcing, Newmark–Newton time integration;
//! - [`analysis`]: modes, Campbell diagrams, transient runs, sweeps, run-ups, spectra — they
//!   return data and write no file;
//! - [`report`]: the only writer of files (CSV, JSON, figures, images), always atomically;
//! - [`study`]: parameter studies: study files, designs, cases run as rotorscope commands
//!   (locally, in shards, or as a Slurm job array), their tables and figures (through
//!   [`report`]);
//! - [`sim`]: the simulation thread streaming state frames through a bounded ring buffer;
//! - [`scene`]: what a picture shows, as plain geometry (polylines, orbit traces, spectra);
//! - `render` (feature `render`): the wgpu renderer; it knows [`scene::Drawing`] only;
//! - `export` (feature `render`): the headless export (stream → scene → renderer → files);
//! - `ui` (feature `gui`): the interactive viewer (winit + egui).
//!
//! The command line (`src/cli/`, in the binary) parses arguments, calls these and prints.
//! The physics (everything up to [`scene`]) never imports a GUI or GPU crate, and builds and
//! tests without the default features.

pub mod analysis;
#[cfg(feature = "render")]
pub mod export;
pub mod model;
#[cfg(feature = "render")]
pub mod render;
pub mod report;
pub mod scene;
pub mod sim;
pub mod solver;
pub mod study;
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
