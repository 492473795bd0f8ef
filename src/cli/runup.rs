//! `rotorscope runup`: both spools accelerate linearly; every window is reduced as a sweep's
//! speed is, against the speed reached, so the resonance crossings show as they happen.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::accuracy;
use rotorscope::analysis::runup::{RunupSpec, WindowStarts, run_up_keeping_starts};
use rotorscope::analysis::sweep::{curve_peaks, window_problem};
use rotorscope::report::points::{PointsMeta, write_points};

use super::interrupt::{self, Interrupted};
use super::outln;
use super::sweep::points_check_outcome;
use super::{Source, output_node, progress_bar};
use rotorscope::model::show;

/// Most time steps of one run-up.
const MAX_STEPS: f64 = 1e10;
/// Longest analysis window, s.
const MAX_WINDOW_S: f64 = 100.0;

/// Options of `runup`.
#[derive(Args)]
pub struct RunupArgs {
    #[command(flatten)]
    source: Source,
    /// Start reference (HP) speed, rpm.
    #[arg(long, default_value_t = 900.0)]
    from: f64,
    /// End reference speed, rpm.
    #[arg(long, default_value_t = 3000.0)]
    to: f64,
    /// Duration of the ramp, s.
    #[arg(long, default_value_t = 20.0)]
    duration: f64,
    /// Analysis window, s.
    #[arg(long, default_value_t = 0.25)]
    window: f64,
    /// Output node as ROTOR:NODE (default: the bolted joint's first node).
    #[arg(long)]
    node: Option<String>,
    /// Output folder.
    #[arg(long, default_value = "runup")]
    out: PathBuf,
    /// Estimate the time-step error of the last window and of the three around each crossing
    /// (run again at dt/2 and 2·dt from a window start three decay times before them):
    /// amplitudes, 1×, the joint's range and the crossing speeds.
    #[arg(long)]
    check_dt: bool,
}

/// The `runup` command.
pub fn run(a: &RunupArgs) -> Result<()> {
    let (from, to, duration, window) = (a.from, a.to, a.duration, a.window);
    for (name, v) in [("--from", from), ("--to", to)] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{name} {v}: give a speed in rpm, 0 or more");
        }
    }
    if !(duration.is_finite() && duration > 0.0 && window.is_finite() && window > 0.0) {
        bail!("--duration and --window must be positive times in seconds");
    }
    if window > MAX_WINDOW_S {
        bail!("--window {window} s: at most {MAX_WINDOW_S} s (its samples are held for the FFT)");
    }
    if window * 4.0 > duration {
        bail!("--window {window} s: give at least four windows in --duration {duration} s");
    }
    let loaded = a.source.load_full()?;
    let model = &loaded.model;
    let steps = duration / model.integrator.dt;
    if steps > MAX_STEPS {
        bail!(
            "--duration {duration} s: {steps:.3e} time steps; at most {MAX_STEPS:e} (a few hours)"
        );
    }
    loaded.check_time_step(from.max(to), if to > from { "--to" } else { "--from" })?;
    loaded.check_speed_tables(from, to, "--from/--to")?;
    // The slowest window is the first: its mean speed.
    let first_rpm = from + (to - from) * 0.5 * window / duration;
    if let Some(why) = window_problem(model, window, first_rpm) {
        bail!(
            "--window {} at the first window's speed (--from {} rpm): {why}",
            show(window),
            show(from)
        );
    }
    let output = output_node(model, a.node.as_deref())?;
    let spec = RunupSpec {
        from_rpm: from,
        to_rpm: to,
        duration_s: duration,
        output,
        window_s: window,
        fmax_hz: 500.0,
    };
    let total = (duration / model.integrator.dt).round() as u64;
    let pb = progress_bar(total, "run-up");
    interrupt::stoppable();
    let mut starts = a.check_dt.then(|| WindowStarts::new(model, &spec));
    let (pts, err) = run_up_keeping_starts(
        model,
        &spec,
        interrupt::flag(),
        |s, _| pb.set_position(s),
        starts.as_mut(),
    );
    let stopped = interrupt::requested();
    pb.finish_and_clear();
    let mut meta = PointsMeta {
        kind: "run-up",
        settings: vec![
            ("from_rpm".into(), from.into()),
            ("to_rpm".into(), to.into()),
            ("duration_s".into(), duration.into()),
            ("window_s".into(), window.into()),
            ("rate_rpm_per_s".into(), ((to - from) / duration).into()),
        ],
        complete: err.is_none() && !stopped,
        missing_rpm: Vec::new(),
    };
    let peaks = curve_peaks(&pts, None);
    let mut check_lines = Vec::new();
    if let Some(starts) = &starts
        && meta.complete
    {
        let checked = accuracy::check_runup(model, &spec, &pts, &peaks, starts, interrupt::flag());
        check_lines = points_check_outcome(checked, "run-up", &mut meta.settings, |c| {
            format!(
                "{} windows run again at dt/2 and 2·dt from window starts three decay times \
                 before them, {:.0}% of the run-up's steps",
                c.points.len(),
                100.0 * c.cost_speeds
            )
        })?;
    }
    let prov = loaded.provenance(Vec::new());
    write_points(&a.out, "runup", model, &prov, output, &pts, &peaks, &meta)?;
    for p in &peaks {
        outln!(
            "resonance crossed at {:.0} rpm ({}): {:.2} µm half p-p",
            p.rpm,
            model.reference_name(),
            p.amplitude_m * 1e6
        );
    }
    for l in &check_lines {
        eprintln!("{l}");
    }
    outln!(
        "wrote {}/runup.csv, runup.json, cascade.csv, amplitude, cascade, stiffness (.png, .svg)",
        a.out.display()
    );
    if let Some(e) = err {
        bail!("{e}\nthe {} windows before it are written", pts.len());
    }
    if stopped {
        return Err(Interrupted(format!(
            "the run-up stopped after {} windows; they are written, marked incomplete",
            pts.len()
        ))
        .into());
    }
    Ok(())
}
