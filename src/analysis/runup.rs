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

/// The state at the start of every window of a run-up (sized once, before the run), from
/// which a stretch of it can be run again (the time-step check).
#[derive(Debug, Clone)]
pub struct WindowStarts {
    /// Start time of each window, s.
    pub t: Vec<f64>,
    /// Displacements there (m, rad).
    pub q: Vec<nalgebra::DVector<f64>>,
    /// Velocities there.
    pub v: Vec<nalgebra::DVector<f64>>,
    filled: usize,
}

impl WindowStarts {
    /// Room for the windows of `spec` on `model`.
    pub fn new(model: &Model, spec: &RunupSpec) -> Self {
        let dt = model.integrator.dt;
        let n_win = ((spec.window_s / dt).round() as usize).max(16);
        let windows = ((spec.duration_s / dt).round() as usize) / n_win + 1;
        let n = model.n_dof();
        Self {
            t: vec![0.0; windows],
            q: vec![nalgebra::DVector::zeros(n); windows],
            v: vec![nalgebra::DVector::zeros(n); windows],
            filled: 0,
        }
    }

    /// Windows whose start is held.
    pub fn len(&self) -> usize {
        self.filled
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.filled == 0
    }

    fn take(&mut self, integ: &Integrator) {
        if self.filled < self.t.len() {
            self.t[self.filled] = integ.time();
            self.q[self.filled].copy_from(integ.q());
            self.v[self.filled].copy_from(integ.v());
            self.filled += 1;
        }
    }
}

/// The run-up's speed profile.
pub fn profile(spec: &RunupSpec) -> SpeedProfile {
    SpeedProfile::RunUp {
        from_rpm: spec.from_rpm,
        to_rpm: spec.to_rpm,
        duration: spec.duration_s,
    }
}

/// Runs the run-up; `progress(step, total)` as in `simulate`. Each window becomes one
/// [`SpeedPoint`] at the window's mean reference speed. On failure the windows done so far are
/// returned with the error; when `cancel` is set the run stops and returns the windows done.
pub fn run_up(
    model: &Model,
    spec: &RunupSpec,
    cancel: &AtomicBool,
    progress: impl FnMut(u64, u64),
) -> (Vec<SpeedPoint>, Option<SolverError>) {
    run_up_keeping_starts(model, spec, cancel, progress, None)
}

/// [`run_up`], keeping the state at the start of every window in `starts`.
pub fn run_up_keeping_starts(
    model: &Model,
    spec: &RunupSpec,
    cancel: &AtomicBool,
    mut progress: impl FnMut(u64, u64),
    starts: Option<&mut WindowStarts>,
) -> (Vec<SpeedPoint>, Option<SolverError>) {
    let mut integ = match Integrator::new(model, profile(spec)) {
        Ok(i) => i,
        Err(e) => return (Vec::new(), Some(e)),
    };
    let total = (spec.duration_s / model.integrator.dt).round() as u64;
    run_windows(
        model,
        spec,
        &mut integ,
        total,
        cancel,
        &mut progress,
        starts,
    )
}

/// Runs windows `first..=last` of the run-up again at the model's `dt` (which may differ
/// from the run's), from the state `starts` held for window `first`.
pub fn rerun_windows(
    model: &Model,
    spec: &RunupSpec,
    starts: &WindowStarts,
    first: usize,
    last: usize,
) -> Result<Vec<SpeedPoint>, SolverError> {
    let n_win = ((spec.window_s / model.integrator.dt).round() as usize).max(16);
    let mut integ = Integrator::resume(
        model,
        profile(spec),
        starts.t[first],
        &starts.q[first],
        &starts.v[first],
    )?;
    let steps = ((last + 1 - first) * n_win) as u64;
    let never = AtomicBool::new(false);
    let (pts, err) = run_windows(model, spec, &mut integ, steps, &never, &mut |_, _| {}, None);
    match err {
        Some(e) => Err(e),
        None => Ok(pts),
    }
}

/// The time loop of a run-up: `total` steps of `integ`, reduced window by window.
fn run_windows(
    model: &Model,
    spec: &RunupSpec,
    integ: &mut Integrator,
    total: u64,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
    mut starts: Option<&mut WindowStarts>,
) -> (Vec<SpeedPoint>, Option<SolverError>) {
    let profile = profile(spec);
    let dt = model.integrator.dt;
    let n_win = ((spec.window_s / dt).round() as usize).max(16);
    let dof = spec.output.index * DOF_PER_NODE;
    let mut watch = JointWatch::new(model);
    let mut buf = Vec::with_capacity(n_win);
    let mut plan = SpectrumPlan::new(n_win);
    let mut out = Vec::with_capacity((total as usize) / n_win + 1);
    for s in 1..=total {
        if buf.is_empty()
            && let Some(st) = starts.as_deref_mut()
        {
            st.take(integ);
        }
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
