//! The interactive viewer: a winit window with egui controls around the wgpu scene.
//!
//! The window draws with the same [`Renderer`] as the headless export and reads the same
//! simulation stream, with lossy delivery: the UI thread never waits for the simulation and
//! the simulation never waits for the UI (frames the UI could not take are counted and
//! shown). Controls go to the simulation thread as [`crate::sim::Command`]s, built and
//! validated by [`state::ViewerState`], which tests drive without a window.

mod app;
mod campbell;
mod capture;
mod controls;
mod help;
pub mod state;

use campbell::{CampbellState, compute_campbell};
use help::EXPLANATIONS;
pub use help::SHORTCUTS;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError, bounded};
use egui::{Color32, Key, RichText};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

use crate::analysis::campbell::{Campbell, campbell_up_to};
use crate::model::{GlobalNode, Model, presets};
use crate::render::gpu::{AdapterSummary, GpuError, request_device, summary};
use crate::render::{Camera, LayerCache, Layout, Overlay, Rect, Renderer, Target};
use crate::render::{Offscreen, RenderError, gpu};
use crate::report::{ReportError, write_png};
use crate::scene::Fed;
use crate::scene::{Drawing, Scene, SceneError, SceneOptions};
use crate::sim::{Command, Delivery, SimConfig, SimError, SimHandle, spawn};
use crate::solver::assembly::{AssemblyOptions, System};
use crate::solver::newmark::SpeedProfile;
use state::{Action, PaceChoice, ViewerState, pace_steps};

/// Why the viewer could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewerError {
    /// No window (no display).
    #[error(
        "cannot open a window: {0}.\n  No display? `rotorscope render` exports the same \
         picture headless (PNG sequence, GIF)."
    )]
    NoWindow(String),
    /// No adapter for the window.
    #[error("{0}\n  `rotorscope render` exports headless where a window cannot be drawn.")]
    Gpu(#[from] GpuError),
    /// The surface could not be used.
    #[error("the window's surface cannot be drawn on: {0}")]
    Surface(String),
    /// Bad scene options.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The simulation could not start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A frame could not be drawn offscreen or read back.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// A frame could not be written.
    #[error(transparent)]
    Report(#[from] ReportError),
}

/// How the viewer starts.
#[derive(Debug, Clone)]
pub struct ViewerOptions {
    /// The model.
    pub model: Model,
    /// Where it came from.
    pub origin: String,
    /// Starting reference speed, rpm.
    pub rpm: f64,
    /// Scene options (orbit nodes, spectrum node, ...).
    pub scene: SceneOptions,
    /// Window size, px.
    pub size: [u32; 2],
    /// Exit after this many frames.
    pub exit_after: Option<u64>,
    /// Write the last frame here (PNG; also `NAME.offscreen.png`, the same frame rendered
    /// offscreen, for comparison).
    pub last_frame: Option<PathBuf>,
    /// Measure for this many seconds and print the figures.
    pub bench: Option<f64>,
    /// Start in teaching mode.
    pub teaching: bool,
    /// Set (by a Ctrl-C or SIGTERM handler) to close the viewer cleanly; the report then
    /// says it was interrupted.
    pub cancel: Option<&'static std::sync::atomic::AtomicBool>,
    /// Start with mode N (1-based, at the starting speed) animated alone (`view --mode`).
    pub mode: Option<usize>,
}

/// What a viewer run measured.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ViewerReport {
    /// Adapter.
    pub adapter: String,
    /// Frames drawn.
    pub frames: u64,
    /// Frames per second drawn (after the first second).
    pub fps: f64,
    /// Simulated seconds per wall second (after the first second).
    pub real_time_factor: f64,
    /// Frames the window could not take while the chosen pace ran.
    pub dropped: u64,
    /// Frames skipped while the start-up ran as fast as possible (by design: their samples
    /// reach the traces).
    pub dropped_settling: u64,
    /// Window size, px.
    pub size: [u32; 2],
    /// Whether the last frame was read from the window's surface (else offscreen).
    pub captured_from_surface: bool,
    /// Whether `cancel` closed the viewer.
    pub interrupted: bool,
    /// A PNG recording in progress when it closed: its folder and the frames it holds.
    pub recording: Option<(PathBuf, u64)>,
    /// The crossing banner of the last frame, if it had one.
    pub banner: Option<String>,
    /// The mode animated alone at the end, if one was.
    pub mode_alone: Option<String>,
    /// Where a frame's time went (means over the frames after the first second).
    pub profile: ViewerProfile,
    /// Frames that drew the controls panel anew (it is drawn again only when it changes).
    pub panel_drawn: u64,
    /// Frames that copied the controls panel from its layer.
    pub panel_reused: u64,
    /// Frames that drew the picture's still panels into their backdrop.
    pub backdrop_drawn: u64,
    /// Frames that started from the backdrop drawn for an earlier frame.
    pub backdrop_reused: u64,
    /// Whether the last frame started from a copy of the picture's still panels (else it
    /// drew them).
    pub last_from_backdrop: bool,
    /// Whether the controls panel was copied into the last frame from its layer before its
    /// pass (else it was drawn in the pass: blitted from the layer).
    pub last_panel_copied: bool,
    /// Whether `--last-frame`'s PNG (and its offscreen twin) were written.
    pub last_frame_written: bool,
}

/// Where the viewer's frames went: the mean per frame of each stage of a redraw, ms, over the
/// frames after the first second (all frames when the run was shorter).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ViewerProfile {
    /// Frames the means are over.
    pub frames: u64,
    /// Taking the simulation's new samples into the scene (trails, spectrum window), ms.
    pub drain_ms: f64,
    /// Building the drawing from the scene: shafts, orbits, spectrum, panels, ms.
    pub scene_ms: f64,
    /// egui: the controls, the picture's text, their layout, ms.
    pub ui_ms: f64,
    /// egui's tessellation into triangles, ms.
    pub tessellate_ms: f64,
    /// Waiting for the window's next image, ms.
    pub acquire_ms: f64,
    /// Meshes, vertex upload, command recording and submission, ms.
    pub encode_ms: f64,
    /// Waiting for the device to execute the frame (on a software adapter, the rasteriser);
    /// measured under `view --bench` only, where the redraw waits for it before presenting
    /// (0 otherwise: the present then waits), ms.
    pub raster_ms: f64,
    /// Presenting the image: handing it to the window system (on a software adapter under
    /// X, copying the picture to the X server), ms.
    pub present_ms: f64,
    /// The rest of the frame period: the event loop, input, waiting for the next redraw, ms.
    pub between_ms: f64,
}

impl ViewerProfile {
    /// The stages in order, with their names (ms).
    pub fn stages(&self) -> [(&'static str, f64); 9] {
        [
            ("drain", self.drain_ms),
            ("scene", self.scene_ms),
            ("ui", self.ui_ms),
            ("tessellate", self.tessellate_ms),
            ("acquire", self.acquire_ms),
            ("encode", self.encode_ms),
            ("raster", self.raster_ms),
            ("present", self.present_ms),
            ("between", self.between_ms),
        ]
    }

    /// One line for the console: "per frame (ms, mean of N frames): drain 0.1, …".
    pub fn summary(&self) -> String {
        format!(
            "per frame (ms, mean of {} frames): {}",
            self.frames,
            crate::render::stage_list(&self.stages())
        )
    }
}

/// Running sums of the redraw stages (s), for [`ViewerProfile`].
#[derive(Debug, Clone, Copy, Default)]
struct StageClock {
    frames: u64,
    /// Seconds per stage, in the order of [`ViewerProfile::stages`] (without `between`).
    sums: [f64; 8],
    since: Option<Instant>,
}

impl StageClock {
    /// Starts over (the bench's warm-up is over).
    fn restart(&mut self) {
        *self = Self {
            since: Some(Instant::now()),
            ..Self::default()
        };
    }

    /// Adds one frame's stage times (s).
    fn add(&mut self, stages: [f64; 8]) {
        self.since.get_or_insert_with(Instant::now);
        self.frames += 1;
        for (s, x) in self.sums.iter_mut().zip(stages) {
            *s += x;
        }
    }

    fn profile(&self) -> ViewerProfile {
        let n = self.frames.max(1) as f64;
        let ms = |i: usize| 1e3 * self.sums[i] / n;
        let period = self
            .since
            .map_or(0.0, |t| 1e3 * t.elapsed().as_secs_f64() / n);
        let busy: f64 = (0..8).map(ms).sum();
        ViewerProfile {
            frames: self.frames,
            drain_ms: ms(0),
            scene_ms: ms(1),
            ui_ms: ms(2),
            tessellate_ms: ms(3),
            acquire_ms: ms(4),
            encode_ms: ms(5),
            raster_ms: ms(6),
            present_ms: ms(7),
            between_ms: (period - busy).max(0.0),
        }
    }
}

struct Gfx {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    device: wgpu::Device,
    queue: wgpu::Queue,
    config: wgpu::SurfaceConfiguration,
    renderer: Renderer,
    egui_state: egui_winit::State,
    adapter: AdapterSummary,
    copy_src: bool,
    /// Whether the surface can be copied into: the frame then starts from the picture's
    /// still panels kept in a backdrop (`render::backdrop`).
    copy_dst: bool,
    /// The egui context of the picture's still text (the backdrop's).
    still: egui::Context,
    /// Texture changes of the main and the still context from frames that were not drawn
    /// (no surface image, no layout yet), handed on with the next frame.
    pending: [egui::TexturesDelta; 2],
    /// Readback of the surface (screenshots, recording, the last frame), kept between frames.
    capture: Option<Offscreen>,
    /// The same frame drawn offscreen, kept between frames.
    twin: Option<Offscreen>,
    /// The controls panel, drawn into its own texture when it changes.
    panel: LayerCache,
}

/// A running measurement window.
struct Meter {
    start: Instant,
    frames0: u64,
    sim0: f64,
}

struct App {
    opts: ViewerOptions,
    state: ViewerState,
    ctx: egui::Context,
    gfx: Option<Gfx>,
    sim: SimHandle,
    scene: Scene,
    drawing: Drawing,
    camera: Camera,
    frames: u64,
    /// Frames drawn since the Campbell diagram was last handed to the scene.
    campbell_frames: u64,
    started: Instant,
    fps: f64,
    rt_factor: f64,
    last_meter: (Instant, u64, f64),
    bench_meter: Option<Meter>,
    /// The redraw stages' times.
    clock: StageClock,
    report: ViewerReport,
    error: Option<ViewerError>,
    sim_error: Option<String>,
    campbell: CampbellState,
    /// The mode drawn as a ghost (1-based), or 0 for the mode being crossed.
    ghost_mode: usize,
    /// The ghost's mode animated alone instead of the simulation (paused meanwhile): its
    /// frames and the next one's number.
    mode_alone: Option<(crate::sim::ModeFrames, u64)>,
    screenshot: bool,
    recording: Option<(PathBuf, u64)>,
    help: bool,
    full_spectrum: bool,
    waterfall: bool,
    auto_exaggeration: bool,
    exaggeration: f64,
    orbit_choice: Vec<GlobalNode>,
    spectrum_choice: GlobalNode,
    /// Whether the start-up transient has been run through (as fast as possible; until then
    /// the pace the controls ask for waits), and the simulation's dropped frames, those of the
    /// start-up runs told apart.
    drops: state::Drops,
}

/// Simulated time run as fast as possible when the viewer starts or restarts, s: the
/// start-up transient fades and the spectrum's window fills before the paced view begins.
const SETTLE: f64 = 1.5;

/// Opens the viewer and runs it until the window closes (or `exit_after` / `bench` ends it).
pub fn run(opts: ViewerOptions) -> Result<ViewerReport, ViewerError> {
    let event_loop = EventLoop::new().map_err(|e| ViewerError::NoWindow(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mode = opts.mode;
    let mut app = App::new(opts)?;
    if let Some(n) = mode {
        app.ghost_mode = n;
        app.set_ghost_mode(n);
        app.start_mode_alone();
    }
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::NoWindow(e.to_string()))?;
    app.finish();
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    Ok(app.report.clone())
}
