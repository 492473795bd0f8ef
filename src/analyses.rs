//! The `sweep`, `campbell` and `plot` commands: run an analysis, write CSV, JSON and figures.

use std::path::Path;
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result, bail};
use serde::Serialize;

use rotorscope::analysis::campbell::campbell;
use rotorscope::analysis::modes::Whirl;
use rotorscope::analysis::output::write_atomic;
use rotorscope::analysis::plot::{Chart, ColorMap, Mark, Series, color_map, line_chart};
use rotorscope::analysis::spectrum::{amplitude_spectrum, full_spectrum};
use rotorscope::analysis::sweep::{Peak, SpeedPoint, SweepSpec, find_peaks, run_sweep};
use rotorscope::model::Model;
use rotorscope::solver::assembly::{AssemblyOptions, System};

use super::{Source, progress_bar};

/// Sweep options from the command line.
pub struct SweepArgs {
    pub from: f64,
    pub to: f64,
    pub step: f64,
    pub settle: f64,
    pub first_settle: f64,
    pub record: f64,
    pub continuation: bool,
    pub node: Option<String>,
    pub fmax: f64,
    pub threads: Option<usize>,
}

fn parse_node(model: &Model, s: &str) -> Result<rotorscope::model::GlobalNode> {
    model
        .parse_node(s)
        .map_err(|e| anyhow::anyhow!("--node {e}"))
}

/// The node given with --node, else the bolted joint's first node, else the first disk's.
fn output_node(model: &Model, node: Option<&str>) -> Result<rotorscope::model::GlobalNode> {
    Ok(match node {
        Some(s) => parse_node(model, s)?,
        None => match model.first_joint() {
            Some((ri, n, _)) => model.node(ri, n),
            None => *model
                .recorded_nodes()
                .first()
                .context("the model has no joint and no disk to take as output; give --node")?,
        },
    })
}

pub fn cmd_runup(
    source: &Source,
    (from, to, duration, window): (f64, f64, f64, f64),
    node: Option<&str>,
    out: &Path,
) -> Result<()> {
    for (name, v) in [("--from", from), ("--to", to)] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{name} {v}: give a speed in rpm, 0 or more");
        }
    }
    if !(duration.is_finite() && duration > 0.0 && window.is_finite() && window > 0.0) {
        bail!("--duration and --window must be positive times in seconds");
    }
    if window * 4.0 > duration {
        bail!("--window {window} s: give at least four windows in --duration {duration} s");
    }
    let loaded = source.load_full()?;
    let model = &loaded.model;
    if let Err(m) = model.check_time_step(from.max(to)) {
        bail!(
            "{}: integrator.dt = {}: {m}",
            loaded.origin,
            model.integrator.dt
        );
    }
    let output = output_node(model, node)?;
    let spec = rotorscope::analysis::runup::RunupSpec {
        from_rpm: from,
        to_rpm: to,
        duration,
        output,
        window_s: window,
        fmax_hz: 500.0,
    };
    let total = (duration / model.integrator.dt).round() as u64;
    let pb = progress_bar(total, "run-up");
    let (pts, err) = rotorscope::analysis::runup::run_up(model, &spec, |s, _| pb.set_position(s));
    pb.finish_and_clear();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let meta = PointsMeta {
        kind: "run-up",
        x_label: "reference (HP) speed during the run-up, rpm",
        settings: vec![
            ("from_rpm".into(), from.into()),
            ("to_rpm".into(), to.into()),
            ("duration_s".into(), duration.into()),
            ("window_s".into(), window.into()),
            ("rate_rpm_per_s".into(), ((to - from) / duration).into()),
        ],
        complete: err.is_none(),
    };
    let peaks = write_points(out, "runup", &loaded, output, &pts, &meta)?;
    for p in &peaks {
        println!(
            "resonance crossed at {:.0} rpm (HP): {:.2} µm half p-p",
            p.rpm,
            p.amplitude_m * 1e6
        );
    }
    println!(
        "wrote {}/runup.csv, runup.json, cascade.csv, amplitude, cascade, stiffness (.png, .svg)",
        out.display()
    );
    if let Some(e) = err {
        bail!("{e}\nthe {} windows before it are written", pts.len());
    }
    Ok(())
}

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
    peaks: Vec<Peak>,
    rows: Vec<SweepRow>,
}

#[derive(Serialize)]
struct SweepRow {
    reference_rpm: f64,
    rotor_rpm: Vec<f64>,
    half_pp_m: f64,
    one_x_m: Vec<f64>,
    joint_k_secant_min_nm_per_rad: f64,
    joint_k_secant_max_nm_per_rad: f64,
    joint_phi_max_rad: f64,
    error: Option<String>,
}

pub fn cmd_sweep(source: &Source, a: &SweepArgs, out: &Path) -> Result<()> {
    for (name, v) in [
        ("--from", a.from),
        ("--to", a.to),
        ("--step", a.step),
        ("--record", a.record),
        ("--fmax", a.fmax),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{name} {v}: give a positive number");
        }
    }
    if !(a.settle >= 0.0 && a.first_settle >= 0.0) {
        bail!("--settle and --first-settle must be 0 s or more");
    }
    if a.to < a.from {
        bail!("--to {} is below --from {}", a.to, a.from);
    }
    let loaded = source.load_full()?;
    let model = &loaded.model;
    if let Err(m) = model.check_time_step(a.to) {
        bail!(
            "{}: integrator.dt = {}: {m}",
            loaded.origin,
            model.integrator.dt
        );
    }
    let output = output_node(model, a.node.as_deref())?;
    let n = ((a.to - a.from) / a.step).round() as usize + 1;
    let speeds: Vec<f64> = (0..n).map(|i| a.from + a.step * i as f64).collect();
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let spec = SweepSpec {
        speeds_rpm: speeds.clone(),
        settle_s: a.settle,
        first_settle_s: a.first_settle,
        record_s: a.record,
        continuation: a.continuation,
        output,
        fmax_hz: a.fmax,
        threads,
    };
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        // A second Ctrl-C while the handler is installed is ignored; the first stops the sweep
        // after the speeds in progress, and what finished is written.
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::Relaxed));
    }
    let pb = progress_bar(n as u64, "sweep");
    let points: Mutex<Vec<SpeedPoint>> = Mutex::new(Vec::with_capacity(n));
    let started = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("sweep-{i}"))
        .build()?;
    pool.install(|| {
        run_sweep(model, &spec, &cancel, &|p| {
            pb.inc(1);
            if let Ok(mut v) = points.lock() {
                v.push(p);
            }
        })
    });
    pb.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let mut pts = points.into_inner().unwrap_or_default();
    pts.sort_by(|a, b| a.rpm.total_cmp(&b.rpm));
    let complete = pts.len() == n;
    let meta = PointsMeta {
        kind: "sweep",
        x_label: "reference (HP) speed, rpm",
        settings: vec![
            ("settle_s".into(), a.settle.into()),
            ("first_settle_s".into(), a.first_settle.into()),
            ("record_s".into(), a.record.into()),
            ("continuation".into(), a.continuation.into()),
        ],
        complete,
    };
    let peaks = write_points(out, "sweep", &loaded, output, &pts, &meta)?;
    println!(
        "{} speeds in {secs:.1} s ({:.3} s per speed per thread, {threads} threads){}",
        pts.len(),
        secs * threads as f64 / pts.len().max(1) as f64,
        if complete {
            ""
        } else {
            " — interrupted; the finished speeds are written"
        }
    );
    for p in &peaks {
        println!(
            "peak at {:.0} rpm (HP): {:.2} µm half p-p",
            p.rpm,
            p.amplitude_m * 1e6
        );
    }
    let failed: Vec<_> = pts.iter().filter(|p| p.error.is_some()).collect();
    for p in &failed {
        eprintln!("{} rpm: {}", p.rpm, p.error.as_deref().unwrap_or(""));
    }
    println!(
        "wrote {}/sweep.csv, sweep.json, cascade.csv, amplitude.png/.svg, cascade.png/.svg, stiffness.png/.svg",
        out.display()
    );
    if !complete {
        bail!("sweep interrupted after {} of {n} speeds", pts.len());
    }
    Ok(())
}

pub fn cmd_campbell(source: &Source, to: f64, step: f64, count: usize, out: &Path) -> Result<()> {
    if !(to.is_finite() && to > 0.0 && step.is_finite() && step > 0.0) {
        bail!("--to and --step must be positive speeds in rpm");
    }
    if count == 0 {
        bail!("--count 0: track 1 mode or more");
    }
    let loaded = source.load_full()?;
    let model = &loaded.model;
    let sys = System::assemble(model, AssemblyOptions::LINEAR)?;
    let n = (to / step).round() as usize + 1;
    let rpm: Vec<f64> = (0..n).map(|i| step * i as f64).collect();
    let c = campbell(model, &sys, &rpm, count)?;
    std::fs::create_dir_all(out)?;
    let mut csv = format!(
        "# rotorscope {}\n# scenario: {} ({})\n# natural frequencies (Hz) of tracked modes; whirl F/B/M\nreference_rpm",
        env!("CARGO_PKG_VERSION"),
        model.name,
        loaded.origin
    );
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
        campbell: &'a rotorscope::analysis::campbell::Campbell,
    }
    let j = J {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: &model.name,
        source: &loaded.origin,
        campbell: &c,
    };
    write_atomic(
        &out.join("campbell.json"),
        serde_json::to_string_pretty(&j)?.as_bytes(),
    )?;
    let fmax = c
        .branches
        .iter()
        .flat_map(|b| b.freq_hz.iter())
        .fold(0.0_f64, |m, f| m.max(*f));
    let mut chart = Chart::new(
        &format!("{}: Campbell diagram", model.name),
        "reference (HP) speed, rpm",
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
            points: vec![(0.0, 0.0), (to, e.slope * to / 60.0)],
            mark: Mark::Dashed,
            color: 2 + i as i32,
        });
    }
    let crit: Vec<(f64, f64)> = c
        .crossings
        .iter()
        .filter(|x| x.excitation.starts_with("1x"))
        .map(|x| (x.rpm, x.freq_hz))
        .collect();
    chart.series.push(Series {
        name: "1x crossings".into(),
        points: crit,
        mark: Mark::Dots,
        color: 1,
    });
    line_chart(&out.join("campbell"), &chart)?;
    println!(
        "{} — critical speeds (crossings of the tracked modes with 1x lines):",
        model.name
    );
    for x in c
        .crossings
        .iter()
        .filter(|x| x.excitation.starts_with("1x"))
    {
        println!(
            "  {:8.0} rpm (HP)  {:7.2} Hz  mode {:2} {:>8} on {:<3}  excited by {}",
            x.rpm,
            x.freq_hz,
            x.branch,
            format!("{:?}", x.whirl).to_lowercase(),
            x.rotor,
            x.excitation
        );
    }
    println!(
        "all crossings (2x and ball-pass lines too) are in {}/campbell.json; figure campbell.png/.svg",
        out.display()
    );
    Ok(())
}

/// Reads a `simulate` CSV: header names and columns.
fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<String> = lines
        .next()
        .with_context(|| format!("{}: no header line", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols = vec![Vec::new(); header.len()];
    for (i, l) in lines.enumerate() {
        for (j, v) in l.split(',').enumerate() {
            let x: f64 = v.trim().parse().with_context(|| {
                format!(
                    "{}: data line {}: column {} '{v}' is not a number",
                    path.display(),
                    i + 1,
                    j + 1
                )
            })?;
            if let Some(c) = cols.get_mut(j) {
                c.push(x);
            }
        }
    }
    Ok((header, cols))
}

pub fn cmd_plot(input: &Path, out: &Path, last: Option<f64>) -> Result<()> {
    let (header, cols) = read_csv(input)?;
    let col = |name: &str| header.iter().position(|h| h == name).map(|i| &cols[i]);
    let t = col("t_s")
        .with_context(|| format!("{}: no t_s column; is it a simulate CSV?", input.display()))?;
    if t.len() < 16 {
        bail!(
            "{}: only {} samples; simulate longer",
            input.display(),
            t.len()
        );
    }
    let dt = t[1] - t[0];
    let t_end = t[t.len() - 1];
    let keep_from = match last {
        Some(s) if s > 0.0 => t_end - s,
        Some(s) => bail!("--last {s}: give a positive time in seconds"),
        None => t[0] + 0.5 * (t_end - t[0]),
    };
    let i0 = t.iter().position(|&x| x >= keep_from).unwrap_or(0);
    std::fs::create_dir_all(out)?;
    let title = input
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let nodes: Vec<String> = header
        .iter()
        .filter_map(|h| h.strip_suffix("_x_m").map(str::to_string))
        .collect();
    let mut written = Vec::new();
    // Orbits.
    let mut orbit = Chart::new(&format!("{title}: orbits"), "x, µm", "y, µm");
    orbit.equal_aspect = true;
    orbit.size = (760, 700);
    for (i, n) in nodes.iter().enumerate() {
        if let (Some(x), Some(y)) = (col(&format!("{n}_x_m")), col(&format!("{n}_y_m"))) {
            orbit.series.push(Series::line(
                n.clone(),
                x[i0..]
                    .iter()
                    .zip(&y[i0..])
                    .map(|(a, b)| (a * 1e6, b * 1e6))
                    .collect(),
                i as i32,
            ));
        }
    }
    written.extend(line_chart(&out.join("orbit"), &orbit)?);
    // Time histories of x.
    let mut th = Chart::new(
        &format!("{title}: time histories"),
        "time, s",
        "x displacement, µm",
    );
    for (i, n) in nodes.iter().enumerate() {
        if let Some(x) = col(&format!("{n}_x_m")) {
            th.series.push(Series::line(
                format!("{n} x"),
                t[i0..]
                    .iter()
                    .zip(&x[i0..])
                    .map(|(a, b)| (*a, b * 1e6))
                    .collect(),
                i as i32,
            ));
        }
    }
    written.extend(line_chart(&out.join("time"), &th)?);
    // Spectrum and full spectrum of the first node (the joint's, when recorded).
    let main = nodes
        .iter()
        .find(|n| n.starts_with("HP:3"))
        .or(nodes.first())
        .cloned()
        .context("no node columns to plot")?;
    if let (Some(x), Some(y)) = (col(&format!("{main}_x_m")), col(&format!("{main}_y_m"))) {
        let s = amplitude_spectrum(&x[i0..], dt);
        let mut sc = Chart::new(
            &format!("{title}: spectrum of {main} x"),
            "frequency, Hz",
            "amplitude, µm",
        );
        sc.x_range = Some((0.0, 500.0_f64.min(0.5 / dt)));
        sc.series.push(Series::line(
            format!("{main} x"),
            s.freq_hz
                .iter()
                .zip(&s.amplitude)
                .map(|(f, a)| (*f, a * 1e6))
                .collect(),
            0,
        ));
        written.extend(line_chart(&out.join("spectrum"), &sc)?);
        let fs = full_spectrum(&x[i0..], &y[i0..], dt);
        let mut fc = Chart::new(
            &format!("{title}: full spectrum of {main} (forward > 0, backward < 0)"),
            "frequency, Hz",
            "whirl radius, µm",
        );
        let lim = 300.0_f64.min(0.5 / dt);
        fc.x_range = Some((-lim, lim));
        fc.series.push(Series::line(
            format!("{main} x + j y"),
            fs.freq_hz
                .iter()
                .zip(&fs.amplitude)
                .map(|(f, a)| (*f, a * 1e6))
                .collect(),
            4,
        ));
        written.extend(line_chart(&out.join("full_spectrum"), &fc)?);
    }
    // Joint stiffness history.
    for h in header
        .iter()
        .filter(|h| h.ends_with("_k_secant_Nm_per_rad"))
    {
        if let Some(k) = col(h) {
            let name = h.trim_end_matches("_k_secant_Nm_per_rad");
            let mut kc = Chart::new(
                &format!("{title}: bending stiffness of {name}"),
                "time, s",
                "secant bending stiffness, N·m/rad",
            );
            kc.series.push(Series::line(
                "k secant (eq. 16)",
                t[i0..]
                    .iter()
                    .zip(&k[i0..])
                    .map(|(a, b)| (*a, *b))
                    .collect(),
                1,
            ));
            written.extend(line_chart(&out.join("stiffness"), &kc)?);
        }
    }
    for w in &written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

pub fn cmd_compare(
    dirs: &[std::path::PathBuf],
    out: &Path,
    from: Option<f64>,
    to: Option<f64>,
) -> Result<()> {
    if dirs.is_empty() {
        bail!("give one or more sweep folders");
    }
    let mut chart = Chart::new(
        "amplitude-frequency curves",
        "reference (HP) speed, rpm",
        "half peak-to-peak amplitude, µm",
    );
    let mut node = String::new();
    for (i, d) in dirs.iter().enumerate() {
        let (header, cols) = read_csv(&d.join("sweep.csv"))?;
        let rpm = &cols[0];
        let j = header
            .iter()
            .position(|h| h.ends_with("_x_half_pp_m"))
            .with_context(|| format!("{}: no amplitude column", d.join("sweep.csv").display()))?;
        node = header[j].trim_end_matches("_x_half_pp_m").to_string();
        let name = d
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let lo = from.unwrap_or(f64::NEG_INFINITY);
        let hi = to.unwrap_or(f64::INFINITY);
        chart.series.push(Series::line(
            name,
            rpm.iter()
                .zip(&cols[j])
                .filter(|(r, _)| **r >= lo && **r <= hi)
                .map(|(r, a)| (*r, a * 1e6))
                .collect(),
            i as i32,
        ));
    }
    chart.title = format!("amplitude-frequency curves at {node} (x)");
    for w in line_chart(out, &chart)? {
        println!("wrote {}", w.display());
    }
    Ok(())
}

/// What a speed-point file says about how it was made.
struct PointsMeta {
    kind: &'static str,
    x_label: &'static str,
    settings: Vec<(String, serde_json::Value)>,
    complete: bool,
}

/// Writes `STEM.csv`, `STEM.json`, `cascade.csv` and the figures `amplitude`, `cascade`,
/// `stiffness` for speed points of a sweep or run-up; returns the peaks found.
fn write_points(
    out: &Path,
    stem: &str,
    loaded: &super::Loaded,
    output: rotorscope::model::GlobalNode,
    pts: &[SpeedPoint],
    meta: &PointsMeta,
) -> Result<Vec<Peak>> {
    let model = &loaded.model;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let label = model.node_label(output);
    let rpm: Vec<f64> = pts.iter().map(|p| p.rpm).collect();
    let amp: Vec<f64> = pts.iter().map(|p| p.half_pp).collect();
    let peaks = find_peaks(&rpm, &amp, 150.0, 1.5);
    // sweep.csv
    let mut csv = format!(
        "# rotorscope {}\n# {}: {} ({})\n# output node: {label} x\n# amplitude: half peak-to-peak over each window; 1x: Hann-windowed DFT at each rotor's speed\n# settings: {}\n",
        env!("CARGO_PKG_VERSION"),
        meta.kind,
        model.name,
        loaded.origin,
        meta.settings
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !loaded.overrides.is_empty() {
        csv.push_str(&format!("# overrides: {}\n", loaded.overrides.join("; ")));
    }
    let mut header = vec!["reference_rpm".to_string()];
    header.extend(model.rotors.iter().map(|r| format!("{}_rpm", r.name)));
    header.push(format!("{label}_x_half_pp_m"));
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
            one_x_m: p.one_x.clone(),
            joint_k_secant_min_nm_per_rad: p.k_joint_min,
            joint_k_secant_max_nm_per_rad: p.k_joint_max,
            joint_phi_max_rad: p.phi_max,
            error: p.error.clone(),
        });
    }
    write_atomic(&out.join(format!("{stem}.csv")), csv.as_bytes())?;
    let df = pts
        .iter()
        .map(|p| p.df_hz)
        .find(|d| *d > 0.0)
        .unwrap_or(0.0);
    let js = SweepJson {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: &model.name,
        source: &loaded.origin,
        overrides: &loaded.overrides,
        output_node: format!("{label} x"),
        amplitude_measure: "half peak-to-peak of x over each window, m",
        kind: meta.kind,
        settings: meta.settings.iter().cloned().collect(),
        spectral_resolution_hz: df,
        complete: meta.complete,
        peaks: peaks.clone(),
        rows,
    };
    write_atomic(
        &out.join(format!("{stem}.json")),
        serde_json::to_string_pretty(&js)?.as_bytes(),
    )?;
    // cascade.csv (long form)
    let mut cas = format!(
        "# rotorscope {}\n# {}: {} ({})\n# amplitude spectrum of {label} x: Hann window, amplitude-corrected\nreference_rpm,freq_hz,amplitude_m\n",
        env!("CARGO_PKG_VERSION"),
        meta.kind,
        model.name,
        loaded.origin
    );
    for p in pts {
        for (k, v) in p.spectrum.iter().enumerate() {
            cas.push_str(&format!("{},{},{:e}\n", p.rpm, k as f64 * p.df_hz, v));
        }
    }
    write_atomic(&out.join("cascade.csv"), cas.as_bytes())?;
    // Figures.
    let mut chart = Chart::new(
        &format!("{}: amplitude-frequency curve at {label} (x)", model.name),
        meta.x_label,
        "half peak-to-peak amplitude, µm",
    );
    chart.series.push(Series::line(
        "half p-p",
        pts.iter().map(|p| (p.rpm, p.half_pp * 1e6)).collect(),
        0,
    ));
    for (ri, r) in model.rotors.iter().enumerate() {
        chart.series.push(Series {
            name: format!("1x {}", r.name),
            points: pts.iter().map(|p| (p.rpm, p.one_x[ri] * 1e6)).collect(),
            mark: Mark::Dashed,
            color: ri as i32 + 1,
        });
    }
    chart.series.push(Series {
        name: "peaks".into(),
        points: peaks.iter().map(|p| (p.rpm, p.amplitude_m * 1e6)).collect(),
        mark: Mark::Dots,
        color: 3,
    });
    line_chart(&out.join("amplitude"), &chart)?;
    let ny = pts.iter().map(|p| p.spectrum.len()).max().unwrap_or(0);
    if ny > 1 && pts.len() > 1 {
        let mut overlay = Vec::new();
        for (ri, r) in model.rotors.iter().enumerate() {
            for k in [1.0, 2.0] {
                overlay.push(Series {
                    name: format!("{k}x {}", r.name),
                    points: vec![
                        (rpm[0], k * r.speed_ratio * rpm[0] / 60.0),
                        (
                            rpm[rpm.len() - 1],
                            k * r.speed_ratio * rpm[rpm.len() - 1] / 60.0,
                        ),
                    ],
                    mark: Mark::Dashed,
                    color: ri as i32 + 1,
                });
            }
        }
        let map = ColorMap {
            title: format!("{}: cascade of {label} x", model.name),
            x_label: "reference (HP) speed, rpm".into(),
            y_label: "frequency, Hz".into(),
            z_label: "amplitude, dB re max".into(),
            x: rpm.clone(),
            y: (0..ny).map(|k| k as f64 * df).collect(),
            z: pts.iter().map(|p| p.spectrum.clone()).collect(),
            range_db: 80.0,
            overlay,
        };
        color_map(&out.join("cascade"), &map, (1000, 620))?;
    }
    let mut kc = Chart::new(
        &format!(
            "{}: bolted-joint secant bending stiffness range",
            model.name
        ),
        meta.x_label,
        "secant bending stiffness, N·m/rad",
    );
    kc.series.push(Series::line(
        "max",
        pts.iter().map(|p| (p.rpm, p.k_joint_max)).collect(),
        0,
    ));
    kc.series.push(Series::line(
        "min",
        pts.iter().map(|p| (p.rpm, p.k_joint_min)).collect(),
        1,
    ));
    line_chart(&out.join("stiffness"), &kc)?;
    Ok(peaks)
}
