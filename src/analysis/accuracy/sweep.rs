//! The check of a sweep (`sweep --check-dt`): its ends and the three speeds around each
//! peak run again from the start each had, at `dt/2` and `2·dt`; the reduced quantities and
//! the peak speeds compared.

use std::sync::atomic::{AtomicBool, Ordering};

use serde::Serialize;

use super::{AccuracyError, MATERIAL, Verdict, converging, not_smooth, percent, richardson};
use crate::analysis::sweep::{Peak, SpeedPoint, SweepSpec, parabola_vertex, rerun_point};
use crate::model::Model;

/// The estimated time-step error of one reduced quantity of a checked sweep speed.
#[derive(Debug, Clone, Serialize)]
pub struct QuantityError {
    /// Which: `half_pp_m`, `one_x_<rotor>_m`, `phi_max_rad`, `k_joint_min_Nm_per_rad`.
    pub name: String,
    /// Its value in the sweep.
    pub value: f64,
    /// Estimated time-step error, in its unit.
    pub error: f64,
    /// `error / |value|`.
    pub relative: f64,
    /// Observed order, where the `2·dt` run could be made and differs from `dt` by at least
    /// 0.1% of the value.
    pub observed_order: Option<f64>,
}

/// A checked sweep speed.
#[derive(Debug, Clone, Serialize)]
pub struct PointCheck {
    /// Reference speed, rpm.
    pub rpm: f64,
    /// Its quantities.
    pub quantities: Vec<QuantityError>,
}

/// A checked resonance peak.
#[derive(Debug, Clone, Serialize)]
pub struct PeakCheck {
    /// The sweep's peak speed, rpm.
    pub rpm: f64,
    /// Estimated time-step error of that speed, rpm (signed: the peak at dt minus the
    /// converged one).
    pub rpm_error: f64,
    /// The peak's amplitude, m.
    pub amplitude_m: f64,
    /// Relative error of that amplitude.
    pub amplitude_relative: f64,
}

/// The time-step check of a sweep (its ends and the three speeds around each peak, each run
/// again from its own start) or of a run-up (its last window and the three around each
/// crossing, run again from a window start before them), at `dt/2` and `2·dt`.
#[derive(Debug, Clone, Serialize)]
pub struct PointsCheck {
    /// The sweep's step, s.
    pub dt_s: f64,
    /// Per checked speed.
    pub points: Vec<PointCheck>,
    /// Per peak.
    pub peaks: Vec<PeakCheck>,
    /// Whether to believe it.
    pub verdict: Verdict,
    /// Extra cost: for a sweep in speeds-worth of its own steps, for a run-up as a share of
    /// its steps.
    pub cost_speeds: f64,
}

/// Compares a quantity at dt, dt/2 and 2·dt.
pub(super) fn quantity(name: String, at: f64, half: f64, double: Option<f64>) -> QuantityError {
    let fine = (at - half).abs();
    let observed_order = double
        .filter(|d| d.is_finite() && (d - at).abs() >= MATERIAL * at.abs() && fine > 0.0)
        .map(|d| ((d - at).abs() / fine).log2());
    let error = richardson(fine, observed_order);
    QuantityError {
        name,
        value: at,
        error,
        relative: if at != 0.0 { error / at.abs() } else { 0.0 },
        observed_order,
    }
}

/// The quantities of a sweep point, named.
pub(super) fn point_quantities(model: &Model, p: &SpeedPoint) -> Vec<(String, f64)> {
    let mut out = vec![("half_pp_m".to_string(), p.half_pp)];
    for (r, a) in model.rotors.iter().zip(&p.one_x) {
        out.push((format!("one_x_{}_m", r.name), *a));
    }
    if p.phi_max.is_finite() {
        out.push(("phi_max_rad".into(), p.phi_max));
    }
    if p.k_joint_min.is_finite() {
        out.push(("k_joint_min_Nm_per_rad".into(), p.k_joint_min));
    }
    out
}

/// The speeds a sweep check runs again (indices into `pts`, sorted): the first and last
/// finished speeds and the three around each peak; and each peak's middle index.
fn chosen_speeds<'a>(
    pts: &[SpeedPoint],
    peaks: &'a [Peak],
) -> (Vec<usize>, Vec<(&'a Peak, usize)>) {
    let ok = |i: usize| pts[i].error.is_none() && pts[i].start.is_some();
    let mut chosen: Vec<usize> = Vec::new();
    chosen.extend((0..pts.len()).find(|&i| ok(i)));
    chosen.extend((0..pts.len()).rev().find(|&i| ok(i)));
    let mut peak_at = Vec::new();
    for pk in peaks {
        // The peak's amplitude is its middle point's own value.
        if let Some(i) = pts.iter().position(|p| p.half_pp == pk.amplitude_m)
            && i > 0
            && i + 1 < pts.len()
        {
            chosen.extend([i - 1, i, i + 1]);
            peak_at.push((pk, i));
        }
    }
    chosen.sort_unstable();
    chosen.dedup();
    (chosen, peak_at)
}

/// A speed run again at `dt/2` and (where it resolves the excitation) `2·dt`.
type Rerun = Result<(SpeedPoint, Option<SpeedPoint>), AccuracyError>;

/// Runs the `chosen` speeds again, in parallel on the caller's rayon pool.
fn rerun_all(
    model: &Model,
    spec: &SweepSpec,
    pts: &[SpeedPoint],
    chosen: &[usize],
    with_double: bool,
    cancel: &AtomicBool,
) -> Vec<(usize, Rerun)> {
    use rayon::prelude::*;
    chosen
        .par_iter()
        .map(|&i| {
            let run = |factor: f64| -> Result<SpeedPoint, AccuracyError> {
                if cancel.load(Ordering::Relaxed) {
                    return Err(AccuracyError::Interrupted);
                }
                match rerun_point(model, spec, &pts[i], factor) {
                    Some(r) => r.map_err(|source| AccuracyError::Run {
                        dt: model.integrator.dt * factor,
                        source,
                    }),
                    None => Err(AccuracyError::Empty(format!(
                        "{} rpm did not run",
                        pts[i].rpm
                    ))),
                }
            };
            let result = run(0.5).and_then(|half| {
                let double = if with_double { Some(run(2.0)?) } else { None };
                Ok((half, double))
            });
            (i, result)
        })
        .collect()
}

/// Each peak's speed and amplitude errors, from the three speeds around it at `dt` and
/// `dt/2` (the parabola's vertex moved by the step).
pub(super) fn peak_checks(
    pts: &[SpeedPoint],
    peak_at: &[(&Peak, usize)],
    points: &[PointCheck],
    halves: &std::collections::HashMap<usize, f64>,
) -> Vec<PeakCheck> {
    let mut out = Vec::new();
    for &(pk, i) in peak_at {
        let x = [pts[i - 1].rpm, pts[i].rpm, pts[i + 1].rpm];
        let at = [pts[i - 1].half_pp, pts[i].half_pp, pts[i + 1].half_pp];
        let (Some(&h0), Some(&h1), Some(&h2)) =
            (halves.get(&(i - 1)), halves.get(&i), halves.get(&(i + 1)))
        else {
            continue;
        };
        let amplitude_relative = points
            .iter()
            .find(|p| p.rpm == pts[i].rpm)
            .and_then(|p| p.quantities.first())
            .map_or(f64::NAN, |q| q.relative);
        out.push(PeakCheck {
            rpm: pk.rpm,
            rpm_error: (parabola_vertex(x, at) - parabola_vertex(x, [h0, h1, h2])) * 4.0 / 3.0,
            amplitude_m: pk.amplitude_m,
            amplitude_relative,
        });
    }
    out
}

/// A checked point: the quantities of `base` (at dt) against the same point run again at
/// `dt/2` and, where it could be, `2·dt`.
pub(super) fn point_check(
    model: &Model,
    base: &SpeedPoint,
    half: &SpeedPoint,
    double: Option<&SpeedPoint>,
) -> PointCheck {
    let h = point_quantities(model, half);
    let d = double.map(|d| point_quantities(model, d));
    let quantities = point_quantities(model, base)
        .into_iter()
        .enumerate()
        .map(|(k, (name, at))| quantity(name, at, h[k].1, d.as_ref().map(|d| d[k].1)))
        .collect();
    PointCheck {
        rpm: base.rpm,
        quantities,
    }
}

/// Steps the reruns take per step of the run they check: 2 at `dt/2`, and ½ more at `2·dt`
/// unless that could not be made.
pub(super) fn rerun_cost(verdict: &Verdict) -> f64 {
    if matches!(verdict, Verdict::Unverified(_)) {
        2.0
    } else {
        2.5
    }
}

/// Unverified where the `2·dt` runs could not be made (`no_double` says why), else trusted
/// unless a quantity does not converge in the step.
pub(super) fn points_verdict(points: &[PointCheck], no_double: Option<String>) -> Verdict {
    if let Some(why) = no_double {
        return Verdict::Unverified(why);
    }
    not_smooth(
        points
            .iter()
            .flat_map(|p| {
                p.quantities.iter().filter_map(move |q| {
                    q.observed_order.filter(|o| !converging(Some(*o))).map(|o| {
                        format!(
                            "{} at {} rpm converges at order {o:.2}",
                            q.name,
                            crate::model::show(p.rpm)
                        )
                    })
                })
            })
            .collect(),
    )
}

/// Checks the time step of a finished sweep `pts` (speed order) with its `peaks`: the first
/// and last speeds and the three around each peak run again at `dt/2` and `2·dt` from the
/// start each had in the sweep (on the rayon pool the caller installed).
pub fn check_sweep(
    model: &Model,
    spec: &SweepSpec,
    pts: &[SpeedPoint],
    peaks: &[Peak],
    cancel: &AtomicBool,
) -> Result<PointsCheck, AccuracyError> {
    let (chosen, peak_at) = chosen_speeds(pts, peaks);
    if chosen.is_empty() {
        return Err(AccuracyError::Empty("no finished speed to check".into()));
    }
    let mut double_model = model.clone();
    double_model.integrator.dt *= 2.0;
    let top = chosen.iter().map(|&i| pts[i].rpm).fold(0.0, f64::max);
    let no_double = double_model
        .check_time_step(top)
        .err()
        .map(|why| format!("2·dt = {:e} s: {why}", double_model.integrator.dt));
    let mut points = Vec::new();
    let mut halves = std::collections::HashMap::new();
    for (i, r) in rerun_all(model, spec, pts, &chosen, no_double.is_none(), cancel) {
        let (half, double) = r?;
        points.push(point_check(model, &pts[i], &half, double.as_ref()));
        halves.insert(i, half.half_pp);
    }
    let peaks = peak_checks(pts, &peak_at, &points, &halves);
    let verdict = points_verdict(&points, no_double);
    Ok(PointsCheck {
        dt_s: model.integrator.dt,
        cost_speeds: rerun_cost(&verdict) * chosen.len() as f64,
        points,
        peaks,
        verdict,
    })
}

impl PointsCheck {
    /// Console lines: per checked speed its worst quantity, per peak its speed and amplitude
    /// errors (or why no figure is given).
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Verdict::Untrusted(why) = &self.verdict {
            out.push(format!("no estimate: {why}"));
            return out;
        }
        if let Verdict::Unverified(why) = &self.verdict {
            out.push(format!(
                "order not verified ({why}); the figures assume second order"
            ));
        }
        for p in &self.points {
            let parts: Vec<String> = p
                .quantities
                .iter()
                .map(|q| format!("{} {}", q.name, percent(q.relative)))
                .collect();
            out.push(format!(
                "{} rpm: {}",
                crate::model::show(p.rpm),
                parts.join(", ")
            ));
        }
        for pk in &self.peaks {
            out.push(format!(
                "peak at {:.0} rpm: its speed {:+.2} rpm, its amplitude {}",
                pk.rpm,
                pk.rpm_error,
                percent(pk.amplitude_relative)
            ));
        }
        out
    }
}
