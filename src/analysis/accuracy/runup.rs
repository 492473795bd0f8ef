//! The check of a run-up (`runup --check-dt`): its last window and the three windows around
//! each crossing run again at `dt/2` and `2·dt` from a window start three decay times before
//! them (or from rest), and the reduced quantities and crossing speeds compared.

use std::sync::atomic::{AtomicBool, Ordering};

use super::sweep::{PointsCheck, peak_checks, point_check, points_verdict, rerun_cost};
use super::{AccuracyError, SETTLE_DECAY_TIMES, slowest_decay_time};
use crate::analysis::runup::{RunupSpec, WindowStarts, profile, rerun_windows};
use crate::analysis::sweep::{Peak, SpeedPoint};
use crate::model::Model;

/// Stretches of windows `(first, last)` compared, and each peak with its middle window.
type Chosen<'a> = (Vec<(usize, usize)>, Vec<(&'a Peak, usize)>);

/// The stretches of windows compared: `(first compared, last compared)`, and each peak's
/// middle window.
fn chosen_windows<'a>(pts: &[SpeedPoint], peaks: &'a [Peak]) -> Chosen<'a> {
    let mut stretches = Vec::new();
    let mut peak_at = Vec::new();
    for pk in peaks {
        if let Some(i) = pts.iter().position(|p| p.half_pp == pk.amplitude_m)
            && i > 0
            && i + 1 < pts.len()
        {
            stretches.push((i - 1, i + 1));
            peak_at.push((pk, i));
        }
    }
    if let Some(last) = pts.len().checked_sub(1) {
        stretches.push((last, last));
    }
    (stretches, peak_at)
}

/// Checks the time step of a finished run-up `pts` with its crossings `peaks`, from the
/// window starts the run kept.
pub fn check_runup(
    model: &Model,
    spec: &RunupSpec,
    pts: &[SpeedPoint],
    peaks: &[Peak],
    starts: &WindowStarts,
    cancel: &AtomicBool,
) -> Result<PointsCheck, AccuracyError> {
    let (stretches, peak_at) = chosen_windows(pts, peaks);
    if stretches.is_empty() || starts.len() < pts.len() {
        return Err(AccuracyError::Empty(format!(
            "{} windows, {} window starts",
            pts.len(),
            starts.len()
        )));
    }
    let decay = slowest_decay_time(model, &profile(spec))?;
    let back = (SETTLE_DECAY_TIMES * decay / spec.window_s).ceil() as usize;
    let mut double_model = model.clone();
    double_model.integrator.dt *= 2.0;
    let no_double = double_model
        .check_time_step(spec.from_rpm.max(spec.to_rpm))
        .err()
        .map(|why| format!("2·dt = {:e} s: {why}", double_model.integrator.dt));
    let rerun = |factor: f64, first: usize, last: usize| {
        if cancel.load(Ordering::Relaxed) {
            return Err(AccuracyError::Interrupted);
        }
        let mut m = model.clone();
        m.integrator.dt *= factor;
        rerun_windows(&m, spec, starts, first, last).map_err(|source| AccuracyError::Run {
            dt: m.integrator.dt,
            source,
        })
    };
    let mut points = Vec::new();
    let mut halves = std::collections::HashMap::new();
    let mut rerun_windows_count = 0;
    for &(a, b) in &stretches {
        let k0 = a.saturating_sub(back);
        let half = rerun(0.5, k0, b)?;
        let double = match no_double {
            None => Some(rerun(2.0, k0, b)?),
            Some(_) => None,
        };
        rerun_windows_count += b + 1 - k0;
        for i in a..=b {
            let (Some(h), Some(base)) = (half.get(i - k0), pts.get(i)) else {
                continue;
            };
            let d = double.as_ref().and_then(|d| d.get(i - k0));
            points.push(point_check(model, base, h, d));
            halves.insert(i, h.half_pp);
        }
    }
    let peaks = peak_checks(pts, &peak_at, &points, &halves);
    let verdict = points_verdict(&points, no_double);
    Ok(PointsCheck {
        dt_s: model.integrator.dt,
        cost_speeds: rerun_cost(&verdict) * rerun_windows_count as f64 / pts.len().max(1) as f64,
        points,
        peaks,
        verdict,
    })
}
