//! The check of a time series (`simulate --check-dt`): the end of the run again from its
//! state at the restart, at `dt/2` and `2·dt`, compared channel by channel; and the step chosen
//! for an accuracy target from a short trial.

use std::sync::atomic::{AtomicBool, Ordering};

use nalgebra::DVector;
use serde::Serialize;

use super::{
    AccuracyError, ChannelKind, CheckPlan, DEFAULT_WINDOW_S, MATERIAL, SIGNIFICANT_PEAK, Verdict,
    converging, not_smooth, percent, plan, richardson,
};
use crate::analysis::transient::{
    Record, RecordSink, RunSpec, SinkError, StepObserver, run_into, run_into_observed,
};
use crate::model::Model;
use crate::solver::newmark::Integrator;

/// Takes the main run's state at the restart step; sized once.
#[derive(Debug, Clone)]
pub struct Snapshot {
    step: u64,
    taken: bool,
    t: f64,
    q: DVector<f64>,
    v: DVector<f64>,
}

impl Snapshot {
    /// A snapshot of `n_dof` DOF at `step`.
    pub fn new(step: u64, n_dof: usize) -> Self {
        Self {
            step,
            taken: false,
            t: 0.0,
            q: DVector::zeros(n_dof),
            v: DVector::zeros(n_dof),
        }
    }
}

impl StepObserver for Snapshot {
    fn after_step(&mut self, integ: &Integrator) {
        if !self.taken && integ.steps() == self.step {
            self.t = integ.time();
            self.q.copy_from(integ.q());
            self.v.copy_from(integ.v());
            self.taken = true;
        }
    }
}

/// A sink that passes every sample on and keeps those of the window (from `from_s`, by the
/// first column, time), in storage sized when the columns are known (no allocation per
/// sample).
pub struct WindowTee<'a> {
    inner: &'a mut dyn RecordSink,
    from_s: f64,
    capacity: usize,
    names: Vec<String>,
    values: Vec<f64>,
}

impl<'a> WindowTee<'a> {
    /// Wraps `inner`; keeps the samples at or after `from_s` (about `capacity` of them).
    pub fn new(inner: &'a mut dyn RecordSink, from_s: f64, capacity: usize) -> Self {
        Self {
            inner,
            from_s,
            capacity,
            names: Vec::new(),
            values: Vec::new(),
        }
    }

    /// The column names and the window's samples, one row each.
    pub fn into_window(self) -> (Vec<String>, Vec<Vec<f64>>) {
        let n = self.names.len().max(1);
        let rows = self.values.chunks(n).map(<[f64]>::to_vec).collect();
        (self.names, rows)
    }
}

impl RecordSink for WindowTee<'_> {
    fn columns(&mut self, names: &[String], rows: usize) -> Result<(), SinkError> {
        self.names = names.to_vec();
        self.values = Vec::with_capacity(self.capacity * names.len());
        self.inner.columns(names, rows)
    }

    fn row(&mut self, values: &[f64]) -> Result<(), SinkError> {
        if values.first().is_some_and(|t| *t >= self.from_s - 1e-9) {
            self.values.extend_from_slice(values);
        }
        self.inner.row(values)
    }
}

/// The error estimate of one channel.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelError {
    /// Column name.
    pub name: String,
    /// What it measures.
    pub kind: ChannelKind,
    /// Estimated time-step error, largest over the window, in the channel's unit.
    pub error: f64,
    /// Largest |value| over the window, in the channel's unit.
    pub peak: f64,
    /// `error / peak`.
    pub relative: f64,
    /// Observed order of convergence `log2((x_2dt − x_dt)/(x_dt − x_dt/2))`, where the
    /// `2·dt` run could be made and differs from `dt` by at least 0.1% of the peak.
    pub observed_order: Option<f64>,
    /// Whether the channel takes part in its kind's figures (its peak is not negligible).
    pub significant: bool,
}

/// The worst channel of a kind.
#[derive(Debug, Clone, Serialize)]
pub struct KindError {
    /// Kind.
    pub kind: ChannelKind,
    /// Largest relative error of its significant channels.
    pub relative: f64,
    /// That channel.
    pub worst: String,
    /// Its error, in its unit.
    pub error: f64,
    /// Lowest and highest observed order over the kind's channels.
    pub order_range: Option<(f64, f64)>,
}

/// The time-step check of a run.
#[derive(Debug, Clone, Serialize)]
pub struct DtReport {
    /// Where it restarted and what it compared.
    pub plan: CheckPlan,
    /// Per channel.
    pub channels: Vec<ChannelError>,
    /// Per kind, worst channel first within each.
    pub kinds: Vec<KindError>,
    /// Whether to believe it.
    pub verdict: Verdict,
}

impl DtReport {
    /// The worst relative error over displacements and bearing forces (what `--accuracy`
    /// bounds).
    pub fn governing(&self) -> f64 {
        self.kinds
            .iter()
            .filter(|k| k.kind.governs())
            .map(|k| k.relative)
            .fold(0.0, f64::max)
    }

    /// One line per kind, for the console and file headers: `bearing forces: 3.9% (b1_fx_N)`,
    /// or why no figure is given.
    pub fn lines(&self) -> Vec<String> {
        if let Verdict::Untrusted(why) = &self.verdict {
            return vec![format!("no estimate: {why}")];
        }
        self.kinds
            .iter()
            .map(|k| {
                format!(
                    "{}: {} (worst {}{})",
                    k.kind.label(),
                    percent(k.relative),
                    k.worst,
                    k.order_range.map_or(String::new(), |(a, b)| {
                        if (b - a) < 0.05 {
                            format!(", observed order {a:.2}")
                        } else {
                            format!(", observed order {a:.2}–{b:.2}")
                        }
                    })
                )
            })
            .collect()
    }

    /// One short line for a picture's overlay: the displacements' and bearing forces' errors.
    pub fn overlay_line(&self) -> String {
        if matches!(self.verdict, Verdict::Untrusted(_)) {
            return format!(
                "dt = {:e} s: time-step error not estimable (not smooth in dt)",
                self.plan.dt_s
            );
        }
        let parts: Vec<String> = self
            .kinds
            .iter()
            .filter(|k| k.kind.governs())
            .map(|k| format!("{} {}", k.kind.label(), percent(k.relative)))
            .collect();
        format!(
            "time-step error (dt = {:e} s): {}",
            self.plan.dt_s,
            parts.join(", ")
        )
    }

    /// `(key, value)` pairs for file headers (`dt_error_bearing_force = 3.9%` ...).
    pub fn settings(&self) -> Vec<(String, String)> {
        let mut out = vec![(
            "dt_check".to_string(),
            format!(
                "dt = {:e} s against dt/2{} over t = {}–{} s, restarted at {} s; {}",
                self.plan.dt_s,
                if matches!(self.verdict, Verdict::Unverified(_)) {
                    ""
                } else {
                    " and 2·dt"
                },
                crate::model::show(self.plan.window_from_s),
                crate::model::show(self.plan.end_s),
                crate::model::show(self.plan.restart_s()),
                match &self.verdict {
                    Verdict::Trusted => "second order observed".to_string(),
                    Verdict::Untrusted(w) => format!("UNTRUSTED: {w}"),
                    Verdict::Unverified(w) => format!("order not verified: {w}"),
                }
            ),
        )];
        if !matches!(self.verdict, Verdict::Untrusted(_)) {
            for k in &self.kinds {
                out.push((
                    format!("dt_error_{}", k.kind.key()),
                    format!("{} ({})", percent(k.relative), k.worst),
                ));
            }
        }
        out
    }
}

/// One check level's samples of the window, by sample index of the main run's grid.
struct Level {
    /// Rows of the main run's grid: `None` where this level has no sample.
    rows: Vec<Option<Vec<f64>>>,
}

/// Runs `model` (whose `dt` is the run's) again from `snap` at step `dt·factor` over the
/// plan's stretch and returns its window samples on the main run's grid.
fn level(
    model: &Model,
    spec: &RunSpec,
    plan: &CheckPlan,
    snap: &Snapshot,
    factor: f64,
    grid: usize,
    cancel: &AtomicBool,
) -> Result<Level, AccuracyError> {
    let mut m = model.clone();
    let h = plan.dt_s * factor;
    m.integrator.dt = h;
    let err = |source| AccuracyError::Run { dt: h, source };
    let mut integ = Integrator::resume(&m, spec.profile, snap.t, &snap.q, &snap.v).map_err(err)?;
    // Samples at the main run's sample times (every other one for 2·dt).
    let stride = if factor < 1.0 {
        2 * plan.stride
    } else {
        plan.stride
    };
    let run = RunSpec {
        duration: plan.end_s - snap.t,
        stride,
        record_from: plan.window_from_s - snap.t,
        ..spec.clone()
    };
    let mut record = Record::default();
    let failed = run_into(&mut integ, &m, &run, cancel, &mut |_, _| {}, &mut record)
        .map_err(|e| AccuracyError::Empty(e.to_string()))?;
    if let Some(e) = failed {
        return Err(err(e));
    }
    if cancel.load(Ordering::Relaxed) {
        return Err(AccuracyError::Interrupted);
    }
    let sample = plan.dt_s * plan.stride as f64;
    let mut rows = vec![None; grid];
    let n = record.len();
    for i in 0..n {
        let t = record.columns[0].values[i];
        let k = ((t - plan.window_from_s) / sample).round();
        if k >= 0.0 && (k as usize) < grid {
            rows[k as usize] = Some(record.columns.iter().map(|c| c.values[i]).collect());
        }
    }
    Ok(Level { rows })
}

/// Estimates the time-step error of the window of a finished run: `base` are the main run's
/// window samples (from [`WindowTee`]) with their column `names`, `snap` its state at the
/// restart.
pub fn estimate(
    model: &Model,
    spec: &RunSpec,
    plan: &CheckPlan,
    snap: &Snapshot,
    names: &[String],
    base: &[Vec<f64>],
    cancel: &AtomicBool,
) -> Result<DtReport, AccuracyError> {
    if !snap.taken || base.is_empty() {
        return Err(AccuracyError::Empty(format!(
            "{} samples, restart state {}",
            base.len(),
            if snap.taken { "taken" } else { "missing" }
        )));
    }
    let grid = base.len();
    let half = level(model, spec, plan, snap, 0.5, grid, cancel)?;
    let mut double_model = model.clone();
    double_model.integrator.dt = 2.0 * plan.dt_s;
    let double = match double_model.check_time_step(spec.profile.max_rpm()) {
        Ok(()) => Ok(level(model, spec, plan, snap, 2.0, grid, cancel)?),
        Err(why) => Err(format!("2·dt = {:e} s: {why}", 2.0 * plan.dt_s)),
    };
    let mut channels = Vec::new();
    for (c, name) in names.iter().enumerate() {
        let Some(kind) = ChannelKind::of(name) else {
            continue;
        };
        let (mut diff, mut peak) = (0.0_f64, 0.0_f64);
        let (mut coarse, mut fine) = (0.0_f64, 0.0_f64);
        for (k, b) in base.iter().enumerate() {
            let Some(h) = &half.rows[k] else { continue };
            diff = diff.max((b[c] - h[c]).abs());
            peak = peak.max(h[c].abs());
            if let Ok(d) = &double
                && let Some(d) = &d.rows[k]
            {
                coarse = coarse.max((d[c] - b[c]).abs());
                fine = fine.max((b[c] - h[c]).abs());
            }
        }
        let observed_order = (double.is_ok() && coarse >= MATERIAL * peak && fine > 0.0)
            .then(|| (coarse / fine).log2());
        let error = richardson(diff, observed_order);
        channels.push(ChannelError {
            name: name.clone(),
            kind,
            error,
            peak,
            relative: if peak > 0.0 { error / peak } else { 0.0 },
            observed_order,
            significant: false,
        });
    }
    let kinds = summarise(&mut channels);
    let verdict = verdict(&channels, double.err());
    Ok(DtReport {
        plan: *plan,
        channels,
        kinds,
        verdict,
    })
}

/// Marks the significant channels and gives each kind's worst.
fn summarise(channels: &mut [ChannelError]) -> Vec<KindError> {
    let mut kinds: Vec<ChannelKind> = channels.iter().map(|c| c.kind).collect();
    kinds.sort();
    kinds.dedup();
    let mut out = Vec::new();
    for kind in kinds {
        let top = channels
            .iter()
            .filter(|c| c.kind == kind)
            .map(|c| c.peak)
            .fold(0.0, f64::max);
        for c in channels.iter_mut().filter(|c| c.kind == kind) {
            c.significant = c.peak > 0.0 && c.peak >= SIGNIFICANT_PEAK * top;
        }
        let of_kind = || channels.iter().filter(|c| c.kind == kind && c.significant);
        let Some(worst) = of_kind().max_by(|a, b| a.relative.total_cmp(&b.relative)) else {
            continue;
        };
        let orders: Vec<f64> = of_kind().filter_map(|c| c.observed_order).collect();
        let order_range = (!orders.is_empty()).then(|| {
            (
                orders.iter().copied().fold(f64::INFINITY, f64::min),
                orders.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            )
        });
        out.push(KindError {
            kind,
            relative: worst.relative,
            worst: worst.name.clone(),
            error: worst.error,
            order_range,
        });
    }
    out
}

/// Trusted where every significant channel with a measurable difference converges at about
/// the second order.
fn verdict(channels: &[ChannelError], no_double: Option<String>) -> Verdict {
    if let Some(why) = no_double {
        return Verdict::Unverified(why);
    }
    let off: Vec<String> = channels
        .iter()
        .filter(|c| c.significant)
        .filter(|c| !converging(c.observed_order))
        .map(|c| {
            format!(
                "{} converges at order {:.2}",
                c.name,
                c.observed_order.unwrap_or(f64::NAN)
            )
        })
        .collect();
    not_smooth(off)
}

/// A sink that drops every sample (a trial run keeps only its window, through [`WindowTee`]).
struct Discard;

impl RecordSink for Discard {
    fn columns(&mut self, _names: &[String], _rows: usize) -> Result<(), SinkError> {
        Ok(())
    }
    fn row(&mut self, _values: &[f64]) -> Result<(), SinkError> {
        Ok(())
    }
}

/// What a checked run gave.
#[derive(Debug)]
pub struct Checked {
    /// The solver's error, if the run failed (the check is then not made).
    pub solver_error: Option<crate::solver::newmark::SolverError>,
    /// The check, where the run finished (`None` if it failed or was interrupted).
    pub report: Option<Result<DtReport, AccuracyError>>,
}

/// Runs `integ` (fresh, at the model's `dt`) under `spec` into `sink` as
/// [`run_into`] does, then checks its time step as `plan` says.
pub fn run_into_checked(
    integ: &mut Integrator,
    model: &Model,
    spec: &RunSpec,
    plan: &CheckPlan,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
    sink: &mut dyn RecordSink,
) -> Result<Checked, SinkError> {
    let mut snap = Snapshot::new(plan.restart_step, integ.q().len());
    let window_samples =
        ((plan.end_s - plan.window_from_s) / (plan.dt_s * plan.stride as f64)).ceil() as usize + 2;
    let mut tee = WindowTee::new(sink, plan.window_from_s, window_samples);
    let solver_error =
        run_into_observed(integ, model, spec, cancel, progress, &mut tee, &mut snap)?;
    let (names, base) = tee.into_window();
    let report = (solver_error.is_none() && !cancel.load(Ordering::Relaxed))
        .then(|| estimate(model, spec, plan, &snap, &names, &base, cancel));
    Ok(Checked {
        solver_error,
        report,
    })
}

/// Length of the trial run that `--accuracy` measures on (the start of the run), s.
pub const TRIAL_S: f64 = 2.0;

/// Largest predicted error accepted for a candidate step, as a share of the target (the
/// estimate itself is checked after).
const CHOICE_MARGIN: f64 = 0.8;

/// A time step chosen for an accuracy target.
#[derive(Debug, Clone, Serialize)]
pub struct DtChoice {
    /// The chosen step, s: the output interval divided by a whole number.
    pub dt_s: f64,
    /// The record stride at that step (the output interval is kept).
    pub stride: usize,
    /// The governing estimated error at the scenario's step, in the trial.
    pub error_at_scenario_dt: f64,
    /// The governing estimated error at the chosen step, in the trial.
    pub error_at_chosen_dt: f64,
    /// The worst channel at the chosen step.
    pub worst: String,
    /// Trial length, s.
    pub trial_s: f64,
}

/// Runs `spec` on `model` (recording nothing) and checks its time step over the last
/// `window` s: what a command that shows a run without recording it (an export) reports.
pub fn check_run(
    model: &Model,
    spec: &RunSpec,
    window: f64,
    cancel: &AtomicBool,
) -> Result<DtReport, AccuracyError> {
    let plan = plan(model, &spec.profile, spec.duration, spec.stride, window)?;
    let run = RunSpec {
        record_from: 0.0,
        ..spec.clone()
    };
    let dt = model.integrator.dt;
    let mut integ =
        Integrator::new(model, spec.profile).map_err(|source| AccuracyError::Run { dt, source })?;
    let checked = run_into_checked(
        &mut integ,
        model,
        &run,
        &plan,
        cancel,
        &mut |_, _| {},
        &mut Discard,
    )
    .map_err(|e| AccuracyError::Empty(e.to_string()))?;
    if let Some(source) = checked.solver_error {
        return Err(AccuracyError::Run { dt, source });
    }
    checked.report.ok_or(AccuracyError::Interrupted)?
}

/// The trial's check at the model's own `dt`: the run's first [`TRIAL_S`] s, its second half
/// compared (or the last `window` s, if shorter).
fn trial(
    model: &Model,
    spec: &RunSpec,
    window: f64,
    cancel: &AtomicBool,
) -> Result<DtReport, AccuracyError> {
    let duration = spec.duration.min(TRIAL_S);
    let run = RunSpec {
        duration,
        ..spec.clone()
    };
    let report = check_run(model, &run, window.min(duration / 2.0), cancel)?;
    if let Verdict::Untrusted(why) = &report.verdict {
        return Err(AccuracyError::NoChoice(why.clone()));
    }
    Ok(report)
}

/// Chooses the largest step that divides the output interval (`stride · dt` of `model`) a
/// whole number of times and keeps the estimated error of displacements and bearing forces
/// below `tol` (a fraction): measured on a trial of the run's first [`TRIAL_S`] s at the
/// scenario's step, scaled as dt² (the method's order, checked by the trial), and confirmed
/// by a trial at the chosen step.
pub fn choose_dt(
    model: &Model,
    spec: &RunSpec,
    tol: f64,
    cancel: &AtomicBool,
) -> Result<DtChoice, AccuracyError> {
    let window = DEFAULT_WINDOW_S;
    let dt0 = model.integrator.dt;
    let first = trial(model, spec, window, cancel)?;
    let e0 = first.governing();
    let interval = dt0 * spec.stride as f64;
    let rpm = spec.profile.max_rpm();
    let fits = |m: usize| {
        let mut c = model.clone();
        c.integrator.dt = interval / m as f64;
        c.check_time_step(rpm).is_ok().then_some(c)
    };
    // Smallest divisor m whose predicted error is within the margin.
    let mut m = (1..=4096)
        .find(|&m| {
            let h = interval / m as f64;
            e0 * (h / dt0).powi(2) <= CHOICE_MARGIN * tol && fits(m).is_some()
        })
        .ok_or_else(|| {
            AccuracyError::NoChoice(format!(
                "the error at dt = {dt0:e} s is {}, and no step down to 1/4096 of the output \
                 interval is predicted to reach {}",
                percent(e0),
                percent(tol)
            ))
        })?;
    for _ in 0..4 {
        let Some(candidate) = fits(m) else { break };
        let spec_m = RunSpec {
            stride: m,
            ..spec.clone()
        };
        let at = trial(&candidate, &spec_m, window, cancel)?;
        let e = at.governing();
        if e <= tol {
            let worst = at
                .kinds
                .iter()
                .filter(|k| k.kind.governs())
                .max_by(|a, b| a.relative.total_cmp(&b.relative))
                .map(|k| k.worst.clone())
                .unwrap_or_default();
            return Ok(DtChoice {
                dt_s: interval / m as f64,
                stride: m,
                error_at_scenario_dt: e0,
                error_at_chosen_dt: e,
                worst,
                trial_s: spec.duration.min(TRIAL_S),
            });
        }
        m *= 2;
    }
    Err(AccuracyError::NoChoice(format!(
        "the estimated error did not fall below {} as the step was refined (down to {:e} s)",
        percent(tol),
        interval / m as f64
    )))
}
