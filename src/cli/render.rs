//! `rotorscope render`: the headless export of an orbit animation to a PNG sequence and an
//! animated GIF; and the flags of what the picture shows, shared with `view`.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use rotorscope::analysis::accuracy;
use rotorscope::analysis::modes::modes;
use rotorscope::export::{ExportError, ExportSpec, MAX_STEPS_PER_FRAME, Progress, export};
use rotorscope::model::{Model, show};
use rotorscope::report::remove_stale_frames;
use rotorscope::rpm_to_rad_s;
use rotorscope::scene::SceneOptions;
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::solver::newmark::SpeedProfile;

use super::interrupt::{self, Interrupted};
use super::outln;
use super::simulate::check_lines;
use super::{Loaded, Source, parse_node, parse_size, progress_bar};

/// Longest settling run before the first frame, simulated s.
const MAX_SETTLE_S: f64 = 600.0;

/// Options of `render`.
#[derive(Args, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    pub source: Source,
    /// Constant reference (HP) speed, rpm (default: the scenario's).
    #[arg(long, conflicts_with = "run_up")]
    pub rpm: Option<f64>,
    /// Linear run-up FROM:TO:SECONDS (rpm, rpm, simulated seconds).
    #[arg(long, value_name = "FROM:TO:SECONDS")]
    pub run_up: Option<String>,
    /// Animate mode N (1 = lowest, as `modes` numbers them at the speed) alone at its
    /// natural frequency instead of the simulation, its shape also drawn as a ghost: the
    /// shape that resonates (teaching)
    #[arg(long, value_name = "N", conflicts_with_all = ["run_up", "check_dt"])]
    pub mode: Option<usize>,
    /// Frames to write (default: 120 at constant speed; 12 s of video for a run-up).
    #[arg(long)]
    pub frames: Option<u64>,
    /// Video frame rate, frames/s.
    #[arg(long, default_value_t = 30.0)]
    pub fps: f64,
    /// Image size WIDTHxHEIGHT, px.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Output folder for frame_00001.png, ...
    #[arg(long, default_value = "frames")]
    pub out: PathBuf,
    /// Also write an animated GIF (half the frame size).
    #[arg(long)]
    pub gif: Option<PathBuf>,
    /// Also write an MP4 (H.264) at the full size and frame rate, what slides take (even
    /// width and height)
    #[arg(long)]
    pub mp4: Option<PathBuf>,
    /// Write no PNG sequence (with --gif or --mp4: only those).
    #[arg(long)]
    pub no_png: bool,
    /// Slow-motion factor, video time over simulated time (default: a revolution of the
    /// faster spool takes 1.6 s of video; for a run-up, the ramp fills the frames).
    #[arg(long)]
    pub slow_motion: Option<f64>,
    /// Simulated seconds run before the first frame (default 3 s at constant speed: the
    /// start-up transient dies out and the spectrum's window fills; 0 for a run-up).
    #[arg(long)]
    pub settle: Option<f64>,
    #[command(flatten)]
    pub scene: SceneArgs,
    /// Name the parts in the 3D view (teaching labels).
    #[arg(long)]
    pub labels: bool,
    /// Before the export, estimate the time-step error of the simulation it shows (the same
    /// run, checked at dt/2 and 2·dt over the exported span, at least its last 0.5 s); printed
    /// and shown in the overlay.
    #[arg(long)]
    pub check_dt: bool,
}

/// What the picture shows; shared by `render` and `view`.
#[derive(Args, Clone)]
pub struct SceneArgs {
    /// Orbit panel node ROTOR:NODE, repeatable (default: first disk, bolted joint, last disk).
    #[arg(long = "orbit", value_name = "ROTOR:NODE")]
    pub orbits: Vec<String>,
    /// Node whose spectrum is shown, ROTOR:NODE (default: the bolted joint's).
    #[arg(long, value_name = "ROTOR:NODE")]
    pub spectrum_node: Option<String>,
    /// Full spectrum of x + j·y (forward and backward whirl) instead of the spectrum of x.
    #[arg(long)]
    pub full_spectrum: bool,
    /// Show a waterfall of past spectra (newest at the bottom) instead of the spectrum line.
    #[arg(long)]
    pub waterfall: bool,
    /// Spectrum window, simulated seconds.
    #[arg(long, default_value_t = 1.0)]
    pub window: f64,
    /// Deflection exaggeration (default: chosen from the motion).
    #[arg(long)]
    pub exaggeration: Option<f64>,
    /// Hide the Campbell panel (modes against speed, the 1x lines, the critical speeds and the
    /// current speed, beside the 3D view) and the crossing banner
    #[arg(long)]
    pub no_campbell: bool,
    /// Draw the 2x and ball-pass lines and their crossings in the Campbell panel too
    #[arg(long)]
    pub campbell_all: bool,
}

impl Default for SceneArgs {
    fn default() -> Self {
        Self {
            orbits: Vec::new(),
            spectrum_node: None,
            full_spectrum: false,
            waterfall: false,
            window: 1.0,
            exaggeration: None,
            no_campbell: false,
            campbell_all: false,
        }
    }
}

/// The scene options the flags ask for.
pub fn scene_options(args: &SceneArgs, model: &Model, max_rpm: f64) -> Result<SceneOptions> {
    let mut o = SceneOptions::defaults(model, max_rpm);
    if !args.orbits.is_empty() {
        o.orbit_nodes = args
            .orbits
            .iter()
            .map(|s| parse_node(model, "--orbit", s))
            .collect::<Result<_>>()?;
        if o.orbit_nodes.len() > 6 {
            bail!(
                "--orbit: at most 6 orbit panels, {} given",
                o.orbit_nodes.len()
            );
        }
    }
    if let Some(s) = &args.spectrum_node {
        o.spectrum_node = parse_node(model, "--spectrum-node", s)?;
    }
    o.full_spectrum = args.full_spectrum;
    o.waterfall = args.waterfall;
    if !(args.window > 0.0 && args.window <= 20.0) {
        bail!("--window {}: give 0 to 20 simulated seconds", args.window);
    }
    o.spectrum_window = args.window;
    if let Some(e) = args.exaggeration {
        if !(e.is_finite() && e > 0.0) {
            bail!("--exaggeration {e}: must be a positive number");
        }
        o.exaggeration = Some(e);
    }
    o.campbell = !args.no_campbell;
    o.campbell_all_lines = args.campbell_all;
    Ok(o)
}

/// The export the flags ask for, every value checked and named when refused.
fn export_spec(args: &RenderArgs, loaded: &Loaded) -> Result<ExportSpec> {
    let model = &loaded.model;
    let size = parse_size(&args.size)?;
    if !(args.fps.is_finite() && args.fps > 0.0 && args.fps <= 240.0) {
        bail!("--fps {}: give 1 to 240 frames per second", args.fps);
    }
    let profile = loaded.checked_profile(args.rpm, args.run_up.as_deref(), true, 0.0)?;
    let ramp = matches!(profile, SpeedProfile::RunUp { .. });
    let frames = args.frames.unwrap_or(if ramp {
        (12.0 * args.fps).round() as u64
    } else {
        120
    });
    if frames == 0 {
        bail!("--frames 0: write at least one frame");
    }
    let sim_time_per_frame = match (args.slow_motion, &profile) {
        (Some(s), _) => {
            if !(s.is_finite() && s > 0.0) {
                bail!("--slow-motion {s}: must be a positive number");
            }
            1.0 / (args.fps * s)
        }
        (None, SpeedProfile::RunUp { duration, .. }) => duration / frames as f64,
        (None, _) => {
            let f_fast = model
                .rotors
                .iter()
                .map(|r| (r.speed_ratio * profile.max_rpm() / 60.0).abs())
                .fold(0.0, f64::max);
            if f_fast > 0.0 {
                1.0 / (1.6 * f_fast * args.fps)
            } else {
                0.02
            }
        }
    };
    let dt = model.integrator.dt;
    let steps_per_frame = (sim_time_per_frame / dt).round();
    if steps_per_frame > MAX_STEPS_PER_FRAME as f64 {
        bail!(
            "{}: {sim_time_per_frame:.3e} simulated s per frame is {steps_per_frame:.3e} time \
             steps; at most {MAX_STEPS_PER_FRAME} (more slow motion, or a higher --fps)",
            if args.slow_motion.is_some() {
                "--slow-motion"
            } else if ramp {
                "--run-up"
            } else {
                "--rpm (the default slow motion follows the speed; give --slow-motion)"
            }
        );
    }
    let settle = args.settle.unwrap_or(if ramp { 0.0 } else { 3.0 });
    if !(settle.is_finite() && settle >= 0.0) {
        bail!("--settle {settle}: give simulated seconds, 0 or more");
    }
    if settle > MAX_SETTLE_S {
        bail!(
            "--settle {settle}: {:.3e} time steps before the first frame; at most {MAX_SETTLE_S} s",
            settle / dt
        );
    }
    if args.no_png && args.gif.is_none() && args.mp4.is_none() {
        bail!("--no-png without --gif or --mp4 would write nothing");
    }
    if let Some(m) = &args.mp4 {
        if !m.extension().is_some_and(|e| e.eq_ignore_ascii_case("mp4")) {
            bail!(
                "--mp4 {}: the file is an MP4 video; give a name ending in .mp4",
                m.display()
            );
        }
        if !size[0].is_multiple_of(2) || !size[1].is_multiple_of(2) {
            bail!(
                "--mp4 with --size {}x{}: H.264 needs an even width and height",
                size[0],
                size[1]
            );
        }
    }
    if let Some(g) = &args.gif
        && !g.extension().is_some_and(|e| e.eq_ignore_ascii_case("gif"))
    {
        bail!(
            "--gif {}: the file is an animated GIF; give a name ending in .gif",
            g.display()
        );
    }
    let mut scene = scene_options(&args.scene, model, profile.max_rpm())?;
    // A run-up shows its story: the Bode strip of each spool's 1x amplitude against speed.
    if let SpeedProfile::RunUp {
        from_rpm, to_rpm, ..
    } = profile
    {
        scene.bode = Some([from_rpm.min(to_rpm), from_rpm.max(to_rpm)]);
    }
    let spec = ExportSpec {
        profile,
        frames,
        fps: args.fps,
        sim_time_per_frame,
        settle,
        size,
        out_dir: (!args.no_png).then(|| args.out.clone()),
        gif: args.gif.clone(),
        mp4: args.mp4.clone(),
        scene,
        labels: args.labels,
        info: vec![loaded.origin.clone()],
        cancel: Some(interrupt::flag()),
        mode: match args.mode {
            Some(n) => Some((mode_to_show(model, n, profile.max_rpm())?, MODE_AMPLITUDE_M)),
            None => None,
        },
    };
    Ok(spec)
}

/// Largest translation of a mode animated alone (`--mode`), m.
const MODE_AMPLITUDE_M: f64 = 10e-6;

/// Mode `n` (1-based, by frequency as `modes` lists them) of `model` at `rpm`, as a ghost.
fn mode_to_show(model: &Model, n: usize, rpm: f64) -> Result<rotorscope::scene::ModeGhost> {
    const MOST: usize = 40;
    if n == 0 || n > MOST {
        bail!("--mode {n}: give a mode number from 1 to {MOST} (1 is the lowest)");
    }
    let sys = System::assemble(model, AssemblyOptions::LINEAR)?;
    let speeds = model.rotor_speeds(rpm_to_rad_s(rpm));
    let ms = modes(model, &sys, &speeds, Some(n))?;
    let Some(m) = ms.get(n - 1) else {
        bail!(
            "--mode {n}: {} has {} modes at {} rpm",
            model.name,
            ms.len(),
            show(rpm)
        );
    };
    Ok(rotorscope::scene::mode_ghost(model, m, n))
}

/// Shortest stretch of an export's simulation whose time-step error is compared, s.
const MIN_CHECK_WINDOW_S: f64 = 0.5;

/// Checks the time step of the simulation an export shows (its settling and its frames, the
/// frames' span compared) and adds the result to the overlay.
fn check_export(model: &Model, spec: &mut ExportSpec) -> Result<()> {
    let shown = spec.frames as f64 * spec.sim_time_per_frame;
    let mut run = rotorscope::analysis::transient::RunSpec::constant(model, spec.profile.max_rpm());
    run.profile = spec.profile;
    run.duration = spec.settle + shown;
    run.stride = 1;
    eprintln!(
        "checking the time step of the {} simulated s the export shows…",
        show(run.duration)
    );
    // Short exports show a few milliseconds: the comparison takes at least the last half
    // second (many revolutions), where the largest differences are not one sample's luck.
    let window = shown.max(MIN_CHECK_WINDOW_S).min(run.duration);
    let report = accuracy::check_run(model, &run, window, interrupt::flag());
    if interrupt::requested() {
        return Err(Interrupted("no frame was written".into()).into());
    }
    if let Ok(r) = &report {
        spec.info.push(r.overlay_line());
    }
    if let Some((_, lines)) = check_lines(Some(&report)) {
        for l in lines {
            eprintln!("{l}");
        }
    }
    Ok(())
}

/// The `render` command.
pub fn run(args: &RenderArgs) -> Result<()> {
    let loaded = args.source.load_full()?;
    let model = &loaded.model;
    let mut spec = export_spec(args, &loaded)?;
    let (frames, size) = (spec.frames, spec.size);
    interrupt::stoppable();
    if args.check_dt {
        check_export(model, &mut spec)?;
    }
    if !args.no_png {
        let stale = remove_stale_frames(&args.out, frames)?;
        if stale > 0 {
            eprintln!(
                "removed {stale} frames of an earlier export from {} (beyond frame_{frames:05}.png)",
                args.out.display()
            );
        }
    }
    let pb = progress_bar(frames, "render");
    let report = export(
        model,
        &spec,
        &mut |p| match p {
            Progress::Settling(done, total) => {
                pb.set_message(format!("settling {done}/{total} frames"));
            }
            Progress::Written(n) => {
                pb.set_message("render");
                pb.set_position(n);
            }
        },
        &mut |a| eprintln!("adapter: {a}"),
    );
    pb.finish_and_clear();
    let report = report.map_err(|e| match &e {
        ExportError::Solver { .. } => anyhow::Error::new(e).context(format!(
            "render stopped; the frames written are kept in {}",
            args.out.display()
        )),
        _ => anyhow::Error::new(e),
    })?;
    let mut wrote = Vec::new();
    if !args.no_png {
        wrote.push(format!(
            "{} frames {}x{} in {}/frame_00001.png ...",
            report.frames,
            size[0],
            size[1],
            args.out.display()
        ));
    }
    if let Some(g) = &args.gif {
        wrote.push(format!("GIF {}", g.display()));
    }
    if let Some(m) = &args.mp4 {
        wrote.push(format!("MP4 {}", m.display()));
    }
    if let Some(p) = rotorscope::export::frame_log_path(&spec) {
        wrote.push(format!("the per-frame log {}", p.display()));
    }
    outln!("wrote {}", wrote.join(", "));
    outln!(
        "{} steps/frame, {}; {:.2} s in all: settling {:.2} s, first frame {:.2} s, then {:.1} \
         frames/s",
        report.steps_per_frame,
        rotorscope::export::slow_motion_text(report.slow_motion),
        report.seconds + report.settle_seconds,
        report.settle_seconds,
        report.first_frame_seconds,
        report.fps
    );
    outln!("{}", report.profile.summary());
    let b = report.backdrop;
    outln!(
        "still panels (frames, grids, axes, the Campbell panel): drawn {} time{}, copied into {} \
         more frame{}, {} frame{} drawn whole",
        b.drawn,
        plural(b.drawn),
        b.reused,
        plural(b.reused),
        b.whole,
        plural(b.whole)
    );
    match report.crossed_rpm.as_deref() {
        Some([]) => outln!(
            "note: this run-up crosses no critical speed of the linear model (see `rotorscope \
             campbell`)"
        ),
        Some(r) => outln!(
            "the run-up crosses {} critical speed{}: {} rpm ({})",
            r.len(),
            plural(r.len() as u64),
            r.iter()
                .map(|x| format!("{x:.0}"))
                .collect::<Vec<_>>()
                .join(", "),
            loaded.model.reference_name()
        ),
        None => {}
    }
    if report.interrupted {
        return Err(Interrupted(format!(
            "{} of {frames} frames were written (whole) before the stop",
            report.frames
        ))
        .into());
    }
    Ok(())
}

/// "s" unless `n` is 1.
fn plural(n: u64) -> &'static str {
    if n == 1 { "" } else { "s" }
}
