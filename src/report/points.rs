//! The tables and figures of speed points, a sweep's or a run-up's: `STEM.csv` and
//! `STEM.json` (half peak-to-peak and 1× amplitudes of each spool at the output node, the
//! joint's secant-stiffness range, the resonance peaks), `cascade.csv` (the spectra, long
//! form) and the figures `amplitude`, `cascade` and `stiffness` (PNG and SVG).

use std::path::Path;

use serde::Serialize;

use super::plot::{Chart, ColorMap, Mark, Series, color_map, line_chart};
use super::{Provenance, ReportError, write_atomic};
use crate::analysis::sweep::{HysteresisBand, Peak, STEADY_TOLERANCE, SpeedPoint};
use crate::model::{GlobalNode, Model};

#[derive(Serialize)]
struct SweepJson<'a> {
    rotorscope_version: &'static str,
    scenario: &'a str,
    source: &'a str,
    overrides: &'a [String],
    output_node: String,
    amplitude_measure: &'static str,
    kind: &'static str,
    settings: serde_json::Map<String, serde_json::Value>,
    spectral_resolution_hz: f64,
    complete: bool,
    /// Speeds asked for that were never run (an interrupted sweep), rpm.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    missing_rpm: Vec<f64>,
    /// Speeds at which the run failed, with why.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    failed: Vec<Failed>,
    peaks: Vec<PeakRow>,
    /// A sweep's largest change of the half peak-to-peak between its record window's halves
    /// for a speed to count as steady (share of the window's); not for a run-up.
    #[serde(skip_serializing_if = "Option::is_none")]
    steady_tolerance: Option<f64>,
    /// A sweep's speeds whose amplitude was not steady over the record window, rpm.
    #[serde(skip_serializing_if = "Option::is_none")]
    not_steady_rpm: Option<Vec<f64>>,
    rows: Vec<SweepRow>,
}

/// A resonance peak, and for a sweep whether the speed it was measured at was steady.
#[derive(Serialize)]
struct PeakRow {
    #[serde(flatten)]
    peak: Peak,
    #[serde(skip_serializing_if = "Option::is_none")]
    steady: Option<bool>,
}

#[derive(Serialize)]
struct Failed {
    reference_rpm: f64,
    error: String,
}

#[derive(Serialize)]
struct SweepRow {
    reference_rpm: f64,
    rotor_rpm: Vec<f64>,
    half_pp_m: f64,
    /// A sweep's half peak-to-peak over the first and the second half of the window, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    half_pp_halves_m: Option<[f64; 2]>,
    /// Whether a sweep's speed was steady ([`SpeedPoint::is_steady`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    steady: Option<bool>,
    one_x_m: Vec<f64>,
    joint_k_secant_min_nm_per_rad: f64,
    joint_k_secant_max_nm_per_rad: f64,
    joint_phi_max_rad: f64,
    error: Option<String>,
}

/// The speed axis of a sweep's or run-up's figures.
fn speed_axis_of(model: &Model, meta: &PointsMeta) -> String {
    super::speed_axis(
        model,
        if meta.kind == "run-up" {
            " during the run-up"
        } else {
            ""
        },
    )
}

/// What a speed-point file says about how it was made.
pub struct PointsMeta {
    /// `sweep` or `run-up`. A sweep's tables and amplitude figure also say which speeds were
    /// not steady over their record window; a run-up's windows are at a changing speed.
    pub kind: &'static str,
    /// The run's settings, for the headers.
    pub settings: Vec<(String, serde_json::Value)>,
    /// Whether every speed asked for was run and none failed.
    pub complete: bool,
    /// Speeds asked for that were never run (an interrupted sweep), rpm: the tables say so,
    /// and the figures' lines break there.
    pub missing_rpm: Vec<f64>,
}

/// Writes `STEM.csv`, `STEM.json`, `cascade.csv` and the figures `amplitude`, `cascade`,
/// `stiffness` for the speed points `pts` of a sweep or run-up of `model` at node `output`,
/// with their resonance `peaks`; `prov` says where the model came from.
#[allow(clippy::too_many_arguments)] // each is one distinct part of the report
pub fn write_points(
    out: &Path,
    stem: &str,
    model: &Model,
    prov: &Provenance,
    output: GlobalNode,
    pts: &[SpeedPoint],
    peaks: &[Peak],
    meta: &PointsMeta,
) -> Result<(), ReportError> {
    std::fs::create_dir_all(out).map_err(|source| ReportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let label = model.node_label(output);
    // Failed speeds are listed, not written as rows of NaN.
    let good: Vec<SpeedPoint> = pts.iter().filter(|p| p.error.is_none()).cloned().collect();
    let failed: Vec<Failed> = pts
        .iter()
        .filter_map(|p| {
            p.error.as_ref().map(|e| Failed {
                reference_rpm: p.rpm,
                error: e.clone(),
            })
        })
        .collect();
    write_tables(out, stem, model, prov, &label, &good, &failed, peaks, meta)?;
    write_cascade_csv(out, model, prov, &label, &good, meta)?;
    let mut gaps: Vec<f64> = failed.iter().map(|f| f.reference_rpm).collect();
    gaps.extend(&meta.missing_rpm);
    write_figures(out, model, &label, &good, &gaps, peaks, meta)
}

impl PointsMeta {
    /// Whether the tables and figures say which speeds were steady: a sweep's do.
    fn checks_steadiness(&self) -> bool {
        self.kind == "sweep"
    }
}

/// The finished speeds of `pts` whose amplitude was not steady over the window.
fn unsteady<'a>(
    pts: impl IntoIterator<Item = &'a SpeedPoint>,
) -> impl Iterator<Item = &'a SpeedPoint> {
    pts.into_iter()
        .filter(|p| p.error.is_none() && !p.is_steady())
}

/// The speeds of `pts` (finished ones) whose amplitude was not steady over the window, rpm.
pub fn not_steady(pts: &[SpeedPoint]) -> Vec<f64> {
    unsteady(pts).map(|p| p.rpm).collect()
}

/// Rings on the curve at the speeds of `pts` that were not steady; `None` if all were.
fn not_steady_rings<'a>(pts: impl IntoIterator<Item = &'a SpeedPoint>) -> Option<Series> {
    let points: Vec<(f64, f64)> = unsteady(pts).map(|p| (p.rpm, p.half_pp * 1e6)).collect();
    (!points.is_empty()).then(|| not_steady_series(points))
}

/// Rings around the points (rpm, µm) of speeds that were not steady, with their legend entry.
pub(crate) fn not_steady_series(points: Vec<(f64, f64)>) -> Series {
    Series {
        name: format!(
            "not steady (moved > {:.0}% in its window)",
            STEADY_TOLERANCE * 100.0
        ),
        points,
        mark: Mark::Rings,
        color: -2,
        edge_label: false,
    }
}

/// Speeds as a list, `1890, 1900, 2290`.
fn rpm_list(rpm: &[f64]) -> String {
    rpm.iter()
        .map(|r| r.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `points` with a break (NaN) between two neighbours that have a speed of `gaps` between
/// them, so that no line is drawn across a speed that was not simulated.
fn broken(points: Vec<(f64, f64)>, gaps: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(points.len());
    for (i, p) in points.iter().enumerate() {
        if let Some(prev) = i.checked_sub(1).map(|j| points[j])
            && gaps.iter().any(|g| *g > prev.0 && *g < p.0)
        {
            out.push((f64::NAN, f64::NAN));
        }
        out.push(*p);
    }
    out
}

/// `STEM.csv` and `STEM.json`.
#[allow(clippy::too_many_arguments)] // each is one distinct part of the report
fn write_tables(
    out: &Path,
    stem: &str,
    model: &Model,
    prov: &Provenance,
    label: &str,
    pts: &[SpeedPoint],
    failed: &[Failed],
    peaks: &[Peak],
    meta: &PointsMeta,
) -> Result<(), ReportError> {
    // sweep.csv
    let mut csv = format!(
        "# rotorscope {}\n# {}: {} ({})\n# output node: {label} x\n# amplitude: half peak-to-peak over each window; 1x: Hann-windowed DFT at each rotor's speed\n# settings: {}\n",
        env!("CARGO_PKG_VERSION"),
        meta.kind,
        model.name,
        prov.source,
        meta.settings
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !prov.overrides.is_empty() {
        csv.push_str(&format!(
            "# overrides: {}\n",
            super::comment_text(&prov.overrides.join("; "))
        ));
    }
    if !meta.complete {
        csv.push_str(
            "# INCOMPLETE: the speeds below were not run or failed; no row stands for them\n",
        );
    }
    if !meta.missing_rpm.is_empty() {
        let list: Vec<String> = meta.missing_rpm.iter().map(|r| r.to_string()).collect();
        csv.push_str(&format!("# missing (not run): {} rpm\n", list.join(", ")));
    }
    for f in failed {
        csv.push_str(&format!(
            "# failed at {} rpm: {}\n",
            f.reference_rpm,
            f.error.replace('\n', " ")
        ));
    }
    let steadiness = meta.checks_steadiness();
    if steadiness {
        let unsteady = not_steady(pts);
        csv.push_str(&format!(
            "# steady: half_pp_change = (second half - first half of the window) / whole window, \
             of the half peak-to-peak; beyond +-{:.0}% a speed is not steady ({} of {}{})\n",
            STEADY_TOLERANCE * 100.0,
            unsteady.len(),
            pts.len(),
            if unsteady.is_empty() {
                String::new()
            } else {
                format!(": {} rpm", rpm_list(&unsteady))
            }
        ));
    }
    let mut header = vec!["reference_rpm".to_string()];
    header.extend(model.rotors.iter().map(|r| format!("{}_rpm", r.name)));
    header.push(format!("{label}_x_half_pp_m"));
    if steadiness {
        header.push(format!("{label}_x_half_pp_change"));
    }
    header.extend(
        model
            .rotors
            .iter()
            .map(|r| format!("{label}_x_1x_{}_m", r.name)),
    );
    header.extend([
        "joint_k_secant_min_Nm_per_rad".into(),
        "joint_k_secant_max_Nm_per_rad".into(),
        "joint_phi_max_rad".into(),
    ]);
    csv.push_str(&header.join(","));
    csv.push('\n');
    let mut rows = Vec::new();
    for p in pts {
        let rr: Vec<f64> = model.rotors.iter().map(|r| r.speed_ratio * p.rpm).collect();
        let mut line = vec![format!("{}", p.rpm)];
        line.extend(rr.iter().map(|x| format!("{x}")));
        line.push(format!("{:e}", p.half_pp));
        if steadiness {
            line.push(format!("{:e}", p.half_pp_change()));
        }
        line.extend(p.one_x.iter().map(|x| format!("{x:e}")));
        line.extend(
            [p.k_joint_min, p.k_joint_max, p.phi_max]
                .iter()
                .map(|x| format!("{x:e}")),
        );
        csv.push_str(&line.join(","));
        csv.push('\n');
        rows.push(SweepRow {
            reference_rpm: p.rpm,
            rotor_rpm: rr,
            half_pp_m: p.half_pp,
            half_pp_halves_m: steadiness.then_some(p.half_pp_halves),
            steady: steadiness.then(|| p.is_steady()),
            one_x_m: p.one_x.clone(),
            joint_k_secant_min_nm_per_rad: p.k_joint_min,
            joint_k_secant_max_nm_per_rad: p.k_joint_max,
            joint_phi_max_rad: p.phi_max,
            error: p.error.clone(),
        });
    }
    write_atomic(&out.join(format!("{stem}.csv")), csv.as_bytes())?;
    write_json(
        out, stem, model, prov, label, pts, rows, failed, peaks, meta,
    )
}

/// `cascade.csv`, the spectra in long form.
fn write_cascade_csv(
    out: &Path,
    model: &Model,
    prov: &Provenance,
    label: &str,
    pts: &[SpeedPoint],
    meta: &PointsMeta,
) -> Result<(), ReportError> {
    // cascade.csv (long form)
    let mut cas = format!(
        "# rotorscope {}\n# {}: {} ({})\n# amplitude spectrum of {label} x: Hann window, amplitude-corrected\nreference_rpm,freq_hz,amplitude_m\n",
        env!("CARGO_PKG_VERSION"),
        meta.kind,
        model.name,
        prov.source
    );
    for p in pts {
        for (k, v) in p.spectrum.iter().enumerate() {
            cas.push_str(&format!("{},{},{:e}\n", p.rpm, k as f64 * p.df_hz, v));
        }
    }
    write_atomic(&out.join("cascade.csv"), cas.as_bytes())?;
    Ok(())
}

/// The figures `amplitude`, `cascade` and `stiffness` (PNG and SVG).
fn write_figures(
    out: &Path,
    model: &Model,
    label: &str,
    pts: &[SpeedPoint],
    gaps: &[f64],
    peaks: &[Peak],
    meta: &PointsMeta,
) -> Result<(), ReportError> {
    let rpm: Vec<f64> = pts.iter().map(|p| p.rpm).collect();
    let df = pts
        .iter()
        .map(|p| p.df_hz)
        .find(|d| *d > 0.0)
        .unwrap_or(0.0);
    // Figures: an incomplete run says so in every title.
    let mark = if meta.complete {
        String::new()
    } else {
        format!(" — INCOMPLETE: {} speeds not run or failed", gaps.len())
    };
    let mut chart = Chart::new(
        &format!(
            "{}: amplitude-frequency curve at {label} (x){mark}",
            model.name
        ),
        &speed_axis_of(model, meta),
        "half peak-to-peak amplitude, µm",
    );
    chart.series.push(Series::line(
        "half peak-to-peak",
        broken(pts.iter().map(|p| (p.rpm, p.half_pp * 1e6)).collect(), gaps),
        0,
    ));
    for (ri, r) in model.rotors.iter().enumerate() {
        chart.series.push(Series {
            name: format!("1× {} component", r.name),
            points: broken(
                pts.iter().map(|p| (p.rpm, p.one_x[ri] * 1e6)).collect(),
                gaps,
            ),
            mark: Mark::Dashed,
            color: ri as i32 + 1,
            edge_label: false,
        });
    }
    chart.series.push(Series {
        name: "resonance peaks".into(),
        points: peaks.iter().map(|p| (p.rpm, p.amplitude_m * 1e6)).collect(),
        mark: Mark::Dots,
        color: 3,
        edge_label: false,
    });
    if meta.checks_steadiness() {
        chart.series.extend(not_steady_rings(pts));
    }
    line_chart(&out.join("amplitude"), &chart)?;
    // The figure shows up to four times the fastest rotor's speed at the top of the sweep
    // (rounded up to 50 Hz), where the orders an engineer reads are; cascade.csv keeps them all.
    let top_rpm = rpm.iter().copied().fold(0.0_f64, f64::max);
    let fastest = model
        .rotors
        .iter()
        .map(|r| r.speed_ratio.abs())
        .fold(0.0_f64, f64::max);
    let f_show = ((4.0 * fastest * top_rpm / 60.0) / 50.0).ceil() * 50.0;
    let ny_all = pts.iter().map(|p| p.spectrum.len()).max().unwrap_or(0);
    let ny = if df > 0.0 && f_show > 0.0 {
        ny_all.min((f_show / df).ceil() as usize + 1)
    } else {
        ny_all
    };
    if ny > 1 && pts.len() > 1 {
        let mut overlay = Vec::new();
        for (ri, r) in model.rotors.iter().enumerate() {
            for k in [1.0, 2.0] {
                overlay.push(Series {
                    name: format!("{k}× {}", r.name),
                    points: vec![
                        (rpm[0], k * r.speed_ratio * rpm[0] / 60.0),
                        (
                            rpm[rpm.len() - 1],
                            k * r.speed_ratio * rpm[rpm.len() - 1] / 60.0,
                        ),
                    ],
                    mark: if k == 1.0 { Mark::Dashed } else { Mark::Dotted },
                    color: ri as i32 + 1,
                    edge_label: true,
                });
            }
        }
        let map = ColorMap {
            title: format!(
                "{}: cascade of {label} x (amplitude spectrum at each speed){mark}",
                model.name
            ),
            x_label: super::speed_axis(model, ""),
            y_label: "frequency, Hz".into(),
            z_label: "amplitude re the largest, dB".into(),
            x: rpm.clone(),
            y: (0..ny).map(|k| k as f64 * df).collect(),
            z: pts
                .iter()
                .map(|p| p.spectrum.iter().take(ny).copied().collect())
                .collect(),
            range_db: 80.0,
            overlay,
        };
        color_map(&out.join("cascade"), &map, (1000, 620))?;
    }
    let mut kc = Chart::new(
        &format!(
            "{}: bolted-joint secant bending stiffness range{mark}",
            model.name
        ),
        &speed_axis_of(model, meta),
        "secant bending stiffness, N·m/rad",
    );
    kc.series.push(Series::line(
        "largest over the window",
        broken(pts.iter().map(|p| (p.rpm, p.k_joint_max)).collect(), gaps),
        0,
    ));
    kc.series.push(Series::line(
        "smallest over the window",
        broken(pts.iter().map(|p| (p.rpm, p.k_joint_min)).collect(), gaps),
        1,
    ));
    line_chart(&out.join("stiffness"), &kc)?;
    Ok(())
}

/// `STEM.json`: the provenance, the settings, the peaks, the missing and failed speeds and the
/// rows.
#[allow(clippy::too_many_arguments)] // each is one distinct part of the report
fn write_json(
    out: &Path,
    stem: &str,
    model: &Model,
    prov: &Provenance,
    label: &str,
    pts: &[SpeedPoint],
    rows: Vec<SweepRow>,
    failed: &[Failed],
    peaks: &[Peak],
    meta: &PointsMeta,
) -> Result<(), ReportError> {
    let df = pts
        .iter()
        .map(|p| p.df_hz)
        .find(|d| *d > 0.0)
        .unwrap_or(0.0);
    let js = SweepJson {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: &model.name,
        source: &prov.source,
        overrides: &prov.overrides,
        output_node: format!("{label} x"),
        amplitude_measure: "half peak-to-peak of x over each window, m",
        kind: meta.kind,
        settings: meta.settings.iter().cloned().collect(),
        spectral_resolution_hz: df,
        complete: meta.complete,
        missing_rpm: meta.missing_rpm.clone(),
        failed: failed
            .iter()
            .map(|f| Failed {
                reference_rpm: f.reference_rpm,
                error: f.error.clone(),
            })
            .collect(),
        peaks: peaks
            .iter()
            .map(|p| PeakRow {
                peak: p.clone(),
                steady: meta
                    .checks_steadiness()
                    .then(|| p.measured_at(pts).is_none_or(SpeedPoint::is_steady)),
            })
            .collect(),
        steady_tolerance: meta.checks_steadiness().then_some(STEADY_TOLERANCE),
        not_steady_rpm: meta.checks_steadiness().then(|| not_steady(pts)),
        rows,
    };
    write_atomic(
        &out.join(format!("{stem}.json")),
        serde_json::to_string_pretty(&js)
            .map_err(|source| ReportError::Json {
                path: out.join(format!("{stem}.json")),
                source,
            })?
            .as_bytes(),
    )?;
    Ok(())
}

/// An up- and a down-sweep overlaid: `both.csv` (speed, both amplitudes, whether they differ)
/// and the figure `both` (PNG, SVG) with the bands of two stable responses marked.
pub fn write_both(
    out: &Path,
    model: &Model,
    prov: &Provenance,
    output: GlobalNode,
    up: &[SpeedPoint],
    down: &[SpeedPoint],
    bands: &[HysteresisBand],
) -> Result<(), ReportError> {
    let label = model.node_label(output);
    let mut csv = format!(
        "# rotorscope {}\n# up- and down-sweep of {} ({}) at {label}: half peak-to-peak \
         amplitude of x, m; two_responses: inside a band where they differ by more than \
         {:.0}%\n# command: {}\nrpm,up_half_pp_m,down_half_pp_m,two_responses\n",
        env!("CARGO_PKG_VERSION"),
        super::comment_text(&model.name),
        super::comment_text(&prov.source),
        100.0 * crate::analysis::sweep::HYSTERESIS_SHARE,
        super::comment_text(&prov.command)
    );
    let amp = |pts: &[SpeedPoint], rpm: f64| {
        pts.iter()
            .find(|p| p.rpm == rpm && p.error.is_none())
            .map(|p| p.half_pp)
    };
    let mut rpm: Vec<f64> = up.iter().map(|p| p.rpm).collect();
    rpm.sort_by(f64::total_cmp);
    for r in &rpm {
        let inside = bands.iter().any(|b| *r >= b.from_rpm && *r <= b.to_rpm);
        let show = |v: Option<f64>| v.map(|x| format!("{x:e}")).unwrap_or_default();
        csv.push_str(&format!(
            "{r},{},{},{}\n",
            show(amp(up, *r)),
            show(amp(down, *r)),
            u8::from(inside)
        ));
    }
    write_atomic(&out.join("both.csv"), csv.as_bytes())?;
    let mut chart = Chart::new(
        &format!("{}: up- and down-sweep at {label} (x)", model.name),
        &super::speed_axis(model, ""),
        "half peak-to-peak amplitude, µm",
    );
    let curve = |pts: &[SpeedPoint]| {
        let mut v: Vec<(f64, f64)> = pts
            .iter()
            .filter(|p| p.error.is_none())
            .map(|p| (p.rpm, p.half_pp * 1e6))
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    chart.series.push(Series::line("up", curve(up), 0));
    chart.series.push(Series {
        name: "down".into(),
        points: curve(down),
        mark: Mark::Dashed,
        color: 1,
        edge_label: false,
    });
    let top = up
        .iter()
        .chain(down)
        .filter(|p| p.error.is_none())
        .map(|p| p.half_pp * 1e6)
        .fold(0.0_f64, f64::max);
    for (i, b) in bands.iter().enumerate() {
        chart.series.push(Series {
            name: if i == 0 {
                "two stable responses".into()
            } else {
                String::new()
            },
            points: vec![
                (b.from_rpm, 0.0),
                (b.from_rpm, top),
                (b.to_rpm, top),
                (b.to_rpm, 0.0),
            ],
            mark: Mark::Dashed,
            color: 3,
            edge_label: false,
        });
    }
    chart.series.extend(not_steady_rings(up.iter().chain(down)));
    line_chart(&out.join("both"), &chart)?;
    Ok(())
}
