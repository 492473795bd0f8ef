//! Numerical solution: assembly of the system matrices, the nonlinear forces, the speed
//! profile and the forcing, and Newmark time integration.

pub mod assembly;
pub mod dense;
pub mod excitation;
pub mod kernels;
#[cfg(target_arch = "x86_64")]
mod lanes;
mod modal;
pub mod newmark;
pub mod nonlinear;
pub mod profile;
pub mod turning;
