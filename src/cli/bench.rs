//! `rotorscope bench`: steps per second of the nonlinear integrator (paper-study at 3000 rpm,
//! one thread), the paper's full sweep on every core, and the headless export's frames per
//! second at 1280×720.

use anyhow::{Context, Result, bail};
use clap::Args;
use serde::Serialize;

use rotorscope::analysis::sweep::{DEFAULT_CHUNKS, JointWatch, SweepSpec, run_sweep};
use rotorscope::model::{DOF_PER_NODE, Model, presets, show};
use rotorscope::solver::newmark::SpeedProfile;

use super::outln;
use super::threads;

/// Options of `bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Seconds of wall time per measurement.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Also time the paper's full sweep (900–6000 rpm, 10 rpm steps, default windows) on
    /// all cores (about half a minute).
    #[arg(long)]
    sweep: bool,
    /// Skip the headless render benchmark.
    #[arg(long)]
    no_render: bool,
    /// Frames of the render benchmark (1280x720).
    #[arg(long, default_value_t = 150)]
    render_frames: u64,
    /// Also time `simulate --check-dt`'s extra work: paper-study at 1530 rpm for 2, 20 and 60
    /// simulated s, with and without the check (about a minute).
    #[arg(long)]
    check_dt: bool,
    /// Runs of the sweep and of the export benchmarks (each reported as median, min and max).
    #[arg(long, default_value_t = 3)]
    repeat: usize,
    /// Also time a parameter study (12 cases of a 43-speed sweep of paper-study, each about a
    /// second) on 1 worker and on every core: cases per minute and the time per case.
    #[arg(long)]
    study: bool,
    /// Also time the viewer: `rotorscope view --size 1280x720 --bench SECONDS` in its own
    /// process, `--repeat` times, on the display this runs under (under `xvfb-run` on a
    /// machine without one); frames/s and the simulation's real-time factor.
    #[arg(long)]
    viewer: bool,
    /// Compare with another build: run this one's and OTHER's `bench` (with the same options)
    /// alternately, `--repeat` pairs, each run in its own process, and print each figure's
    /// median for both and the ratio this/other pair by pair (builds measured an hour apart on
    /// a shared VM say little: its speed moves by tens of percent).
    #[arg(long, value_name = "OTHER")]
    against: Option<std::path::PathBuf>,
}

impl BenchArgs {
    /// Whether this bench opens a GPU adapter.
    pub fn renders(&self) -> bool {
        cfg!(feature = "render") && !self.no_render && self.render_frames > 0
    }
}

#[cfg(feature = "render")]
fn bench_render(frames: Option<u64>, repeat: usize) -> Result<Option<serde_json::Value>> {
    match frames {
        Some(n) if n > 0 => Ok(Some(serde_json::to_value(render_bench::bench_render(
            [1280, 720],
            n,
            repeat,
        )?)?)),
        _ => Ok(None),
    }
}

#[cfg(not(feature = "render"))]
fn bench_render(_frames: Option<u64>, _repeat: usize) -> Result<Option<serde_json::Value>> {
    Ok(None)
}

#[derive(Serialize)]
struct BenchReport {
    rotorscope_version: &'static str,
    machine: String,
    threads: usize,
    newmark: NewmarkBench,
    sweep_step: SweepStepBench,
    #[serde(skip_serializing_if = "Option::is_none")]
    sweep: Option<SweepBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    render: Option<serde_json::Value>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    check_dt: Vec<CheckBench>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    study: Vec<StudyBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    viewer: Option<ViewerBench>,
}

/// The viewer's frame rate, from `view --bench` runs.
#[derive(Serialize)]
struct ViewerBench {
    adapter: String,
    width: u32,
    height: u32,
    seconds_per_run: f64,
    /// Frames per second: the median run, with every run's spread.
    fps: f64,
    fps_spread: Spread,
    /// The simulation's pace against real time (1 = kept up): the median run.
    real_time_factor: f64,
    real_time_factor_spread: Spread,
    /// Frames the window could not take at that pace, the most of any run (those skipped
    /// while the start-up ran ahead are not counted: `view --bench`'s `dropped_settling`).
    dropped_at_pace: u64,
    /// Where the median run's frames went (`view --bench`'s profile).
    profile: Option<serde_json::Value>,
}

/// The value of the run whose frame rate is the median of `runs` (frames/s, value).
fn median_run<T>(mut runs: Vec<(f64, T)>) -> Option<T> {
    runs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mid = runs.len() / 2;
    runs.into_iter().nth(mid).map(|(_, v)| v)
}

/// Fails unless this process has a display to open the viewer on.
fn require_display() -> Result<()> {
    let has_display = ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|x| !x.is_empty()));
    if !has_display {
        bail!(
            "--viewer: no display (DISPLAY and WAYLAND_DISPLAY are unset); on a machine without \
             one run it under Xvfb: xvfb-run -a -s '-screen 0 1920x1200x24' rotorscope bench \
             --viewer"
        );
    }
    Ok(())
}

/// Runs `rotorscope view --size 1280x720 --bench seconds --json` `repeat` times on this
/// process's display.
fn bench_viewer(seconds: f64, repeat: usize) -> Result<ViewerBench> {
    let exe = std::env::current_exe()?;
    let (mut fps, mut pace) = (Vec::new(), Vec::new());
    let mut profiles = Vec::new();
    let mut adapter = String::new();
    let mut dropped_at_pace = 0;
    for run in 0..repeat.max(1) {
        let out = std::process::Command::new(&exe)
            .args(["view", "--size", "1280x720", "--json", "--bench"])
            .arg(format!("{seconds}"))
            .stdin(std::process::Stdio::null())
            .output()?;
        let text = String::from_utf8_lossy(&out.stdout);
        if !out.status.success() {
            bail!(
                "--viewer: run {} of `rotorscope view --bench` failed ({}): {}",
                run + 1,
                out.status,
                String::from_utf8_lossy(&out.stderr).trim()
            );
        }
        let start = text.find('{').unwrap_or(0);
        let v: serde_json::Value = serde_json::from_str(&text[start..]).map_err(|e| {
            anyhow::anyhow!("--viewer: `rotorscope view --bench --json` printed no report: {e}")
        })?;
        let (Some(f), Some(r)) = (v["fps"].as_f64(), v["real_time_factor"].as_f64()) else {
            bail!("--viewer: the viewer's report has no fps or real_time_factor: {v}");
        };
        let Some(dropped) = v["dropped"].as_u64() else {
            bail!("--viewer: the viewer's report has no dropped: {v}");
        };
        dropped_at_pace = dropped_at_pace.max(dropped);
        fps.push(f);
        pace.push(r);
        profiles.push((f, v["profile"].clone()));
        adapter = v["adapter"].as_str().unwrap_or("?").to_string();
    }
    let (fps, pace) = (Spread::of(fps), Spread::of(pace));
    let profile = median_run(profiles).filter(|p| p.is_object());
    Ok(ViewerBench {
        adapter,
        width: 1280,
        height: 720,
        seconds_per_run: seconds,
        fps: fps.median,
        fps_spread: fps,
        real_time_factor: pace.median,
        real_time_factor_spread: pace,
        dropped_at_pace,
        profile,
    })
}

/// The study `bench --study` runs: 2 × 6 cases of a 43-speed sweep.
const BENCH_STUDY: &str = r#"name = "bench"
scenario = "paper-study"
analysis = "sweep"
collect = ["peaks:2", "joint"]

[options]
from = 900
to = 3000
step = 50
settle = 0.2
first_settle = 1.0
record = 0.5

[[parameter]]
path = "rotor.LP.disk.disk 1.node"
values = [3, 4]

[[parameter]]
path = "rotor.LP.disk.disk 1.eccentricity"
from = 3e-5
to = 9e-5
count = 6
"#;

#[derive(Serialize)]
struct StudyBench {
    cases: usize,
    workers: usize,
    seconds: f64,
    cases_per_minute: f64,
    /// Median wall time of one case (its own process), s.
    case_seconds_median: f64,
    case_seconds_min: f64,
    case_seconds_max: f64,
}

/// Runs [`BENCH_STUDY`] in a temporary folder with `workers` cases at once.
fn bench_study(workers: usize) -> Result<StudyBench> {
    use rotorscope::study::run::{Event, RunOptions, run};
    let dir = std::env::temp_dir().join(format!(
        "rotorscope-bench-study-{}-{workers}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let s = rotorscope::study::spec::parse(std::path::Path::new("bench-study.toml"), BENCH_STUDY)?;
    let opts = RunOptions {
        exe: std::env::current_exe()?,
        shard: None,
        workers,
    };
    let times = std::sync::Mutex::new(Vec::new());
    let start = std::time::Instant::now();
    let summary = run(&s, &dir, &opts, super::interrupt::flag(), &|e| {
        if let Event::Finished(r) = e
            && let Ok(mut t) = times.lock()
        {
            t.push(r.seconds);
        }
    });
    let secs = start.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let summary = summary?;
    if summary.ok != s.cases.len() {
        bail!(
            "the bench study ran {} of {} cases",
            summary.ok,
            s.cases.len()
        );
    }
    let mut t = times.into_inner().unwrap_or_default();
    t.sort_by(f64::total_cmp);
    Ok(StudyBench {
        cases: s.cases.len(),
        workers,
        seconds: secs,
        cases_per_minute: 60.0 * s.cases.len() as f64 / secs,
        case_seconds_median: t[t.len() / 2],
        case_seconds_min: t[0],
        case_seconds_max: t[t.len() - 1],
    })
}

#[derive(Serialize)]
struct CheckBench {
    scenario: String,
    hp_rpm: f64,
    duration_s: f64,
    run_seconds: f64,
    checked_seconds: f64,
    extra_share: f64,
    restart_s: f64,
    window_s: f64,
}

/// Times a run of `duration` s with and without its time-step check (last second).
fn bench_check(model: &Model, duration: f64) -> Result<CheckBench> {
    use rotorscope::analysis::accuracy;
    use rotorscope::analysis::transient::{RunSpec, run_into};
    struct Nothing;
    impl rotorscope::analysis::transient::RecordSink for Nothing {
        fn columns(
            &mut self,
            _: &[String],
            _: usize,
        ) -> Result<(), rotorscope::analysis::transient::SinkError> {
            Ok(())
        }
        fn row(&mut self, _: &[f64]) -> Result<(), rotorscope::analysis::transient::SinkError> {
            Ok(())
        }
    }
    let rpm = 1530.0;
    let mut spec = RunSpec::constant(model, rpm);
    spec.duration = duration;
    let never = std::sync::atomic::AtomicBool::new(false);
    let start = std::time::Instant::now();
    let mut integ = rotorscope::solver::newmark::Integrator::new(model, spec.profile)?;
    let failed = run_into(
        &mut integ,
        model,
        &spec,
        &never,
        &mut |_, _| {},
        &mut Nothing,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    if let Some(e) = failed {
        bail!("{e}");
    }
    let run_seconds = start.elapsed().as_secs_f64();
    let start = std::time::Instant::now();
    let report = accuracy::check_run(model, &spec, accuracy::DEFAULT_WINDOW_S, &never)?;
    let checked_seconds = start.elapsed().as_secs_f64();
    Ok(CheckBench {
        scenario: model.name.clone(),
        hp_rpm: rpm,
        duration_s: duration,
        run_seconds,
        checked_seconds,
        extra_share: (checked_seconds - run_seconds) / run_seconds,
        restart_s: report.plan.restart_s(),
        window_s: report.plan.end_s - report.plan.window_from_s,
    })
}

/// Several runs of one measurement.
#[derive(Serialize, Clone, Copy, Debug)]
pub(super) struct Spread {
    pub(super) median: f64,
    pub(super) min: f64,
    pub(super) max: f64,
    pub(super) runs: usize,
}

impl Spread {
    pub(super) fn of(mut v: Vec<f64>) -> Self {
        v.sort_by(f64::total_cmp);
        Self {
            median: if v.is_empty() {
                f64::NAN
            } else {
                v[v.len() / 2]
            },
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
            runs: v.len(),
        }
    }
}

#[derive(Serialize)]
struct SweepBench {
    scenario: String,
    speeds: usize,
    from_rpm: f64,
    to_rpm: f64,
    step_rpm: f64,
    settle_s: f64,
    first_settle_s: f64,
    record_s: f64,
    /// Continuation chunks (each from rest at its first speed).
    chunks: usize,
    threads: usize,
    /// Median run, s.
    seconds: f64,
    /// Every run's wall time, s.
    seconds_spread: Spread,
    seconds_per_speed_per_thread: f64,
    peak_rss_mib: f64,
}

fn peak_rss_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map(|kb| kb / 1024.0)
        .unwrap_or(f64::NAN)
}

fn bench_sweep(model: &Model, repeat: usize) -> Result<SweepBench> {
    let speeds: Vec<f64> = (0..511).map(|i| 900.0 + 10.0 * i as f64).collect();
    let threads = threads(None).min(DEFAULT_CHUNKS);
    let spec = SweepSpec {
        speeds_rpm: speeds.clone(),
        settle_s: 0.4,
        first_settle_s: 3.0,
        record_s: 1.0,
        continuation: true,
        output: sweep_output(model)?,
        fmax_hz: 500.0,
        chunks: DEFAULT_CHUNKS,
    };
    let count = std::sync::atomic::AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mut runs = Vec::new();
    for _ in 0..repeat.max(1) {
        count.store(0, std::sync::atomic::Ordering::Relaxed);
        let start = std::time::Instant::now();
        pool.install(|| {
            run_sweep(
                model,
                &spec,
                &std::sync::atomic::AtomicBool::new(false),
                &|_| {
                    count.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                },
            )
        });
        runs.push(start.elapsed().as_secs_f64());
    }
    let spread = Spread::of(runs);
    let secs = spread.median;
    Ok(SweepBench {
        scenario: model.name.clone(),
        speeds: count.into_inner(),
        from_rpm: 900.0,
        to_rpm: 6000.0,
        step_rpm: 10.0,
        settle_s: 0.4,
        first_settle_s: 3.0,
        record_s: 1.0,
        chunks: spec.chunk_starts().len(),
        threads,
        seconds: secs,
        seconds_spread: spread,
        seconds_per_speed_per_thread: secs * threads as f64 / speeds.len() as f64,
        peak_rss_mib: peak_rss_mib(),
    })
}

#[derive(Serialize)]
struct NewmarkBench {
    scenario: String,
    hp_rpm: f64,
    dt_s: f64,
    dof: usize,
    condensed_dof: usize,
    steps: u64,
    seconds: f64,
    steps_per_second: f64,
    microseconds_per_step: f64,
    best_microseconds_per_step: f64,
    worst_microseconds_per_step: f64,
    real_time_factor: f64,
    mean_newton_iterations: f64,
}

/// Per-step times of windows of 2000 steps, run for a wall time.
struct StepWindows {
    /// Seconds per step of each window, sorted.
    windows: Vec<f64>,
    steps: u64,
    /// Wall time of all the windows, s.
    seconds: f64,
}

impl StepWindows {
    /// Runs `step` in windows of 2000 until `seconds` of wall time have passed (at least one
    /// window).
    fn time(seconds: f64, mut step: impl FnMut() -> Result<()>) -> Result<Self> {
        let start = std::time::Instant::now();
        let mut windows = Vec::new();
        let mut steps = 0;
        while windows.is_empty() || start.elapsed().as_secs_f64() < seconds {
            let w = std::time::Instant::now();
            for _ in 0..2000 {
                step()?;
            }
            windows.push(w.elapsed().as_secs_f64() / 2000.0);
            steps += 2000;
        }
        windows.sort_by(f64::total_cmp);
        Ok(Self {
            windows,
            steps,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// The median, best and worst window's time per step, µs.
    fn microseconds(&self) -> [f64; 3] {
        let w = &self.windows;
        [w[w.len() / 2], w[0], w[w.len() - 1]].map(|x| 1e6 * x)
    }
}

/// The node whose displacement the benchmarks' sweeps record: paper-study's joint's first node.
fn sweep_output(model: &Model) -> Result<rotorscope::model::GlobalNode> {
    let (ri, n, _) = model.first_joint().context("paper-study has a joint")?;
    Ok(model.node(ri, n))
}

/// The step a sweep's speeds take: the same integration, watching only what a sweep reads at
/// each step (the output displacement and the joint's relative rotations), on the modal form
/// of Newmark's map where the model allows it.
#[derive(Serialize)]
struct SweepStepBench {
    /// Whether the steps ran on the modal form (false: the plain step, as in `newmark`).
    modal: bool,
    /// Displacements kept current at each step.
    watched: usize,
    steps: u64,
    steps_per_second: f64,
    microseconds_per_step: f64,
    best_microseconds_per_step: f64,
    worst_microseconds_per_step: f64,
}

/// Times the sweep's step (see [`SweepStepBench`]) on `integ`, already past its start
/// transient, watching what `bench_sweep`'s sweep watches.
fn bench_sweep_step(
    model: &Model,
    integ: &mut rotorscope::solver::newmark::Integrator,
    seconds: f64,
) -> Result<SweepStepBench> {
    let dofs = JointWatch::new(model).watch_dofs(sweep_output(model)?.index * DOF_PER_NODE);
    let mut run = integ.watching(&dofs)?;
    let modal = run.is_modal();
    let t = StepWindows::time(seconds, || Ok(run.step()?))?;
    let [median, best, worst] = t.microseconds();
    Ok(SweepStepBench {
        modal,
        watched: dofs.len(),
        steps: t.steps,
        steps_per_second: 1e6 / median,
        microseconds_per_step: median,
        best_microseconds_per_step: best,
        worst_microseconds_per_step: worst,
    })
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    format!("{cpu}, {} cores", threads(None))
}

/// The `bench` command.
pub fn run(args: &BenchArgs) -> Result<()> {
    let (json, seconds, sweep) = (args.json, args.seconds, args.sweep);
    let render = (!args.no_render).then_some(args.render_frames);
    if !(seconds.is_finite() && seconds > 0.0) {
        bail!("--seconds {seconds}: give a positive time");
    }
    if args.repeat == 0 {
        bail!("--repeat 0: give 1 or more runs");
    }
    if args.viewer {
        require_display()?;
    }
    if let Some(other) = &args.against {
        if args.check_dt || args.study {
            bail!(
                "--against compares the steps, the sweep, the export and the viewer; run \
                 --check-dt and --study without it"
            );
        }
        let mut pass = vec![
            "--json".to_string(),
            "--repeat".into(),
            "1".into(),
            "--seconds".into(),
            format!("{seconds}"),
            "--render-frames".into(),
            format!("{}", args.render_frames),
        ];
        for (on, flag) in [
            (args.sweep, "--sweep"),
            (args.no_render, "--no-render"),
            (args.viewer, "--viewer"),
        ] {
            if on {
                pass.push(flag.into());
            }
        }
        let c = super::bench_against::compare(other, &pass, args.repeat, json)?;
        if json {
            outln!("{}", serde_json::to_string_pretty(&c)?);
        }
        return Ok(());
    }
    let model = presets::load(presets::DEFAULT, &[])?;
    let rpm = 3000.0;
    let mut integ =
        rotorscope::solver::newmark::Integrator::new(&model, SpeedProfile::Constant { rpm })?;
    // Past the start transient, so that every bearing is in contact as in a real run.
    for _ in 0..4000 {
        integ.step()?;
    }
    // Windows of 2000 steps; the median window is reported (robust to other load on the
    // machine), with the best and worst windows beside it.
    let mut iters = 0u64;
    let plain = StepWindows::time(seconds, || {
        integ.step()?;
        iters += integ.last_iterations() as u64;
        Ok(())
    })?;
    let sweep_step = bench_sweep_step(&model, &mut integ, seconds)?;
    let [median, best, worst] = plain.microseconds();
    let (steps, secs, sps) = (plain.steps, plain.seconds, 1e6 / median);
    let sweep = if sweep {
        Some(bench_sweep(&model, args.repeat)?)
    } else {
        None
    };
    let render = bench_render(render, args.repeat)?;
    let check_dt = if args.check_dt {
        [2.0, 20.0, 60.0]
            .into_iter()
            .map(|d| bench_check(&model, d))
            .collect::<Result<Vec<_>>>()?
    } else {
        Vec::new()
    };
    let study = if args.study {
        let mut v = vec![bench_study(1)?];
        if threads(None) > 1 {
            v.push(bench_study(threads(None))?);
        }
        v
    } else {
        Vec::new()
    };
    let viewer = if args.viewer {
        Some(bench_viewer(seconds, args.repeat)?)
    } else {
        None
    };
    let report = BenchReport {
        render,
        check_dt,
        study,
        viewer,
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        machine: machine(),
        threads: 1,
        sweep,
        sweep_step,
        newmark: NewmarkBench {
            scenario: model.name.clone(),
            hp_rpm: rpm,
            dt_s: model.integrator.dt,
            dof: model.n_dof(),
            condensed_dof: integ.n_condensed(),
            steps,
            seconds: secs,
            steps_per_second: sps,
            microseconds_per_step: median,
            best_microseconds_per_step: best,
            worst_microseconds_per_step: worst,
            real_time_factor: sps * model.integrator.dt,
            mean_newton_iterations: iters as f64 / steps as f64,
        },
    };
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(&report)?;
    }
    Ok(())
}

/// The benchmark's figures as text.
fn print_report(report: &BenchReport) -> Result<()> {
    let n = &report.newmark;
    outln!("machine: {}", report.machine);
    outln!(
        "newmark ({}, {} rpm, {} DOF, {} condensed, 1 thread): {:.0} steps/s (median of \
             2000-step windows), {:.2} us/step (best {:.2}, worst {:.2}), {:.1}x real time, \
             {:.2} Newton iterations/step",
        n.scenario,
        n.hp_rpm,
        n.dof,
        n.condensed_dof,
        n.steps_per_second,
        n.microseconds_per_step,
        n.best_microseconds_per_step,
        n.worst_microseconds_per_step,
        n.real_time_factor,
        n.mean_newton_iterations
    );
    let w = &report.sweep_step;
    outln!(
        "the sweep's step (the same run watching {} displacements, {}): {:.0} steps/s, {:.2} \
         us/step (best {:.2}, worst {:.2})",
        w.watched,
        if w.modal {
            "on the modal form"
        } else {
            "the plain step: this model has no modal form"
        },
        w.steps_per_second,
        w.microseconds_per_step,
        w.best_microseconds_per_step,
        w.worst_microseconds_per_step
    );
    if let Some(s) = &report.sweep {
        outln!(
            "sweep ({}, {} speeds {}-{} rpm, settle {} s, record {} s, {} chunks on {} threads): {:.1} s \
                 (median of {}: {:.1} to {:.1}), {:.3} s per speed per thread, peak memory \
                 {:.0} MiB",
            s.scenario,
            s.speeds,
            s.from_rpm,
            s.to_rpm,
            s.settle_s,
            s.record_s,
            s.chunks,
            s.threads,
            s.seconds,
            s.seconds_spread.runs,
            s.seconds_spread.min,
            s.seconds_spread.max,
            s.seconds_per_speed_per_thread,
            s.peak_rss_mib
        );
    }
    for c in &report.check_dt {
        outln!(
            "check-dt ({}, {} rpm, {} s): run {:.2} s, with the check {:.2} s: +{:.0}% \
                 (restart at {} s, window {} s)",
            c.scenario,
            c.hp_rpm,
            c.duration_s,
            c.run_seconds,
            c.checked_seconds,
            100.0 * c.extra_share,
            show(c.restart_s),
            show(c.window_s)
        );
    }
    for s in &report.study {
        outln!(
            "study ({} cases of a 43-speed sweep, {} at a time): {:.1} s, {:.1} cases/min, \
                 {:.2} s per case (median; {:.2} to {:.2})",
            s.cases,
            s.workers,
            s.seconds,
            s.cases_per_minute,
            s.case_seconds_median,
            s.case_seconds_min,
            s.case_seconds_max
        );
    }
    if let Some(v) = &report.viewer {
        outln!(
            "viewer ({}, {}x{}, {} runs of {} s): {:.1} frames/s ({:.1} to {:.1}), the simulation \
             at {:.2}x real time ({:.2} to {:.2}), {} frames dropped at that pace (the most of a run)",
            v.adapter,
            v.width,
            v.height,
            v.fps_spread.runs,
            v.seconds_per_run,
            v.fps,
            v.fps_spread.min,
            v.fps_spread.max,
            v.real_time_factor,
            v.real_time_factor_spread.min,
            v.real_time_factor_spread.max,
            v.dropped_at_pace
        );
        // Only a build with the viewer runs one (`view` is that feature's).
        #[cfg(feature = "gui")]
        if let Some(Ok(p)) = v
            .profile
            .clone()
            .map(serde_json::from_value::<rotorscope::ui::ViewerProfile>)
        {
            outln!("  viewer, the median run: {}", p.summary());
        }
    }
    if let Some(r) = &report.render {
        outln!(
            "render ({}, {}x{}, {} frames): {:.1} frames/s render + readback ({:.1} to {:.1}), \
                 {:.1} frames/s with PNG encode and write ({:.1} to {:.1}; end to end, \
                 simulation included; medians of {} runs)",
            r["adapter"].as_str().unwrap_or("?"),
            r["width"],
            r["height"],
            r["frames"],
            r["render_readback_fps"].as_f64().unwrap_or(0.0),
            r["render_readback_fps_spread"]["min"]
                .as_f64()
                .unwrap_or(0.0),
            r["render_readback_fps_spread"]["max"]
                .as_f64()
                .unwrap_or(0.0),
            r["export_png_fps"].as_f64().unwrap_or(0.0),
            r["export_png_fps_spread"]["min"].as_f64().unwrap_or(0.0),
            r["export_png_fps_spread"]["max"].as_f64().unwrap_or(0.0),
            r["export_png_fps_spread"]["runs"]
        );
        #[cfg(feature = "render")]
        if let Ok(p) =
            serde_json::from_value::<rotorscope::export::FrameProfile>(r["export_profile"].clone())
        {
            outln!("  export with PNG, {}", p.summary());
        }
    }
    Ok(())
}

#[cfg(feature = "render")]
mod render_bench {
    //! The headless export's speed.

    use anyhow::Result;

    use rotorscope::export::{ExportSpec, export};
    use rotorscope::scene::SceneOptions;
    use rotorscope::solver::newmark::SpeedProfile;

    /// Headless export speed, for `bench`.
    #[derive(serde::Serialize)]
    pub struct RenderBench {
        adapter: String,
        scenario: String,
        width: u32,
        height: u32,
        frames: u64,
        steps_per_frame: usize,
        /// Render + readback (and the simulation feeding it), frames/s: the median run.
        render_readback_fps: f64,
        /// Every run's render + readback frames/s.
        render_readback_fps_spread: super::Spread,
        /// Render + readback + PNG encode (fast, 2 writer threads) + write, frames/s: the
        /// median run.
        export_png_fps: f64,
        /// Every run's export frames/s.
        export_png_fps_spread: super::Spread,
        /// Where a frame's time went in the median PNG run.
        export_profile: rotorscope::export::FrameProfile,
    }

    /// Times the headless export of paper-study at `size`: once without writing (render and
    /// readback), once writing PNGs to a temporary folder.
    pub fn bench_render(size: [u32; 2], frames: u64, repeat: usize) -> Result<RenderBench> {
        let model = rotorscope::model::presets::load(rotorscope::model::presets::DEFAULT, &[])?;
        let profile = SpeedProfile::Constant { rpm: model.rpm };
        let f_fast = model
            .rotors
            .iter()
            .map(|r| (r.speed_ratio * model.rpm / 60.0).abs())
            .fold(0.0, f64::max);
        let dir = std::env::temp_dir().join(format!("rotorscope-bench-{}", std::process::id()));
        let mut spec = ExportSpec {
            profile,
            frames,
            fps: 30.0,
            sim_time_per_frame: 1.0 / (1.6 * f_fast * 30.0),
            settle: 1.0,
            size,
            out_dir: None,
            gif: None,
            mp4: None,
            scene: SceneOptions::defaults(&model, model.rpm),
            labels: false,
            info: vec![],
            cancel: None,
            mode: None,
        };
        let mut adapter = String::new();
        let (mut bare_fps, mut png_fps) = (Vec::new(), Vec::new());
        let mut profiles = Vec::new();
        let mut steps_per_frame = 0;
        for _ in 0..repeat.max(1) {
            spec.out_dir = None;
            let bare = export(&model, &spec, &mut |_| {}, &mut |a| adapter = a.to_string())?;
            steps_per_frame = bare.steps_per_frame;
            bare_fps.push(bare.fps);
            spec.out_dir = Some(dir.clone());
            let png = export(&model, &spec, &mut |_| {}, &mut |_| {});
            let _ = std::fs::remove_dir_all(&dir);
            let png = png?;
            png_fps.push(png.fps);
            profiles.push((png.fps, png.profile));
        }
        let export_profile = super::median_run(profiles).unwrap_or_default();
        let (bare, png) = (super::Spread::of(bare_fps), super::Spread::of(png_fps));
        Ok(RenderBench {
            adapter,
            scenario: model.name.clone(),
            width: size[0],
            height: size[1],
            frames,
            steps_per_frame,
            render_readback_fps: bare.median,
            render_readback_fps_spread: bare,
            export_png_fps: png.median,
            export_png_fps_spread: png,
            export_profile,
        })
    }
}
