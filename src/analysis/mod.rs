//! Analyses: modes, Campbell diagrams, transient runs, sweeps, run-ups and spectra. They
//! return data; [`crate::report`] writes it.

pub mod accuracy;
pub mod campbell;
pub mod modes;
pub mod runup;
pub mod spectrum;
pub mod sweep;
pub mod transient;
pub mod unbalance;
