//! `rotorscope simulate`: integrates the nonlinear system in time and records the chosen
//! nodes' displacements, the bearing forces, the joints' angle and stiffness, the speeds and
//! the Newton iterations (CSV or JSON, with provenance).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;

use rotorscope::analysis::transient::RecordSink;
use rotorscope::analysis::transient::{RunSpec, run_into};
use rotorscope::model::Model;
use rotorscope::report::arrow::ArrowStream;
use rotorscope::report::{CsvStream, JsonStream};
use rotorscope::solver::newmark::Integrator;

use super::interrupt::{self, Interrupted};
use super::{Source, progress_bar};
use rotorscope::analysis::accuracy;
use rotorscope::model::show;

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
    /// Estimate the time-step error of every recorded channel (Richardson: the end of the run
    /// again at dt/2, and at 2·dt for the order), printed and written to the file's header.
    #[arg(long)]
    check_dt: bool,
    /// With --check-dt or --accuracy: the window whose error is estimated, the last SECONDS of
    /// the run.
    #[arg(long, value_name = "SECONDS", default_value_t = accuracy::DEFAULT_WINDOW_S)]
    check_window: f64,
    /// Choose dt so that the estimated error of displacements and bearing forces stays below
    /// TOL (e.g. 1% or 0.01): the largest dt that divides the output interval, from a short
    /// trial; implies --check-dt.
    #[arg(long, value_name = "TOL")]
    accuracy: Option<String>,
}

/// Parses an accuracy target: `1%`, `0.5 %` or a fraction such as `0.01`.
fn parse_tolerance(text: &str) -> Result<f64> {
    let t = text.trim();
    let value = match t.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map(|v| v / 100.0),
        None => t.parse::<f64>(),
    };
    match value {
        Ok(v) if v.is_finite() && v > 0.0 && v < 0.5 => Ok(v),
        Ok(v) => bail!(
            "--accuracy {text}: give a relative error above 0 and below 50% (e.g. 1% or 0.01), \
             not {}",
            rotorscope::model::show(v)
        ),
        Err(_) => bail!("--accuracy {text}: give a relative error such as 1% or 0.01"),
    }
}

/// Applies `--accuracy`: a model whose dt meets the target and the stride that keeps the
/// output interval; prints the choice and why.
fn choose_step(model: &Model, spec: &mut RunSpec, text: &str) -> Result<Model> {
    let tol = parse_tolerance(text)?;
    eprintln!(
        "--accuracy {text}: measuring the time-step error on the first {} s of the run…",
        rotorscope::model::show(spec.duration.min(accuracy::TRIAL_S))
    );
    let choice = accuracy::choose_dt(model, spec, tol, interrupt::flag())
        .with_context(|| format!("--accuracy {text}"))?;
    if interrupt::requested() {
        return Err(Interrupted("the run had not started; nothing was written".into()).into());
    }
    eprintln!(
        "--accuracy {text}: dt = {:e} s, stride {} (the output every {:e} s as before): at the \
         scenario's dt = {:e} s the estimated error was {}; at the chosen dt {} (worst {}, \
         trial of {} s)",
        choice.dt_s,
        choice.stride,
        choice.dt_s * choice.stride as f64,
        model.integrator.dt,
        accuracy::percent(choice.error_at_scenario_dt),
        accuracy::percent(choice.error_at_chosen_dt),
        choice.worst,
        rotorscope::model::show(choice.trial_s)
    );
    let mut chosen = model.clone();
    chosen.integrator.dt = choice.dt_s;
    spec.stride = choice.stride;
    Ok(chosen)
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
    let ext = output_format(out)?;
    let loaded = args.source.load_full()?;
    let mut model = &loaded.model;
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
    if !(args.check_window.is_finite() && args.check_window > 0.0) {
        bail!(
            "--check-window {}: give the length of the checked window in seconds, greater than 0",
            args.check_window
        );
    }
    interrupt::stoppable();
    let chosen;
    if let Some(text) = &args.accuracy {
        chosen = choose_step(model, &mut spec, text)?;
        model = &chosen;
    }
    check_size(model, &spec, duration)?;
    let check = (args.check_dt || args.accuracy.is_some())
        .then(|| {
            accuracy::plan(
                model,
                &spec.profile,
                duration,
                spec.stride,
                args.check_window,
            )
        })
        .transpose()?;
    let total = (duration / model.integrator.dt).round() as u64;
    let pb = progress_bar(total, "simulate");
    // Only runs that take more than about a second of wall time show a bar.
    if total < 250_000 {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let started = std::time::Instant::now();
    let mut integ = Integrator::new(model, spec.profile)?;
    let mut progress = |s, _| pb.set_position(s);
    let mut sink = match ext.as_str() {
        "json" => Sink::Json(JsonStream::create(out)?),
        "csv" => Sink::Csv(CsvStream::create(out)?),
        _ => Sink::Arrow(Box::new(ArrowStream::create(out)?)),
    };
    let checked = match &check {
        Some(plan) => accuracy::run_into_checked(
            &mut integ,
            model,
            &spec,
            plan,
            interrupt::flag(),
            &mut progress,
            sink.as_sink(),
        ),
        None => run_into(
            &mut integ,
            model,
            &spec,
            interrupt::flag(),
            &mut progress,
            sink.as_sink(),
        )
        .map(|solver_error| accuracy::Checked {
            solver_error,
            report: None,
        }),
    }
    .map_err(|e| anyhow::anyhow!("cannot write {}: {e}", out.display()))?;
    pb.finish_and_clear();
    let error = checked.solver_error;
    let dt_lines = check_lines(checked.report.as_ref());
    let (samples, n_columns) = sink.size();
    let last_t = integ.time();
    let finished = last_t >= duration - 0.5 * model.integrator.dt;
    let stopped = error.is_none() && interrupt::requested() && !finished;
    let mut settings = vec![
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
    ];
    settings.extend(dt_lines.iter().flat_map(|(s, _)| s.iter().cloned()));
    let prov = loaded.provenance(settings);
    match sink {
        Sink::Json(s) => s.finish(&prov)?,
        Sink::Csv(s) => s.finish(&prov)?,
        Sink::Arrow(s) => s.finish(&prov)?,
    }
    let run = Outcome {
        out,
        samples,
        n_columns,
        steps: total,
        seconds: started.elapsed().as_secs_f64(),
        last_t,
        duration,
        stopped,
    };
    run.report(error, dt_lines.as_ref().map(|(_, lines)| lines.as_slice()))
}

/// The output's format from its extension (lower case): csv, json, arrow or feather.
fn output_format(out: &std::path::Path) -> Result<String> {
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
    Ok(ext)
}

/// How a written run ended, for the console and the exit status.
struct Outcome<'a> {
    out: &'a std::path::Path,
    samples: usize,
    n_columns: usize,
    steps: u64,
    /// Wall time, s.
    seconds: f64,
    /// Simulated time reached, s.
    last_t: f64,
    /// Simulated time asked for, s.
    duration: f64,
    /// Interrupted (Ctrl-C, SIGTERM) before the end.
    stopped: bool,
}

impl Outcome<'_> {
    /// Says what was written and how the run ended: Ok for a whole run, an error (the
    /// interrupt's status, or the solver's failure) otherwise; `dt_lines` are the time-step
    /// check's console lines.
    fn report(
        &self,
        error: Option<rotorscope::solver::newmark::SolverError>,
        dt_lines: Option<&[String]>,
    ) -> Result<()> {
        let Self {
            out,
            samples,
            n_columns,
            steps: total,
            seconds: secs,
            last_t,
            duration,
            stopped,
        } = *self;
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
            for l in dt_lines.unwrap_or_default() {
                eprintln!("{l}");
            }
            if interrupt::requested() {
                return Err(Interrupted(format!(
                    "the run finished and {} holds it whole; its time-step check was not",
                    out.display()
                ))
                .into());
            }
            Ok(())
        }
        Some(e) => bail!(
            "{e}\nthe {} samples recorded before it are in {}",
            samples,
            out.display()
        ),
    }
    }
}

/// The time-step check as header settings and console lines; `None` without a check.
pub(super) type DtLines = Option<(Vec<(String, String)>, Vec<String>)>;

/// Renders the time-step check's outcome (or why there is none).
pub(super) fn check_lines(
    report: Option<&Result<accuracy::DtReport, accuracy::AccuracyError>>,
) -> DtLines {
    match report? {
        Ok(r) => {
            let p = &r.plan;
            let run_steps = (p.end_s / p.dt_s).round().max(1.0);
            let decay = if p.decay_time_s > 1e6 {
                "the slowest mode is undamped".to_string()
            } else {
                format!("the slowest mode decays in {} s", show(p.decay_time_s))
            };
            let start = if p.restart_s() == 0.0 {
                format!("the checks rerun the run from its start ({decay})")
            } else {
                format!(
                    "the checks start at t = {} s, three decay times before the window ({decay})",
                    show(p.restart_s())
                )
            };
            let mut lines = vec![format!(
                "time-step error at dt = {:e} s (Richardson against dt/2 and 2·dt over t = {}–{} \
                 s; {start}; they cost {} steps, {:.0}% of the run's):",
                p.dt_s,
                show(p.window_from_s),
                show(p.end_s),
                p.extra_steps(),
                100.0 * p.extra_steps() as f64 / run_steps
            )];
            if r.kinds.is_empty() {
                lines.push(
                    "  every recorded channel is zero over the window: there is no error to \
                     estimate"
                        .into(),
                );
            }
            if let accuracy::Verdict::Unverified(why) = &r.verdict {
                lines.push(format!(
                    "  order not verified ({why}); the figures assume second order"
                ));
            }
            lines.extend(r.lines().into_iter().map(|l| format!("  {l}")));
            Some((r.settings(), lines))
        }
        Err(e) => Some((
            vec![("dt_check".into(), format!("failed: {e}"))],
            vec![format!(
                "warning: {e}; the record is whole, its time-step error unknown"
            )],
        )),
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
