//! Run-up (or run-down) analysis: both spools accelerate linearly, and the response of an
//! output node is reduced window by window to its amplitude, 1× components and spectrum
//! against the speed reached, so that a resonance crossing shows as it happens. Only the
//! reductions are kept.

use std::sync::atomic::{AtomicBool, Ordering};

use super::spectrum::SpectrumPlan;
use super::sweep::{JointWatch, SpeedPoint, reduce_window};
use crate::model::{DOF_PER_NODE, GlobalNode, Model};
use crate::rad_s_to_rpm;
use crate::solver::newmark::{Integrator, SolverError, SpeedProfile};

/// What a run-up does.
#[derive(Debug, Clone, PartialEq)]
pub struct RunupSpec {
    /// Start speed (reference), rpm.
    pub from_rpm: f64,
    /// End speed, rpm.
    pub to_rpm: f64,
    /// Duration of the ramp, s.
    pub duration_s: f64,
    /// Node whose x is reduced.
    pub output: GlobalNode,
    /// Window length, s.
    pub window_s: f64,
    /// Highest spectrum frequency kept, Hz.
    pub fmax_hz: f64,
}

/// Runs the run-up; `progress(step, total)` as in `simulate`. Each window becomes one
/// [`SpeedPoint`] at the window's mean reference speed. On failure the windows done so far are
/// returned with the error; when `cancel` is set the run stops and returns the windows done.
pub fn run_up(
    model: &Model,
    spec: &RunupSpec,
    cancel: &AtomicBool,
    mut progress: impl FnMut(u64, u64),
) -> (Vec<SpeedPoint>, Option<SolverError>) {
    let profile = SpeedProfile::RunUp {
        from_rpm: spec.from_rpm,
        to_rpm: spec.to_rpm,
        duration: spec.duration_s,
    };
    let mut integ = match Integrator::new(model, profile) {
        Ok(i) => i,
        Err(e) => return (Vec::new(), Some(e)),
    };
    let dt = model.integrator.dt;
    let n_win = ((spec.window_s / dt).round() as usize).max(16);
    let total = (spec.duration_s / dt).round() as u64;
    let dof = spec.output.index * DOF_PER_NODE;
    let mut watch = JointWatch::new(model);
    let mut buf = Vec::with_capacity(n_win);
    let mut plan = SpectrumPlan::new(n_win);
    let mut out = Vec::with_capacity((total as usize) / n_win + 1);
    for s in 1..=total {
        if let Err(e) = integ.step() {
            return (out, Some(e));
        }
        buf.push(integ.q()[dof]);
        watch.observe(integ.q());
        if buf.len() == n_win {
            let t_mid = integ.time() - 0.5 * n_win as f64 * dt;
            let rpm = rad_s_to_rpm(profile.omega(t_mid));
            out.push(reduce_window(
                model,
                rpm,
                &buf,
                dt,
                spec.fmax_hz,
                &watch,
                &mut plan,
            ));
            buf.clear();
            watch.reset();
        }
        if s % 8192 == 0 {
            progress(s, total);
            if cancel.load(Ordering::Relaxed) {
                return (out, None);
            }
        }
    }
    progress(total, total);
    (out, None)
}
