//! Speed sweeps: at each reference speed, integrate past the transient (a settle window,
//! starting from the previous speed's state when continuation is on), then record a window and
//! reduce it to the amplitude–frequency curve, the cascade spectrum and the joint's secant
//! stiffness range. Only those reductions are kept, never the histories, so memory stays flat
//! with the number of speeds.
//!
//! The speed list is cut into [`SweepSpec::chunks`] contiguous chunks, run on whichever worker
//! thread of the caller's rayon pool is free; within a chunk each speed continues from the last
//! one's state with the unbalance and cage phases carried on, as on a test rig that steps its
//! speed, and each chunk's first speed settles from rest. The chunks, not the threads, decide
//! the results: a sweep gives the same numbers on one core as on sixteen.

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::spectrum::{self, SpectrumPlan};
use crate::model::{DOF_PER_NODE, GlobalNode, Model, joint_angle, joint_angle_between, show};
use crate::solver::newmark::{Integrator, SolverError, SpeedProfile, WatchDof};

/// What a sweep does.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepSpec {
    /// Reference speeds, rpm.
    pub speeds_rpm: Vec<f64>,
    /// Settle time at each speed, s (before recording).
    pub settle_s: f64,
    /// Settle time at the first speed of each chunk (from rest), s.
    pub first_settle_s: f64,
    /// Record window, s (its inverse is the spectral resolution).
    pub record_s: f64,
    /// Start each speed from the previous speed's state.
    pub continuation: bool,
    /// Node whose x displacement is the output (default: the bolted joint's first node).
    pub output: GlobalNode,
    /// Highest cascade frequency kept, Hz.
    pub fmax_hz: f64,
    /// Continuation chunks: the speed list is cut into this many contiguous pieces (fewer when
    /// there are fewer speeds), each starting from rest at its first speed. The results depend
    /// on it (a chunk's first speed settles from rest, not from the speed before); how many
    /// threads run the chunks does not change them. 1 is one unbroken sweep.
    pub chunks: usize,
}

/// Chunks of a sweep unless told otherwise: the paper's sweep on both cores of a two-core
/// machine, as every figure of this project was computed.
pub const DEFAULT_CHUNKS: usize = 2;

impl SweepSpec {
    /// The speeds of each continuation chunk, in the order run.
    pub fn chunk_speeds(&self) -> Vec<&[f64]> {
        let n = self.speeds_rpm.len();
        let pieces = self.chunks.clamp(1, n.max(1));
        self.speeds_rpm.chunks(n.div_ceil(pieces).max(1)).collect()
    }

    /// The speeds (rpm) at which a chunk starts from rest.
    pub fn chunk_starts(&self) -> Vec<f64> {
        self.chunk_speeds()
            .iter()
            .filter_map(|c| c.first().copied())
            .collect()
    }
}

/// The reduction of one speed.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedPoint {
    /// Reference speed, rpm.
    pub rpm: f64,
    /// Half peak-to-peak of the output x over the record window, m.
    pub half_pp: f64,
    /// Half peak-to-peak over the first and over the second half of the record window, m:
    /// equal (to the sampling) for a response that repeats within half a window, apart for one
    /// still settling, jumping between branches or beating slower than that. See
    /// [`SpeedPoint::half_pp_change`].
    pub half_pp_halves: [f64; 2],
    /// Amplitude of the output x at 1× of each rotor's speed, m.
    pub one_x: Vec<f64>,
    /// Smallest and largest secant bending stiffness of the first joint, N·m/rad (NaN if none).
    pub k_joint_min: f64,
    /// Largest secant stiffness, N·m/rad.
    pub k_joint_max: f64,
    /// Largest joint relative angle Φ, rad.
    pub phi_max: f64,
    /// Amplitude spectrum of the output x up to `fmax_hz` (Hann, amplitude-corrected), m.
    pub spectrum: Vec<f64>,
    /// Bin width of `spectrum`, Hz.
    pub df_hz: f64,
    /// Set if the solver failed at this speed.
    pub error: Option<String>,
    /// Where the speed's run started (to run it again, e.g. at another time step).
    pub start: Option<SpeedStart>,
}

/// Largest change of the half peak-to-peak between the two halves of a record window, as a
/// share of the whole window's, for a speed to count as steady (10%).
pub const STEADY_TOLERANCE: f64 = 0.10;

impl SpeedPoint {
    /// How much the half peak-to-peak changed over the record window: (second half − first
    /// half) / whole window, between −1 and 1; 0 for a window without motion, NaN for a failed
    /// speed.
    pub fn half_pp_change(&self) -> f64 {
        let [a, b] = self.half_pp_halves;
        if self.half_pp > 0.0 {
            (b - a) / self.half_pp
        } else if self.half_pp == 0.0 {
            0.0
        } else {
            f64::NAN
        }
    }

    /// Whether the amplitude held within [`STEADY_TOLERANCE`] over the record window. A speed
    /// that is not steady has an amplitude that depends on when it was recorded: a longer
    /// settle (or record) window shows where it goes.
    pub fn is_steady(&self) -> bool {
        self.half_pp_change().abs() <= STEADY_TOLERANCE
    }
}

/// How a speed's run started: from the previous speed's state (continuation) or from rest,
/// at rotor angle `theta0`, settling `settle_s` before its record window.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedStart {
    /// Displacements (m, rad) and velocities carried over; `None` from rest.
    pub state: Option<(nalgebra::DVector<f64>, nalgebra::DVector<f64>)>,
    /// Reference rotor angle at the start, rad.
    pub theta0: f64,
    /// Settling before the record window, s.
    pub settle_s: f64,
}

/// Follows the first bolted joint's relative angle Φ and secant stiffness over a window.
#[derive(Debug, Clone)]
pub struct JointWatch {
    joint: Option<(usize, usize, crate::model::BoltedJoint)>,
    /// Smallest secant stiffness seen, N·m/rad (NaN without a joint).
    pub k_min: f64,
    /// Largest secant stiffness seen, N·m/rad.
    pub k_max: f64,
    /// Largest Φ seen, rad.
    pub phi_max: f64,
}

impl JointWatch {
    /// Watches the model's first joint, if it has one.
    pub fn new(model: &Model) -> Self {
        let joint = model
            .first_joint()
            .map(|(ri, n, j)| (model.node(ri, n).dof(), model.node(ri, n + 1).dof(), j));
        let mut w = Self {
            joint,
            k_min: 0.0,
            k_max: 0.0,
            phi_max: 0.0,
        };
        w.reset();
        w
    }

    /// Starts a new window.
    pub fn reset(&mut self) {
        let none = self.joint.is_none();
        self.k_min = if none { f64::NAN } else { f64::INFINITY };
        self.k_max = if none { f64::NAN } else { f64::NEG_INFINITY };
        self.phi_max = if none { f64::NAN } else { 0.0 };
    }

    /// The displacements a step's observation needs: the output DOF `out_dof`, then the
    /// joint's two relative rotations (if there is a joint), for [`Integrator::watching`].
    pub fn watch_dofs(&self, out_dof: usize) -> Vec<WatchDof> {
        let mut w = vec![(out_dof, None)];
        if let Some((a, b, _)) = &self.joint {
            w.push((a + 2, Some(b + 2)));
            w.push((a + 3, Some(b + 3)));
        }
        w
    }

    /// Takes in the displacements `q` of one step.
    pub fn observe(&mut self, q: &nalgebra::DVector<f64>) {
        if let Some(&(a, b, _)) = self.joint.as_ref() {
            self.observe_angle(joint_angle_between(q.as_slice(), a, b));
        }
    }

    /// Takes in the joint's relative rotations (rad) of one step, as
    /// [`JointWatch::watch_dofs`] lists them after the output.
    pub fn observe_relative(&mut self, rel: [f64; 2]) {
        self.observe_angle(joint_angle(rel));
    }

    /// Takes in the joint's relative angle Φ (rad) of one step.
    fn observe_angle(&mut self, phi: f64) {
        if let Some((_, _, j)) = &self.joint {
            let k = j.secant_stiffness(phi);
            self.k_min = self.k_min.min(k);
            self.k_max = self.k_max.max(k);
            self.phi_max = self.phi_max.max(phi);
        }
    }
}

/// Settles `settle_s` (s) at the integrator's constant speed, then records the output DOF's
/// displacement of every step into `xbuf` and shows the joint to `watch` (reset first): on
/// the modal form where it applies ([`Integrator::watching`]), which keeps only those
/// displacements current at each step.
fn record_window(
    integ: &mut Integrator,
    settle_s: f64,
    dt: f64,
    out_dof: usize,
    xbuf: &mut [f64],
    watch: &mut JointWatch,
) -> Result<(), SolverError> {
    let dofs = watch.watch_dofs(out_dof);
    let mut run = integ.watching(&dofs)?;
    for _ in 0..(settle_s / dt).round() as usize {
        run.step()?;
    }
    watch.reset();
    for x in xbuf.iter_mut() {
        run.step()?;
        let v = run.values();
        *x = v[0];
        if let [_, a, b] = *v {
            watch.observe_relative([a, b]);
        }
    }
    Ok(())
}

/// Amplitude of a sinusoid at `f` Hz in `x` (sampled every `dt`), from a Hann-windowed DFT at
/// exactly that frequency ([`spectrum::tone`]; a sweep's windows reuse their plan's window).
pub fn tone_amplitude(x: &[f64], dt: f64, f: f64) -> f64 {
    if x.len() < 2 {
        return 0.0;
    }
    let (window, gain) = spectrum::hann(x.len());
    spectrum::tone(x, &window, gain, dt, f)
}

/// Reduces one recorded window of the output's x (`x`, m, sampled every `dt` s) at reference
/// speed `rpm` to a [`SpeedPoint`]: half peak-to-peak (of the whole window and of each half),
/// 1× of each rotor, the spectrum up to
/// `fmax_hz` (through `plan`, which must have `x.len()` samples) and the joint's range seen by
/// `watch`. The sweep and the run-up both reduce their windows here.
pub fn reduce_window(
    model: &Model,
    rpm: f64,
    x: &[f64],
    dt: f64,
    fmax_hz: f64,
    watch: &JointWatch,
    plan: &mut SpectrumPlan,
) -> SpeedPoint {
    let (lo, hi) = range(x);
    let half = x.len() / 2;
    let halves = [&x[..half], &x[half..]].map(|h| {
        let (l, h) = range(h);
        0.5 * (h - l)
    });
    let w = rpm / 60.0;
    let one_x = model
        .rotors
        .iter()
        .map(|r| plan.tone_amplitude(x, dt, (r.speed_ratio * w).abs()))
        .collect();
    let mut spectrum = Vec::with_capacity(plan.len() / 2 + 1);
    plan.half_into(|i| x[i], &mut spectrum);
    let df = 1.0 / (plan.len() as f64 * dt);
    // Bins up to fmax_hz (all of them for an fmax above Nyquist).
    let bins = (fmax_hz / df.max(1e-12)).floor();
    let keep = if bins < spectrum.len() as f64 {
        bins as usize + 1
    } else {
        spectrum.len()
    }
    .min(spectrum.len());
    spectrum.truncate(keep);
    SpeedPoint {
        rpm,
        half_pp: 0.5 * (hi - lo),
        half_pp_halves: halves,
        one_x,
        k_joint_min: watch.k_min,
        k_joint_max: watch.k_max,
        phi_max: watch.phi_max,
        spectrum,
        df_hz: df,
        error: None,
        start: None,
    }
}

/// Smallest and largest value of `x` (±∞ reversed for an empty slice).
fn range(x: &[f64]) -> (f64, f64) {
    x.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        })
}

/// A speed at which the run failed: every figure NaN, the error kept.
fn failed_point(model: &Model, rpm: f64, error: String) -> SpeedPoint {
    SpeedPoint {
        rpm,
        half_pp: f64::NAN,
        half_pp_halves: [f64::NAN; 2],
        one_x: vec![f64::NAN; model.rotors.len()],
        k_joint_min: f64::NAN,
        k_joint_max: f64::NAN,
        phi_max: f64::NAN,
        spectrum: Vec::new(),
        df_hz: 0.0,
        error: Some(error),
        start: None,
    }
}

/// Runs one chunk of speeds in order; `emit` receives each point as it is done. Stops early
/// when `cancel` is set. One integrator serves the whole chunk: each speed restarts it
/// ([`Integrator::restart`]: `K̂` refactored at the new speed, no reassembly of the model).
fn run_chunk(
    model: &Model,
    spec: &SweepSpec,
    speeds: &[f64],
    cancel: &AtomicBool,
    emit: &(dyn Fn(SpeedPoint) + Sync),
) {
    let Some(&first) = speeds.first() else {
        return;
    };
    let dt = model.integrator.dt;
    if let Some(why) = speeds
        .iter()
        .find_map(|&rpm| window_problem(model, spec.record_s, rpm))
    {
        // Refused before any step: nothing could be reduced from such a window.
        for &rpm in speeds {
            emit(failed_point(model, rpm, format!("record window {why}")));
        }
        return;
    }
    let n_rec = (spec.record_s / dt).round() as usize;
    let mut xbuf = vec![0.0; n_rec];
    let mut plan = SpectrumPlan::new(n_rec);
    let mut watch = JointWatch::new(model);
    let out_dof = spec.output.index * DOF_PER_NODE;
    let mut integ = match Integrator::new(
        model,
        SpeedProfile::ConstantFrom {
            rpm: first,
            theta0: 0.0,
        },
    ) {
        Ok(i) => Some(i),
        Err(e) => {
            for &rpm in speeds {
                emit(failed_point(model, rpm, e.to_string()));
            }
            return;
        }
    };
    // Whether the integrator holds the previous speed's final state to continue from.
    let mut carried = false;
    for &rpm in speeds {
        if cancel.load(Ordering::Relaxed) {
            return;
        }
        let Some(integ) = integ.as_mut() else {
            return;
        };
        let theta0 = if carried {
            integ.profile().theta(integ.time())
        } else {
            0.0
        };
        let profile = SpeedProfile::ConstantFrom { rpm, theta0 };
        let continue_from = carried && spec.continuation;
        let settle = if continue_from {
            spec.settle_s
        } else {
            spec.first_settle_s
        };
        let result = (|| -> Result<SpeedPoint, SolverError> {
            let state = if continue_from {
                let (q, v) = (integ.q().clone(), integ.v().clone());
                integ.restart(profile, Some((&q, &v)))?;
                Some((q, v))
            } else {
                integ.restart(profile, None)?;
                None
            };
            let start = SpeedStart {
                state,
                theta0,
                settle_s: settle,
            };
            record_window(integ, settle, dt, out_dof, &mut xbuf, &mut watch)?;
            let mut point = reduce_window(model, rpm, &xbuf, dt, spec.fmax_hz, &watch, &mut plan);
            point.start = Some(start);
            Ok(point)
        })();
        match result {
            Ok(p) => {
                carried = true;
                emit(p)
            }
            Err(e) => {
                carried = false;
                emit(failed_point(model, rpm, e.to_string()));
            }
        }
    }
}

/// Runs the sweep's chunks ([`SweepSpec::chunk_speeds`]) on the current rayon pool, a chunk at
/// a time per worker. `emit` is called from the workers as each speed finishes (in any order
/// across chunks). Returns when all chunks are done or cancelled.
pub fn run_sweep(
    model: &Model,
    spec: &SweepSpec,
    cancel: &AtomicBool,
    emit: &(dyn Fn(SpeedPoint) + Sync),
) {
    spec.chunk_speeds()
        .par_iter()
        .for_each(|c| run_chunk(model, spec, c, cancel, emit));
}

/// A resonance peak of the amplitude–frequency curve.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Peak {
    /// Reference speed of the peak, rpm (parabolic interpolation between points).
    pub rpm: f64,
    /// Half peak-to-peak amplitude there, m.
    pub amplitude_m: f64,
    /// How much the peak stands above the lowest point within ±`window` rpm (ratio).
    pub prominence: f64,
}

impl Peak {
    /// The speed of `pts` whose amplitude this peak is (the peak's speed is the vertex of a
    /// parabola, between speeds).
    pub fn measured_at<'a>(&self, pts: &'a [SpeedPoint]) -> Option<&'a SpeedPoint> {
        pts.iter().find(|q| q.half_pp == self.amplitude_m)
    }
}

/// Fewest samples a record window may hold.
pub const MIN_WINDOW_SAMPLES: usize = 16;

/// Fewest revolutions of the slowest turning rotor a record window must hold for its 1×
/// amplitude and its spectrum to mean anything.
pub const MIN_WINDOW_REVOLUTIONS: f64 = 1.0;

/// Why a record window of `window_s` seconds cannot be reduced at reference speed `rpm`
/// (rpm) on `model`: fewer than [`MIN_WINDOW_SAMPLES`] steps, or fewer than
/// [`MIN_WINDOW_REVOLUTIONS`] revolutions of the slowest turning rotor. `None` when it can.
pub fn window_problem(model: &Model, window_s: f64, rpm: f64) -> Option<String> {
    let dt = model.integrator.dt;
    let n = (window_s / dt).round();
    // NaN (a non-finite window) fails this too.
    if n.is_nan() || n < MIN_WINDOW_SAMPLES as f64 {
        return Some(format!(
            "{} s holds {} time steps of {} s; give at least {} s ({MIN_WINDOW_SAMPLES} steps)",
            show(window_s),
            show(n),
            show(dt),
            show(MIN_WINDOW_SAMPLES as f64 * dt)
        ));
    }
    let slowest = model
        .rotors
        .iter()
        .map(|r| (r.speed_ratio * rpm / 60.0).abs())
        .filter(|f| *f > 0.0)
        .fold(f64::INFINITY, f64::min);
    if slowest.is_finite() && window_s * slowest < MIN_WINDOW_REVOLUTIONS {
        return Some(format!(
            "{} s holds {} revolutions of the slowest rotor at {} rpm; give at least {} s \
             ({MIN_WINDOW_REVOLUTIONS} revolution) so that its 1x amplitude is taken over a \
             whole period",
            show(window_s),
            show(window_s * slowest),
            show(rpm),
            show(MIN_WINDOW_REVOLUTIONS / slowest)
        ));
    }
    None
}

/// Relative difference of the up- and down-sweep's amplitudes above which a speed is taken
/// to have two stable responses.
pub const HYSTERESIS_SHARE: f64 = 0.1;

/// A band of speeds where an up- and a down-sweep reached different stable responses.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct HysteresisBand {
    /// Lowest speed of the band, rpm.
    pub from_rpm: f64,
    /// Highest, rpm.
    pub to_rpm: f64,
    /// Where the two differ most, rpm.
    pub widest_rpm: f64,
    /// The up-sweep's half peak-to-peak amplitude there, m.
    pub up_m: f64,
    /// The down-sweep's, m.
    pub down_m: f64,
}

/// The bands of speeds where the up-sweep `up` and the down-sweep `down` (points at the same
/// speeds, any order) differ by more than `share` of the larger amplitude: where the
/// response has two stable branches (the up-sweep stays on the upper one past the jump the
/// down-sweep makes lower down). Speeds that failed in either are gaps, and so are speeds
/// not steady in either ([`SpeedPoint::is_steady`]): a response still moving (the jump itself)
/// is no evidence of a stable branch, nor of one response. A band's edges are steady speeds.
pub fn hysteresis_bands(up: &[SpeedPoint], down: &[SpeedPoint], share: f64) -> Vec<HysteresisBand> {
    let usable = |p: &SpeedPoint| p.error.is_none() && p.half_pp.is_finite() && p.is_steady();
    let mut pairs: Vec<(f64, f64, f64)> = up
        .iter()
        .filter(|p| usable(p))
        .filter_map(|p| {
            down.iter()
                .find(|q| q.rpm == p.rpm && usable(q))
                .map(|q| (p.rpm, p.half_pp, q.half_pp))
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let differs = |&(_, u, d): &(f64, f64, f64)| (u - d).abs() > share * u.max(d);
    let mut out: Vec<HysteresisBand> = Vec::new();
    let mut open = false;
    for p in &pairs {
        if !differs(p) {
            open = false;
            continue;
        }
        let gap = (p.1 - p.2).abs();
        match out.last_mut() {
            Some(b) if open => {
                b.to_rpm = p.0;
                if gap > (b.up_m - b.down_m).abs() {
                    (b.widest_rpm, b.up_m, b.down_m) = (p.0, p.1, p.2);
                }
            }
            _ => out.push(HysteresisBand {
                from_rpm: p.0,
                to_rpm: p.0,
                widest_rpm: p.0,
                up_m: p.1,
                down_m: p.2,
            }),
        }
        open = true;
    }
    out
}

/// The resonance peaks of a sweep's or run-up's amplitude curve (half peak-to-peak against
/// speed, `pts` in speed order): maxima over ±150 rpm that stand 1.5 times above their
/// surroundings. With `grid` (the speeds asked for, rpm), the curve is cut wherever a speed of
/// the grid is missing (an interrupted sweep) or failed: no peak is found inside a gap, at its
/// edge, or across it.
pub fn curve_peaks(pts: &[SpeedPoint], grid: Option<&[f64]>) -> Vec<Peak> {
    let mut out = Vec::new();
    for seg in segments(pts, grid) {
        let rpm: Vec<f64> = seg.iter().map(|p| p.rpm).collect();
        let amp: Vec<f64> = seg.iter().map(|p| p.half_pp).collect();
        out.extend(find_peaks(&rpm, &amp, 150.0, 1.5));
    }
    out
}

/// The unbroken runs of finished speeds in `pts` (speed order): a run ends at a failed point
/// and, with `grid`, where a speed of the grid is missing.
pub fn segments<'a>(pts: &'a [SpeedPoint], grid: Option<&[f64]>) -> Vec<&'a [SpeedPoint]> {
    let ok = |p: &SpeedPoint| p.error.is_none() && p.half_pp.is_finite();
    // Position of each point on the grid (exact: the grid made the speeds).
    let pos = |p: &SpeedPoint| grid.and_then(|g| g.iter().position(|&r| r == p.rpm));
    let mut out = Vec::new();
    let mut start = None;
    for i in 0..pts.len() {
        let joined = i > 0
            && ok(&pts[i - 1])
            && match (pos(&pts[i - 1]), pos(&pts[i])) {
                (Some(a), Some(b)) => b == a + 1,
                _ => grid.is_none(),
            };
        if (!ok(&pts[i]) || !joined)
            && let Some(s) = start.take()
        {
            out.push(&pts[s..i]);
        }
        if ok(&pts[i]) && start.is_none() {
            start = Some(i);
        }
    }
    if let Some(s) = start {
        out.push(&pts[s..]);
    }
    out
}

/// Local maxima of `amp(rpm)` that are the largest within ±`window` rpm and stand at least
/// `min_ratio` above the lowest value there, in speed order.
pub fn find_peaks(rpm: &[f64], amp: &[f64], window: f64, min_ratio: f64) -> Vec<Peak> {
    let mut out = Vec::new();
    for i in 0..rpm.len() {
        if !amp[i].is_finite() {
            continue;
        }
        let (mut is_max, mut lo) = (true, f64::INFINITY);
        for j in 0..rpm.len() {
            if (rpm[j] - rpm[i]).abs() <= window && amp[j].is_finite() {
                if amp[j] > amp[i] {
                    is_max = false;
                }
                lo = lo.min(amp[j]);
            }
        }
        if !is_max || i == 0 || i + 1 == rpm.len() || amp[i] < min_ratio * lo {
            continue;
        }
        let xv = parabola_vertex(
            [rpm[i - 1], rpm[i], rpm[i + 1]],
            [amp[i - 1], amp[i], amp[i + 1]],
        );
        out.push(Peak {
            rpm: xv,
            amplitude_m: amp[i],
            prominence: amp[i] / lo,
        });
    }
    out
}

/// The speed of the maximum of the parabola through three points around a local maximum
/// (the middle one where the parabola opens upwards), within the three speeds.
pub fn parabola_vertex(x: [f64; 3], y: [f64; 3]) -> f64 {
    let [x0, x1, x2] = x;
    let [y0, y1, y2] = y;
    let denom = (x0 - x1) * (x0 - x2) * (x1 - x2);
    let a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denom;
    let b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / denom;
    let xv = if a < 0.0 { -b / (2.0 * a) } else { x1 };
    xv.clamp(x0, x2)
}

/// Runs the speed of `point` again as the sweep ran it (same start, settle and window) with
/// the time step multiplied by `factor`: the time-step check of a sweep. `None` for a point
/// that did not run (it has no start).
pub fn rerun_point(
    model: &Model,
    spec: &SweepSpec,
    point: &SpeedPoint,
    factor: f64,
) -> Option<Result<SpeedPoint, SolverError>> {
    let start = point.start.as_ref()?;
    Some(rerun_from(model, spec, point.rpm, start, factor))
}

fn rerun_from(
    model: &Model,
    spec: &SweepSpec,
    rpm: f64,
    start: &SpeedStart,
    factor: f64,
) -> Result<SpeedPoint, SolverError> {
    let mut m = model.clone();
    let dt = model.integrator.dt * factor;
    m.integrator.dt = dt;
    let profile = SpeedProfile::ConstantFrom {
        rpm,
        theta0: start.theta0,
    };
    let mut integ = Integrator::new(&m, profile)?;
    match &start.state {
        Some((q, v)) => integ.restart(profile, Some((q, v)))?,
        None => integ.restart(profile, None)?,
    }
    let n_rec = (spec.record_s / dt).round() as usize;
    let mut xbuf = vec![0.0; n_rec];
    let mut plan = SpectrumPlan::new(n_rec);
    let mut watch = JointWatch::new(&m);
    let out_dof = spec.output.index * DOF_PER_NODE;
    record_window(
        &mut integ,
        start.settle_s,
        dt,
        out_dof,
        &mut xbuf,
        &mut watch,
    )?;
    Ok(reduce_window(
        &m,
        rpm,
        &xbuf,
        dt,
        spec.fmax_hz,
        &watch,
        &mut plan,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tone_amplitude_reads_an_off_bin_sinusoid() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..1000)
            .map(|i| 0.7 * (std::f64::consts::TAU * 30.37 * i as f64 * dt + 0.4).cos())
            .collect();
        assert!((tone_amplitude(&x, dt, 30.37) - 0.7).abs() < 1e-3);
    }

    /// A window of `n` samples every `dt` of a 40 Hz sinusoid whose amplitude is `amp(t)`.
    fn window(n: usize, dt: f64, amp: impl Fn(f64) -> f64) -> Vec<f64> {
        (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                amp(t) * (std::f64::consts::TAU * 40.0 * t).sin()
            })
            .collect()
    }

    #[test]
    fn a_windows_halves_measure_how_its_amplitude_moved() {
        let model = crate::model::presets::load("paper-study", &[]).expect("preset");
        let dt = model.integrator.dt;
        let n = (1.0 / dt).round() as usize;
        let mut plan = SpectrumPlan::new(n);
        let watch = JointWatch::new(&model);
        let reduce = |x: &[f64], plan: &mut SpectrumPlan| {
            reduce_window(&model, 2000.0, x, dt, 500.0, &watch, plan)
        };
        // Steady: every half holds whole periods' peaks; the halves agree to the sampling.
        let steady = reduce(&window(n, dt, |_| 1e-4), &mut plan);
        assert!(
            steady.half_pp_change().abs() < 1e-6,
            "{:?}",
            steady.half_pp_halves
        );
        assert!(steady.is_steady());
        // A response still growing as 1 − e^(−t/τ) (from rest, lightly damped, τ = 0.5 s).
        // Each half (0.5 s, 20 periods of 40 Hz) has its largest value at its last crest,
        // t = 19.25/40 s (0.98125 s in the second half), and its smallest at its last trough,
        // 19.75/40 s (0.99375 s), so its half peak-to-peak is the mean envelope there; the
        // whole window's is the second half's.
        let tau = 0.5;
        let env = |t: f64| 1.0 - (-t / tau).exp();
        let growing = reduce(&window(n, dt, |t| 1e-4 * env(t)), &mut plan);
        let first = env(0.48125) + env(0.49375);
        let second = env(0.98125) + env(0.99375);
        let expect = (second - first) / second;
        assert!(
            (growing.half_pp_change() - expect).abs() < 1e-3,
            "change {} against {expect}",
            growing.half_pp_change()
        );
        assert!(!growing.is_steady());
        // A jump down to a third of the amplitude halfway through: −2/3, not steady.
        let jump = reduce(
            &window(n, dt, |t| if t < 0.5 { 3e-4 } else { 1e-4 }),
            &mut plan,
        );
        assert!(
            (jump.half_pp_change() + 2.0 / 3.0).abs() < 1e-3,
            "{}",
            jump.half_pp_change()
        );
        assert!(!jump.is_steady());
        // No motion at all is steady (not 0/0).
        let still = reduce(&vec![0.0; n], &mut plan);
        assert_eq!(still.half_pp_change(), 0.0);
        assert!(still.is_steady());
    }

    #[test]
    fn peaks_are_found_with_subgrid_speed() {
        let rpm: Vec<f64> = (0..200).map(|i| 1000.0 + 10.0 * i as f64).collect();
        let amp: Vec<f64> = rpm
            .iter()
            .map(|r| {
                1.0 / (1.0 + ((r - 1533.0) / 20.0).powi(2))
                    + 0.5 / (1.0 + ((r - 2200.0) / 30.0).powi(2))
                    + 0.01
            })
            .collect();
        let p = find_peaks(&rpm, &amp, 100.0, 2.0);
        assert_eq!(p.len(), 2, "{p:?}");
        assert!((p[0].rpm - 1533.0).abs() < 2.0 && (p[1].rpm - 2200.0).abs() < 2.0);
    }
}
