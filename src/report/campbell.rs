//! The Campbell diagram's files: `campbell.csv` (each tracked mode's frequency and whirl
//! against speed), `campbell.json` (modes, excitation lines, crossings) and the figure
//! `campbell` (PNG and SVG).

use std::path::Path;

use serde::Serialize;

use super::plot::{Chart, Mark, Series, line_chart};
use super::{Provenance, ReportError, write_atomic};
use crate::analysis::campbell::Campbell;
use crate::analysis::modes::Whirl;
use crate::model::Model;

/// Writes the Campbell diagram `c` of `model`, computed at reference speeds `rpm` (rpm, up to
/// `to`), into the folder `out`. A diagram that stopped early (`c.rpm` shorter than `rpm`) is
/// marked incomplete in both tables.
pub fn write_campbell(
    out: &Path,
    model: &Model,
    prov: &Provenance,
    rpm: &[f64],
    c: &Campbell,
    to: f64,
) -> Result<(), ReportError> {
    let asked = rpm.len();
    let rpm = &rpm[..c.rpm.len().min(rpm.len())];
    std::fs::create_dir_all(out).map_err(|source| ReportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut csv = format!(
        "# rotorscope {}\n# scenario: {} ({})\n# natural frequencies (Hz) of tracked modes; whirl F/B/M\n",
        env!("CARGO_PKG_VERSION"),
        model.name,
        prov.source
    );
    if rpm.len() < asked {
        csv.push_str(&format!(
            "# INCOMPLETE: interrupted after {} of {asked} speeds (up to {} rpm)\n",
            rpm.len(),
            rpm.last().copied().unwrap_or(0.0)
        ));
    }
    csv.push_str("reference_rpm");
    for b in &c.branches {
        csv.push_str(&format!(",mode{}_hz,mode{}_whirl", b.index, b.index));
    }
    csv.push('\n');
    for (k, r) in rpm.iter().enumerate() {
        csv.push_str(&format!("{r}"));
        for b in &c.branches {
            let w = match b.whirl[k] {
                Whirl::Forward => "F",
                Whirl::Backward => "B",
                Whirl::Mixed => "M",
            };
            csv.push_str(&format!(",{},{w}", b.freq_hz[k]));
        }
        csv.push('\n');
    }
    write_atomic(&out.join("campbell.csv"), csv.as_bytes())?;
    #[derive(Serialize)]
    struct J<'a> {
        rotorscope_version: &'static str,
        scenario: &'a str,
        source: &'a str,
        /// Present (false) only for a diagram that stopped early.
        #[serde(skip_serializing_if = "Option::is_none")]
        complete: Option<bool>,
        campbell: &'a Campbell,
    }
    let j = J {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: &model.name,
        source: &prov.source,
        complete: (rpm.len() < asked).then_some(false),
        campbell: c,
    };
    write_atomic(
        &out.join("campbell.json"),
        serde_json::to_string_pretty(&j)
            .map_err(|source| ReportError::Json {
                path: out.join("campbell.json"),
                source,
            })?
            .as_bytes(),
    )?;
    campbell_figure(out, model, rpm, c, to)
}

/// The figure `campbell` (PNG and SVG): the tracked modes by whirl, the excitation lines and
/// the 1x crossings.
fn campbell_figure(
    out: &Path,
    model: &Model,
    rpm: &[f64],
    c: &Campbell,
    to: f64,
) -> Result<(), ReportError> {
    let fmax = c
        .branches
        .iter()
        .flat_map(|b| b.freq_hz.iter())
        .fold(0.0_f64, |m, f| m.max(*f));
    let mut chart = Chart::new(
        &format!("{}: Campbell diagram", model.name),
        &crate::report::speed_axis(model, ""),
        "natural frequency, Hz",
    );
    chart.y_range = Some((0.0, fmax * 1.05));
    chart.x_range = Some((0.0, to));
    for b in &c.branches {
        for (w, col, name) in [
            (Whirl::Forward, 0, "forward"),
            (Whirl::Backward, 1, "backward"),
            (Whirl::Mixed, -1, "planar"),
        ] {
            let pts: Vec<(f64, f64)> = rpm
                .iter()
                .zip(&b.freq_hz)
                .zip(&b.whirl)
                .filter(|(_, ww)| **ww == w)
                .map(|((r, f), _)| (*r, *f))
                .collect();
            if !pts.is_empty() {
                let label = if b.index == 1 || !chart.series.iter().any(|s| s.name == name) {
                    name.to_string()
                } else {
                    String::new()
                };
                chart.series.push(Series {
                    name: label,
                    points: pts,
                    mark: Mark::Dots,
                    color: col,
                });
            }
        }
    }
    for (i, e) in c.excitations.iter().enumerate() {
        chart.series.push(Series {
            name: e.label.clone(),
            points: vec![(0.0, 0.0), (to, e.hz_per_rev_s * to / 60.0)],
            mark: Mark::Dashed,
            color: 2 + i as i32,
        });
    }
    let crit: Vec<(f64, f64)> = c
        .crossings
        .iter()
        .filter(|x| x.source.is_synchronous())
        .map(|x| (x.rpm, x.freq_hz))
        .collect();
    chart.series.push(Series {
        name: "1x crossings".into(),
        points: crit,
        mark: Mark::Dots,
        color: 1,
    });
    line_chart(&out.join("campbell"), &chart)?;
    Ok(())
}
