//! The Campbell diagram's files: `campbell.csv` (each tracked mode's frequency and whirl
//! against speed), `campbell.json` (modes, excitation lines, crossings) and the figure
//! `campbell` (PNG and SVG).

use std::path::Path;

use serde::Serialize;

use super::plot::{Chart, Mark, Series, line_chart};

/// The colour of the critical-speed dots: one no line of the figure uses.
const CRITICAL_COLOUR: i32 = 6;
use super::{Provenance, ReportError, write_atomic};
use crate::analysis::campbell::{Campbell, Source};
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
    // Modes in black, the whirl by line style; each branch is split where its whirl changes,
    // the point of change in both parts so the branch stays one unbroken curve.
    for b in &c.branches {
        for (w, col, mark, name) in [
            (Whirl::Forward, -2, Mark::Line, "forward whirl"),
            (Whirl::Backward, -2, Mark::Dashed, "backward whirl"),
            (Whirl::Mixed, -1, Mark::Dotted, "planar (mixed whirl)"),
        ] {
            let n = rpm.len().min(b.freq_hz.len()).min(b.whirl.len());
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|i| {
                    let here = b.whirl[i] == w;
                    let next_starts = i + 1 < n && b.whirl[i + 1] == w;
                    if here || next_starts {
                        (rpm[i], b.freq_hz[i])
                    } else {
                        (f64::NAN, f64::NAN)
                    }
                })
                .collect();
            if pts.iter().any(|p| p.0.is_finite()) {
                let label = if chart.series.iter().any(|s| s.name == name) {
                    String::new()
                } else {
                    name.to_string()
                };
                chart.series.push(Series::styled(label, pts, mark, col));
            }
        }
    }
    // Excitation lines: a rotor's orders in its colour (1× solid, 2× dashed), each bearing's
    // ball-pass line dotted in a colour of its own; named where they leave the frame.
    const ROTOR_COLOURS: [i32; 3] = [1, 0, 7];
    const BALL_PASS_COLOURS: [i32; 4] = [2, 3, 5, 4];
    let mut ball_pass = 0;
    let mut lines: Vec<Series> = Vec::new();
    for e in &c.excitations {
        let (mark, color) = match e.source {
            Source::Order { order, rotor } => (
                if order == 1 { Mark::Line } else { Mark::Dashed },
                ROTOR_COLOURS[rotor % ROTOR_COLOURS.len()],
            ),
            Source::BallPass { .. } => {
                ball_pass += 1;
                (
                    Mark::Dotted,
                    BALL_PASS_COLOURS[(ball_pass - 1) % BALL_PASS_COLOURS.len()],
                )
            }
        };
        let end = (to, e.hz_per_rev_s * to / 60.0);
        // Lines that coincide (two bearings of the same geometry on one rotor) are one line
        // with both names.
        if let Some(same) = lines
            .iter_mut()
            .find(|l| (l.points[1].1 - end.1).abs() <= 1e-9 * end.1.abs().max(1e-300))
        {
            same.name = format!("{} = {}", same.name, e.label);
            continue;
        }
        lines.push(
            Series::styled(e.label.clone(), vec![(0.0, 0.0), end], mark, color).labelled_at_edge(),
        );
    }
    chart.series.extend(lines);
    let crit: Vec<(f64, f64)> = c
        .crossings
        .iter()
        .filter(|x| x.source.is_synchronous())
        .map(|x| (x.rpm, x.freq_hz))
        .collect();
    chart.series.push(Series::styled(
        "1x critical speeds",
        crit,
        Mark::Dots,
        CRITICAL_COLOUR,
    ));
    line_chart(&out.join("campbell"), &chart)?;
    Ok(())
}
