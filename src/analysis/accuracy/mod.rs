//! How accurate a run is in its time step: a Richardson estimate of the time-step error of
//! every recorded channel, and the choice of a time step for an accuracy target.
//!
//! Newmark's average-acceleration rule is second order: a result at step `h` is
//! `x_h = x + C h² + O(h³)`, so the error of the run at `dt` is
//! `x_dt − x ≈ (x_dt − x_dt/2) · 4/3`. The run at `dt` is the one the user asked for; the
//! check integrates the end of it again at `dt/2` (and at `2·dt`, to see the order: the
//! differences `x_2dt − x_dt` and `x_dt − x_dt/2` stand in the ratio 4 where the response is
//! smooth in the step). Where the observed order is far from 2 (a jump between two stable
//! branches, chaos, a joint switching stage within the window) the estimate is marked
//! untrustworthy instead of printed as a number.
//!
//! The extra runs start from the main run's state at a restart time before the window, and the
//! error they measure is the error accumulated since then: a time-step error is carried by the
//! free motion of the rotor, which forgets it only as fast as its modes decay. The restart is
//! therefore placed three decay times (`1/|Re λ|` of the slowest mode up to twice the highest
//! excitation frequency, from the linear model) before the window, or at the start of the run
//! where that is earlier; the error left unseen is then below e⁻³ = 5% of the estimate.

use serde::Serialize;

use super::modes::modes;
use crate::model::Model;
use crate::solver::assembly::{AssemblyOptions, System};
use crate::solver::newmark::SpeedProfile;

mod runup;
mod series;
mod sweep;

pub use runup::*;
pub use series::*;
pub use sweep::*;

/// Default length of the window whose error is estimated: the last second of a run, s.
pub const DEFAULT_WINDOW_S: f64 = 1.0;

/// Decay times between the restart and the window.
const SETTLE_DECAY_TIMES: f64 = 3.0;

/// Observed orders taken as the method's own second order (the ratio of successive
/// differences within 2^[1.5, 2.5] = [2.8, 5.7], 4 in theory): the error is then
/// `(x_dt − x_dt/2)·4/3`. Outside it, down to [`LOWEST_ORDER`], the observed order `p` is
/// used instead, `(x_dt − x_dt/2)·2^p/(2^p − 1)` (Richardson with the observed order, as in
/// Roache's grid convergence index).
const ORDER_RANGE: (f64, f64) = (1.5, 2.5);

/// Below this observed order (or where the differences do not shrink at all) the response
/// is not converging smoothly in the step, and no figure is given.
const LOWEST_ORDER: f64 = 1.0;

/// The Richardson error estimate from the difference `fine = |x_dt − x_dt/2|` and the
/// observed order, if measured.
fn richardson(fine: f64, order: Option<f64>) -> f64 {
    let p = match order {
        Some(p) if p.is_finite() && !(ORDER_RANGE.0..=ORDER_RANGE.1).contains(&p) => {
            p.clamp(LOWEST_ORDER, 8.0)
        }
        _ => 2.0,
    };
    let r = 2f64.powf(p);
    fine * r / (r - 1.0)
}

/// Whether an observed order says the response converges smoothly in the step.
fn converging(order: Option<f64>) -> bool {
    order.is_none_or(|p| p.is_finite() && p >= LOWEST_ORDER)
}

/// A channel takes part in its kind's figures when its peak is at least this share of the
/// kind's largest peak (a bearing that carries almost nothing would otherwise dominate the
/// relative error).
const SIGNIFICANT_PEAK: f64 = 0.01;

/// The order test looks only at channels and quantities whose difference between `2·dt` and
/// `dt` is at least this share of their value: below it the error is small whatever its order,
/// and round-off, the Newton tolerance and the sampling of a peak blur the ratio.
const MATERIAL: f64 = 1e-3;

/// What a recorded channel measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelKind {
    /// A node's x or y, m.
    Displacement,
    /// A node's α or β, rad.
    Rotation,
    /// A bearing's force, N.
    BearingForce,
    /// A joint's relative angle Φ, rad.
    JointAngle,
    /// A joint's secant bending stiffness, N·m/rad.
    JointStiffness,
}

impl ChannelKind {
    /// The kind of a record column, from its name; `None` for time, speeds and counters.
    pub fn of(name: &str) -> Option<Self> {
        if name.ends_with("_k_secant_Nm_per_rad") {
            Some(Self::JointStiffness)
        } else if name.starts_with("joint_") && name.ends_with("_phi_rad") {
            Some(Self::JointAngle)
        } else if name.ends_with("_N") {
            Some(Self::BearingForce)
        } else if name.ends_with("_x_m") || name.ends_with("_y_m") {
            Some(Self::Displacement)
        } else if name.ends_with("_alpha_rad") || name.ends_with("_beta_rad") {
            Some(Self::Rotation)
        } else {
            None
        }
    }

    /// Whether `--accuracy` bounds this kind: displacements and bearing forces.
    pub fn governs(self) -> bool {
        matches!(self, Self::Displacement | Self::BearingForce)
    }

    /// Plain-words name.
    pub fn label(self) -> &'static str {
        match self {
            Self::Displacement => "displacements",
            Self::Rotation => "rotations",
            Self::BearingForce => "bearing forces",
            Self::JointAngle => "joint angle",
            Self::JointStiffness => "joint stiffness",
        }
    }

    /// Key in file headers.
    pub fn key(self) -> &'static str {
        match self {
            Self::Displacement => "displacement",
            Self::Rotation => "rotation",
            Self::BearingForce => "bearing_force",
            Self::JointAngle => "joint_angle",
            Self::JointStiffness => "joint_stiffness",
        }
    }
}

/// Whether the estimate can be believed.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "verdict", content = "reason", rename_all = "snake_case")]
pub enum Verdict {
    /// The response converges at the method's order: the figures stand.
    Trusted,
    /// The response is not smooth in the step: no figure is given.
    Untrusted(String),
    /// The order could not be checked (the `2·dt` run cannot resolve the excitation); the
    /// figures assume second order.
    Unverified(String),
}

/// [`Verdict::Trusted`] where `off` (the channels or quantities that do not converge, each
/// described) is empty, else [`Verdict::Untrusted`] naming the first three.
fn not_smooth(off: Vec<String>) -> Verdict {
    if off.is_empty() {
        return Verdict::Trusted;
    }
    Verdict::Untrusted(format!(
        "the response is not smooth in the time step ({}{}): a jump between two stable \
         responses, chaos or a joint switching stage near Φ0 within the window; compare runs at \
         dt and dt/4 instead",
        off[..off.len().min(3)].join(", "),
        if off.len() > 3 {
            format!(" and {} more", off.len() - 3)
        } else {
            String::new()
        }
    ))
}

/// Why a check could not be made.
#[derive(Debug, thiserror::Error)]
pub enum AccuracyError {
    /// The linear model for the decay times failed.
    #[error("the time-step check needs the linear model's modes: {0}")]
    Modes(String),
    /// A check run failed.
    #[error("the time-step check's run at dt = {dt:e} s failed: {source}")]
    Run {
        /// Its step, s.
        dt: f64,
        /// Why.
        source: crate::solver::newmark::SolverError,
    },
    /// Nothing to compare.
    #[error("the time-step check found no samples in its window ({0})")]
    Empty(String),
    /// Stopped by Ctrl-C or SIGTERM.
    #[error("the time-step check was interrupted")]
    Interrupted,
    /// The estimate cannot be trusted, so no step can be chosen from it.
    #[error("no time step can be chosen for the accuracy target: {0}")]
    NoChoice(String),
}

/// Where the check restarts and what it compares.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CheckPlan {
    /// The run's time step, s.
    pub dt_s: f64,
    /// The run's record stride.
    pub stride: usize,
    /// The step (of the run at `dt`) from whose state the checks start.
    pub restart_step: u64,
    /// Start of the compared window, s.
    pub window_from_s: f64,
    /// End of the run, s.
    pub end_s: f64,
    /// The slowest decay time found, s (`1/|Re λ|`).
    pub decay_time_s: f64,
}

impl CheckPlan {
    /// Restart time, s.
    pub fn restart_s(&self) -> f64 {
        self.restart_step as f64 * self.dt_s
    }

    /// Steps the checks take, in steps of the run's `dt` (a step at `dt/2` costs as one at
    /// `dt`): `dt/2` takes twice the steps of the checked stretch, `2·dt` half.
    pub fn extra_steps(&self) -> u64 {
        let n = ((self.end_s - self.restart_s()) / self.dt_s).round() as u64;
        n * 2 + n / 2
    }
}

/// Plans the check of a run of `duration` s under `profile` at the model's `dt`, recording
/// every `stride`-th step, over its last `window` s.
pub fn plan(
    model: &Model,
    profile: &SpeedProfile,
    duration: f64,
    stride: usize,
    window: f64,
) -> Result<CheckPlan, AccuracyError> {
    let dt = model.integrator.dt;
    let decay = slowest_decay_time(model, profile)?;
    let window = window.clamp(0.0, duration);
    let restart = (duration - window - SETTLE_DECAY_TIMES * decay).max(0.0);
    // The restart lies on a sample of every level: a multiple of 2·stride steps.
    let grain = 2 * stride.max(1) as u64;
    let restart_step = ((restart / dt).floor() as u64 / grain) * grain;
    Ok(CheckPlan {
        dt_s: dt,
        stride: stride.max(1),
        restart_step,
        window_from_s: duration - window,
        end_s: duration,
        decay_time_s: decay,
    })
}

/// The slowest amplitude decay time `1/|Re λ|` (s) of the linear model's modes up to twice
/// the highest excitation frequency at the profile's top speed.
fn slowest_decay_time(model: &Model, profile: &SpeedProfile) -> Result<f64, AccuracyError> {
    let system = System::assemble(model, AssemblyOptions::LINEAR)
        .map_err(|e| AccuracyError::Modes(e.to_string()))?;
    let rpm = profile.max_rpm();
    let omega = rpm * std::f64::consts::TAU / 60.0;
    let speeds: Vec<f64> = model.rotors.iter().map(|r| r.speed_ratio * omega).collect();
    let top = speeds.iter().fold(0.0_f64, |a, w| a.max(w.abs()));
    let found =
        modes(model, &system, &speeds, None).map_err(|e| AccuracyError::Modes(e.to_string()))?;
    let band = (2.0 * top).max(1.0);
    let slowest = found
        .iter()
        .filter(|m| m.omega_d > 1e-6 && m.omega_d <= band && m.real < 0.0)
        .map(|m| 1.0 / -m.real)
        .fold(0.0_f64, f64::max);
    Ok(slowest)
}

/// A relative error as a percentage with two significant digits.
pub fn percent(r: f64) -> String {
    let p = 100.0 * r;
    if p == 0.0 {
        "0%".to_string()
    } else if p >= 10.0 {
        format!("{p:.0}%")
    } else if p >= 1.0 {
        format!("{p:.1}%")
    } else if p >= 0.01 {
        format!("{p:.2}%")
    } else {
        format!("{p:.1e}%")
    }
}
