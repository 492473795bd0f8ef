//! `rotorscope simulate`: integrates the nonlinear system in time and records the chosen
//! nodes' displacements, the bearing forces, the joints' angle and stiffness, the speeds and
//! the Newton iterations (CSV or JSON, with provenance).

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::transient::RecordSink;
use rotorscope::analysis::transient::{RunSpec, run_into};
use rotorscope::model::Model;
use rotorscope::report::arrow::ArrowStream;
use rotorscope::report::{CsvStream, JsonStream};
use rotorscope::solver::newmark::Integrator;

use super::interrupt::{self, Interrupted};
use super::{Source, progress_bar};

/// Most values a record may hold (streamed to disk: about 140 GiB of CSV, 80 GiB of Arrow,
/// 220 GiB of JSON and its spill).
const MAX_VALUES: f64 = 1e10;

/// Options of `simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    source: Source,
    /// Constant reference (HP) speed, rpm; each rotor turns at its speed_ratio times it.
    #[arg(long, conflicts_with = "run_up")]
    rpm: Option<f64>,
    /// Linear run-up of the reference speed over the duration, FROM:TO in rpm.
    #[arg(long, value_name = "FROM:TO")]
    run_up: Option<String>,
    /// Simulated time, s (default: the scenario's integrator.duration).
    #[arg(long)]
    duration: Option<f64>,
    /// Record every n-th step (default: the scenario's record.stride).
    #[arg(long)]
    stride: Option<usize>,
    /// Output file: .csv or .json (text), or .arrow (Arrow IPC / Feather); all stream to disk.
    #[arg(long, default_value = "run.csv")]
    out: PathBuf,
}

/// Refuses a record too big for the disk, sized before running (every format streams to
/// disk as it is computed).
fn check_size(model: &Model, spec: &RunSpec, duration: f64) -> Result<()> {
    let samples = (duration / model.integrator.dt / spec.stride as f64).floor() + 1.0;
    let joints: usize = model.rotors.iter().map(|r| r.joints().count()).sum();
    let columns = spec.nodes.len() * spec.dofs.len()
        + 2 * model.bearings.len()
        + 2 * joints
        + model.rotors.len()
        + 2;
    let values = samples * columns as f64;
    if values > MAX_VALUES {
        bail!(
            "--duration {duration} s at --stride {}: {samples:.3e} samples of {columns} columns, \
             about {:.1} GiB on disk; at most {MAX_VALUES:e} values (record every n-th step \
             with a larger --stride, or simulate less)",
            spec.stride,
            values * 14.0 / (1u64 << 30) as f64,
        );
    }
    Ok(())
}

/// The `simulate` command.
pub fn run(args: &SimulateArgs) -> Result<()> {
    let out = &args.out;
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if !matches!(ext.as_str(), "csv" | "json" | "arrow" | "feather") {
        bail!(
            "--out {}: unknown output format '{ext}'; use .csv or .json (text), or .arrow \
             (Arrow IPC / Feather, binary, for big runs)",
            out.display()
        );
    }
    let loaded = args.source.load_full()?;
    let model = &loaded.model;
    let duration = args.duration.unwrap_or(model.integrator.duration);
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration {duration}: give a simulated time in seconds, greater than 0");
    }
    let profile = loaded.checked_profile(args.rpm, args.run_up.as_deref(), false, duration)?;
    if args.stride == Some(0) {
        bail!("--stride 0: record every n-th step with n of 1 or more");
    }
    let mut spec = RunSpec::constant(model, profile.max_rpm());
    spec.profile = profile;
    spec.duration = duration;
    if let Some(s) = args.stride {
        spec.stride = s;
    }
    check_size(model, &spec, duration)?;
    let total = (duration / model.integrator.dt).round() as u64;
    let pb = progress_bar(total, "simulate");
    // Only runs that take more than about a second of wall time show a bar.
    if total < 250_000 {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let started = std::time::Instant::now();
    interrupt::stoppable();
    let mut integ = Integrator::new(model, spec.profile)?;
    let mut progress = |s, _| pb.set_position(s);
    let mut sink = match ext.as_str() {
        "json" => Sink::Json(JsonStream::create(out)?),
        "csv" => Sink::Csv(CsvStream::create(out)?),
        _ => Sink::Arrow(Box::new(ArrowStream::create(out)?)),
    };
    let error = run_into(
        &mut integ,
        model,
        &spec,
        interrupt::flag(),
        &mut progress,
        sink.as_sink(),
    )
    .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
    pb.finish_and_clear();
    let (samples, n_columns) = sink.size();
    let last_t = integ.time();
    let stopped = error.is_none() && interrupt::requested();
    let prov = loaded.provenance(vec![
        ("speed".into(), format!("{profile:?}")),
        ("dt_s".into(), model.integrator.dt.to_string()),
        ("duration_s".into(), duration.to_string()),
        ("stride".into(), spec.stride.to_string()),
        (
            "status".into(),
            match &error {
                None if stopped => format!(
                    "incomplete: interrupted (Ctrl-C or SIGTERM) at t = {last_t} s of {duration} s"
                ),
                None => "complete".into(),
                Some(e) => format!("stopped: {e}"),
            },
        ),
    ]);
    match sink {
        Sink::Json(s) => s.finish(&prov)?,
        Sink::Csv(s) => s.finish(&prov)?,
        Sink::Arrow(s) => s.finish(&prov)?,
    }
    let secs = started.elapsed().as_secs_f64();
    match error {
        None if stopped => Err(Interrupted(format!(
            "the run stopped at t = {last_t} s of {duration} s; the {} samples recorded are in {}, \
             marked incomplete",
            samples,
            out.display()
        ))
        .into()),
        None => {
            eprintln!(
                "wrote {} ({} samples, {} columns); {} steps in {secs:.2} s",
                out.display(),
                samples,
                n_columns,
                total
            );
            Ok(())
        }
        Some(e) => bail!(
            "{e}\nthe {} samples recorded before it are in {}",
            samples,
            out.display()
        ),
    }
}

/// Where the samples go: a CSV, JSON or Arrow file, streamed to disk.
enum Sink {
    Json(JsonStream),
    Csv(CsvStream),
    Arrow(Box<ArrowStream>),
}

impl Sink {
    fn as_sink(&mut self) -> &mut dyn RecordSink {
        match self {
            Sink::Json(s) => s,
            Sink::Csv(s) => s,
            Sink::Arrow(s) => s.as_mut(),
        }
    }

    /// Samples and columns written.
    fn size(&self) -> (usize, usize) {
        match self {
            Sink::Json(s) => (s.rows(), s.column_count()),
            Sink::Csv(s) => (s.rows(), s.column_count()),
            Sink::Arrow(s) => (s.rows(), s.column_count()),
        }
    }
}
