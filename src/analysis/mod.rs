//! Analyses: modes, time histories and their output files.

pub mod modes;
pub mod output;
pub mod spectrum;
pub mod transient;
