//! Analyses: modes (and, built on the solver, sweeps, spectra and Campbell diagrams).

pub mod modes;
