//! The command line: the clap tree ([`Cli`]), where a model comes from ([`Source`]), the
//! parsers every command shares (sizes, speed ramps, `ROTOR:NODE`, the time-step check), and
//! one file per subcommand. Each subcommand turns its flags into the library's specs, runs
//! the analysis, hands the result to [`rotorscope::report`] and prints what it wrote.
//! `anyhow` lives here and nowhere else.

mod bench;
mod bench_against;
mod campbell;
mod compare;
mod gpu_env;
pub mod interrupt;
mod modes;
mod plot;
mod presets;
#[cfg(feature = "render")]
mod render;
mod runup;
mod simulate;
mod study;
mod sweep;
mod unbalance;
#[cfg(feature = "gui")]
mod view;

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

use rotorscope::model::{GlobalNode, Model, presets as model_presets, show};
use rotorscope::report::Provenance;
use rotorscope::solver::newmark::SpeedProfile;

/// The `rotorscope` command.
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
pub struct Cli {
    /// Without a command: the viewer where there is a display, else this help.
    #[command(subcommand)]
    command: Option<Command>,
}

impl Cli {
    /// Sets up the process environment the command needs before any thread starts: for the
    /// commands that open a GPU adapter, Mesa's device-select layer is turned off where it
    /// would print spurious errors and llvmpipe gets one rasteriser thread more than the
    /// cores ([`gpu_env`]; this may re-execute the program).
    pub fn prepare_environment(&self) {
        let gpu = match &self.command {
            None => true,
            #[cfg(feature = "render")]
            Some(Command::Render(_)) => true,
            #[cfg(feature = "gui")]
            Some(Command::View(_)) => true,
            Some(Command::Bench(a)) => a.renders(),
            Some(_) => false,
        };
        if gpu {
            gpu_env::prepare_software_driver();
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// List the embedded presets.
    Presets,
    /// Damped natural frequencies, damping, whirl and mode location at given speeds.
    #[command(allow_negative_numbers = true)]
    Modes(modes::ModesArgs),
    /// Integrate the nonlinear system in time and record histories (CSV or JSON).
    #[command(allow_negative_numbers = true)]
    Simulate(simulate::SimulateArgs),
    /// Amplitude–frequency sweep over reference speeds: curve, cascade, joint stiffness, peaks.
    #[command(allow_negative_numbers = true)]
    Sweep(sweep::SweepArgs),
    /// Run-up: both spools accelerate linearly; amplitude, 1x and spectra against speed.
    #[command(allow_negative_numbers = true)]
    Runup(runup::RunupArgs),
    /// Campbell diagram and critical speeds.
    #[command(allow_negative_numbers = true)]
    Campbell(campbell::CampbellArgs),
    /// Linear unbalance response in the frequency domain: Bode, polar, deflected shapes, peaks
    /// with amplification factors and API separation margins.
    #[command(allow_negative_numbers = true)]
    Unbalance(unbalance::UnbalanceArgs),
    /// Draw the figures of a `simulate` CSV: orbits, time histories, spectra, joint stiffness.
    #[command(allow_negative_numbers = true)]
    Plot(plot::PlotArgs),
    /// Overlay the amplitude–frequency curves of several `sweep` folders in one figure.
    #[command(allow_negative_numbers = true)]
    Compare(compare::CompareArgs),
    /// Render an orbit animation headless: a PNG sequence (and a GIF) of the 3D rotor, orbit
    /// panels and live spectrum, on a GPU or Mesa's software rasteriser.
    #[cfg(feature = "render")]
    #[command(allow_negative_numbers = true)]
    Render(Box<render::RenderArgs>),
    /// Open the interactive viewer: watch the rotor cross its critical speeds live, change
    /// speeds and physics, teach with labels and explanations.
    #[cfg(feature = "gui")]
    #[command(allow_negative_numbers = true)]
    View(Box<view::ViewArgs>),
    /// Parameter study: run an analysis over a grid or samples of scenario values, here or
    /// as a Slurm job array; one table and figures of the collected quantities.
    Study(Box<study::StudyArgs>),
    /// Measure speed: nonlinear Newmark steps per second on paper-study at 3000 rpm.
    #[command(allow_negative_numbers = true)]
    Bench(bench::BenchArgs),
}

/// Prints a line on standard output; when the reader has gone (`rotorscope … | head`),
/// the command ends quietly instead of panicking.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?;
    }};
}
pub(crate) use outln;

/// Prints the error `e` with its causes, each once (a cause already quoted by the message
/// above it is not repeated), and returns the exit status: [`interrupt::EXIT_INTERRUPTED`]
/// for an interrupted run, 141 (128 + SIGPIPE) when standard output was closed, else 1.
pub fn report_error(e: &anyhow::Error) -> i32 {
    if e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    }) {
        return 141;
    }
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg.push_str(": ");
            msg.push_str(&c);
        }
    }
    eprintln!("error: {msg}");
    if e.chain().any(|c| c.is::<interrupt::Interrupted>()) {
        interrupt::EXIT_INTERRUPTED
    } else {
        1
    }
}

/// Runs the command `cli` asks for.
pub fn run(cli: Cli) -> Result<()> {
    let Some(command) = cli.command else {
        return no_command();
    };
    match command {
        Command::Presets => presets::run(),
        Command::Modes(a) => modes::run(&a),
        Command::Simulate(a) => simulate::run(&a),
        Command::Sweep(a) => sweep::run(&a),
        Command::Runup(a) => runup::run(&a),
        Command::Campbell(a) => campbell::run(&a),
        Command::Unbalance(a) => unbalance::run(&a),
        Command::Plot(a) => plot::run(&a),
        Command::Compare(a) => compare::run(&a),
        #[cfg(feature = "render")]
        Command::Render(a) => render::run(&a),
        #[cfg(feature = "gui")]
        Command::View(a) => view::run(&a),
        Command::Study(a) => study::run(&a),
        Command::Bench(a) => bench::run(&a),
    }
}

/// Plain `rotorscope`: the viewer on a machine with a display, else the help.
fn no_command() -> Result<()> {
    let display = ["DISPLAY", "WAYLAND_DISPLAY"]
        .iter()
        .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()));
    #[cfg(feature = "gui")]
    if display {
        return view::run(&view::ViewArgs {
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

/// Where the model comes from.
#[derive(Args, Clone, Default)]
pub struct Source {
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
pub struct Loaded {
    /// The model.
    pub model: Model,
    /// The file or preset it was read from.
    pub origin: String,
    /// The scenario file's text.
    pub text: String,
    /// The preset's and the command line's `--set` overrides.
    pub overrides: Vec<String>,
}

impl Source {
    /// The model alone.
    pub fn load(&self) -> Result<Model> {
        Ok(self.load_full()?.model)
    }

    /// The model and where it came from.
    pub fn load_full(&self) -> Result<Loaded> {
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
            let name = self.preset.as_deref().unwrap_or(model_presets::DEFAULT);
            let model = model_presets::load(name, &self.set)?;
            let p = model_presets::find(name).context("preset vanished")?;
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

impl Loaded {
    /// What the files written from this model say about where they came from; `settings`
    /// are the run's own.
    pub fn provenance(&self, settings: Vec<(String, String)>) -> Provenance {
        Provenance {
            rotorscope_version: env!("CARGO_PKG_VERSION").into(),
            scenario: self.model.name.clone(),
            source: self.origin.clone(),
            overrides: self.overrides.clone(),
            command: std::env::args().collect::<Vec<_>>().join(" "),
            settings,
            scenario_text: self.text.clone(),
        }
    }

    /// Refuses a time step too coarse for `max_rpm` (the highest reference speed, rpm, set
    /// by the flag `flag`), naming the flag, the file and the value.
    pub fn check_time_step(&self, max_rpm: f64, flag: &str) -> Result<()> {
        if let Err(m) = self.model.check_time_step(max_rpm) {
            bail!(
                "{flag} {}: {}: integrator.dt = {}: {m}",
                show(max_rpm),
                self.origin,
                self.model.integrator.dt
            );
        }
        Ok(())
    }

    /// Refuses reference speeds `lo..=hi` (rpm, set by `flags`) outside a bearing's speed
    /// table, naming the flags, the file, the bearing and its range.
    pub fn check_speed_tables(&self, lo: f64, hi: f64, flags: &str) -> Result<()> {
        if let Err(m) = self.model.check_speed_tables(lo.min(hi), lo.max(hi)) {
            bail!(
                "{flags} {}–{} rpm: {}: {m}",
                show(lo.min(hi)),
                show(lo.max(hi)),
                self.origin
            );
        }
        Ok(())
    }

    /// The speed profile of `--rpm` / `--run-up` (as [`speed_profile`]), refused when the time
    /// step cannot resolve its highest speed, naming the flag that set it.
    pub fn checked_profile(
        &self,
        rpm: Option<f64>,
        run_up: Option<&str>,
        with_seconds: bool,
        duration: f64,
    ) -> Result<SpeedProfile> {
        let profile = speed_profile(rpm, run_up, with_seconds, duration, &self.model)?;
        let flag = if run_up.is_some() {
            "--run-up"
        } else {
            "--rpm"
        };
        self.check_time_step(profile.max_rpm(), flag)?;
        let lo = match profile {
            SpeedProfile::RunUp {
                from_rpm, to_rpm, ..
            }
            | SpeedProfile::Ramp {
                from_rpm, to_rpm, ..
            } => from_rpm.min(to_rpm),
            _ => profile.max_rpm(),
        };
        self.check_speed_tables(lo, profile.max_rpm(), flag)?;
        Ok(profile)
    }
}

/// Parses `ROTOR:NODE` for `flag` (e.g. `--node`) against `model`.
pub fn parse_node(model: &Model, flag: &str, s: &str) -> Result<GlobalNode> {
    model
        .parse_node(s)
        .map_err(|e| anyhow::anyhow!("{flag} {e}"))
}

/// The node given with `--node`, else the bolted joint's first node, else the first disk's.
pub fn output_node(model: &Model, node: Option<&str>) -> Result<GlobalNode> {
    Ok(match node {
        Some(s) => parse_node(model, "--node", s)?,
        None => match model.first_joint() {
            Some((ri, n, _)) => model.node(ri, n),
            None => *model
                .recorded_nodes()
                .first()
                .context("the model has no joint and no disk to take as output; give --node")?,
        },
    })
}

/// Parses a reference speed `--rpm` (0 or more), or takes the scenario's.
pub fn reference_rpm(rpm: Option<f64>, model: &Model) -> Result<f64> {
    match rpm {
        Some(r) if !(r.is_finite() && r >= 0.0) => {
            bail!("--rpm {r}: give the reference speed in rpm, 0 or more")
        }
        Some(r) => Ok(r),
        None => Ok(model.rpm),
    }
}

/// Parses a speed ramp `FROM:TO` (rpm) or, with `with_seconds`, `FROM:TO:SECONDS`, for
/// `--run-up`; the duration is `None` without seconds.
pub fn parse_ramp(s: &str, with_seconds: bool) -> Result<(f64, f64, Option<f64>)> {
    let form = if with_seconds {
        "FROM:TO:SECONDS (rpm, rpm, simulated s), e.g. 1200:2200:10"
    } else {
        "FROM:TO in rpm, e.g. --run-up 900:3000"
    };
    let parts: Vec<&str> = s.split(':').collect();
    if parts.len() != if with_seconds { 3 } else { 2 } {
        bail!("--run-up {s}: write {form}");
    }
    let mut v = [0.0f64; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p
            .trim()
            .parse()
            .with_context(|| format!("--run-up {s}: '{}' is not a number", p.trim()))?;
        if !v[i].is_finite() || v[i] < 0.0 {
            bail!("--run-up {s}: '{}' must be 0 or more", p.trim());
        }
    }
    if with_seconds && v[2] <= 0.0 {
        bail!("--run-up {s}: the ramp needs a duration above 0 s");
    }
    Ok((v[0], v[1], with_seconds.then_some(v[2])))
}

/// The speed profile of `--rpm X` or `--run-up FROM:TO[:SECONDS]` (the duration from the
/// ramp's seconds or `duration`, s); the scenario's speed when neither is given.
pub fn speed_profile(
    rpm: Option<f64>,
    run_up: Option<&str>,
    with_seconds: bool,
    duration: f64,
    model: &Model,
) -> Result<SpeedProfile> {
    Ok(match run_up {
        Some(r) => {
            let (from_rpm, to_rpm, secs) = parse_ramp(r, with_seconds)?;
            SpeedProfile::RunUp {
                from_rpm,
                to_rpm,
                duration: secs.unwrap_or(duration),
            }
        }
        None => SpeedProfile::Constant {
            rpm: reference_rpm(rpm, model)?,
        },
    })
}

/// Parses `WIDTHxHEIGHT` (px, 16 to 8192 each).
#[cfg(feature = "render")]
pub fn parse_size(s: &str) -> Result<[u32; 2]> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size {s}: write WIDTHxHEIGHT in pixels, e.g. 1280x720"))?;
    let p = |v: &str| -> Result<u32> {
        let n: u32 = v
            .trim()
            .parse()
            .with_context(|| format!("--size {s}: '{v}' is not a whole number of pixels"))?;
        if !(16..=8192).contains(&n) {
            bail!("--size {s}: {n} px is outside 16 to 8192");
        }
        Ok(n)
    };
    Ok([p(w)?, p(h)?])
}

/// The worker threads for `--threads` (default: every core).
pub fn threads(n: Option<usize>) -> usize {
    n.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    })
}

/// A progress bar of `total` steps labelled `label`.
pub fn progress_bar(total: u64, label: &str) -> indicatif::ProgressBar {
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
