//! Time histories: runs the Newmark–Newton integrator and records node displacements, the
//! supports' displacements, bearing forces, the joints' relative angle and secant stiffness, and the spool speeds.

use std::sync::atomic::{AtomicBool, Ordering};

use crate::model::{BearingKind, GlobalNode, Model, Segment, joint_angle_between};
use crate::rad_s_to_rpm;
use crate::solver::newmark::{Integrator, SolverError, SpeedProfile};
use crate::solver::nonlinear::NlKind;

/// A recorded column: name (with its unit) and values.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Name, ending in its unit, e.g. `HP:3_x_m`.
    pub name: String,
    /// Values, one per recorded sample.
    pub values: Vec<f64>,
}

/// A recorded run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Record {
    /// Columns; the first is time `t_s`.
    pub columns: Vec<Column>,
}

impl Record {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.columns.first().map(|c| c.values.len()).unwrap_or(0)
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.values.as_slice())
    }
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Speed profile.
    pub profile: SpeedProfile,
    /// Simulated time, s.
    pub duration: f64,
    /// Record every n-th step.
    pub stride: usize,
    /// Nodes whose x and y are recorded.
    pub nodes: Vec<GlobalNode>,
    /// Samples before this time (s) are not recorded (a settle window).
    pub record_from: f64,
    /// DOF of each node, as indices into `[x, y, α, β]`.
    pub dofs: Vec<usize>,
}

impl RunSpec {
    /// The scenario's own settings at a constant reference speed (rpm).
    pub fn constant(model: &Model, rpm: f64) -> Self {
        Self {
            profile: SpeedProfile::Constant { rpm },
            duration: model.integrator.duration,
            stride: model.record.stride,
            nodes: model.recorded_nodes(),
            record_from: 0.0,
            dofs: model.record.dofs.clone(),
        }
    }
}

/// Probes: what each column reads from the integrator state.
enum Probe {
    Time,
    Speed(f64),
    Dof(usize),
    /// Force on the inner race of nonlinear element i, component c.
    Element(usize, usize),
    /// A linear ground bearing: −(k u + c u̇) on (x, y), component c.
    GroundLinear {
        dof: usize,
        k: crate::model::elements::Coeffs2,
        c: crate::model::elements::Coeffs2,
        comp: usize,
    },
    JointPhi(usize, usize),
    JointSecant(usize, usize, crate::model::BoltedJoint),
    Iterations,
}

/// Builds the recording probes and column names.
fn probes(model: &Model, integ: &Integrator, spec: &RunSpec) -> (Vec<Probe>, Vec<String>) {
    let mut p = vec![Probe::Time];
    let mut names = vec!["t_s".to_string()];
    for r in &model.rotors {
        p.push(Probe::Speed(r.speed_ratio));
        names.push(format!("speed_{}_rpm", r.name));
    }
    for n in &spec.nodes {
        let label = model.node_label(*n);
        for &c in &spec.dofs {
            let (comp, unit) = [("x", "m"), ("y", "m"), ("alpha", "rad"), ("beta", "rad")][c % 4];
            p.push(Probe::Dof(n.dof() + c % 4));
            names.push(format!("{label}_{comp}_{unit}"));
        }
    }
    // Supports (housings, pedestals): always recorded, their motion is what a casing
    // probe measures.
    for (s, sup) in model.supports.iter().enumerate() {
        for (c, comp) in ["x", "y"].iter().enumerate() {
            p.push(Probe::Dof(model.support_dof(s) + c));
            names.push(format!("{}_{comp}_m", sup.name));
        }
    }
    for b in &model.bearings {
        let nl = integ.elements().iter().position(|e| e.name == b.name);
        for (c, comp) in ["fx", "fy"].iter().enumerate() {
            names.push(format!("{}_{comp}_N", b.name));
            match (nl, &b.kind) {
                (Some(i), _) => p.push(Probe::Element(i, c)),
                (None, BearingKind::Linear { stiffness }) => p.push(Probe::GroundLinear {
                    dof: b.inner.dof(),
                    k: *stiffness,
                    c: b.damping,
                    comp: c,
                }),
                (None, BearingKind::Hertz(_)) => p.push(Probe::Time),
            }
        }
    }
    for (ri, r) in model.rotors.iter().enumerate() {
        for (i, seg) in r.segments.iter().enumerate() {
            if let Segment::Joint { joint, .. } = seg {
                let a = model.node(ri, i).dof();
                let b = model.node(ri, i + 1).dof();
                let tag = format!("joint_{}:{}-{}", r.name, i + 1, i + 2);
                p.push(Probe::JointPhi(a, b));
                names.push(format!("{tag}_phi_rad"));
                p.push(Probe::JointSecant(a, b, *joint));
                names.push(format!("{tag}_k_secant_Nm_per_rad"));
            }
        }
    }
    p.push(Probe::Iterations);
    names.push("newton_iterations".into());
    (p, names)
}

fn read(p: &Probe, integ: &Integrator) -> f64 {
    let q = integ.q();
    match p {
        Probe::Time => integ.time(),
        Probe::Speed(r) => rad_s_to_rpm(r * integ.profile().omega(integ.time())),
        Probe::Dof(d) => q[*d],
        Probe::Element(i, c) => {
            let e = &integ.elements()[*i];
            match e.kind {
                NlKind::Hertz { .. } | NlKind::Linear { .. } => -integ.element_states()[*i].f[*c],
                NlKind::Joint { .. } => integ.element_states()[*i].f[*c],
            }
        }
        Probe::GroundLinear { dof, k, c, comp } => {
            let v = integ.v();
            let (x, y, vx, vy) = (q[*dof], q[dof + 1], v[*dof], v[dof + 1]);
            if *comp == 0 {
                -(k.xx * x + k.xy * y + c.xx * vx + c.xy * vy)
            } else {
                -(k.yx * x + k.yy * y + c.yx * vx + c.yy * vy)
            }
        }
        Probe::JointPhi(a, b) => joint_angle_between(q.as_slice(), *a, *b),
        Probe::JointSecant(a, b, j) => {
            j.secant_stiffness(joint_angle_between(q.as_slice(), *a, *b))
        }
        Probe::Iterations => integ.last_iterations() as f64,
    }
}

/// Runs `spec` on `model`. `progress(step, total)` is called every few thousand steps. On
/// failure the record holds everything up to the failing step, and the error says when and where.
pub fn simulate(
    model: &Model,
    spec: &RunSpec,
    mut progress: impl FnMut(u64, u64),
) -> (Record, Option<SolverError>) {
    simulate_until(model, spec, &AtomicBool::new(false), &mut progress)
}

/// [`simulate`], stopping early (after the step in progress, with what was recorded) when
/// `cancel` is set; the record's last time says where it stopped.
pub fn simulate_until(
    model: &Model,
    spec: &RunSpec,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
) -> (Record, Option<SolverError>) {
    let mut integ = match Integrator::new(model, spec.profile) {
        Ok(i) => i,
        Err(e) => return (Record::default(), Some(e)),
    };
    run_until(&mut integ, model, spec, cancel, progress)
}

/// Runs an existing integrator for `spec.duration` more seconds, recording as `spec` says.
pub fn run_with(
    integ: &mut Integrator,
    model: &Model,
    spec: &RunSpec,
    progress: &mut dyn FnMut(u64, u64),
) -> (Record, Option<SolverError>) {
    run_until(integ, model, spec, &AtomicBool::new(false), progress)
}

/// [`run_with`], stopping early when `cancel` is set (checked every 4096 steps).
pub fn run_until(
    integ: &mut Integrator,
    model: &Model,
    spec: &RunSpec,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
) -> (Record, Option<SolverError>) {
    let mut record = Record::default();
    match run_into(integ, model, spec, cancel, progress, &mut record) {
        Ok(error) => (record, error),
        // An in-memory record takes every row.
        Err(_) => (record, None),
    }
}

/// Where the samples of a run go as they are computed: a [`Record`] in memory, or a file
/// streamed to disk by [`crate::report`] (memory then stays flat with the duration).
pub trait RecordSink {
    /// The column names, once, before the first row; about `rows` rows will follow.
    fn columns(&mut self, names: &[String], rows: usize) -> Result<(), SinkError>;
    /// One sample, a value per column.
    fn row(&mut self, values: &[f64]) -> Result<(), SinkError>;
}

/// Why a sink could not take a sample (a full disk, say).
pub type SinkError = Box<dyn std::error::Error + Send + Sync>;

impl RecordSink for Record {
    fn columns(&mut self, names: &[String], rows: usize) -> Result<(), SinkError> {
        // Sized up front: recording does not allocate in the time loop.
        self.columns = names
            .iter()
            .map(|name| Column {
                name: name.clone(),
                values: Vec::with_capacity(rows),
            })
            .collect();
        Ok(())
    }

    fn row(&mut self, values: &[f64]) -> Result<(), SinkError> {
        for (c, v) in self.columns.iter_mut().zip(values) {
            c.values.push(*v);
        }
        Ok(())
    }
}

/// Runs `integ` for `spec.duration` more seconds, handing every recorded sample to `sink` as
/// it is computed; stops early when `cancel` is set (checked every 4096 steps). Returns the
/// solver's error if the run failed (the samples before it are in the sink), or the sink's
/// error if it could not take a sample.
pub fn run_into(
    integ: &mut Integrator,
    model: &Model,
    spec: &RunSpec,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
    sink: &mut dyn RecordSink,
) -> Result<Option<SolverError>, SinkError> {
    run_into_observed(integ, model, spec, cancel, progress, sink, &mut ())
}

/// Sees the integrator before the first step and after every step of a run (e.g. to take
/// its state at a chosen step); it must not allocate.
pub trait StepObserver {
    /// Called with the integrator after a step (and once before the first).
    fn after_step(&mut self, integ: &Integrator);
}

impl StepObserver for () {
    fn after_step(&mut self, _integ: &Integrator) {}
}

/// [`run_into`], with `observer` shown the integrator before the first step and after each.
pub fn run_into_observed(
    integ: &mut Integrator,
    model: &Model,
    spec: &RunSpec,
    cancel: &AtomicBool,
    progress: &mut dyn FnMut(u64, u64),
    sink: &mut dyn RecordSink,
    observer: &mut dyn StepObserver,
) -> Result<Option<SolverError>, SinkError> {
    let (probes, names) = probes(model, integ, spec);
    let total = (spec.duration / integ.dt()).round() as u64;
    let stride = spec.stride.max(1) as u64;
    sink.columns(&names, (total / stride + 1) as usize)?;
    let t0 = integ.time();
    let mut row = vec![0.0; probes.len()];
    let mut record = |integ: &Integrator, sink: &mut dyn RecordSink| {
        if integ.time() - t0 >= spec.record_from - 1e-12 {
            for (v, p) in row.iter_mut().zip(&probes) {
                *v = read(p, integ);
            }
            sink.row(&row)?;
        }
        Ok::<(), SinkError>(())
    };
    if integ.steps() == 0 {
        record(integ, sink)?;
    }
    let mut error = None;
    observer.after_step(integ);
    for s in 1..=total {
        if let Err(e) = integ.step() {
            error = Some(e);
            break;
        }
        observer.after_step(integ);
        if s % stride == 0 {
            record(integ, sink)?;
        }
        if s % 4096 == 0 {
            progress(s, total);
            if cancel.load(Ordering::Relaxed) {
                break;
            }
        }
    }
    progress(total, total);
    Ok(error)
}
