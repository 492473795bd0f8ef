//! `rotorscope sweep`: the amplitude–frequency sweep over reference speeds, on every core;
//! writes the curve, the cascade, the joint's stiffness range and the resonance peaks.

use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::accuracy;
use rotorscope::analysis::sweep::{
    DEFAULT_CHUNKS, HYSTERESIS_SHARE, Peak, STEADY_TOLERANCE, SpeedPoint, SweepSpec, curve_peaks,
    hysteresis_bands, run_sweep, window_problem,
};
use rotorscope::report::points::{PointsMeta, not_steady, write_both, write_points};

use super::interrupt::{self, Interrupted};
use super::outln;
use super::{Source, output_node, progress_bar, threads};
use rotorscope::model::{GlobalNode, Model, show};

/// Most speeds one sweep may have (about a day of computing on two cores).
const MAX_SPEEDS: f64 = 1e6;
/// Longest settling at a speed, simulated s.
const MAX_SETTLE_S: f64 = 3600.0;
/// Longest record window at a speed, simulated s (its samples are held for the FFT).
const MAX_RECORD_S: f64 = 100.0;

/// Options of `sweep`.
#[derive(Args)]
pub struct SweepArgs {
    #[command(flatten)]
    source: Source,
    /// First reference (HP) speed, rpm.
    #[arg(long, default_value_t = 900.0)]
    from: f64,
    /// Last reference speed, rpm (below --from: a down-sweep, continued downwards).
    #[arg(long, default_value_t = 6000.0)]
    to: f64,
    /// Speed step, rpm.
    #[arg(long, default_value_t = 10.0)]
    step: f64,
    /// Settle time at each speed before recording, s.
    #[arg(long, default_value_t = 0.4)]
    settle: f64,
    /// Settle time at the first speed of each chunk (from rest), s.
    #[arg(long, default_value_t = 3.0)]
    first_settle: f64,
    /// Record window at each speed, s (1 s gives 1 Hz resolution).
    #[arg(long, default_value_t = 1.0)]
    record: f64,
    /// Start every speed from rest instead of the previous speed's state.
    #[arg(long)]
    no_continuation: bool,
    /// Output node as ROTOR:NODE (default: the bolted joint's first node).
    #[arg(long)]
    node: Option<String>,
    /// Highest cascade frequency, Hz.
    #[arg(long, default_value_t = 500.0)]
    fmax: f64,
    /// Continuation chunks: the speeds are cut into this many contiguous pieces, each settling
    /// from rest at its first speed (--first-settle) and continuing speed by speed from there;
    /// the pieces run side by side. The results depend on it, never on --threads: 1 is one
    /// unbroken sweep, as on a rig [default: 2; with --both 1, the up- and down-sweeps
    /// running side by side instead]
    #[arg(long)]
    chunks: Option<usize>,
    /// Worker threads (default: all cores, at most one a chunk). Changes the time a sweep
    /// takes, never its results.
    #[arg(long)]
    threads: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "sweep")]
    out: PathBuf,
    /// Sweep up from --from to --to and down again (each with continuation, one unbroken sweep
    /// unless --chunks says otherwise; the two side by side), into OUT/up and OUT/down, and
    /// overlay the two in OUT/both.png: where they differ the response has
    /// two stable branches (a jump up and a jump down at different speeds), and that band is
    /// marked and printed.
    #[arg(long)]
    both: bool,
    /// Estimate the time-step error of the ends and of the three speeds around each peak
    /// (each run again from its own start at dt/2 and 2·dt): amplitudes, 1×, the joint's
    /// range and the peak speeds; printed and written to sweep.json and sweep.csv.
    #[arg(long)]
    check_dt: bool,
}

/// Checks the flags that need no model; returns the number of speeds.
fn check_flags(a: &SweepArgs) -> Result<f64> {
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
    for (name, v, max) in [
        ("--settle", a.settle, MAX_SETTLE_S),
        ("--first-settle", a.first_settle, MAX_SETTLE_S),
        ("--record", a.record, MAX_RECORD_S),
    ] {
        if !(v.is_finite() && (0.0..=max).contains(&v)) {
            bail!("{name} {v}: give 0 to {max} simulated seconds");
        }
    }
    if a.chunks == Some(0) {
        bail!("--chunks 0: give at least 1 (1 is one unbroken sweep)");
    }
    if a.both && a.to <= a.from {
        bail!(
            "--both sweeps from --from up to --to and back: give --to above --from ({} ≤ {})",
            show(a.to),
            show(a.from)
        );
    }
    let count = ((a.to - a.from).abs() / a.step).round() + 1.0;
    if count > MAX_SPEEDS {
        bail!(
            "--step {}: {count:.3e} speeds from --from {} to --to {} rpm; at most {MAX_SPEEDS:e} \
             (give a larger step)",
            show(a.step),
            show(a.from),
            show(a.to)
        );
    }
    Ok(count)
}

/// The console lines of a sweep's or run-up's time-step check; `how` says what was run again.
pub(super) fn points_check_lines(c: &accuracy::PointsCheck, how: &str) -> Vec<String> {
    let mut lines = vec![format!(
        "time-step error at dt = {:e} s (Richardson: {how}):",
        c.dt_s
    )];
    lines.extend(c.lines().into_iter().map(|l| format!("  {l}")));
    lines
}

/// A sweep's or run-up's (`what`) time-step check, as it ended: its console lines (`how`
/// says what was run again) with the check added to `settings`; a failed check is a warning
/// and marked in `settings`; an interrupted one ends the command with nothing written.
pub(super) fn points_check_outcome(
    checked: Result<accuracy::PointsCheck, accuracy::AccuracyError>,
    what: &str,
    settings: &mut Vec<(String, serde_json::Value)>,
    how: impl Fn(&accuracy::PointsCheck) -> String,
) -> Result<Vec<String>> {
    match checked {
        Ok(c) => {
            let lines = points_check_lines(&c, &how(&c));
            settings.push(("dt_check".into(), serde_json::to_value(&c)?));
            Ok(lines)
        }
        Err(accuracy::AccuracyError::Interrupted) => Err(Interrupted(format!(
            "the {what} finished but its time-step check did not; nothing was written"
        ))
        .into()),
        Err(e) => {
            settings.push(("dt_check".into(), format!("failed: {e}").into()));
            Ok(vec![format!(
                "warning: {e}; the {what} is whole, its time-step error unknown"
            )])
        }
    }
}

/// The `sweep` command.
pub fn run(a: &SweepArgs) -> Result<()> {
    let count = check_flags(a)?;
    let loaded = a.source.load_full()?;
    let model = &loaded.model;
    let (lo, hi) = (a.from.min(a.to), a.from.max(a.to));
    loaded.check_time_step(hi, if a.to >= a.from { "--to" } else { "--from" })?;
    loaded.check_speed_tables(lo, hi, "--from/--to")?;
    if let Some(why) = window_problem(model, a.record, lo) {
        bail!(
            "--record {} at {} {} rpm: {why}",
            show(a.record),
            if a.to >= a.from { "--from" } else { "--to" },
            show(lo)
        );
    }
    let output = output_node(model, a.node.as_deref())?;
    let n = count as usize;
    let chunks = chunks(a);
    let bars = indicatif::MultiProgress::new();
    // Ctrl-C or SIGTERM stops the sweep after the speeds in progress; what finished is
    // written, marked incomplete.
    interrupt::stoppable();
    if !a.both {
        let threads = a.threads.unwrap_or_else(|| threads(None).min(chunks));
        let speeds = speeds(a.from, a.to, a.step, n);
        sweep_once(a, &loaded, speeds, output, threads, &a.out, &bars)?;
        return Ok(());
    }
    // The up- and down-sweeps run side by side, each on half the threads (one after the other
    // on a single thread); neither's numbers depend on it.
    let threads = a.threads.unwrap_or_else(|| threads(None).min(2 * chunks));
    let half = (threads / 2).max(1);
    let up_speeds = speeds(a.from, a.to, a.step, n);
    let down_speeds = speeds(a.to, a.from, a.step, n);
    let (up_dir, down_dir) = (a.out.join("up"), a.out.join("down"));
    let (up, down) = if threads >= 2 {
        std::thread::scope(|s| {
            let up = std::thread::Builder::new()
                .name("sweep-up".into())
                .spawn_scoped(s, || {
                    sweep_once(a, &loaded, up_speeds, output, half, &up_dir, &bars)
                })?;
            let down = sweep_once(a, &loaded, down_speeds, output, half, &down_dir, &bars);
            let up = up
                .join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("the up-sweep's thread panicked")));
            anyhow::Ok((up, down))
        })?
    } else {
        // One after the other: an up-sweep that stopped leaves the down-sweep unstarted.
        let up = sweep_once(a, &loaded, up_speeds, output, 1, &up_dir, &bars)?;
        let down = sweep_once(a, &loaded, down_speeds, output, 1, &down_dir, &bars);
        (Ok(up), down)
    };
    let (up, down) = match (up, down) {
        (Ok(u), Ok(d)) => (u, d),
        (Err(e), Ok(_)) | (Ok(_), Err(e)) => return Err(e),
        (Err(u), Err(d)) => {
            // Both stopped (a Ctrl-C reaches both): say both, as an interruption if either was.
            let (ui, di) = (
                u.downcast_ref::<Interrupted>(),
                d.downcast_ref::<Interrupted>(),
            );
            let say = |e: &anyhow::Error, i: Option<&Interrupted>| {
                i.map_or_else(|| format!("{e:#}"), |i| i.0.clone())
            };
            let both = format!("up: {}; down: {}", say(&u, ui), say(&d, di));
            return Err(if ui.is_some() || di.is_some() {
                Interrupted(both).into()
            } else {
                anyhow::anyhow!(both)
            });
        }
    };
    let bands = hysteresis_bands(&up, &down, HYSTERESIS_SHARE);
    let prov = loaded.provenance(Vec::new());
    write_both(&a.out, model, &prov, output, &up, &down, &bands)?;
    if bands.is_empty() {
        outln!(
            "up and down agree within {:.0}% at every speed: one stable response",
            100.0 * HYSTERESIS_SHARE
        );
    }
    for b in &bands {
        outln!(
            "two stable responses from {} to {} rpm ({}): up {:.2} µm, down {:.2} µm at {} rpm, \
             where they differ most",
            show(b.from_rpm),
            show(b.to_rpm),
            model.reference_name(),
            b.up_m * 1e6,
            b.down_m * 1e6,
            show(b.widest_rpm)
        );
    }
    outln!(
        "wrote {}/both.csv, both.png/.svg (the up- and down-sweeps in up/ and down/)",
        a.out.display()
    );
    Ok(())
}

/// The continuation chunks asked for: `--chunks`, else 1 with `--both` (each direction one
/// unbroken sweep, as the hysteresis it looks for needs) and [`DEFAULT_CHUNKS`] without.
fn chunks(a: &SweepArgs) -> usize {
    a.chunks
        .unwrap_or(if a.both { 1 } else { DEFAULT_CHUNKS })
        .max(1)
}

/// `n` speeds from `from` towards `to` by `step` (rpm), up or down.
fn speeds(from: f64, to: f64, step: f64, n: usize) -> Vec<f64> {
    let s = if to >= from { step } else { -step };
    (0..n).map(|i| from + s * i as f64).collect()
}

/// One sweep over `speeds` (in the order run, with continuation) into `out`; returns its
/// points in speed order. An interrupted or failed sweep is an error (after writing).
fn sweep_once(
    a: &SweepArgs,
    loaded: &super::Loaded,
    speeds: Vec<f64>,
    output: GlobalNode,
    threads: usize,
    out: &std::path::Path,
    bars: &indicatif::MultiProgress,
) -> Result<Vec<SpeedPoint>> {
    let model = &loaded.model;
    let n = speeds.len();
    let down = speeds.len() > 1 && speeds[1] < speeds[0];
    let spec = sweep_spec(a, speeds, output);
    // The grid in speed order, for the table's gaps and the peaks.
    let mut grid = spec.speeds_rpm.clone();
    grid.sort_by(f64::total_cmp);
    let pb = bars.add(progress_bar(
        n as u64,
        match (a.both, down) {
            (false, _) => "sweep",
            (true, false) => "sweep up",
            (true, true) => "sweep down",
        },
    ));
    let points: Mutex<Vec<SpeedPoint>> = Mutex::new(Vec::with_capacity(n));
    let started = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("sweep-{i}"))
        .build()?;
    pool.install(|| {
        run_sweep(model, &spec, interrupt::flag(), &|p| {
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
    let missing_rpm: Vec<f64> = spec
        .speeds_rpm
        .iter()
        .copied()
        .filter(|r| !pts.iter().any(|p| p.rpm == *r))
        .collect();
    let n_failed = pts.iter().filter(|p| p.error.is_some()).count();
    let complete = missing_rpm.is_empty() && n_failed == 0;
    let chunk_starts = spec.chunk_starts();
    let mut settings: Vec<(String, serde_json::Value)> = vec![
        ("settle_s".into(), a.settle.into()),
        ("first_settle_s".into(), a.first_settle.into()),
        ("record_s".into(), a.record.into()),
        ("continuation".into(), (!a.no_continuation).into()),
        ("chunks".into(), chunk_starts.len().into()),
        ("chunk_starts_rpm".into(), chunk_starts.clone().into()),
    ];
    if down {
        settings.push((
            "direction".into(),
            "down (speeds run from the highest)".into(),
        ));
    }
    let meta = PointsMeta {
        kind: "sweep",
        settings,
        complete,
        missing_rpm: missing_rpm.clone(),
    };
    let peaks = curve_peaks(&pts, Some(&grid));
    let mut meta = meta;
    let mut check_lines = Vec::new();
    if a.check_dt && complete {
        let checked =
            pool.install(|| accuracy::check_sweep(model, &spec, &pts, &peaks, interrupt::flag()));
        check_lines = points_check_outcome(checked, "sweep", &mut meta.settings, |c| {
            format!(
                "{} speeds run again from their own starts at dt/2 and 2·dt, about {:.0} \
                 speeds-worth of work; error carried in from earlier speeds by continuation is \
                 not seen",
                c.points.len(),
                c.cost_speeds
            )
        })?;
    }
    let prov = loaded.provenance(Vec::new());
    write_points(out, "sweep", model, &prov, output, &pts, &peaks, &meta)?;
    say_outcome(
        out,
        model,
        &pts,
        &peaks,
        &check_lines,
        n,
        secs,
        threads,
        &chunk_starts,
        spec.continuation,
    )?;
    Ok(pts)
}

/// The sweep's spec from the flags, over `speeds` (rpm, in the order run).
fn sweep_spec(a: &SweepArgs, speeds: Vec<f64>, output: GlobalNode) -> SweepSpec {
    SweepSpec {
        speeds_rpm: speeds,
        settle_s: a.settle,
        first_settle_s: a.first_settle,
        record_s: a.record,
        continuation: !a.no_continuation,
        output,
        fmax_hz: a.fmax,
        chunks: chunks(a),
    }
}

/// Speeds (rpm) as a list for the console, `1400, 1420, …, 2600`: at most `max` entries, the
/// last always shown.
fn elided(rpm: &[f64], max: usize) -> String {
    let mut list: Vec<String> = rpm.iter().map(|r| show(*r)).collect();
    if list.len() > max {
        list.splice(max - 2..list.len() - 1, ["…".to_string()]);
    }
    list.join(", ")
}

/// What the written sweep holds, on the console, and how it ended: an error where speeds are
/// missing (interrupted) or failed. `secs` is its wall time.
#[allow(clippy::too_many_arguments)]
fn say_outcome(
    out: &std::path::Path,
    model: &Model,
    pts: &[SpeedPoint],
    peaks: &[Peak],
    check_lines: &[String],
    n: usize,
    secs: f64,
    threads: usize,
    chunk_starts: &[f64],
    continuation: bool,
) -> Result<()> {
    let missing = n - pts.len();
    let n_failed = pts.iter().filter(|p| p.error.is_some()).count();
    // The whole lists are in sweep.csv's header and sweep.json.
    let starts = elided(chunk_starts, 8);
    let starts = match chunk_starts.len() {
        _ if !continuation => "every speed from rest (--no-continuation)".to_string(),
        1 => format!("one unbroken sweep from rest at {starts} rpm"),
        k => format!("{k} chunks, each from rest at {starts} rpm"),
    };
    // A chunk runs on one thread: more threads than chunks wait.
    let busy = threads.min(chunk_starts.len()).max(1);
    outln!(
        "{} speeds in {secs:.1} s ({:.3} s per speed per thread, {busy} thread{}; {starts}){}",
        pts.len(),
        secs * busy as f64 / pts.len().max(1) as f64,
        if busy == 1 { "" } else { "s" },
        if missing == 0 {
            ""
        } else {
            " — interrupted; the finished speeds are written, the missing ones listed"
        }
    );
    for p in peaks {
        let moved = p
            .measured_at(pts)
            .filter(|q| !q.is_steady())
            .map_or(String::new(), |q| {
                format!(
                    " — not steady: {:.2} then {:.2} µm over the window's halves",
                    q.half_pp_halves[0] * 1e6,
                    q.half_pp_halves[1] * 1e6
                )
            });
        outln!(
            "peak at {:.0} rpm ({}): {:.2} µm half p-p{moved}",
            p.rpm,
            model.reference_name(),
            p.amplitude_m * 1e6
        );
    }
    let unsteady = not_steady(pts);
    if !unsteady.is_empty() {
        outln!(
            "{} of {} speeds not steady (half peak-to-peak moved by more than {:.0}% between the \
             record window's halves: a jump, a transient still settling or a slow beat): {} rpm; \
             each speed's change is in sweep.csv, rings mark them in amplitude.png, and a longer \
             --settle or --record shows where they go",
            unsteady.len(),
            pts.iter().filter(|p| p.error.is_none()).count(),
            STEADY_TOLERANCE * 100.0,
            elided(&unsteady, 12)
        );
    }
    for l in check_lines {
        eprintln!("{l}");
    }
    for p in pts.iter().filter(|p| p.error.is_some()) {
        eprintln!("{} rpm: {}", p.rpm, p.error.as_deref().unwrap_or(""));
    }
    outln!(
        "wrote {}/sweep.csv, sweep.json, cascade.csv, amplitude.png/.svg, cascade.png/.svg, stiffness.png/.svg",
        out.display()
    );
    if missing > 0 {
        return Err(Interrupted(format!(
            "the sweep ran {} of {n} speeds; {} and its figures are marked incomplete",
            pts.len(),
            out.join("sweep.json").display()
        ))
        .into());
    }
    if n_failed > 0 {
        bail!(
            "the run failed at {n_failed} of {n} speeds (listed above and in {}); no peak is \
             reported in or next to them",
            out.join("sweep.json").display()
        );
    }
    Ok(())
}
