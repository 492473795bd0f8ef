//! The headless export: runs the simulation, turns its stream into pictures and writes them
//! as a PNG sequence and an animated GIF.
//!
//! The simulation thread streams frames losslessly (it waits for the export, so an export is
//! deterministic); the main thread feeds them to the [`Scene`] ([`Scene::feed`]), renders and
//! reads back ([`Headless`]), two frames deep: frame k is read back and handed on after frame
//! k + 1 is submitted, so that the device draws while the next frame is built; PNG encoding
//! runs on writer threads in parallel (fast compression) and the GIF on its own thread. Every file is written by [`crate::report`]'s
//! atomic writer, so a failed run leaves whole frames only.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use crossbeam_channel::{Receiver, Sender, bounded};

use crate::model::Model;
use crate::render::{FramePixels, Headless, RenderError, RenderTimes, stage_list};
use crate::report::frames::FrameLog;
use crate::report::{AtomicFile, ReportError, write_png};
use crate::scene::{Drawing, Fed, ModeGhost, Scene, SceneError, SceneOptions};
use crate::sim::{Delivery, ModeFrames, Pace, SimConfig, SimError, spawn};
use crate::solver::newmark::{SolverError, SpeedProfile};

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// No device, or a frame could not be drawn.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// Bad scene options.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The simulation could not start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The simulation failed during the export.
    #[error("the simulation failed after {written} frames were written: {source}")]
    Solver {
        /// Frames written before the failure (they are kept).
        written: u64,
        /// The solver's error.
        source: SolverError,
    },
    /// A file could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A writer thread could not be started.
    #[error("cannot start the {what} thread: {source}")]
    Thread {
        /// Which writer.
        what: &'static str,
        /// Why.
        source: std::io::Error,
    },
    /// Bad request.
    #[error("{0}")]
    Invalid(String),
}

/// What to export.
#[derive(Debug, Clone)]
pub struct ExportSpec {
    /// Speed profile.
    pub profile: SpeedProfile,
    /// Frames to write.
    pub frames: u64,
    /// Video frame rate, frames/s (sets the GIF's delay).
    pub fps: f64,
    /// Simulated time per video frame, s (rounded to whole integration steps).
    pub sim_time_per_frame: f64,
    /// Simulated time run before the first written frame, s (lets the start-up transient
    /// die out and fills the spectrum's window).
    pub settle: f64,
    /// Image size, px.
    pub size: [u32; 2],
    /// Folder for `frame_00001.png`, ...; `None` writes no PNG.
    pub out_dir: Option<PathBuf>,
    /// Animated GIF to write, at half the frame size.
    pub gif: Option<PathBuf>,
    /// MP4 (H.264) to write, at the full frame size and frame rate.
    pub mp4: Option<PathBuf>,
    /// What the scene shows.
    pub scene: SceneOptions,
    /// Name the parts (teaching labels).
    pub labels: bool,
    /// Extra overlay lines (e.g. the preset name).
    pub info: Vec<String>,
    /// When set, the export stops after the frame in progress (Ctrl-C): the frames written
    /// stay, [`ExportReport::interrupted`] says so.
    pub cancel: Option<&'static AtomicBool>,
    /// Instead of the simulation, animate this mode alone at its natural frequency (the
    /// largest translation `amplitude_m`, m), the rotors turning at `profile`'s speed.
    pub mode: Option<(ModeGhost, f64)>,
}

/// Most integration steps in one frame (the trace of one frame is held in memory).
pub const MAX_STEPS_PER_FRAME: usize = 1_000_000;

/// How far an export has got, for a progress display.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Settling before the first frame: frames simulated of the settling frames.
    Settling(u64, u64),
    /// Frames written.
    Written(u64),
}

/// What an export did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportReport {
    /// Frames written.
    pub frames: u64,
    /// Adapter used.
    pub adapter: String,
    /// Integration steps per frame.
    pub steps_per_frame: usize,
    /// Slow-motion factor: video time over simulated time.
    pub slow_motion: f64,
    /// Wall time of the written frames (render, readback, encode, write), s.
    pub seconds: f64,
    /// Frames per second end to end after the first frame (which compiles the pipelines).
    pub fps: f64,
    /// Wall time of the first frame, s.
    pub first_frame_seconds: f64,
    /// Wall time of the settling run, s.
    pub settle_seconds: f64,
    /// Whether the export was stopped (Ctrl-C) before all frames were written.
    pub interrupted: bool,
    /// With a Campbell diagram and a run-up: the critical speeds (rpm) the run-up passes;
    /// `None` without either.
    pub crossed_rpm: Option<Vec<f64>>,
    /// Where a frame's time went.
    pub profile: FrameProfile,
    /// How often the panels' still parts were drawn into their backdrop, copied from it, or
    /// drawn with the frame whole (they had changed since the frame before).
    pub backdrop: crate::render::BackdropStats,
}

/// Where an export's frames spent their time: mean milliseconds per frame over the frames
/// after the first (which compiles the pipelines). The main thread's stages run one after
/// another, so they add up to at most the wall time per frame; the PNG writers run beside it.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FrameProfile {
    /// Frames the means are over.
    pub frames: u64,
    /// Waiting for the simulation thread's next frame (its integration steps), ms.
    pub simulate_ms: f64,
    /// Building the drawing from the scene: shafts, orbits, spectrum, panels, ms.
    pub scene_ms: f64,
    /// egui: the text's layout and tessellation, ms.
    pub ui_ms: f64,
    /// Vertex data and command recording, ms.
    pub encode_ms: f64,
    /// Waiting for the device to draw the frame (on a software adapter, the rasteriser): in
    /// the submission (lavapipe executes it before returning) and in the readback, where a
    /// GPU has drawn it while the next frame was built, ms.
    pub raster_ms: f64,
    /// Mapping the readback buffer, removing the row padding, ms.
    pub readback_ms: f64,
    /// Handing the frame to the writers (waiting while they are behind), and the frame log, ms.
    pub handoff_ms: f64,
    /// PNG encoding and writing of one frame on a writer thread (two run at once), ms; `None`
    /// when no PNG was written.
    pub png_ms: Option<f64>,
}

impl FrameProfile {
    /// The main thread's stages, in order, with their names (ms).
    pub fn stages(&self) -> [(&'static str, f64); 7] {
        [
            ("simulate", self.simulate_ms),
            ("scene", self.scene_ms),
            ("ui", self.ui_ms),
            ("encode", self.encode_ms),
            ("raster", self.raster_ms),
            ("readback", self.readback_ms),
            ("hand-off", self.handoff_ms),
        ]
    }

    /// One line for the console: "per frame (ms, mean of N): simulate 0.4, scene 1.2, …".
    pub fn summary(&self) -> String {
        let png = match self.png_ms {
            Some(ms) => format!("; PNG {ms:.2} on a writer thread (two run beside the rest)"),
            None => String::new(),
        };
        format!(
            "per frame (ms, mean of {} frames between the first and the last): {}{png}",
            self.frames,
            stage_list(&self.stages())
        )
    }
}

/// A frame for a PNG writer: where it goes and its RGBA bytes.
type Job = (PathBuf, Arc<FramePixels>);

/// The PNG writers: their job queue, their results, their threads, their busy time.
type Writers = (
    Sender<Job>,
    Receiver<Result<(), ExportError>>,
    Vec<std::thread::JoinHandle<()>>,
    // Nanoseconds spent encoding and writing, summed over the writers.
    Arc<AtomicU64>,
);

/// The GIF writer: its frame queue (`None` ends the file) and its thread.
type GifWriter = (
    Sender<Option<Arc<FramePixels>>>,
    std::thread::JoinHandle<Result<(), ExportError>>,
);

/// Starts `n` PNG writer threads for frames of `size` px; an export whose writers cannot
/// start fails.
fn writers(n: usize, size: [u32; 2]) -> Result<Writers, ExportError> {
    let (tx, rx) = bounded::<Job>(2 * n);
    let (etx, erx) = bounded::<Result<(), ExportError>>(1024);
    let busy = Arc::new(AtomicU64::new(0));
    let mut handles = Vec::new();
    for i in 0..n {
        let rx = rx.clone();
        let etx = etx.clone();
        let busy = busy.clone();
        let h = std::thread::Builder::new()
            .name(format!("rotorscope-png-{i}"))
            .spawn(move || {
                // The queue closing (the sender dropped) ends the writer.
                while let Ok((path, data)) = rx.recv() {
                    let t = Instant::now();
                    let r = write_png(&path, &data, size).map_err(ExportError::from);
                    let ns = u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    busy.fetch_add(ns, Ordering::Relaxed);
                    if etx.send(r).is_err() {
                        return;
                    }
                }
            })
            .map_err(|source| ExportError::Thread {
                what: "PNG writer",
                source,
            })?;
        handles.push(h);
    }
    Ok((tx, erx, handles, busy))
}

/// Starts the MP4 writer of `path`: frames of `size` px arrive on its queue and are encoded
/// at `fps` frames per second; `None` ends and commits the file.
fn mp4_writer(path: PathBuf, size: [u32; 2], fps: f64) -> Result<GifWriter, ExportError> {
    let (tx, rx) = bounded::<Option<Arc<FramePixels>>>(4);
    let mut stream = crate::report::mp4::Mp4Stream::create(&path, size, fps)?;
    let h = std::thread::Builder::new()
        .name("rotorscope-mp4".into())
        .spawn(move || -> Result<(), ExportError> {
            while let Ok(Some(data)) = rx.recv() {
                stream.push(&data)?;
            }
            Ok(stream.finish()?)
        })
        .map_err(|source| ExportError::Thread {
            what: "MP4 writer",
            source,
        })?;
    Ok((tx, h))
}

/// Starts the GIF writer of `path`: frames of `size` px arrive on its queue and are written at
/// half size, `fps` frames per second; `None` ends and commits the file.
fn gif_writer(path: PathBuf, size: [u32; 2], fps: f64) -> Result<GifWriter, ExportError> {
    let (tx, rx) = bounded::<Option<Arc<FramePixels>>>(4);
    let mut file = AtomicFile::create(&path)?;
    let h = std::thread::Builder::new()
        .name("rotorscope-gif".into())
        .spawn(move || {
            let img_err = |source| ReportError::Image {
                path: path.clone(),
                source,
            };
            {
                let mut enc = image::codecs::gif::GifEncoder::new_with_speed(file.writer(), 20);
                enc.set_repeat(image::codecs::gif::Repeat::Infinite)
                    .map_err(img_err)?;
                let delay = image::Delay::from_numer_denom_ms(1000, fps.round().max(1.0) as u32);
                let (gw, gh) = ((size[0] / 2).max(1), (size[1] / 2).max(1));
                while let Ok(Some(data)) = rx.recv() {
                    let Some(img) = image::RgbaImage::from_raw(size[0], size[1], data.to_vec())
                    else {
                        continue;
                    };
                    let small = image::imageops::resize(
                        &img,
                        gw,
                        gh,
                        image::imageops::FilterType::Triangle,
                    );
                    enc.encode_frame(image::Frame::from_parts(small, 0, 0, delay))
                        .map_err(img_err)?;
                }
            }
            file.writer().flush().map_err(|e| file.error(e))?;
            Ok(file.commit(false)?)
        })
        .map_err(|source| ExportError::Thread {
            what: "GIF writer",
            source,
        })?;
    Ok((tx, h))
}

/// The export's files: the PNG writers' queue and threads, and the GIF writer.
struct Outputs {
    out_dir: Option<PathBuf>,
    png: Option<Writers>,
    gif: Option<GifWriter>,
    mp4: Option<GifWriter>,
}

impl Outputs {
    /// Starts the writers `spec` asks for.
    fn start(spec: &ExportSpec) -> Result<Self, ExportError> {
        if let Some(dir) = &spec.out_dir {
            std::fs::create_dir_all(dir).map_err(|source| ReportError::Io {
                path: dir.clone(),
                source,
            })?;
        }
        let png = Some(writers(2, spec.size)?);
        let gif = match &spec.gif {
            Some(p) => Some(gif_writer(p.clone(), spec.size, spec.fps)?),
            None => None,
        };
        let mp4 = match &spec.mp4 {
            Some(p) => Some(mp4_writer(p.clone(), spec.size, spec.fps)?),
            None => None,
        };
        Ok(Self {
            out_dir: spec.out_dir.clone(),
            png,
            gif,
            mp4,
        })
    }

    /// Hands frame number `n` (from 1) to the writers. An error a writer reported so far
    /// stops the export; so does a writer that ended early (`Ok(false)`: its error is
    /// collected by [`Outputs::finish`]).
    fn write(&mut self, n: u64, data: Arc<FramePixels>) -> Result<bool, ExportError> {
        if let (Some(dir), Some((tx, ..))) = (&self.out_dir, &self.png) {
            let path = dir.join(format!("frame_{n:05}.png"));
            if tx.send((path, data.clone())).is_err() {
                return Ok(false);
            }
        }
        if let Some((tx, _)) = &self.mp4
            && tx.send(Some(data.clone())).is_err()
        {
            return Ok(false);
        }
        if let Some((tx, _)) = &self.gif
            && tx.send(Some(data)).is_err()
        {
            return Ok(false);
        }
        if let Some((_, errors, ..)) = &self.png {
            while let Ok(r) = errors.try_recv() {
                r?;
            }
        }
        Ok(true)
    }

    /// Lets the writers finish what was handed to them; the first error wins (`failure`'s,
    /// then the writers' in the order they report).
    fn finish(mut self, mut failure: Option<ExportError>) -> Result<(), ExportError> {
        if let Some((tx, errors, threads, _)) = self.png.take() {
            drop(tx);
            for h in threads {
                if h.join().is_err() && failure.is_none() {
                    failure = Some(ExportError::Invalid("a PNG writer thread panicked".into()));
                }
            }
            while let Ok(r) = errors.try_recv() {
                if let Err(e) = r
                    && failure.is_none()
                {
                    failure = Some(e);
                }
            }
        }
        for (what, w) in [("GIF", self.gif.take()), ("MP4", self.mp4.take())] {
            let Some((tx, h)) = w else { continue };
            // A writer that already ended has nothing to be told.
            let _ = tx.send(None);
            match h.join() {
                Ok(Err(e)) if failure.is_none() => failure = Some(e),
                Err(_) if failure.is_none() => {
                    failure = Some(ExportError::Invalid(format!(
                        "the {what} writer thread panicked"
                    )));
                }
                _ => {}
            }
        }
        failure.map_or(Ok(()), Err)
    }
}

/// Refuses a spec whose frame rate, simulated time per frame or settling time is not a
/// positive (settling: non-negative) finite number.
fn check(spec: &ExportSpec) -> Result<(), ExportError> {
    if !spec.fps.is_finite() || spec.fps <= 0.0 {
        return Err(ExportError::Invalid(format!(
            "fps {}: must be a positive number",
            spec.fps
        )));
    }
    if spec.sim_time_per_frame.is_nan()
        || spec.sim_time_per_frame <= 0.0
        || spec.sim_time_per_frame.is_infinite()
    {
        return Err(ExportError::Invalid(format!(
            "simulated time per frame {} s: must be > 0",
            spec.sim_time_per_frame
        )));
    }
    if !spec.settle.is_finite() || spec.settle < 0.0 {
        return Err(ExportError::Invalid(format!(
            "settle {} s: must be ≥ 0",
            spec.settle
        )));
    }
    Ok(())
}

/// The overlay's slow-motion line: `slow motion ×48` (whole numbers from 10), `×2.5`, or for a
/// video faster than the simulation `time-lapse ×4` (never `×0`).
pub fn slow_motion_text(k: f64) -> String {
    let n = |x: f64| {
        if x >= 10.0 {
            format!("{x:.0}")
        } else {
            format!("{}", (x * 10.0).round() / 10.0)
        }
    };
    if k >= 0.95 || k <= 0.0 {
        format!("slow motion ×{}", n(k))
    } else {
        format!(
            "time-lapse ×{} (video faster than the simulation)",
            n(1.0 / k)
        )
    }
}

/// Where an export's frames come from: the simulation thread, or one mode's motion (frames
/// `next` of `total`).
enum Source {
    Sim(crate::sim::SimHandle),
    Mode(ModeFrames, u64, u64),
}

impl Source {
    /// Feeds the next frame to `scene`.
    fn next(&mut self, scene: &mut Scene) -> Fed {
        match self {
            Source::Sim(sim) => scene.feed(sim, true),
            Source::Mode(m, next, total) => {
                if *next >= *total {
                    return Fed::Finished(*total);
                }
                let f = m.frame(*next);
                scene.push(&f);
                *next += 1;
                Fed::Frame(f.index)
            }
        }
    }
}

/// Where the per-frame log of `spec` goes: `frames.csv` in the PNG folder, else beside the
/// GIF or the MP4 (`NAME.frames.csv`).
pub fn frame_log_path(spec: &ExportSpec) -> Option<PathBuf> {
    match (&spec.out_dir, spec.gif.as_ref().or(spec.mp4.as_ref())) {
        (Some(d), _) => Some(d.join("frames.csv")),
        (None, Some(g)) => Some(g.with_extension("frames.csv")),
        (None, None) => None,
    }
}

/// Runs the simulation of `model` and writes `spec.frames` frames. `progress` is called
/// after each written frame with the count so far. The frames written before a failure stay.
pub fn export(
    model: &Model,
    spec: &ExportSpec,
    progress: &mut dyn FnMut(Progress),
    adapter: &mut dyn FnMut(&str),
) -> Result<ExportReport, ExportError> {
    check(spec)?;
    let dt = model.integrator.dt;
    let steps_f = (spec.sim_time_per_frame / dt).round();
    if steps_f > MAX_STEPS_PER_FRAME as f64 {
        return Err(ExportError::Invalid(format!(
            "{} s of simulated time per frame is {steps_f:.3e} time steps of {dt} s; at most \
             {MAX_STEPS_PER_FRAME} (less slow motion, or a higher frame rate)",
            spec.sim_time_per_frame
        )));
    }
    let steps = (steps_f as usize).max(1);
    let frame_time = steps as f64 * dt;
    let settle_frames = (spec.settle / frame_time).ceil() as u64;
    let mut scene = Scene::new(model, spec.scene.clone())?;
    let mut crossed = None;
    if spec.scene.campbell {
        let c = crate::analysis::campbell::campbell_up_to(model, spec.scene.max_rpm).map_err(|e| {
            ExportError::Invalid(format!(
                "the Campbell panel's diagram cannot be computed ({e}); --no-campbell leaves it \
                 out"
            ))
        })?;
        let ghosts = crate::analysis::campbell::crossing_modes(model, &c)
            .map(|ms| {
                ms.iter()
                    .zip(&c.crossings)
                    .map(|(m, x)| {
                        m.as_ref()
                            .map(|m| crate::scene::mode_ghost(model, m, x.branch))
                    })
                    .collect()
            })
            .unwrap_or_default();
        if let crate::solver::newmark::SpeedProfile::RunUp {
            from_rpm, to_rpm, ..
        } = spec.profile
        {
            let (lo, hi) = (from_rpm.min(to_rpm), from_rpm.max(to_rpm));
            crossed = Some(
                crate::scene::excited_crossings(&c)
                    .iter()
                    .map(|&i| c.crossings[i].rpm)
                    .filter(|r| *r >= lo && *r <= hi)
                    .collect(),
            );
        }
        scene.set_campbell(Some(c));
        scene.set_crossing_ghosts(ghosts);
    }
    let mut hl = Headless::new(spec.size)?;
    hl.renderer.style.labels = spec.labels;
    adapter(&hl.gpu.summary.to_string());
    let mut outputs = Outputs::start(spec)?;
    let log_path = frame_log_path(spec);
    let mut log = match &log_path {
        Some(p) => {
            let node = spec
                .scene
                .orbit_nodes
                .first()
                .map(|n| model.node_label(*n))
                .unwrap_or_default();
            Some(FrameLog::create(p, model, &node)?)
        }
        None => None,
    };
    let mut source = match &spec.mode {
        None => Source::Sim(spawn(
            model.clone(),
            SimConfig {
                profile: spec.profile,
                steps_per_frame: steps,
                frames: Some(settle_frames + spec.frames),
                capacity: 16,
                delivery: Delivery::Lossless,
                trace_dofs: scene.trace_dofs().to_vec(),
                pace: Pace::Max,
                // Lossless: every frame carries its own steps, nothing is held back.
                trace_backlog: 0,
            },
        )?),
        Some((g, amplitude_m)) => {
            let w = spec.profile.omega(0.0);
            scene.set_ghost(Some(g.clone()));
            Source::Mode(
                ModeFrames {
                    shape: g.shape.clone(),
                    freq_hz: g.freq_hz,
                    amplitude_m: *amplitude_m,
                    speed: model.rotors.iter().map(|r| r.speed_ratio * w).collect(),
                    dt,
                    steps_per_frame: steps,
                    trace_dofs: scene.trace_dofs().to_vec(),
                    joint_k: model
                        .first_joint()
                        .map(|(_, _, j)| j.k_theta1)
                        .unwrap_or(0.0),
                },
                0,
                settle_frames + spec.frames,
            )
        }
    };
    let slow_motion = 1.0 / (spec.fps * frame_time);
    let mut info = spec.info.clone();
    if let Some((g, _)) = &spec.mode {
        info.push(format!(
            "{} alone at its natural frequency (no simulation)",
            g.title.split(',').next().unwrap_or("the mode")
        ));
    }
    info.push(slow_motion_text(slow_motion));
    let mut drawing = Drawing::default();
    let mut written = 0u64;
    let t_start = Instant::now();
    let mut t_first = None;
    let mut t_second = None;
    let mut failure = None;
    let mut solver_failure = None;
    let mut interrupted = false;
    // Stage times of the frames in the profile window (s): simulate, scene, hand-off.
    let mut stage = [0.0f64; 3];
    let mut render_from = RenderTimes::default();
    // The frame submitted and not read yet: its facts for the frame log and its simulate and
    // scene times (s). Frame k is read while the device draws frame k + 1.
    let mut pending: Option<Pending> = None;
    // False once a writer failed or ended: nothing more is handed to them.
    let mut writers_ok = true;
    let mut hand_off = |p: Pending,
                        hl: &mut Headless,
                        log: &mut Option<FrameLog>,
                        outputs: &mut Outputs,
                        progress: &mut dyn FnMut(Progress),
                        profiled: bool|
     -> Result<bool, ExportError> {
        let Some(frame) = hl.read_oldest_pixels()? else {
            return Err(ExportError::Invalid(
                "a frame submitted was not in flight to be read".into(),
            ));
        };
        let t_handoff = Instant::now();
        written += 1;
        if let (Some(l), Some(f)) = (log.as_mut(), &p.facts) {
            l.row(written, f)?;
        }
        if !outputs.write(written, Arc::new(frame))? {
            return Ok(false);
        }
        if written == 1 {
            t_second = Some(Instant::now());
            render_from = hl.times;
        } else if profiled {
            stage[0] += p.simulated;
            stage[1] += p.built;
            stage[2] += t_handoff.elapsed().as_secs_f64();
        }
        progress(Progress::Written(written));
        Ok(true)
    };
    loop {
        if spec.cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            interrupted = true;
            break;
        }
        let t_next = Instant::now();
        let fed = source.next(&mut scene);
        let simulated = t_next.elapsed().as_secs_f64();
        match fed {
            Fed::Frame(index) if index < settle_frames => {
                if index % 64 == 0 {
                    progress(Progress::Settling(index, settle_frames));
                }
            }
            Fed::Frame(_) => {
                t_first.get_or_insert_with(Instant::now);
                let t_scene = Instant::now();
                scene.drawing(&mut drawing, &info);
                let facts = log.as_ref().map(|_| scene.facts(&drawing));
                let built = t_scene.elapsed().as_secs_f64();
                if let Err(e) = hl.submit(&drawing) {
                    failure = Some(e.into());
                    break;
                }
                let this = Pending {
                    facts,
                    simulated,
                    built,
                };
                // The frame before this one is read while the device draws this one.
                if let Some(p) = pending.replace(this) {
                    let r = hand_off(p, &mut hl, &mut log, &mut outputs, progress, true);
                    if !matches!(r, Ok(true)) {
                        writers_ok = false;
                        failure = r.err();
                        break;
                    }
                }
            }
            Fed::Empty | Fed::Finished(_) => break,
            Fed::Failed(e) => {
                solver_failure = Some(e);
                break;
            }
        }
    }
    // The profile's window: from the first frame's hand-off to here, where as many frames
    // were read as were recorded (frames 2 to N − 1 of N; the last one's read follows).
    let render_to = hl.times;
    // The last frame drawn is still to be read and written, whatever stopped the loop (a
    // failed step or frame after it does not lose it), unless the writers are gone.
    if let Some(p) = pending.take()
        && writers_ok
        && let Err(e) = hand_off(p, &mut hl, &mut log, &mut outputs, progress, false)
    {
        failure.get_or_insert(e);
    }
    if let Some(e) = solver_failure {
        failure.get_or_insert(ExportError::Solver { written, source: e });
    }
    if let Some(l) = log {
        let why = match (&failure, interrupted) {
            (Some(e), _) => Some(e.to_string()),
            (None, true) => Some(format!("interrupted after {written} frames")),
            (None, false) if written < spec.frames => {
                Some(format!("{written} of {} frames", spec.frames))
            }
            _ => None,
        };
        if let Err(e) = l.finish(why.as_deref())
            && failure.is_none()
        {
            failure = Some(e.into());
        }
    }
    let png_busy = match (&outputs.out_dir, &outputs.png) {
        (Some(_), Some((.., busy))) => Some(busy.clone()),
        _ => None,
    };
    outputs.finish(failure)?;
    let profile = frame_profile(
        &render_to.since(&render_from),
        stage,
        png_busy.map(|b| b.load(Ordering::Relaxed)),
        written,
    );
    let t0 = t_first.unwrap_or(t_start);
    let t1 = t_second.unwrap_or(t0);
    let seconds = t0.elapsed().as_secs_f64();
    let steady = t1.elapsed().as_secs_f64();
    Ok(ExportReport {
        frames: written,
        adapter: hl.gpu.summary.to_string(),
        steps_per_frame: steps,
        slow_motion,
        seconds,
        fps: if written > 1 {
            (written - 1) as f64 / steady.max(1e-9)
        } else {
            1.0 / seconds.max(1e-9)
        },
        first_frame_seconds: (t1 - t0).as_secs_f64(),
        settle_seconds: (t0 - t_start).as_secs_f64(),
        interrupted,
        crossed_rpm: crossed,
        profile,
        backdrop: hl.renderer.backdrop_stats(),
    })
}

/// A frame submitted to the device and not read back yet.
struct Pending {
    /// What the frame log says of it.
    facts: Option<crate::scene::FrameFacts>,
    /// Waiting for its simulation frame, s.
    simulated: f64,
    /// Building its drawing, s.
    built: f64,
}

/// The means per frame of an export's stage times: `render` and `stage` (simulate, scene,
/// hand-off, s) over the profile window's frames, the PNG writers' `png_ns` over all
/// `written` frames.
fn frame_profile(
    render: &RenderTimes,
    stage: [f64; 3],
    png_ns: Option<u64>,
    written: u64,
) -> FrameProfile {
    let n = render.frames;
    let ms = |s: f64| if n > 0 { 1e3 * s / n as f64 } else { 0.0 };
    FrameProfile {
        frames: n,
        simulate_ms: ms(stage[0]),
        scene_ms: ms(stage[1]),
        ui_ms: ms(render.ui_s),
        encode_ms: ms(render.encode_s),
        raster_ms: ms(render.submit_s + render.raster_s),
        readback_ms: ms(render.readback_s),
        handoff_ms: ms(stage[2]),
        png_ms: png_ns
            .filter(|_| written > 0)
            .map(|ns| ns as f64 * 1e-6 / written as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::slow_motion_text;

    #[test]
    fn slow_motion_is_never_printed_as_zero() {
        assert_eq!(slow_motion_text(48.5), "slow motion ×48");
        assert_eq!(slow_motion_text(2.46), "slow motion ×2.5");
        assert_eq!(slow_motion_text(1.0), "slow motion ×1");
        assert_eq!(
            slow_motion_text(0.8),
            "time-lapse ×1.3 (video faster than the simulation)"
        );
        assert!(slow_motion_text(0.004).starts_with("time-lapse ×250"));
    }
}
