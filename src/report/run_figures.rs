//! Figures of finished runs read back from their files: `plot` (orbits, time histories,
//! spectra and the joint's stiffness history of a `simulate` CSV) and `compare` (the
//! amplitude curves of several sweeps in one figure).

use std::path::{Path, PathBuf};

use super::ReportError;
use super::plot::{Chart, Series, line_chart, small_multiples};
use crate::analysis::spectrum::{amplitude_spectrum, full_spectrum};
use crate::analysis::sweep::STEADY_TOLERANCE;

fn read_err(path: &Path, message: String) -> ReportError {
    ReportError::Read {
        path: path.to_path_buf(),
        message,
    }
}

/// Reads a `simulate` CSV: header names and columns.
pub fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), ReportError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| read_err(path, format!("cannot read it: {e}")))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .ok_or_else(|| read_err(path, "no header line".into()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for (i, l) in lines.enumerate() {
        let fields: Vec<&str> = l.split(',').collect();
        if fields.len() != header.len() {
            return Err(read_err(
                path,
                format!(
                    "data line {} has {} values; the header names {} columns",
                    i + 1,
                    fields.len(),
                    header.len()
                ),
            ));
        }
        for (j, v) in fields.iter().enumerate() {
            let x: f64 = v.trim().parse().map_err(|_| {
                read_err(
                    path,
                    format!(
                        "data line {}: column {} '{v}' is not a number",
                        i + 1,
                        j + 1
                    ),
                )
            })?;
            if !x.is_finite() {
                return Err(read_err(
                    path,
                    format!(
                        "data line {}: column {} ({}) is {x}; a figure of it would be invented",
                        i + 1,
                        j + 1,
                        header[j]
                    ),
                ));
            }
            cols[j].push(x);
        }
    }
    Ok((header, cols))
}

/// A figure title's start for the run in `input`: its scenario (from the file's header) and
/// its reference speed over the part shown (`paper-study, 1830 rpm (HP)`; a run-up gives
/// its range), else the file's name.
fn run_title(input: &Path, header: &[String], cols: &[Vec<f64>], i0: usize) -> String {
    let scenario = std::fs::File::open(input).ok().and_then(|f| {
        use std::io::BufRead;
        std::io::BufReader::new(f)
            .lines()
            .take(40)
            .map_while(Result::ok)
            .find_map(|l| {
                l.strip_prefix("# scenario: ")
                    .map(|s| s.split(" (").next().unwrap_or(s).trim().to_string())
            })
    });
    let scenario = scenario.unwrap_or_else(|| {
        input
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    // The reference rotor's speed is the last speed column (the CSV lists rotors in order and
    // the reference is named by the header's speed line; both agree for every preset).
    let speed = header
        .iter()
        .enumerate()
        .rev()
        .find(|(_, h)| h.starts_with("speed_") && h.ends_with("_rpm"))
        .map(|(j, h)| {
            let name = h.trim_start_matches("speed_").trim_end_matches("_rpm");
            let v = &cols[j][i0.min(cols[j].len())..];
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                    (a.min(*x), b.max(*x))
                });
            if !lo.is_finite() {
                String::new()
            } else if hi - lo < 0.5 {
                format!(", {:.0} rpm ({name})", 0.5 * (lo + hi))
            } else {
                format!(", {:.0}–{:.0} rpm ({name})", lo, hi)
            }
        })
        .unwrap_or_default();
    format!("{scenario}{speed}")
}

/// A `simulate` CSV read back, cut to the part shown.
struct RunTable {
    header: Vec<String>,
    cols: Vec<Vec<f64>>,
    /// First row shown.
    i0: usize,
    /// Sample interval, s.
    dt: f64,
    /// Figure title prefix (the file's stem).
    title: String,
    /// Nodes with an `x` column.
    nodes: Vec<String>,
}

impl RunTable {
    /// Reads `input` and keeps the last `last` seconds (default: the last half).
    fn read(input: &Path, last: Option<f64>) -> Result<Self, ReportError> {
        let (header, cols) = read_csv(input)?;
        let ti = header
            .iter()
            .position(|h| h == "t_s")
            .ok_or_else(|| read_err(input, "no t_s column; is it a simulate CSV?".into()))?;
        let t = &cols[ti];
        if t.len() < 16 {
            return Err(read_err(
                input,
                format!("only {} samples; simulate longer", t.len()),
            ));
        }
        let dt = t[1] - t[0];
        if let Some(k) = (1..t.len()).find(|&k| t[k] <= t[k - 1]) {
            return Err(read_err(
                input,
                format!(
                    "t_s does not increase at data line {}: {} s after {} s",
                    k + 1,
                    t[k],
                    t[k - 1]
                ),
            ));
        }
        let t_end = t[t.len() - 1];
        let keep_from = match last {
            Some(s) if s > 0.0 => t_end - s,
            Some(s) => {
                return Err(read_err(
                    input,
                    format!("--last {s}: give a positive time in seconds"),
                ));
            }
            None => t[0] + 0.5 * (t_end - t[0]),
        };
        let i0 = t.iter().position(|&x| x >= keep_from).unwrap_or(0);
        let title = run_title(input, &header, &cols, i0);
        let nodes = header
            .iter()
            .filter_map(|h| h.strip_suffix("_x_m").map(str::to_string))
            .collect();
        Ok(Self {
            header,
            cols,
            i0,
            dt,
            title,
            nodes,
        })
    }

    /// The shown part of column `name`.
    fn col(&self, name: &str) -> Option<&[f64]> {
        self.header
            .iter()
            .position(|h| h == name)
            .map(|i| &self.cols[i][self.i0..])
    }

    /// The shown times, s.
    fn t(&self) -> &[f64] {
        self.col("t_s").unwrap_or(&[])
    }
}

/// Draws the figures of the `simulate` CSV `input` into the folder `out`: orbits, time
/// histories, the spectrum and full spectrum of the joint node (else the first), and each
/// joint's bending-stiffness history, over the last `last` seconds (default: the last half).
/// Returns the files written.
pub fn plot_run(input: &Path, out: &Path, last: Option<f64>) -> Result<Vec<PathBuf>, ReportError> {
    let run = RunTable::read(input, last)?;
    std::fs::create_dir_all(out).map_err(|source| ReportError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    written.extend(orbit_figure(&run, out)?);
    written.extend(time_figure(&run, out)?);
    // Spectrum and full spectrum of the first node (the joint's, when recorded).
    let main = run
        .nodes
        .iter()
        .find(|n| n.starts_with("HP:3"))
        .or(run.nodes.first())
        .cloned()
        .ok_or_else(|| read_err(input, "no node columns to plot".into()))?;
    written.extend(spectrum_figures(&run, &main, out)?);
    written.extend(stiffness_figures(&run, out)?);
    Ok(written)
}

/// Most curves that share one axis; more are drawn as small multiples.
const SHARED_AXIS_MAX: usize = 4;

/// Rows and columns of small multiples for `n` panels of at most `cols` columns.
fn grid(n: usize, cols: usize) -> (usize, usize) {
    let c = cols.min(n).max(1);
    (n.div_ceil(c), c)
}

/// Every node's orbit, µm: on one axis for a few nodes, else one panel per node.
fn orbit_figure(run: &RunTable, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let orbits: Vec<(String, Vec<(f64, f64)>)> = run
        .nodes
        .iter()
        .filter_map(|n| {
            let (x, y) = (run.col(&format!("{n}_x_m"))?, run.col(&format!("{n}_y_m"))?);
            Some((
                n.clone(),
                x.iter().zip(y).map(|(a, b)| (a * 1e6, b * 1e6)).collect(),
            ))
        })
        .collect();
    let title = format!("{}: orbits (x, y of each node)", run.title);
    if orbits.len() > SHARED_AXIS_MAX {
        let (rows, cols) = grid(orbits.len(), 3);
        let charts: Vec<Chart> = orbits
            .into_iter()
            .enumerate()
            .map(|(i, (n, pts))| {
                let mut c = Chart::new(&n, "x, µm", "y, µm");
                c.equal_aspect = true;
                c.size = (400, 380);
                c.series.push(Series::line("", pts, i as i32));
                c
            })
            .collect();
        return Ok(small_multiples(
            &out.join("orbit"),
            &title,
            &charts,
            (rows, cols),
            (400 * cols as u32, 380 * rows as u32 + 40),
        )?);
    }
    let mut orbit = Chart::new(&title, "x, µm", "y, µm");
    orbit.equal_aspect = true;
    orbit.size = (760, 700);
    for (i, (n, pts)) in orbits.into_iter().enumerate() {
        orbit.series.push(Series::line(n, pts, i as i32));
    }
    Ok(line_chart(&out.join("orbit"), &orbit)?)
}

/// Every node's x against time, µm: on one axis for a few nodes, else one panel per node
/// with a shared time axis.
fn time_figure(run: &RunTable, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let curves: Vec<(String, Vec<(f64, f64)>)> = run
        .nodes
        .iter()
        .filter_map(|n| {
            let x = run.col(&format!("{n}_x_m"))?;
            Some((
                n.clone(),
                run.t().iter().zip(x).map(|(a, b)| (*a, b * 1e6)).collect(),
            ))
        })
        .collect();
    let title = format!("{}: x displacement against time", run.title);
    if curves.len() > SHARED_AXIS_MAX {
        let n = curves.len();
        let charts: Vec<Chart> = curves
            .into_iter()
            .enumerate()
            .map(|(i, (name, pts))| {
                let mut c = Chart::new(&format!("{name} x"), "time, s", "x, µm");
                c.size = (900, 200);
                c.series.push(Series::line("", pts, i as i32));
                c
            })
            .collect();
        return Ok(small_multiples(
            &out.join("time"),
            &title,
            &charts,
            (n, 1),
            (900, 200 * n as u32 + 40),
        )?);
    }
    let mut th = Chart::new(&title, "time, s", "x displacement, µm");
    for (i, (n, pts)) in curves.into_iter().enumerate() {
        th.series
            .push(Series::line(format!("{n} x"), pts, i as i32));
    }
    Ok(line_chart(&out.join("time"), &th)?)
}

/// The spectrum of node `main`'s x and the full spectrum of its orbit.
fn spectrum_figures(run: &RunTable, main: &str, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let (Some(x), Some(y)) = (
        run.col(&format!("{main}_x_m")),
        run.col(&format!("{main}_y_m")),
    ) else {
        return Ok(Vec::new());
    };
    let (dt, title) = (run.dt, &run.title);
    let mut written = Vec::new();
    let s = amplitude_spectrum(x, dt);
    let mut sc = Chart::new(
        &format!("{title}: spectrum of {main} x"),
        "frequency, Hz",
        "amplitude, µm",
    );
    sc.x_range = Some((0.0, 500.0_f64.min(0.5 / dt)));
    // One curve, named by the title: no legend.
    sc.series.push(Series::line(
        "",
        s.freq_hz
            .iter()
            .zip(&s.amplitude)
            .map(|(f, a)| (*f, a * 1e6))
            .collect(),
        0,
    ));
    written.extend(line_chart(&out.join("spectrum"), &sc)?);
    let fs = full_spectrum(x, y, dt);
    let mut fc = Chart::new(
        &format!("{title}: full spectrum of {main} (forward > 0, backward < 0)"),
        "frequency, Hz",
        "whirl radius, µm",
    );
    let lim = 300.0_f64.min(0.5 / dt);
    fc.x_range = Some((-lim, lim));
    fc.series.push(Series::line(
        "",
        fs.freq_hz
            .iter()
            .zip(&fs.amplitude)
            .map(|(f, a)| (*f, a * 1e6))
            .collect(),
        4,
    ));
    written.extend(line_chart(&out.join("full_spectrum"), &fc)?);
    Ok(written)
}

/// Each joint's secant bending stiffness against time.
fn stiffness_figures(run: &RunTable, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let mut written = Vec::new();
    for h in run
        .header
        .iter()
        .filter(|h| h.ends_with("_k_secant_Nm_per_rad"))
    {
        if let Some(k) = run.col(h) {
            let name = h.trim_end_matches("_k_secant_Nm_per_rad");
            let mut kc = Chart::new(
                &format!("{}: secant bending stiffness (eq. 16) of {name}", run.title),
                "time, s",
                "secant bending stiffness, N·m/rad",
            );
            kc.series.push(Series::line(
                "",
                run.t().iter().zip(k).map(|(a, b)| (*a, *b)).collect(),
                1,
            ));
            written.extend(line_chart(&out.join("stiffness"), &kc)?);
        }
    }
    Ok(written)
}

/// Overlays the amplitude–frequency curves of the sweep folders `dirs` (each with a
/// `sweep.csv`) between `from` and `to` rpm in the figure `out` (PNG and SVG); returns the
/// files written.
/// A node's label and its curve `(rpm, amplitude in m)`.
type NodeCurve = (String, Vec<(f64, f64)>);

/// The x amplitude of each node of an `unbalance.csv` against speed: the spools' sum bound
/// where there are several, else the one spool's |X|, m.
fn read_unbalance(path: &Path) -> Result<Vec<NodeCurve>, ReportError> {
    let text = std::fs::read_to_string(path).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| read_err(path, format!("no {name} column")))
    };
    let (ir, inode, ispool, ix) = (
        col("rpm")?,
        col("node")?,
        col("spool")?,
        col("x_amplitude_m")?,
    );
    let mut rows: Vec<(String, String, f64, f64)> = Vec::new();
    for (k, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        let num = |i: usize| {
            f.get(i)
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or_else(|| read_err(path, format!("row {}: a number is missing or bad", k + 1)))
        };
        let text = |i: usize| f.get(i).map(|s| s.to_string()).unwrap_or_default();
        rows.push((text(inode), text(ispool), num(ir)?, num(ix)?));
    }
    let spools: Vec<&String> = {
        let mut v: Vec<&String> = rows.iter().map(|r| &r.1).collect();
        v.sort();
        v.dedup();
        v
    };
    let want = if spools.iter().any(|s| *s == "sum") {
        "sum".to_string()
    } else {
        spools.first().map(|s| s.to_string()).unwrap_or_default()
    };
    let mut out: Vec<NodeCurve> = Vec::new();
    for (node, spool, rpm, x) in rows {
        if spool != want {
            continue;
        }
        match out.iter_mut().find(|(n, _)| *n == node) {
            Some((_, pts)) => pts.push((rpm, x)),
            None => out.push((node, vec![(rpm, x)])),
        }
    }
    Ok(out)
}

/// Where a nonlinear sweep parts from the linear response of the same node: the speed of the
/// largest ratio of their amplitudes (the linear curve interpolated at the sweep's speeds),
/// and that ratio.
pub fn largest_departure(sweep: &[(f64, f64)], linear: &[(f64, f64)]) -> Option<(f64, f64)> {
    let at = |r: f64| {
        let j = linear.iter().position(|p| p.0 >= r)?;
        if j == 0 {
            return (linear[0].0 == r).then_some(linear[0].1);
        }
        let (a, b) = (linear[j - 1], linear[j]);
        Some(a.1 + (b.1 - a.1) * (r - a.0) / (b.0 - a.0))
    };
    sweep
        .iter()
        .filter_map(|&(r, a)| at(r).filter(|l| *l > 0.0).map(|l| (r, a / l)))
        .max_by(|x, y| (x.1.ln().abs()).total_cmp(&y.1.ln().abs()))
}

/// Overlays sweeps (folders with `sweep.csv`) and linear unbalance responses (folders with
/// `unbalance.csv`, drawn dashed at the sweeps' nodes): where they part is where the
/// nonlinearity matters. Returns the figures written and, per sweep and linear response of
/// the same node, the largest departure (see [`largest_departure`]).
pub fn compare_with_linear(
    dirs: &[PathBuf],
    out: &Path,
    from: Option<f64>,
    to: Option<f64>,
) -> Result<(Vec<PathBuf>, Vec<String>), ReportError> {
    let (sweeps, linear): (Vec<&PathBuf>, Vec<&PathBuf>) = dirs
        .iter()
        .partition(|d| !d.join("unbalance.csv").exists() || d.join("sweep.csv").exists());
    let sweep_dirs: Vec<PathBuf> = sweeps.into_iter().cloned().collect();
    let mut chart = sweep_chart(&sweep_dirs, from, to)?;
    let nodes: Vec<String> = chart.nodes.clone();
    let mut notes = Vec::new();
    let (lo, hi) = (
        from.unwrap_or(f64::NEG_INFINITY),
        to.unwrap_or(f64::INFINITY),
    );
    for d in linear {
        let name = d
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        for (node, pts) in read_unbalance(&d.join("unbalance.csv"))? {
            if !nodes.is_empty() && !nodes.contains(&node) {
                continue;
            }
            for (sweep_name, (sweep_node, curve)) in &chart.curves {
                if *sweep_node == node
                    && let Some((rpm, ratio)) = largest_departure(curve, &pts)
                {
                    notes.push(format!(
                        "{sweep_name} against {name} at {node} x: the largest departure is at \
                         {rpm:.0} rpm, where the nonlinear amplitude is {ratio:.2} times the \
                         linear one"
                    ));
                }
            }
            chart.chart.series.push(Series {
                name: format!("{name} (linear, {node} x)"),
                points: pts
                    .iter()
                    .filter(|p| p.0 >= lo && p.0 <= hi)
                    .map(|p| (p.0, p.1 * 1e6))
                    .collect(),
                mark: super::plot::Mark::Dashed,
                color: chart.chart.series.len() as i32,
                edge_label: false,
            });
        }
    }
    Ok((line_chart(out, &chart.chart)?, notes))
}

/// A sweep overlay in the making: the chart, its nodes, and each sweep's curve (m).
struct SweepChart {
    chart: Chart,
    nodes: Vec<String>,
    /// Per sweep: its name, its node and its curve (rpm, m).
    curves: Vec<(String, NodeCurve)>,
}

/// Overlays the amplitude curves of the sweeps in `dirs` (each with a `sweep.csv`) in one
/// figure `out` (`.png` and `.svg`).
pub fn compare_sweeps(
    dirs: &[PathBuf],
    out: &Path,
    from: Option<f64>,
    to: Option<f64>,
) -> Result<Vec<PathBuf>, ReportError> {
    Ok(line_chart(out, &sweep_chart(dirs, from, to)?.chart)?)
}

fn sweep_chart(
    dirs: &[PathBuf],
    from: Option<f64>,
    to: Option<f64>,
) -> Result<SweepChart, ReportError> {
    let mut chart = Chart::new(
        "amplitude-frequency curves",
        "reference (HP) speed, rpm",
        "half peak-to-peak amplitude, µm",
    );
    let mut nodes: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut curves = Vec::new();
    let mut unsteady = Vec::new();
    for d in dirs {
        let (header, cols) = read_csv(&d.join("sweep.csv"))?;
        let rpm = &cols[0];
        let j = header
            .iter()
            .position(|h| h.ends_with("_x_half_pp_m"))
            .ok_or_else(|| read_err(&d.join("sweep.csv"), "no amplitude column".into()))?;
        let node = header[j].trim_end_matches("_x_half_pp_m").to_string();
        let name = d
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lo = from.unwrap_or(f64::NEG_INFINITY);
        let hi = to.unwrap_or(f64::INFINITY);
        // Speeds the sweep marked not steady (a sweep.csv from before session 13 has no
        // such column, and none is marked).
        if let Some(c) = header.iter().position(|h| h.ends_with("_x_half_pp_change")) {
            unsteady.extend(
                rpm.iter()
                    .zip(&cols[j])
                    .zip(&cols[c])
                    .filter(|((r, _), ch)| **r >= lo && **r <= hi && ch.abs() > STEADY_TOLERANCE)
                    .map(|((r, a), _)| (*r, a * 1e6)),
            );
        }
        names.push((name.clone(), node.clone()));
        curves.push((
            name,
            (
                node.clone(),
                rpm.iter().copied().zip(cols[j].iter().copied()).collect(),
            ),
        ));
        if !nodes.contains(&node) {
            nodes.push(node);
        }
        chart.series.push(Series::line(
            String::new(),
            rpm.iter()
                .zip(&cols[j])
                .filter(|(r, _)| **r >= lo && **r <= hi)
                .map(|(r, a)| (*r, a * 1e6))
                .collect(),
            chart.series.len() as i32,
        ));
    }
    // Sweeps of different nodes say which node each curve is.
    for (s, (name, node)) in chart.series.iter_mut().zip(names) {
        s.name = if nodes.len() > 1 {
            format!("{name} ({node} x)")
        } else {
            name
        };
    }
    if !unsteady.is_empty() {
        chart
            .series
            .push(super::points::not_steady_series(unsteady));
    }
    chart.title = if nodes.len() > 1 {
        format!("amplitude-frequency curves at {} (x)", nodes.join(", "))
    } else {
        format!("amplitude-frequency curves at {} (x)", nodes.join(""))
    };
    Ok(SweepChart {
        chart,
        nodes,
        curves,
    })
}
