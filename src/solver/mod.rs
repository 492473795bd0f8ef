//! Numerical solution: assembly of the system matrices, the nonlinear forces and Newmark time
//! integration.

pub mod assembly;
pub mod kernels;
pub mod newmark;
pub mod nonlinear;
