//! Numerical solution: assembly of the system matrices.

pub mod assembly;
