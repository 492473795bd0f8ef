//! The `rotorscope` command line: presets, modes, and the analyses built on them.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;

use rotorscope::analysis::modes::{Mode, modes};
use rotorscope::analysis::output::{Provenance, write_record};
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::model::{Model, presets};
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::solver::newmark::SpeedProfile;
use rotorscope::{rad_s_to_rpm, rpm_to_rad_s};

#[derive(Parser)]
#[command(
    name = "rotorscope",
    version,
    about = "Nonlinear dynamics of a bolted-joint dual-rotor system (Wen et al. 2025)",
    long_about = "Nonlinear dynamics of a bolted-joint dual-rotor system: Timoshenko shafts, rigid \
                  disks, a bilinear bolted joint, Hertzian ball bearings with clearance and an \
                  intershaft bearing. Speeds are given in rpm of the reference (HP) rotor; each \
                  rotor turns at its speed_ratio times it."
)]
struct Cli {
    /// Without a command: the viewer where there is a display, else this help.
    #[command(subcommand)]
    command: Option<Command>,
}

/// Where the model comes from.
#[derive(Args, Clone, Default)]
struct Source {
    /// Scenario file (TOML); see docs/scenario.md.
    scenario: Option<PathBuf>,
    /// Embedded preset (see `rotorscope presets`); the default is paper-study.
    #[arg(long, conflicts_with = "scenario")]
    preset: Option<String>,
    /// Override a scenario value, e.g. --set "rotor.LP.disk.disk 1.node=4" (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
}

/// A loaded model and where it came from.
struct Loaded {
    model: Model,
    origin: String,
    text: String,
    overrides: Vec<String>,
}

impl Source {
    fn load(&self) -> Result<Model> {
        Ok(self.load_full()?.model)
    }

    fn load_full(&self) -> Result<Loaded> {
        if let Some(path) = &self.scenario {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read scenario file {}", path.display()))?;
            let name = path.display().to_string();
            let model = rotorscope::model::scenario::parse_with_overrides(&name, &text, &self.set)?;
            Ok(Loaded {
                model,
                origin: name,
                text,
                overrides: self.set.clone(),
            })
        } else {
            let name = self.preset.as_deref().unwrap_or(presets::DEFAULT);
            let model = presets::load(name, &self.set)?;
            let p = presets::find(name).context("preset vanished")?;
            let mut overrides: Vec<String> = p.overrides.iter().map(|s| s.to_string()).collect();
            overrides.extend(self.set.iter().cloned());
            Ok(Loaded {
                model,
                origin: format!("preset {} ({})", p.name, p.file),
                text: p.source.to_string(),
                overrides,
            })
        }
    }
}

/// Parses `FROM:TO` (rpm).
fn parse_run_up(s: &str) -> Result<(f64, f64)> {
    let (a, b) = s
        .split_once(':')
        .with_context(|| format!("--run-up {s}: write FROM:TO in rpm, e.g. --run-up 900:3000"))?;
    let a: f64 = a
        .trim()
        .parse()
        .with_context(|| format!("--run-up {s}: '{a}' is not a number"))?;
    let b: f64 = b
        .trim()
        .parse()
        .with_context(|| format!("--run-up {s}: '{b}' is not a number"))?;
    if !(a.is_finite() && b.is_finite() && a >= 0.0 && b >= 0.0) {
        bail!("--run-up {s}: speeds must be 0 rpm or more");
    }
    Ok((a, b))
}

fn progress_bar(total: u64, label: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new(total);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {percent}% {elapsed_precise} eta {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    pb.set_message(label.to_string());
    pb
}

#[derive(Subcommand)]
enum Command {
    /// List the embedded presets.
    Presets,
    /// Damped natural frequencies, damping, whirl and mode location at given speeds.
    #[command(allow_negative_numbers = true)]
    Modes {
        #[command(flatten)]
        source: Source,
        /// Reference (HP) speeds, rpm, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        rpm: Vec<f64>,
        /// How many modes per speed.
        #[arg(long, default_value_t = 10)]
        count: usize,
        /// Print JSON (its form is in the README) instead of a table.
        #[arg(long)]
        json: bool,
        /// With --json, include each mode's shape (complex x, y, α, β at every node).
        #[arg(long, requires = "json")]
        shapes: bool,
    },
    /// Integrate the nonlinear system in time and record histories (CSV or JSON).
    #[command(allow_negative_numbers = true)]
    Simulate {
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
        /// Output file: .csv or .json.
        #[arg(long, default_value = "run.csv")]
        out: PathBuf,
    },
    /// Amplitude–frequency sweep over reference speeds: curve, cascade, joint stiffness, peaks.
    #[command(allow_negative_numbers = true)]
    Sweep {
        #[command(flatten)]
        source: Source,
        /// First reference (HP) speed, rpm.
        #[arg(long, default_value_t = 900.0)]
        from: f64,
        /// Last reference speed, rpm.
        #[arg(long, default_value_t = 6000.0)]
        to: f64,
        /// Speed step, rpm.
        #[arg(long, default_value_t = 10.0)]
        step: f64,
        /// Settle time at each speed before recording, s.
        #[arg(long, default_value_t = 0.4)]
        settle: f64,
        /// Settle time at the first speed of each worker (from rest), s.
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
        /// Worker threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Output folder.
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
    },
    /// Run-up: both spools accelerate linearly; amplitude, 1x and spectra against speed.
    #[command(allow_negative_numbers = true)]
    Runup {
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
    },
    /// Campbell diagram and critical speeds.
    Campbell {
        #[command(flatten)]
        source: Source,
        /// Highest reference speed, rpm.
        #[arg(long, default_value_t = 6000.0)]
        to: f64,
        /// Speed step, rpm.
        #[arg(long, default_value_t = 50.0)]
        step: f64,
        /// Modes to track.
        #[arg(long, default_value_t = 8)]
        count: usize,
        /// Output folder.
        #[arg(long, default_value = "campbell")]
        out: PathBuf,
    },
    /// Draw the figures of a `simulate` CSV: orbits, time histories, spectra, joint stiffness.
    Plot {
        /// A CSV written by `rotorscope simulate`.
        input: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "plots")]
        out: PathBuf,
        /// Only the last S seconds (default: the last half of the run).
        #[arg(long)]
        last: Option<f64>,
    },
    /// Overlay the amplitude–frequency curves of several `sweep` folders in one figure.
    Compare {
        /// Sweep output folders (each with a sweep.csv).
        dirs: Vec<PathBuf>,
        /// Output figure, without extension (PNG and SVG are written).
        #[arg(long, default_value = "compare")]
        out: PathBuf,
        /// Lowest speed shown, rpm.
        #[arg(long)]
        from: Option<f64>,
        /// Highest speed shown, rpm.
        #[arg(long)]
        to: Option<f64>,
    },
    /// Render an orbit animation headless: a PNG sequence (and a GIF) of the 3D rotor, orbit
    /// panels and live spectrum, on a GPU or Mesa's software rasteriser.
    #[cfg(feature = "render")]
    #[command(allow_negative_numbers = true)]
    Render(Box<render_cmd::RenderArgs>),
    /// Open the interactive viewer: watch the rotor cross its critical speeds live, change
    /// speeds and physics, teach with labels and explanations.
    #[cfg(feature = "gui")]
    View(Box<view_cmd::ViewArgs>),
    /// Measure speed: nonlinear Newmark steps per second on paper-study at 3000 rpm.
    Bench {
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
    },
}

/// Plain `rotorscope`: the viewer on a machine with a display, else the help.
fn no_command() -> Result<()> {
    let display = ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()));
    #[cfg(feature = "gui")]
    if display {
        return view_cmd::cmd_view(&view_cmd::ViewArgs {
            size: "1280x800".into(),
            ..Default::default()
        });
    }
    let _ = display;
    use clap::CommandFactory;
    Cli::command().print_help()?;
    eprintln!(
        "\nNo display here: `rotorscope render` exports the viewer's picture headless \
         (see README.md)."
    );
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    let Some(command) = cli.command else {
        return no_command();
    };
    match command {
        Command::Presets => {
            for p in presets::PRESETS {
                let default = if p.name == presets::DEFAULT {
                    " (default)"
                } else {
                    ""
                };
                println!("{:<20} {}{default}", p.name, p.summary);
            }
            Ok(())
        }
        Command::Modes {
            source,
            rpm,
            count,
            json,
            shapes,
        } => cmd_modes(&source, &rpm, count, json, shapes),
        Command::Simulate {
            source,
            rpm,
            run_up,
            duration,
            stride,
            out,
        } => cmd_simulate(&source, rpm, run_up.as_deref(), duration, stride, &out),
        Command::Bench {
            json,
            seconds,
            sweep,
            no_render,
            render_frames,
        } => cmd_bench(json, seconds, sweep, (!no_render).then_some(render_frames)),
        #[cfg(feature = "render")]
        Command::Render(args) => render_cmd::cmd_render(&args),
        #[cfg(feature = "gui")]
        Command::View(args) => view_cmd::cmd_view(&args),
        Command::Sweep {
            source,
            from,
            to,
            step,
            settle,
            first_settle,
            record,
            no_continuation,
            node,
            fmax,
            threads,
            out,
        } => {
            let args = SweepArgs {
                from,
                to,
                step,
                settle,
                first_settle,
                record,
                continuation: !no_continuation,
                node,
                fmax,
                threads,
            };
            cmd_sweep(&source, &args, &out)
        }
        Command::Campbell {
            source,
            to,
            step,
            count,
            out,
        } => cmd_campbell(&source, to, step, count, &out),
        Command::Runup {
            source,
            from,
            to,
            duration,
            window,
            node,
            out,
        } => cmd_runup(&source, (from, to, duration, window), node.as_deref(), &out),
        Command::Plot { input, out, last } => cmd_plot(&input, &out, last),
        Command::Compare {
            dirs,
            out,
            from,
            to,
        } => cmd_compare(&dirs, &out, from, to),
    }
}

#[derive(Serialize)]
struct ModesReport {
    rotorscope_version: &'static str,
    scenario: String,
    rotors: Vec<String>,
    speeds: Vec<SpeedModes>,
}

#[derive(Serialize)]
struct SpeedModes {
    reference_rpm: f64,
    rotor_rpm: Vec<f64>,
    modes: Vec<ModeOut>,
}

#[derive(Serialize)]
struct ModeOut {
    index: usize,
    freq_hz: f64,
    omega_d_rad_s: f64,
    omega_n_rad_s: f64,
    damping_ratio: f64,
    log_decrement: f64,
    whirl: rotorscope::analysis::modes::Whirl,
    forward_share: f64,
    rotor_share: Vec<f64>,
    dominant_rotor: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    shape: Option<Vec<NodeShape>>,
}

/// One node of a mode shape: complex amplitudes `[re, im]`, normalised to a largest
/// translation of 1 (x, y in m per m, α, β in rad per m).
#[derive(Serialize)]
struct NodeShape {
    node: String,
    z_m: f64,
    x: [f64; 2],
    y: [f64; 2],
    alpha: [f64; 2],
    beta: [f64; 2],
}

fn node_shapes(model: &Model, m: &Mode) -> Vec<NodeShape> {
    let mut out = Vec::new();
    for (ri, r) in model.rotors.iter().enumerate() {
        for node in 0..r.n_nodes() {
            let o = (r.first_node + node) * 4;
            let c = |k: usize| [m.shape[o + k].re, m.shape[o + k].im];
            out.push(NodeShape {
                node: model.node_label(model.node(ri, node)),
                z_m: r.node_z[node],
                x: c(0),
                y: c(1),
                alpha: c(2),
                beta: c(3),
            });
        }
    }
    out
}

fn mode_out(model: &Model, i: usize, m: &Mode, shapes: bool) -> ModeOut {
    ModeOut {
        index: i + 1,
        freq_hz: m.freq_hz,
        omega_d_rad_s: m.omega_d,
        omega_n_rad_s: m.omega_n,
        damping_ratio: m.damping_ratio,
        log_decrement: m.log_decrement,
        whirl: m.whirl,
        forward_share: m.forward_share,
        rotor_share: m.rotor_share.clone(),
        dominant_rotor: model.rotors[m.dominant_rotor].name.clone(),
        shape: shapes.then(|| node_shapes(model, m)),
    }
}

fn cmd_modes(source: &Source, rpms: &[f64], count: usize, json: bool, shapes: bool) -> Result<()> {
    for &r in rpms {
        if !r.is_finite() || r < 0.0 {
            bail!(
                "--rpm: {r} is not a speed; give speeds in rpm, 0 or more, e.g. --rpm 0,1000,4000"
            );
        }
    }
    if count == 0 {
        bail!("--count: 0 modes asked for; give 1 or more");
    }
    let model = source.load()?;
    let system = System::assemble(&model, AssemblyOptions::LINEAR)?;
    let mut report = ModesReport {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: model.name.clone(),
        rotors: model.rotors.iter().map(|r| r.name.clone()).collect(),
        speeds: Vec::new(),
    };
    for &rpm in rpms {
        let speeds = model.rotor_speeds(rpm_to_rad_s(rpm));
        let ms = modes(&model, &system, &speeds, Some(count))?;
        report.speeds.push(SpeedModes {
            reference_rpm: rpm,
            rotor_rpm: speeds.iter().map(|&w| rad_s_to_rpm(w)).collect(),
            modes: ms
                .iter()
                .enumerate()
                .map(|(i, m)| mode_out(&model, i, m, shapes))
                .collect(),
        });
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("{} — {}", model.name, model.description);
    for s in &report.speeds {
        let spd: Vec<String> = report
            .rotors
            .iter()
            .zip(&s.rotor_rpm)
            .map(|(n, r)| format!("{n} {r:.0} rpm"))
            .collect();
        println!();
        println!("reference {:.0} rpm ({})", s.reference_rpm, spd.join(", "));
        println!(
            "  {:>3}  {:>10}  {:>10}  {:>9}  {:>8}  {:>5}  {:>7}  {:>6}",
            "#", "f (Hz)", "wd (rad/s)", "zeta", "log dec", "whirl", "fwd", "rotor"
        );
        for m in &s.modes {
            println!(
                "  {:>3}  {:>10.3}  {:>10.3}  {:>9.5}  {:>8.5}  {:>5}  {:>7.3}  {:>6}",
                m.index,
                m.freq_hz,
                m.omega_d_rad_s,
                m.damping_ratio,
                m.log_decrement,
                m.whirl_label(),
                m.forward_share,
                m.dominant_rotor
            );
        }
    }
    Ok(())
}

impl ModeOut {
    fn whirl_label(&self) -> &'static str {
        self.whirl.short()
    }
}

fn cmd_simulate(
    source: &Source,
    rpm: Option<f64>,
    run_up: Option<&str>,
    duration: Option<f64>,
    stride: Option<usize>,
    out: &std::path::Path,
) -> Result<()> {
    let ext = out
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "csv" && ext != "json" {
        bail!(
            "--out {}: unknown output format '{ext}'; use .csv or .json",
            out.display()
        );
    }
    let loaded = source.load_full()?;
    let model = &loaded.model;
    let duration = duration.unwrap_or(model.integrator.duration);
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration {duration}: give a simulated time in seconds, greater than 0");
    }
    let profile = match (rpm, run_up) {
        (_, Some(r)) => {
            let (from_rpm, to_rpm) = parse_run_up(r)?;
            SpeedProfile::RunUp {
                from_rpm,
                to_rpm,
                duration,
            }
        }
        (Some(r), None) => {
            if !(r.is_finite() && r >= 0.0) {
                bail!("--rpm {r}: give the reference speed in rpm, 0 or more");
            }
            SpeedProfile::Constant { rpm: r }
        }
        (None, None) => SpeedProfile::Constant { rpm: model.rpm },
    };
    if let Err(m) = model.check_time_step(profile.max_rpm()) {
        bail!(
            "{}: integrator.dt = {}: {m}",
            loaded.origin,
            model.integrator.dt
        );
    }
    if stride == Some(0) {
        bail!("--stride 0: record every n-th step with n of 1 or more");
    }
    let mut spec = RunSpec::constant(model, profile.max_rpm());
    spec.profile = profile;
    spec.duration = duration;
    if let Some(s) = stride {
        spec.stride = s;
    }
    let total = (duration / model.integrator.dt).round() as u64;
    let pb = progress_bar(total, "simulate");
    // Only runs that take more than about a second of wall time show a bar.
    if total < 250_000 {
        pb.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let started = std::time::Instant::now();
    let (record, error) = simulate(model, &spec, |s, _| pb.set_position(s));
    pb.finish_and_clear();
    let prov = Provenance {
        rotorscope_version: env!("CARGO_PKG_VERSION").into(),
        scenario: model.name.clone(),
        source: loaded.origin.clone(),
        overrides: loaded.overrides.clone(),
        command: std::env::args().collect::<Vec<_>>().join(" "),
        settings: vec![
            ("speed".into(), format!("{profile:?}")),
            ("dt_s".into(), model.integrator.dt.to_string()),
            ("duration_s".into(), duration.to_string()),
            ("stride".into(), spec.stride.to_string()),
            (
                "status".into(),
                match &error {
                    None => "complete".into(),
                    Some(e) => format!("stopped: {e}"),
                },
            ),
        ],
        scenario_text: loaded.text.clone(),
    };
    write_record(out, &record, &prov)?;
    let secs = started.elapsed().as_secs_f64();
    match error {
        None => {
            eprintln!(
                "wrote {} ({} samples, {} columns); {} steps in {secs:.2} s",
                out.display(),
                record.len(),
                record.columns.len(),
                total
            );
            Ok(())
        }
        Some(e) => bail!(
            "{e}\nthe {} samples recorded before it are in {}",
            record.len(),
            out.display()
        ),
    }
}

#[cfg(feature = "render")]
fn bench_render(frames: Option<u64>) -> Result<Option<serde_json::Value>> {
    match frames {
        Some(n) if n > 0 => Ok(Some(serde_json::to_value(render_cmd::bench_render(
            [1280, 720],
            n,
        )?)?)),
        _ => Ok(None),
    }
}

#[cfg(not(feature = "render"))]
fn bench_render(_frames: Option<u64>) -> Result<Option<serde_json::Value>> {
    Ok(None)
}

#[derive(Serialize)]
struct BenchReport {
    rotorscope_version: &'static str,
    machine: String,
    threads: usize,
    newmark: NewmarkBench,
    #[serde(skip_serializing_if = "Option::is_none")]
    sweep: Option<SweepBench>,
    #[serde(skip_serializing_if = "Option::is_none")]
    render: Option<serde_json::Value>,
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
    threads: usize,
    seconds: f64,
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

fn bench_sweep(model: &Model) -> Result<SweepBench> {
    use rotorscope::analysis::sweep::{SweepSpec, run_sweep};
    let speeds: Vec<f64> = (0..511).map(|i| 900.0 + 10.0 * i as f64).collect();
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    let (ri, n, _) = model.first_joint().context("paper-study has a joint")?;
    let spec = SweepSpec {
        speeds_rpm: speeds.clone(),
        settle_s: 0.4,
        first_settle_s: 3.0,
        record_s: 1.0,
        continuation: true,
        output: model.node(ri, n),
        fmax_hz: 500.0,
        threads,
    };
    let count = std::sync::atomic::AtomicUsize::new(0);
    let start = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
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
    let secs = start.elapsed().as_secs_f64();
    Ok(SweepBench {
        scenario: model.name.clone(),
        speeds: count.into_inner(),
        from_rpm: 900.0,
        to_rpm: 6000.0,
        step_rpm: 10.0,
        settle_s: 0.4,
        first_settle_s: 3.0,
        record_s: 1.0,
        threads,
        seconds: secs,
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
    let cores = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!("{cpu}, {cores} cores")
}

fn cmd_bench(json: bool, seconds: f64, sweep: bool, render: Option<u64>) -> Result<()> {
    if !(seconds.is_finite() && seconds > 0.0) {
        bail!("--seconds {seconds}: give a positive time");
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
    let start = std::time::Instant::now();
    let mut steps = 0u64;
    let mut iters = 0u64;
    let mut windows = Vec::new();
    while start.elapsed().as_secs_f64() < seconds {
        let w = std::time::Instant::now();
        for _ in 0..2000 {
            integ.step()?;
            iters += integ.last_iterations() as u64;
        }
        windows.push(w.elapsed().as_secs_f64() / 2000.0);
        steps += 2000;
    }
    let secs = start.elapsed().as_secs_f64();
    windows.sort_by(f64::total_cmp);
    let median = windows[windows.len() / 2];
    let sps = 1.0 / median;
    let sweep = if sweep {
        Some(bench_sweep(&model)?)
    } else {
        None
    };
    let render = bench_render(render)?;
    let report = BenchReport {
        render,
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        machine: machine(),
        threads: 1,
        sweep,
        newmark: NewmarkBench {
            scenario: model.name.clone(),
            hp_rpm: rpm,
            dt_s: model.integrator.dt,
            dof: model.n_dof(),
            condensed_dof: integ.n_condensed(),
            steps,
            seconds: secs,
            steps_per_second: sps,
            microseconds_per_step: 1e6 * median,
            best_microseconds_per_step: 1e6 * windows[0],
            worst_microseconds_per_step: 1e6 * windows[windows.len() - 1],
            real_time_factor: sps * model.integrator.dt,
            mean_newton_iterations: iters as f64 / steps as f64,
        },
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let n = &report.newmark;
        println!("machine: {}", report.machine);
        println!(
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
        if let Some(s) = &report.sweep {
            println!(
                "sweep ({}, {} speeds {}-{} rpm, settle {} s, record {} s, {} threads): {:.1} s, \
                 {:.3} s per speed per thread, peak memory {:.0} MiB",
                s.scenario,
                s.speeds,
                s.from_rpm,
                s.to_rpm,
                s.settle_s,
                s.record_s,
                s.threads,
                s.seconds,
                s.seconds_per_speed_per_thread,
                s.peak_rss_mib
            );
        }
        if let Some(r) = &report.render {
            println!(
                "render ({}, {}x{}, {} frames): {:.1} frames/s render + readback, {:.1} frames/s \
                 with PNG encode and write (end to end, simulation included)",
                r["adapter"].as_str().unwrap_or("?"),
                r["width"],
                r["height"],
                r["frames"],
                r["render_readback_fps"].as_f64().unwrap_or(0.0),
                r["export_png_fps"].as_f64().unwrap_or(0.0)
            );
        }
    }
    Ok(())
}

mod analyses;
#[cfg(feature = "render")]
mod render_cmd;
#[cfg(feature = "gui")]
mod view_cmd;
use analyses::{SweepArgs, cmd_campbell, cmd_compare, cmd_plot, cmd_runup, cmd_sweep};
