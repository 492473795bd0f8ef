//! The linear unbalance response's files: `unbalance.csv` (one row per speed, node and
//! spool), `unbalance.json` (the same with the peaks, amplification factors and separation
//! margins), the Bode figures (amplitude and phase), the polar figure and the deflected
//! shapes.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::plot::{Chart, Mark, Series, line_chart};
use super::{Provenance, ReportError, comment_text, write_atomic};
use crate::analysis::unbalance::{NodeResponse, Response, ResponsePeak};
use crate::model::{DOF_PER_NODE, Model, show};

/// What the linear model is, said in every output.
pub const LINEAR_MODEL_NOTE: &str = "linear model: Hertz bearings at their tangent stiffness \
     at linearize_at, bolted joints at their first-stage stiffness k_theta1, gravity left out; \
     each spool's unbalance solved at that spool's speed (superposition)";

#[derive(Serialize)]
struct Json<'a> {
    #[serde(flatten)]
    provenance: &'a Provenance,
    model: &'static str,
    operating_rpm: Option<(f64, f64)>,
    #[serde(flatten)]
    response: &'a Response,
    peaks: &'a [ResponsePeak],
}

/// `unbalance.csv`.
fn csv(model: &Model, prov: &Provenance, resp: &Response) -> String {
    let mut s = format!(
        "# rotorscope {}\n# unbalance response: {} ({})\n# {}\n# amplitudes: |X| of x(t) = \
         Re(X e^(i w t)), m; phases: arg X, degrees (the response lags the unbalance by -phase); \
         forward/backward: radii of the orbit's whirl circles; major/minor: the ellipse's \
         semi-axes; spool 'sum': the bound the spools reach together\n",
        env!("CARGO_PKG_VERSION"),
        model.name,
        prov.source,
        LINEAR_MODEL_NOTE
    );
    if !prov.overrides.is_empty() {
        s.push_str(&format!(
            "# overrides: {}\n",
            comment_text(&prov.overrides.join("; "))
        ));
    }
    s.push_str(&format!("# command: {}\n", comment_text(&prov.command)));
    s.push_str(
        "rpm,node,spool,x_amplitude_m,x_phase_deg,y_amplitude_m,y_phase_deg,forward_m,\
         backward_m,major_m,minor_m\n",
    );
    for sp in &resp.speeds {
        for (ni, node) in resp.nodes.iter().enumerate() {
            for (si, spool) in resp.spools.iter().enumerate() {
                let r = &sp.spools[si][ni];
                s.push_str(&format!(
                    "{},{node},{spool},{:e},{},{:e},{},{:e},{:e},{:e},{:e}\n",
                    sp.rpm,
                    r.x_amplitude_m,
                    r.x_phase_deg,
                    r.y_amplitude_m,
                    r.y_phase_deg,
                    r.forward_m,
                    r.backward_m,
                    r.major_m,
                    r.minor_m
                ));
            }
            if resp.spools.len() > 1 {
                s.push_str(&format!(
                    "{},{node},sum,{:e},,,,,,{:e},\n",
                    sp.rpm, sp.sum_x_m[ni], sp.sum_major_m[ni]
                ));
            }
        }
    }
    s
}

/// Writes the tables and figures into `out`; returns the paths written.
pub fn write_unbalance(
    out: &Path,
    model: &Model,
    prov: &Provenance,
    resp: &Response,
    peaks: &[ResponsePeak],
    operating: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    let path = out.join("unbalance.csv");
    write_atomic(&path, csv(model, prov, resp).as_bytes())?;
    written.push(path);
    let json = serde_json::to_string_pretty(&Json {
        provenance: prov,
        model: LINEAR_MODEL_NOTE,
        operating_rpm: operating,
        response: resp,
        peaks,
    })
    .map_err(|source| ReportError::Json {
        path: out.join("unbalance.json"),
        source,
    })?;
    let path = out.join("unbalance.json");
    write_atomic(&path, json.as_bytes())?;
    written.push(path);
    written.extend(figures(out, model, resp, peaks, operating)?);
    Ok(written)
}

/// One series per node and spool, a point per speed: `point(response)` (the node's response
/// to that spool's unbalance at that speed) gives (x, y).
fn per_curve(resp: &Response, point: impl Fn(f64, &NodeResponse) -> (f64, f64)) -> Vec<Series> {
    let mut out = Vec::new();
    for (ni, node) in resp.nodes.iter().enumerate() {
        for (si, spool) in resp.spools.iter().enumerate() {
            out.push(Series {
                name: format!("{node}, {spool} unbalance"),
                points: resp
                    .speeds
                    .iter()
                    .map(|sp| point(sp.rpm, &sp.spools[si][ni]))
                    .collect(),
                mark: if si == 0 { Mark::Line } else { Mark::Dashed },
                color: out.len() as i32,
            });
        }
    }
    out
}

/// Bode (amplitude, phase), polar and deflected-shape figures.
fn figures(
    out: &Path,
    model: &Model,
    resp: &Response,
    peaks: &[ResponsePeak],
    operating: Option<(f64, f64)>,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    let mut amp = Chart::new(
        &format!(
            "{}: unbalance response (linear), major semi-axis",
            model.name
        ),
        &crate::report::speed_axis(model, ""),
        "major semi-axis, µm",
    );
    amp.series = per_curve(resp, |rpm, r| (rpm, 1e6 * r.major_m));
    if let Some((lo, hi)) = operating {
        let top = amp
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .fold(0.0, f64::max);
        for (x, name) in [(lo, "operating range"), (hi, "")] {
            amp.series.push(Series {
                name: name.into(),
                points: vec![(x, 0.0), (x, top)],
                mark: Mark::Dashed,
                color: -1,
            });
        }
    }
    for p in peaks {
        amp.series.push(Series {
            name: String::new(),
            points: vec![(p.rpm, 1e6 * p.amplitude_m)],
            mark: Mark::Dots,
            color: -1,
        });
    }
    written.extend(line_chart(&out.join("bode_amplitude"), &amp)?);
    let mut phase = Chart::new(
        &format!("{}: unbalance response (linear), phase of x", model.name),
        &crate::report::speed_axis(model, ""),
        "phase of x, degrees",
    );
    phase.series = per_curve(resp, |rpm, r| (rpm, r.x_phase_deg));
    written.extend(line_chart(&out.join("bode_phase"), &phase)?);
    let mut polar = Chart::new(
        &format!(
            "{}: unbalance response (linear), polar plot of x",
            model.name
        ),
        "Re X, µm",
        "Im X, µm",
    );
    polar.equal_aspect = true;
    polar.series = per_curve(resp, |_, r| (1e6 * r.x.re, 1e6 * r.x.im));
    written.extend(line_chart(&out.join("polar"), &polar)?);
    for (rpm, full) in &resp.shapes {
        written.extend(shape(out, model, resp, *rpm, full)?);
    }
    Ok(written)
}

/// The deflected shape at `rpm`: each rotor's major semi-axis along its axis, per spool, and
/// each support's as a dot at its bearings.
fn shape(
    out: &Path,
    model: &Model,
    resp: &Response,
    rpm: f64,
    full: &[nalgebra::DVector<nalgebra::Complex<f64>>],
) -> Result<Vec<PathBuf>, ReportError> {
    let mut chart = Chart::new(
        &format!(
            "{}: deflected shape at {} rpm (linear unbalance response)",
            model.name,
            show(rpm)
        ),
        "axial position z, m",
        "major semi-axis, µm",
    );
    let mut colour = 0;
    for (ri, r) in model.rotors.iter().enumerate() {
        for (si, spool) in resp.spools.iter().enumerate() {
            let points = (0..r.node_z.len())
                .map(|node| {
                    let d = (r.first_node + node) * DOF_PER_NODE;
                    let nr =
                        crate::analysis::unbalance::NodeResponse::new(full[si][d], full[si][d + 1]);
                    (r.node_z[node], 1e6 * nr.major_m)
                })
                .collect();
            chart.series.push(Series {
                name: format!("rotor {}, {spool} unbalance", model.rotors[ri].name),
                points,
                mark: if si == 0 { Mark::Line } else { Mark::Dashed },
                color: colour,
            });
            colour += 1;
        }
    }
    // Supports (housings, pedestals): their motion as dots at their bearings' positions.
    for (si, spool) in resp.spools.iter().enumerate() {
        let points: Vec<(f64, f64)> = (0..model.supports.len())
            .flat_map(|s| {
                let d = model.support_dof(s);
                let nr =
                    crate::analysis::unbalance::NodeResponse::new(full[si][d], full[si][d + 1]);
                model.bearings_on_support(s).map(move |b| {
                    let z = model.rotors[b.inner.rotor].node_z[b.inner.node];
                    (z, 1e6 * nr.major_m)
                })
            })
            .collect();
        if !points.is_empty() {
            chart.series.push(Series {
                name: format!("supports, {spool} unbalance"),
                points,
                mark: Mark::Dots,
                color: colour,
            });
            colour += 1;
        }
    }
    Ok(line_chart(
        &out.join(format!("shape_{}rpm", show(rpm))),
        &chart,
    )?)
}
