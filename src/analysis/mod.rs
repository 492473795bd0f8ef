//! Analyses: modes, time histories and their output files.

pub mod campbell;
pub mod modes;
pub mod output;
pub mod plot;
pub mod runup;
pub mod spectrum;
pub mod sweep;
pub mod transient;
