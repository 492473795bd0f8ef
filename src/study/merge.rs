//! A study's tables and figures from whatever cases are finished: `study.csv` and
//! `study.json` (one row per case: its parameters, its quantities, its status, its error), and
//! figures of each quantity against the parameters (a line for one parameter, a heat map for
//! two, a row of scatter panels for more). A case without a finished `case.json` of the same
//! hash is "missing": the tables say so and name it. Nothing here depends on where or when the
//! cases ran, so a local, a sharded, a resumed and a Slurm run give the same bytes.

use std::path::{Path, PathBuf};

use super::collect::Cell;
use super::design::Value;
use super::run::{case_dir, read_record};
use super::{Study, StudyError};
use crate::report::plot::{Chart, Mark, Series, line_chart};
use crate::report::study::{
    HeatMap, ScatterRow, heat_map, scatter_matrix, scatter_row, write_table,
};
use crate::report::write_atomic;

/// How a case stands in the merged tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Status {
    /// Finished, quantities collected.
    Ok,
    /// Finished with an error (recorded).
    Failed,
    /// Not finished (not run yet, interrupted, or run for another version of the case).
    Missing,
}

/// One case's row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// The case's number.
    pub case: usize,
    /// Its parameter values.
    pub values: Vec<Value>,
    /// How it stands.
    pub status: Status,
    /// Its quantities (empty unless ok).
    pub quantities: Vec<Cell>,
    /// Why it failed.
    pub error: Option<String>,
}

/// The merged study.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    /// The quantities' columns.
    pub columns: Vec<String>,
    /// One row per case, in case order.
    pub rows: Vec<Row>,
}

impl Merged {
    /// The cases not finished.
    pub fn missing(&self) -> Vec<usize> {
        self.rows
            .iter()
            .filter(|r| r.status == Status::Missing)
            .map(|r| r.case)
            .collect()
    }

    /// The cases that failed.
    pub fn failed(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.status == Status::Failed)
            .count()
    }
}

/// Reads every case of `study` in `out`.
pub fn gather(study: &Study, out: &Path) -> Result<Merged, StudyError> {
    let columns: Vec<String> = study
        .collect
        .iter()
        .flat_map(|q| q.columns(study.analysis))
        .collect();
    let mut rows = Vec::with_capacity(study.cases.len());
    for c in &study.cases {
        let dir = case_dir(out, c.index);
        let hash = study.case_hash(&study.case_scenario(c).unwrap_or_default());
        let rec = read_record(&dir);
        if let Some(r) = &rec
            && r.study_hash != study.hash
        {
            return Err(StudyError::Foreign {
                path: dir,
                message: format!("this case folder belongs to another study ('{}')", r.study),
            });
        }
        let row = match rec {
            Some(r) if r.finished() && r.case_hash == hash => Row {
                case: c.index,
                values: c.values.clone(),
                status: if r.status == "ok" {
                    Status::Ok
                } else {
                    Status::Failed
                },
                quantities: if r.status == "ok" {
                    r.quantities.clone()
                } else {
                    Vec::new()
                },
                error: r.error.clone(),
            },
            _ => Row {
                case: c.index,
                values: c.values.clone(),
                status: Status::Missing,
                quantities: Vec::new(),
                error: None,
            },
        };
        rows.push(row);
    }
    Ok(Merged { columns, rows })
}

/// A number as the tables write it: the shortest form that reads back exactly.
fn num(v: f64) -> String {
    format!("{v:?}")
}

/// A list of case numbers, with runs shortened: `3, 7-9, 12`.
pub fn case_list(cases: &[usize]) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < cases.len() {
        let mut j = i;
        while j + 1 < cases.len() && cases[j + 1] == cases[j] + 1 {
            j += 1;
        }
        parts.push(if j > i + 1 {
            format!("{}-{}", cases[i], cases[j])
        } else if j == i + 1 {
            format!("{}, {}", cases[i], cases[j])
        } else {
            cases[i].to_string()
        });
        i = j + 1;
    }
    parts.join(", ")
}

/// Writes `study.csv`, `study.json` and the figures of `merged` into `out`; returns the
/// figures written.
pub fn write(study: &Study, out: &Path, merged: &Merged) -> Result<Vec<PathBuf>, StudyError> {
    let missing = merged.missing();
    let complete = missing.is_empty();
    let ok = merged
        .rows
        .iter()
        .filter(|r| r.status == Status::Ok)
        .count();
    let mut comments = vec![
        format!(
            "rotorscope study '{}'",
            study.name.replace(['\n', '\r'], " ")
        ),
        format!("study hash: {}", study.hash),
        format!(
            "analysis per case: rotorscope {} SCENARIO {}",
            study.analysis.command(),
            study.args.join(" ").replace(['\n', '\r'], " ")
        ),
        format!(
            "cases: {} ({ok} ok, {} failed, {} missing)",
            merged.rows.len(),
            merged.failed(),
            missing.len()
        ),
    ];
    if !complete {
        comments.push(format!(
            "INCOMPLETE: cases {} are not finished; their rows say missing",
            case_list(&missing)
        ));
    }
    let mut header = vec!["case".to_string(), "status".to_string()];
    header.extend(study.parameters.iter().map(|p| p.path.clone()));
    header.extend(merged.columns.iter().cloned());
    header.push("error".into());
    let rows: Vec<Vec<String>> = merged
        .rows
        .iter()
        .map(|r| {
            let mut v = vec![format!("{:05}", r.case), status_word(r.status).into()];
            v.extend(r.values.iter().map(Value::cell));
            for k in 0..merged.columns.len() {
                v.push(
                    r.quantities
                        .get(k)
                        .copied()
                        .flatten()
                        .map(num)
                        .unwrap_or_default(),
                );
            }
            v.push(r.error.clone().unwrap_or_default());
            v
        })
        .collect();
    write_table(&out.join("study.csv"), &comments, &header, &rows)?;
    let json = serde_json::json!({
        "study": study.name,
        "study_hash": study.hash,
        "analysis": study.analysis.command(),
        "args": study.args,
        "design": study.design,
        "parameters": study.parameters.iter().map(|p| serde_json::json!({
            "path": p.path, "label": p.label,
        })).collect::<Vec<_>>(),
        "columns": merged.columns,
        "complete": complete,
        "missing": missing,
        "cases": merged.rows.iter().map(|r| serde_json::json!({
            "case": r.case,
            "status": r.status,
            "parameters": r.values.iter().map(|v| match v {
                Value::Int(i) => serde_json::json!(i),
                Value::Float(f) => serde_json::json!(f),
                Value::Text(s) => serde_json::json!(s),
            }).collect::<Vec<_>>(),
            "quantities": r.quantities,
            "error": r.error,
        })).collect::<Vec<_>>(),
    });
    let mut text = serde_json::to_string_pretty(&json).unwrap_or_default();
    text.push('\n');
    write_atomic(&out.join("study.json"), text.as_bytes())?;
    figures(study, out, merged)
}

fn status_word(s: Status) -> &'static str {
    match s {
        Status::Ok => "ok",
        Status::Failed => "failed",
        Status::Missing => "missing",
    }
}

/// A column name as an axis label with its unit: `peak1_rpm` is "peak 1 speed, rpm".
pub fn quantity_label(column: &str) -> String {
    let numbered = |prefix: &str| -> Option<(String, String)> {
        let rest = column.strip_prefix(prefix)?;
        let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
        (!digits.is_empty()).then(|| (digits.clone(), rest[digits.len()..].to_string()))
    };
    let named = match column {
        "max_half_pp_um" => Some("largest half peak-to-peak, µm".to_string()),
        "max_half_pp_rpm" => Some("speed of the largest amplitude, rpm".to_string()),
        "not_steady_speeds" => {
            Some("speeds not steady over their record window, count".to_string())
        }
        "joint_phi_max_rad" => Some("joint's largest relative angle Φ, rad".to_string()),
        "joint_k_secant_min_nm_per_rad" => {
            Some("joint's lowest secant bending stiffness, N·m/rad".to_string())
        }
        _ => None,
    };
    if let Some(n) = named {
        return n;
    }
    if let Some((k, rest)) = numbered("peak") {
        match rest.as_str() {
            "_rpm" => return format!("peak {k} speed, rpm"),
            "_half_pp_um" => return format!("peak {k} half peak-to-peak, µm"),
            "_amplitude_um" => return format!("peak {k} amplitude (major semi-axis), µm"),
            _ => {}
        }
    }
    if let Some((k, rest)) = numbered("critical")
        && rest == "_rpm"
    {
        return format!("critical speed {k}, rpm");
    }
    if let Some((k, rest)) = numbered("mode") {
        match rest.as_str() {
            "_hz" => return format!("mode {k} frequency, Hz"),
            "_damping_ratio" => return format!("mode {k} damping ratio, 1"),
            _ => {}
        }
    }
    for (prefix, what) in [
        ("peak_", "peak |x| of"),
        ("half_pp_", "half peak-to-peak of"),
        ("rms_", "RMS of"),
    ] {
        if let Some(c) = column.strip_prefix(prefix) {
            // simulate's columns end in their unit.
            for (suffix, unit) in [
                ("_Nm_per_rad", "N·m/rad"),
                ("_rpm", "rpm"),
                ("_rad", "rad"),
                ("_m", "m"),
                ("_N", "N"),
                ("_s", "s"),
            ] {
                if let Some(stem) = c.strip_suffix(suffix) {
                    return format!("{what} {stem}, {unit}");
                }
            }
            return format!("{what} {c}");
        }
    }
    column.to_string()
}

/// The figures: per quantity column with at least one value, `figures/COLUMN.png/.svg`.
fn figures(study: &Study, out: &Path, merged: &Merged) -> Result<Vec<PathBuf>, StudyError> {
    let numeric: Vec<usize> = (0..study.parameters.len())
        .filter(|&j| merged.rows.iter().all(|r| r.values[j].number().is_some()))
        .collect();
    let mut written = Vec::new();
    if numeric.is_empty() {
        return Ok(written);
    }
    let dir = out.join("figures");
    for (k, col) in merged.columns.iter().enumerate() {
        let value = |r: &Row| {
            r.quantities
                .get(k)
                .copied()
                .flatten()
                .filter(|v| v.is_finite())
        };
        if !merged.rows.iter().any(|r| value(r).is_some()) {
            continue;
        }
        let base = dir.join(col.replace(['/', '\\'], "_"));
        let label = quantity_label(col);
        let x = |r: &Row, j: usize| r.values[j].number().unwrap_or(f64::NAN);
        let files = match numeric.as_slice() {
            [j] => {
                let mut pts: Vec<(f64, f64)> = merged
                    .rows
                    .iter()
                    .map(|r| (x(r, *j), value(r).unwrap_or(f64::NAN)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                let p = &study.parameters[*j];
                let mut chart = Chart::new(
                    &format!("{}: {label} against {}", study.name, p.label),
                    &p.label,
                    &label,
                );
                chart
                    .series
                    .push(Series::line(label.clone(), pts.clone(), 0));
                chart.series.push(Series {
                    name: String::new(),
                    points: pts,
                    mark: Mark::Dots,
                    color: 0,
                    edge_label: false,
                });
                line_chart(&base, &chart)?
            }
            [a, b] => {
                let (pa, pb) = (&study.parameters[*a], &study.parameters[*b]);
                heat_map(
                    &base,
                    &HeatMap {
                        title: format!("{}: {label}", study.name),
                        x_label: pa.label.clone(),
                        y_label: pb.label.clone(),
                        z_label: label.clone(),
                        points: merged
                            .rows
                            .iter()
                            .map(|r| (x(r, *a), x(r, *b), value(r)))
                            .collect(),
                    },
                )?
            }
            many => scatter_row(
                &base,
                &ScatterRow {
                    title: format!("{}: {label} against each parameter", study.name),
                    y_label: label.clone(),
                    panels: many
                        .iter()
                        .map(|&j| {
                            (
                                study.parameters[j].label.clone(),
                                merged
                                    .rows
                                    .iter()
                                    .filter_map(|r| Some((x(r, j), value(r)?)))
                                    .collect(),
                            )
                        })
                        .collect(),
                },
            )?,
        };
        written.extend(files);
    }
    // Three or more parameters: every quantity against every parameter in one figure too.
    if numeric.len() > 2 {
        let rows: Vec<ScatterRow> = merged
            .columns
            .iter()
            .enumerate()
            .filter_map(|(k, col)| {
                let value = |r: &Row| {
                    r.quantities
                        .get(k)
                        .copied()
                        .flatten()
                        .filter(|v| v.is_finite())
                };
                merged
                    .rows
                    .iter()
                    .any(|r| value(r).is_some())
                    .then(|| ScatterRow {
                        title: String::new(),
                        y_label: quantity_label(col),
                        panels: numeric
                            .iter()
                            .map(|&j| {
                                (
                                    study.parameters[j].label.clone(),
                                    merged
                                        .rows
                                        .iter()
                                        .filter_map(|r| Some((r.values[j].number()?, value(r)?)))
                                        .collect(),
                                )
                            })
                            .collect(),
                    })
            })
            .collect();
        if !rows.is_empty() {
            written.extend(scatter_matrix(
                &dir.join("scatter_matrix"),
                &format!("{}: each quantity against each parameter", study.name),
                &rows,
            )?);
        }
    }
    Ok(written)
}
