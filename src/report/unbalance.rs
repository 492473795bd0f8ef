//! The linear unbalance response's files: `unbalance.csv` (one row per speed, node and
//! spool), `unbalance.json` (the same with the peaks, amplification factors and separation
//! margins), the Bode figures (amplitude and phase), the polar figure and the deflected
//! shapes.

use std::path::{Path, PathBuf};

use serde::Serialize;

use super::plot::{Chart, Mark, Series, line_chart, small_multiples};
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

/// Most curves one axis carries; more are drawn as one panel per node.
const SHARED_AXIS_MAX: usize = 4;

/// One series per node and spool, a point per speed: `point(response)` (the node's response
/// to that spool's unbalance at that speed) gives (x, y). The node is told by colour, the
/// spool whose unbalance drives it by line style.
fn per_curve(resp: &Response, point: impl Fn(f64, &NodeResponse) -> (f64, f64)) -> Vec<Series> {
    let mut out = Vec::new();
    for ni in 0..resp.nodes.len() {
        out.extend(node_curves(resp, ni, true, &point));
    }
    out
}

/// Node `ni`'s series, one per spool (named with the node when `with_node`).
fn node_curves(
    resp: &Response,
    ni: usize,
    with_node: bool,
    point: &impl Fn(f64, &NodeResponse) -> (f64, f64),
) -> Vec<Series> {
    resp.spools
        .iter()
        .enumerate()
        .map(|(si, spool)| {
            let name = if with_node {
                format!("{}, {spool} unbalance", resp.nodes[ni])
            } else {
                format!("{spool} unbalance")
            };
            Series::styled(
                name,
                resp.speeds
                    .iter()
                    .map(|sp| point(sp.rpm, &sp.spools[si][ni]))
                    .collect(),
                [Mark::Line, Mark::Dashed, Mark::Dotted][si % 3],
                if with_node { ni as i32 } else { 0 },
            )
        })
        .collect()
}

/// A figure of every node: on one chart when the curves are few, else one panel per node
/// (stacked, sharing the speed axis; `cols` panels a row). `extra(node)` adds a panel's
/// marks (peaks, the operating range).
#[allow(clippy::too_many_arguments)]
fn node_figure(
    base: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    resp: &Response,
    point: &impl Fn(f64, &NodeResponse) -> (f64, f64),
    extra: &dyn Fn(Option<&str>) -> Vec<Series>,
    equal_aspect: bool,
    cols: usize,
) -> Result<Vec<PathBuf>, ReportError> {
    if resp.nodes.len() * resp.spools.len() <= SHARED_AXIS_MAX {
        let mut c = Chart::new(title, x_label, y_label);
        c.equal_aspect = equal_aspect;
        c.series = per_curve(resp, point);
        c.series.extend(extra(None));
        return Ok(line_chart(base, &c)?);
    }
    let n = resp.nodes.len();
    let cols = cols.min(n).max(1);
    let rows = n.div_ceil(cols);
    let (w, h) = if cols == 1 { (900, 230) } else { (420, 380) };
    let charts: Vec<Chart> = (0..n)
        .map(|ni| {
            let mut c = Chart::new(&resp.nodes[ni], x_label, y_label);
            c.size = (w, h);
            c.equal_aspect = equal_aspect;
            c.series = node_curves(resp, ni, false, point);
            c.series.extend(extra(Some(&resp.nodes[ni])));
            c
        })
        .collect();
    Ok(small_multiples(
        base,
        title,
        &charts,
        (rows, cols),
        (w * cols as u32, h * rows as u32 + 40),
    )?)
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
    let speed = crate::report::speed_axis(model, "");
    let top = |node: Option<&str>| {
        resp.speeds
            .iter()
            .flat_map(|sp| sp.spools.iter())
            .flat_map(|per_node| {
                per_node
                    .iter()
                    .enumerate()
                    .filter(move |(ni, _)| node.is_none_or(|n| resp.nodes[*ni] == n))
                    .map(|(_, r)| r.major_m * 1e6)
            })
            .fold(0.0_f64, f64::max)
    };
    let marks = |node: Option<&str>| -> Vec<Series> {
        let mut v = Vec::new();
        if let Some((lo, hi)) = operating {
            let t = top(node);
            for (x, name) in [(lo, "operating range"), (hi, "")] {
                v.push(Series::styled(
                    name,
                    vec![(x, 0.0), (x, t)],
                    Mark::Dashed,
                    -1,
                ));
            }
        }
        let here: Vec<(f64, f64)> = peaks
            .iter()
            .filter(|p| node.is_none_or(|n| p.node == n))
            .map(|p| (p.rpm, 1e6 * p.amplitude_m))
            .collect();
        if !here.is_empty() {
            v.push(Series::styled("resonance peaks", here, Mark::Dots, -2));
        }
        v
    };
    written.extend(node_figure(
        &out.join("bode_amplitude"),
        &format!(
            "{}: linear unbalance response, major semi-axis of each node's orbit",
            model.name
        ),
        &speed,
        "major semi-axis, µm",
        resp,
        &|rpm, r: &NodeResponse| (rpm, 1e6 * r.major_m),
        &marks,
        false,
        1,
    )?);
    written.extend(node_figure(
        &out.join("bode_phase"),
        &format!("{}: linear unbalance response, phase of x", model.name),
        &speed,
        "phase of x, degrees",
        resp,
        &|rpm, r: &NodeResponse| (rpm, r.x_phase_deg),
        &|_| Vec::new(),
        false,
        1,
    )?);
    written.extend(node_figure(
        &out.join("polar"),
        &format!("{}: linear unbalance response, polar plot of x", model.name),
        "Re X, µm",
        "Im X, µm",
        resp,
        &|_, r: &NodeResponse| (1e6 * r.x.re, 1e6 * r.x.im),
        &|_| Vec::new(),
        true,
        3,
    )?);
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
                mark: [Mark::Line, Mark::Dashed, Mark::Dotted][si % 3],
                color: ri as i32,
                edge_label: false,
            });
        }
    }
    let mut colour = model.rotors.len() as i32;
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
                edge_label: false,
            });
            colour += 1;
        }
    }
    let top = chart
        .series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.0_f64, f64::max);
    // A deflection is read from zero.
    chart.y_range = Some((0.0, if top > 0.0 { 1.05 * top } else { 1.0 }));
    Ok(line_chart(
        &out.join(format!("shape_{}rpm", show(rpm))),
        &chart,
    )?)
}
