//! The interactive viewer: a winit window with egui controls around the wgpu scene.
//!
//! The window draws with the same [`Renderer`] as the headless export and reads the same
//! simulation stream, with lossy delivery: the UI thread never waits for the simulation and
//! the simulation never waits for the UI (frames the UI could not take are counted and
//! shown). Controls go to the simulation thread as [`crate::sim::Command`]s, built and
//! validated by [`state::ViewerState`], which tests drive without a window.

pub mod state;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError, bounded};
use egui::{Color32, Key, RichText};
use winit::application::ApplicationHandler;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::window::{Window, WindowId};

use crate::analysis::campbell::{Campbell, campbell};
use crate::model::{GlobalNode, Model, presets};
use crate::render::gpu::{AdapterSummary, GpuError, request_device, summary};
use crate::render::{Camera, Layout, Overlay, Rect, Renderer, Target};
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
    /// Frames the UI could not take.
    pub dropped: u64,
    /// Window size, px.
    pub size: [u32; 2],
    /// Whether the last frame was read from the window's surface (else offscreen).
    pub captured_from_surface: bool,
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
    /// Readback of the surface (screenshots, recording, the last frame), kept between frames.
    capture: Option<Offscreen>,
    /// The same frame drawn offscreen, kept between frames.
    twin: Option<Offscreen>,
}

/// The offscreen target in `slot`, made anew only when the size changed.
fn offscreen<'a>(
    slot: &'a mut Option<Offscreen>,
    device: &wgpu::Device,
    size: [u32; 2],
    format: wgpu::TextureFormat,
) -> &'a Offscreen {
    if slot.as_ref().is_none_or(|o| o.size() != size) {
        *slot = Some(Offscreen::with_format(device, size, format));
    }
    slot.get_or_insert_with(|| Offscreen::with_format(device, size, format))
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
    started: Instant,
    fps: f64,
    rt_factor: f64,
    last_meter: (Instant, u64, f64),
    bench_meter: Option<Meter>,
    report: ViewerReport,
    error: Option<ViewerError>,
    sim_error: Option<String>,
    campbell: CampbellState,
    screenshot: bool,
    recording: Option<(PathBuf, u64)>,
    help: bool,
    full_spectrum: bool,
    waterfall: bool,
    auto_exaggeration: bool,
    exaggeration: f64,
    orbit_choice: Vec<GlobalNode>,
    spectrum_choice: GlobalNode,
    /// Until the start-up transient has been run through (as fast as possible), the pace
    /// the controls ask for waits.
    settled: bool,
}

/// Simulated time run as fast as possible when the viewer starts or restarts, s: the
/// start-up transient fades and the spectrum's window fills before the paced view begins.
const SETTLE: f64 = 1.5;

/// Explanations shown in teaching mode.
const EXPLANATIONS: &[(&str, &str)] = &[
    (
        "What you see",
        "Two shafts on one axis: the LP rotor (blue) and the HP rotor (orange, drawn \
         see-through around it). Four ball bearings hold them: three to the casing and one \
         intershaft bearing between the spools. The bolted joint (the coloured collar) \
         softens when it bends past Φ0: green is its first-stage stiffness, red the second.",
    ),
    (
        "Whirl",
        "Each cross-section moves on a small orbit (the panels below, in µm). Forward whirl \
         turns the same way as the shaft, backward whirl against it. The dot on each orbit \
         marks where the section was once per revolution of its own rotor, like a \
         Keyphasor: a dot that stands still means motion locked to that rotor's speed.",
    ),
    (
        "Critical speeds",
        "Unbalance pushes each rotor once per revolution. When that push (1×LP or 1×HP in \
         the Campbell diagram) meets a natural frequency, little damping is left to resist \
         it and the orbit grows: a critical speed. A dual rotor has two excitations, so one \
         mode can be crossed twice: by 1×LP first, then by 1×HP.",
    ),
    (
        "Ball-pass frequency",
        "The balls of a bearing roll with the cage. Each time a ball passes under the load \
         the bearing's stiffness changes, so the bearing shakes the rotor at Nb × cage \
         speed: the BP lines of the spectrum. The intershaft bearing's cage speed mixes \
         both spools' speeds.",
    ),
];

/// The keyboard shortcuts, as shown in the help overlay.
pub const SHORTCUTS: &[(&str, &str)] = &[
    ("Space", "pause / resume"),
    ("N", "single step (while paused)"),
    ("R", "restart from rest"),
    ("1 / 2 / 3", "real time / slow motion / as fast as possible"),
    ("Up / Down", "ωH +/− 50 rpm"),
    ("F", "half / full spectrum"),
    ("W", "waterfall of past spectra on / off"),
    ("T", "teaching mode (labels, explanations)"),
    ("C", "reset the camera"),
    ("P", "save a screenshot (PNG)"),
    ("V", "start / stop recording a PNG sequence"),
    ("H or F1", "this help"),
    ("Esc", "quit"),
];

/// The viewer's Campbell diagram: being computed on its worker, ready, or failed (the panel
/// says why).
enum CampbellState {
    Computing(Receiver<Result<Campbell, String>>),
    Ready(Campbell),
    Failed(String),
}

/// Starts computing the Campbell diagram of `model` up to `max_rpm` on a worker thread.
fn compute_campbell(model: Model, max_rpm: f64) -> CampbellState {
    let (tx, rx) = bounded(1);
    let started = std::thread::Builder::new()
        .name("rotorscope-campbell".into())
        .spawn(move || {
            let r = System::assemble(&model, AssemblyOptions::LINEAR)
                .map_err(|e| e.to_string())
                .and_then(|sys| {
                    let n = 40;
                    let rpm: Vec<f64> = (0..=n).map(|i| max_rpm * i as f64 / n as f64).collect();
                    campbell(&model, &sys, &rpm, 6).map_err(|e| e.to_string())
                });
            // The viewer may have moved on to another model and dropped the receiver.
            let _ = tx.send(r);
        });
    match started {
        Ok(_) => CampbellState::Computing(rx),
        Err(e) => CampbellState::Failed(format!("cannot start the Campbell worker: {e}")),
    }
}

/// A node picker; `true` when the choice changed.
fn node_combo(
    ui: &mut egui::Ui,
    id: (&str, usize),
    what: &str,
    slot: &mut GlobalNode,
    nodes: &[GlobalNode],
    model: &Model,
) -> bool {
    let before = *slot;
    egui::ComboBox::from_id_salt(id)
        .selected_text(format!("{what}: {}", node_name(model, *slot)))
        .show_ui(ui, |ui| {
            for n in nodes {
                ui.selectable_value(slot, *n, node_name(model, *n));
            }
        });
    *slot != before
}

fn node_name(model: &Model, n: GlobalNode) -> String {
    let mut s = model.node_label(n);
    for d in &model.rotors[n.rotor].disks {
        if d.node == n.node {
            s = format!("{s} ({})", d.name);
        }
    }
    s
}

impl App {
    fn new(opts: ViewerOptions) -> Result<Self, ViewerError> {
        let scene = Scene::new(&opts.model, opts.scene.clone())?;
        let mut state = ViewerState::new(opts.model.clone(), opts.origin.clone(), opts.rpm);
        if opts.bench.is_some() {
            state.controls.pace = PaceChoice::RealTime;
        }
        let sim = spawn(
            opts.model.clone(),
            SimConfig {
                profile: SpeedProfile::Constant { rpm: opts.rpm },
                steps_per_frame: pace_steps(crate::sim::Pace::Max, opts.model.integrator.dt),
                frames: None,
                capacity: 64,
                delivery: Delivery::Lossy,
                trace_dofs: scene.trace_dofs().to_vec(),
                pace: crate::sim::Pace::Max,
            },
        )?;
        let max_rpm = (opts.rpm * 2.5).max(3000.0);
        let campbell = compute_campbell(opts.model.clone(), max_rpm);
        let ctx = egui::Context::default();
        let orbit_choice = opts.scene.orbit_nodes.clone();
        let spectrum_choice = opts.scene.spectrum_node;
        let full_spectrum = opts.scene.full_spectrum;
        Ok(Self {
            drawing: Drawing::default(),
            camera: Camera::default(),
            frames: 0,
            started: Instant::now(),
            fps: 0.0,
            rt_factor: 0.0,
            last_meter: (Instant::now(), 0, 0.0),
            bench_meter: None,
            report: ViewerReport::default(),
            error: None,
            sim_error: None,
            campbell,
            screenshot: false,
            recording: None,
            help: false,
            full_spectrum,
            waterfall: false,
            auto_exaggeration: opts.scene.exaggeration.is_none(),
            exaggeration: opts.scene.exaggeration.unwrap_or(1000.0),
            orbit_choice,
            spectrum_choice,
            settled: false,
            ctx,
            gfx: None,
            sim,
            scene,
            state,
            opts,
        })
    }

    fn init_gfx(&mut self, el: &ActiveEventLoop) -> Result<(), ViewerError> {
        let attrs = Window::default_attributes()
            .with_title(format!("rotorscope — {}", self.opts.model.name))
            .with_inner_size(winit::dpi::PhysicalSize::new(
                self.opts.size[0],
                self.opts.size[1],
            ));
        let window = Arc::new(
            el.create_window(attrs)
                .map_err(|e| ViewerError::NoWindow(e.to_string()))?,
        );
        let (instance, backends) = gpu::instance(
            wgpu::InstanceDescriptor::new_with_display_handle(Box::new(el.owned_display_handle())),
        );
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| ViewerError::Surface(e.to_string()))?;
        let adapter = gpu::request_adapter(&instance, &backends, Some(&surface))?;
        let (device, queue) = request_device(&adapter)?;
        let size = window.inner_size();
        let caps = surface.get_capabilities(&adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| {
                matches!(
                    f,
                    wgpu::TextureFormat::Bgra8UnormSrgb | wgpu::TextureFormat::Rgba8UnormSrgb
                )
            })
            .ok_or_else(|| {
                ViewerError::Surface(format!("no 8-bit sRGB format among {:?}", caps.formats))
            })?;
        let mut config = surface
            .get_default_config(&adapter, size.width.max(1), size.height.max(1))
            .ok_or_else(|| ViewerError::Surface("the adapter cannot present to it".into()))?;
        config.format = format;
        let copy_src = caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        if copy_src {
            config.usage |= wgpu::TextureUsages::COPY_SRC;
        }
        config.present_mode = if self.opts.bench.is_some() {
            wgpu::PresentMode::AutoNoVsync
        } else {
            wgpu::PresentMode::AutoVsync
        };
        surface.configure(&device, &config);
        let renderer = Renderer::new(&device, format);
        let egui_state = egui_winit::State::new(
            self.ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(device.limits().max_texture_dimension_2d as usize),
        );
        let adapter = summary(&adapter);
        eprintln!("adapter: {adapter}");
        self.report.adapter = adapter.to_string();
        self.gfx = Some(Gfx {
            window,
            surface,
            device,
            queue,
            config,
            renderer,
            egui_state,
            adapter,
            copy_src,
            capture: None,
            twin: None,
        });
        Ok(())
    }

    fn send_outcome(&mut self, o: state::Outcome) {
        for c in o.commands {
            self.sim.send(c);
        }
        if o.rebuild_scene {
            self.rebuild_scene();
            // A restart runs through its start-up transient again before the pace applies.
            self.settled = false;
            let steps = pace_steps(crate::sim::Pace::Max, self.state.model.integrator.dt);
            self.sim.send(Command::Pace(crate::sim::Pace::Max, steps));
        }
        if o.recompute_campbell {
            let max_rpm = (self.state.target_rpm * 2.5).max(3000.0);
            self.campbell = compute_campbell(self.state.model.clone(), max_rpm);
        }
    }

    fn rebuild_scene(&mut self) {
        let model = &self.state.model;
        let mut o = SceneOptions::defaults(model, (self.state.target_rpm * 2.0).max(6000.0));
        let fits = |n: &GlobalNode| {
            n.rotor < model.rotors.len() && n.node < model.rotors[n.rotor].n_nodes()
        };
        if self.orbit_choice.iter().all(fits) && !self.orbit_choice.is_empty() {
            o.orbit_nodes = self.orbit_choice.clone();
        } else {
            self.orbit_choice = o.orbit_nodes.clone();
        }
        if fits(&self.spectrum_choice) {
            o.spectrum_node = self.spectrum_choice;
        } else {
            self.spectrum_choice = o.spectrum_node;
        }
        o.full_spectrum = self.full_spectrum;
        o.waterfall = self.waterfall;
        o.exaggeration = (!self.auto_exaggeration).then_some(self.exaggeration);
        match Scene::new(model, o) {
            Ok(s) => {
                self.scene = s;
                self.sim
                    .send(Command::Trace(self.scene.trace_dofs().to_vec()));
            }
            Err(e) => self.state.message = Some((e.to_string(), true)),
        }
    }

    fn drain(&mut self) {
        if !self.settled && self.scene.time() >= SETTLE {
            self.settled = true;
            let o = self.state.apply(Action::ApplyPace);
            self.send_outcome(o);
        }
        // At most this many messages a redraw, so that a flood cannot starve the window.
        for _ in 0..=4096 {
            match self.scene.feed(&self.sim, false) {
                Fed::Empty => break,
                Fed::Frame(_) | Fed::Finished(_) => {}
                Fed::Failed(e) => {
                    self.sim_error = Some(format!(
                        "the simulation stopped: {e}. Change a setting and press Restart."
                    ));
                }
            }
        }
    }

    fn handle_keys(&mut self) {
        if self.ctx.egui_wants_keyboard_input() {
            return;
        }
        let ctx = self.ctx.clone();
        let pressed = |k: Key| ctx.input(|i| i.key_pressed(k));
        let mut actions = Vec::new();
        if pressed(Key::Space) {
            actions.push(Action::TogglePause);
        }
        if pressed(Key::N) {
            actions.push(Action::Step);
        }
        if pressed(Key::R) {
            actions.push(Action::Restart);
        }
        for (k, p) in [
            (Key::Num1, PaceChoice::RealTime),
            (Key::Num2, PaceChoice::SlowMotion),
            (Key::Num3, PaceChoice::Max),
        ] {
            if pressed(k) {
                self.state.controls.pace = p;
                actions.push(Action::ApplyPace);
            }
        }
        for (k, d) in [(Key::ArrowUp, 50.0), (Key::ArrowDown, -50.0)] {
            if pressed(k) {
                let rpm = (self.state.target_rpm + d).max(0.0);
                self.state.controls.rpm = format!("{rpm}");
                actions.push(Action::ApplySpeed);
            }
        }
        if pressed(Key::F) {
            self.full_spectrum = !self.full_spectrum;
            self.rebuild_scene();
        }
        if pressed(Key::W) {
            self.waterfall = !self.waterfall;
            self.scene.set_waterfall(self.waterfall);
        }
        if pressed(Key::T) {
            self.teaching_toggle();
        }
        if pressed(Key::C) {
            self.camera = Camera::default();
        }
        if pressed(Key::P) {
            self.screenshot = true;
        }
        if pressed(Key::V) {
            self.toggle_recording();
        }
        if pressed(Key::H) || pressed(Key::F1) {
            self.help = !self.help;
        }
        for a in actions {
            let o = self.state.apply(a);
            self.send_outcome(o);
        }
    }

    fn teaching_toggle(&mut self) {
        self.opts.teaching = !self.opts.teaching;
    }

    fn toggle_recording(&mut self) {
        if let Some((dir, n)) = self.recording.take() {
            self.state.message = Some((format!("recorded {n} frames in {}", dir.display()), false));
        } else {
            let stamp = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            let dir = PathBuf::from(format!("rotorscope-recording-{stamp}"));
            match std::fs::create_dir_all(&dir) {
                Ok(()) => {
                    self.state.message = Some((format!("recording into {}", dir.display()), false));
                    self.recording = Some((dir, 0));
                }
                Err(e) => {
                    self.state.message =
                        Some((format!("cannot record: {}: {e}", dir.display()), true))
                }
            }
        }
    }

    /// The controls panel.
    fn controls(&mut self, ui: &mut egui::Ui) {
        let mut actions: Vec<Action> = Vec::new();
        let model_rotors: Vec<String> = self
            .state
            .model
            .rotors
            .iter()
            .map(|r| r.name.clone())
            .collect();
        egui::ScrollArea::vertical().show(ui, |ui| {
            ui.heading("rotorscope");
            ui.label(RichText::new(&self.state.origin).small());
            ui.horizontal(|ui| {
                if ui
                    .button(if self.state.paused { "Run" } else { "Pause" })
                    .clicked()
                {
                    actions.push(Action::TogglePause);
                }
                if ui.button("Step").clicked() {
                    actions.push(Action::Step);
                }
                if ui.button("Restart").clicked() {
                    actions.push(Action::Restart);
                }
            });
            ui.separator();
            ui.label(RichText::new("Pace").strong());
            let c = &mut self.state.controls;
            ui.horizontal(|ui| {
                let mut changed = ui
                    .radio_value(&mut c.pace, PaceChoice::RealTime, "real time")
                    .changed();
                changed |= ui
                    .radio_value(&mut c.pace, PaceChoice::SlowMotion, "slow ×")
                    .changed();
                ui.add(egui::TextEdit::singleline(&mut c.slow_motion).desired_width(40.0));
                changed |= ui
                    .radio_value(&mut c.pace, PaceChoice::Max, "max")
                    .changed();
                if changed {
                    actions.push(Action::ApplyPace);
                }
            });
            if ui.button("Apply pace").clicked() {
                actions.push(Action::ApplyPace);
            }
            ui.separator();
            ui.label(RichText::new("Speed").strong());
            egui::Grid::new("speed").num_columns(2).show(ui, |ui| {
                ui.label("ωH (rpm)");
                ui.add(egui::TextEdit::singleline(&mut c.rpm).desired_width(70.0));
                ui.end_row();
                if model_rotors.len() >= 2 {
                    ui.label(format!("ω{}/ω{} (live)", model_rotors[0], model_rotors[1]));
                    ui.add(egui::TextEdit::singleline(&mut c.ratio).desired_width(70.0));
                    ui.end_row();
                }
                ui.label("run-up to (rpm)");
                ui.add(egui::TextEdit::singleline(&mut c.ramp_to).desired_width(70.0));
                ui.end_row();
                ui.label("rate (rpm/s)");
                ui.add(egui::TextEdit::singleline(&mut c.ramp_rate).desired_width(70.0));
                ui.end_row();
            });
            ui.horizontal(|ui| {
                if ui.button("Set ωH").clicked() {
                    actions.push(Action::ApplySpeed);
                }
                if model_rotors.len() >= 2 && ui.button("Set ratio").clicked() {
                    actions.push(Action::ApplyRatio);
                }
            });
            ui.horizontal(|ui| {
                if ui.button("Start run-up").clicked() {
                    actions.push(Action::StartRunUp);
                }
                if ui.button("Hold speed").clicked() {
                    actions.push(Action::StopRunUp);
                }
            });
            ui.separator();
            ui.label(RichText::new("Physics (live: the motion goes on)").strong());
            egui::Grid::new("physics").num_columns(2).show(ui, |ui| {
                for (label, field) in [
                    ("disk 1 eccentricity (µm)", &mut c.eccentricity_um),
                    ("disk 1 phase (°)", &mut c.phase_deg),
                    ("joint Φ0 (µrad)", &mut c.phi0_urad),
                    ("joint kθ1 (N·m/rad)", &mut c.k_theta1),
                    ("joint kθ2 (N·m/rad)", &mut c.k_theta2),
                    ("damping ξ1", &mut c.xi1),
                    ("damping ξ2", &mut c.xi2),
                ] {
                    ui.label(label);
                    ui.add(egui::TextEdit::singleline(field).desired_width(80.0));
                    ui.end_row();
                }
            });
            if ui.button("Apply physics").clicked() {
                actions.push(Action::ApplyPhysics);
            }
            ui.label(RichText::new("Restarts from rest").strong());
            let nn = self
                .state
                .model
                .rotors
                .first()
                .map(|r| r.n_nodes())
                .unwrap_or(1);
            let mut node = c.disk1_node;
            egui::ComboBox::from_label("disk 1 node")
                .selected_text(format!("{node}"))
                .show_ui(ui, |ui| {
                    for n in 1..=nn {
                        let tag = match n {
                            3 => " (P1)",
                            4 => " (P2)",
                            5 => " (P3)",
                            _ => "",
                        };
                        ui.selectable_value(&mut node, n, format!("{n}{tag}"));
                    }
                });
            if node != c.disk1_node {
                actions.push(Action::SetDisk1Node(node));
            }
            let mut mesh = self.state.mesh;
            egui::ComboBox::from_label("mesh (elements per element)")
                .selected_text(format!("×{mesh}"))
                .show_ui(ui, |ui| {
                    for k in 1..=4 {
                        ui.selectable_value(&mut mesh, k, format!("×{k}"));
                    }
                });
            if mesh != self.state.mesh {
                actions.push(Action::SetMesh(mesh));
            }
            egui::ComboBox::from_label("preset")
                .selected_text(c.preset.clone())
                .show_ui(ui, |ui| {
                    for p in presets::PRESETS {
                        ui.selectable_value(&mut c.preset, p.name.to_string(), p.name);
                    }
                });
            if ui.button("Load preset").clicked() {
                actions.push(Action::LoadPreset);
            }
            ui.horizontal(|ui| {
                ui.add(
                    egui::TextEdit::singleline(&mut c.file)
                        .hint_text("scenario.toml")
                        .desired_width(150.0),
                );
                if ui.button("Open").clicked() {
                    actions.push(Action::OpenFile);
                }
            });
            ui.separator();
            ui.label(RichText::new("View").strong());
            let model = &self.state.model;
            let nodes: Vec<GlobalNode> = model
                .rotors
                .iter()
                .enumerate()
                .flat_map(|(ri, r)| (0..r.n_nodes()).map(move |n| (ri, n)))
                .map(|(ri, n)| model.node(ri, n))
                .collect();
            let mut rebuild = false;
            for (k, slot) in self.orbit_choice.iter_mut().enumerate() {
                rebuild |= node_combo(
                    ui,
                    ("orbit", k),
                    &format!("orbit {}", k + 1),
                    slot,
                    &nodes,
                    model,
                );
            }
            rebuild |= node_combo(
                ui,
                ("spectrum", 0),
                "spectrum",
                &mut self.spectrum_choice,
                &nodes,
                model,
            );
            rebuild |= ui
                .checkbox(&mut self.full_spectrum, "full spectrum (forward/backward)")
                .changed();
            ui.horizontal(|ui| {
                rebuild |= ui.checkbox(&mut self.auto_exaggeration, "auto").changed();
                let r = ui.add_enabled(
                    !self.auto_exaggeration,
                    egui::Slider::new(&mut self.exaggeration, 10.0..=1e6)
                        .logarithmic(true)
                        .text("deflection ×"),
                );
                if r.changed() {
                    self.scene.set_exaggeration(Some(self.exaggeration));
                }
            });
            if rebuild {
                if self.auto_exaggeration {
                    self.scene.set_exaggeration(None);
                }
                self.rebuild_scene();
            }
            ui.horizontal(|ui| {
                ui.checkbox(&mut self.opts.teaching, "teaching mode");
                if ui.button("Reset view").clicked() {
                    self.camera = Camera::default();
                }
            });
            ui.horizontal(|ui| {
                if ui.button("Screenshot").clicked() {
                    self.screenshot = true;
                }
                let label = if self.recording.is_some() {
                    "Stop recording"
                } else {
                    "Record PNGs"
                };
                if ui.button(label).clicked() {
                    self.toggle_recording();
                }
                if ui.button("Help").clicked() {
                    self.help = !self.help;
                }
            });
            ui.separator();
            self.campbell_panel(ui);
            ui.separator();
            ui.label(format!(
                "frame {}   {:.0} frames/s   sim {:.2}× real time   dropped {}",
                self.frames,
                self.fps,
                self.rt_factor,
                self.sim.dropped()
            ));
            if let Some(g) = &self.gfx {
                ui.label(RichText::new(format!("adapter: {}", g.adapter)).small());
            }
            if let Some((m, err)) = &self.state.message {
                ui.label(RichText::new(m).color(if *err {
                    Color32::from_rgb(255, 110, 90)
                } else {
                    Color32::from_rgb(150, 220, 150)
                }));
            }
            if let Some(e) = &self.sim_error {
                ui.label(RichText::new(e).color(Color32::from_rgb(255, 110, 90)));
            }
        });
        for a in actions {
            let o = self.state.apply(a);
            self.send_outcome(o);
        }
    }

    /// The small Campbell diagram, with the current speed and the critical speeds.
    fn campbell_panel(&mut self, ui: &mut egui::Ui) {
        use egui_plot::{Line, Plot, Points, VLine};
        if let CampbellState::Computing(rx) = &self.campbell {
            match rx.try_recv() {
                Ok(Ok(c)) => self.campbell = CampbellState::Ready(c),
                Ok(Err(e)) => self.campbell = CampbellState::Failed(e),
                Err(TryRecvError::Disconnected) => {
                    self.campbell =
                        CampbellState::Failed("the Campbell worker ended without a result".into())
                }
                Err(TryRecvError::Empty) => {}
            }
        }
        ui.label(RichText::new("Campbell diagram").strong());
        let c = match &self.campbell {
            CampbellState::Ready(c) => c,
            CampbellState::Computing(_) => {
                ui.label("computing…");
                return;
            }
            CampbellState::Failed(e) => {
                ui.colored_label(
                    Color32::from_rgb(230, 90, 80),
                    format!("not available: {e}"),
                );
                return;
            }
        };
        let current = self.scene.reference_rpm().unwrap_or(self.state.target_rpm);
        let rpm_max = c.rpm.last().copied().unwrap_or(1.0);
        Plot::new("campbell")
            .height(170.0)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .x_axis_label("ωH (rpm)")
            .y_axis_label("Hz")
            .show(ui, |p| {
                for b in &c.branches {
                    let pts: Vec<[f64; 2]> = c
                        .rpm
                        .iter()
                        .zip(&b.freq_hz)
                        .map(|(r, f)| [*r, *f])
                        .collect();
                    p.line(
                        Line::new(format!("mode {}", b.index + 1), pts)
                            .color(Color32::from_gray(170)),
                    );
                }
                for e in &c.excitations {
                    let pts = vec![[0.0, 0.0], [rpm_max, e.hz_per_rev_s * rpm_max / 60.0]];
                    p.line(
                        Line::new(e.label.clone(), pts)
                            .color(Color32::from_rgb(120, 160, 255))
                            .width(1.0),
                    );
                }
                let crit: Vec<[f64; 2]> = c
                    .crossings
                    .iter()
                    .filter(|x| x.excitation.starts_with("1×"))
                    .map(|x| [x.rpm, x.freq_hz])
                    .collect();
                p.points(
                    Points::new("critical speeds", crit)
                        .radius(3.0)
                        .color(Color32::from_rgb(255, 200, 80)),
                );
                p.vline(VLine::new("now", current).color(Color32::from_rgb(255, 90, 90)));
            });
        // Say when a critical speed is being crossed (within 3%).
        if let Some(x) = c
            .crossings
            .iter()
            .filter(|x| x.excitation.starts_with("1×"))
            .find(|x| (x.rpm - current).abs() < 0.03 * x.rpm.max(1.0))
        {
            ui.label(
                RichText::new(format!(
                    "crossing a critical speed: {:.0} rpm ({} meets a {:?} mode at {:.1} Hz)",
                    x.rpm, x.excitation, x.whirl, x.freq_hz
                ))
                .color(Color32::from_rgb(255, 200, 80)),
            );
        }
    }

    fn redraw(&mut self) -> Result<(), ViewerError> {
        self.drain();
        let Some(mut gfx) = self.gfx.take() else {
            return Ok(());
        };
        let result = self.redraw_with(&mut gfx);
        self.gfx = Some(gfx);
        result
    }

    fn redraw_with(&mut self, gfx: &mut Gfx) -> Result<(), ViewerError> {
        let raw = gfx.egui_state.take_egui_input(&gfx.window);
        let ctx = self.ctx.clone();
        let mut scene_rect = egui::Rect::NOTHING;
        let mut layout = None;
        let dropped = self.sim.dropped();
        let info = vec![
            self.state.origin.clone(),
            format!(
                "{}  {:.0} frames/s  sim {:.2}× real time  dropped {}",
                if self.state.paused {
                    "paused"
                } else {
                    "running"
                },
                self.fps,
                self.rt_factor,
                dropped
            ),
        ];
        self.scene.drawing(&mut self.drawing, &info);
        gfx.renderer.style.labels = self.opts.teaching;
        let ppp = ctx.pixels_per_point();
        let full = ctx.run_ui(raw, |ui| {
            // The panel is not filled: the cleared background shows through, which spares a
            // software rasteriser a large blended fill.
            egui::Panel::left("controls")
                .frame(egui::Frame::side_top_panel(ui.style()).fill(Color32::TRANSPARENT))
                .resizable(true)
                .default_size(300.0)
                .show(ui, |ui| self.controls(ui));
            egui::CentralPanel::no_frame().show(ui, |ui| {
                scene_rect = ui.max_rect();
                let resp = ui.allocate_rect(scene_rect, egui::Sense::click_and_drag());
                let d = resp.drag_delta();
                self.camera.yaw -= 0.008 * d.x;
                self.camera.pitch = (self.camera.pitch + 0.008 * d.y).clamp(-1.4, 1.4);
                if resp.hovered() {
                    let s = ui.input(|i| i.smooth_scroll_delta.y);
                    self.camera.zoom = (self.camera.zoom * (1.0 + 0.002 * s)).clamp(0.2, 20.0);
                }
                if resp.double_clicked() {
                    self.camera = Camera::default();
                }
                let px = |v: f32| v * ppp;
                let l = Layout::new(
                    Rect::new(
                        px(scene_rect.min.x),
                        px(scene_rect.min.y),
                        px(scene_rect.width()),
                        px(scene_rect.height()),
                    ),
                    self.drawing.orbits.len(),
                    ppp,
                );
                gfx.renderer
                    .paint_text(ui.painter(), &self.drawing, &l, &self.camera, ppp);
                layout = Some(l);
            });
            if self.help {
                egui::Window::new("Keyboard shortcuts")
                    .collapsible(false)
                    .show(ui.ctx(), |ui| {
                        egui::Grid::new("keys").show(ui, |ui| {
                            for (k, what) in SHORTCUTS {
                                ui.label(RichText::new(*k).strong());
                                ui.label(*what);
                                ui.end_row();
                            }
                        });
                    });
            }
            if self.opts.teaching {
                egui::Window::new("What is on screen")
                    .default_width(340.0)
                    .default_pos(egui::pos2(
                        scene_rect.right() - 360.0,
                        scene_rect.top() + 10.0,
                    ))
                    .show(ui.ctx(), |ui| {
                        for (title, text) in EXPLANATIONS {
                            ui.label(RichText::new(*title).strong());
                            ui.label(*text);
                        }
                    });
            }
        });
        self.handle_keys();
        gfx.egui_state
            .handle_platform_output(&gfx.window, full.platform_output);
        let prims = ctx.tessellate(full.shapes, full.pixels_per_point);
        let Some(layout) = layout else {
            return Ok(());
        };
        let frame = match gfx.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f)
            | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                gfx.surface.configure(&gfx.device, &gfx.config);
                return Ok(());
            }
            _ => return Ok(()),
        };
        let view = frame.texture.create_view(&Default::default());
        let size = [gfx.config.width, gfx.config.height];
        let mut encoder = gfx.device.create_command_encoder(&Default::default());
        let overlay = Overlay {
            primitives: &prims,
            textures: &full.textures_delta,
            pixels_per_point: full.pixels_per_point,
        };
        gfx.renderer.render(
            &gfx.device,
            &gfx.queue,
            &mut encoder,
            Target { view: &view, size },
            &layout,
            &self.drawing,
            &self.camera,
            overlay,
        );
        let last = self.opts.exit_after.is_some_and(|n| self.frames + 1 >= n);
        let capture =
            self.screenshot || self.recording.is_some() || (last && self.opts.last_frame.is_some());
        let from_surface = capture && gfx.copy_src;
        if from_surface {
            let off = offscreen(&mut gfx.capture, &gfx.device, size, gfx.config.format);
            off.copy_from(&mut encoder, &frame.texture);
        }
        gfx.queue.submit([encoder.finish()]);
        gfx.window.pre_present_notify();
        let mut rgba = Vec::new();
        if let (true, Some(off)) = (from_surface, &gfx.capture) {
            off.read(&gfx.device, &mut rgba)?;
        }
        gfx.queue.present(frame);
        if capture {
            // The same frame drawn offscreen: the capture where the surface cannot be read,
            // and, for the last frame, the comparison the window test makes.
            let want_twin = !from_surface || (last && self.opts.last_frame.is_some());
            let mut twin = Vec::new();
            if want_twin {
                let off = offscreen(&mut gfx.twin, &gfx.device, size, gfx.config.format);
                let mut enc = gfx.device.create_command_encoder(&Default::default());
                // Textures were uploaded in the first pass; an empty delta now.
                let none = egui::TexturesDelta::default();
                gfx.renderer.render(
                    &gfx.device,
                    &gfx.queue,
                    &mut enc,
                    Target {
                        view: off.view(),
                        size,
                    },
                    &layout,
                    &self.drawing,
                    &self.camera,
                    Overlay {
                        primitives: &prims,
                        textures: &none,
                        pixels_per_point: full.pixels_per_point,
                    },
                );
                off.copy(&mut enc);
                gfx.queue.submit([enc.finish()]);
                off.read(&gfx.device, &mut twin)?;
                if !from_surface {
                    rgba.clone_from(&twin);
                }
            }
            if self.screenshot {
                self.screenshot = false;
                let stamp = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_millis())
                    .unwrap_or(0);
                let path = PathBuf::from(format!("rotorscope-{stamp}.png"));
                write_png(&path, &rgba, size)?;
                self.state.message = Some((format!("saved {}", path.display()), false));
            }
            if let Some((dir, n)) = &mut self.recording {
                *n += 1;
                write_png(&dir.join(format!("frame_{:05}.png", *n)), &rgba, size)?;
            }
            if last && let Some(p) = &self.opts.last_frame {
                write_png(p, &rgba, size)?;
                write_png(&p.with_extension("offscreen.png"), &twin, size)?;
                self.report.captured_from_surface = from_surface;
            }
        }
        self.frames += 1;
        self.meter();
        Ok(())
    }

    fn meter(&mut self) {
        let now = Instant::now();
        let (t0, f0, s0) = self.last_meter;
        let dt = now.duration_since(t0).as_secs_f64();
        if dt >= 0.5 {
            self.fps = (self.frames - f0) as f64 / dt;
            self.rt_factor = (self.scene.time() - s0).max(0.0) / dt;
            self.last_meter = (now, self.frames, self.scene.time());
        }
        if self.opts.bench.is_some()
            && self.bench_meter.is_none()
            && self.started.elapsed() > Duration::from_secs(1)
        {
            self.bench_meter = Some(Meter {
                start: now,
                frames0: self.frames,
                sim0: self.scene.time(),
            });
        }
    }

    fn finish(&mut self) {
        if let Some(m) = &self.bench_meter {
            let dt = m.start.elapsed().as_secs_f64().max(1e-9);
            self.report.fps = (self.frames - m.frames0) as f64 / dt;
            self.report.real_time_factor = (self.scene.time() - m.sim0) / dt;
        } else {
            self.report.fps = self.fps;
            self.report.real_time_factor = self.rt_factor;
        }
        self.report.frames = self.frames;
        self.report.dropped = self.sim.dropped();
        if let Some(g) = &self.gfx {
            self.report.size = [g.config.width, g.config.height];
        }
        self.sim.stop();
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.gfx.is_none()
            && let Err(e) = self.init_gfx(el)
        {
            self.error = Some(e);
            el.exit();
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if let Some(g) = &mut self.gfx
            && !matches!(event, WindowEvent::Destroyed)
        {
            let resp = g.egui_state.on_window_event(&g.window, &event);
            if resp.repaint {
                g.window.request_redraw();
            }
        }
        match event {
            WindowEvent::CloseRequested => el.exit(),
            // Destroyed from outside (not through the close button): nothing may touch it.
            WindowEvent::Destroyed => {
                self.gfx = None;
                el.exit();
            }
            WindowEvent::KeyboardInput { event, .. }
                if event.logical_key
                    == winit::keyboard::Key::Named(winit::keyboard::NamedKey::Escape)
                    && !self.ctx.egui_wants_keyboard_input() =>
            {
                el.exit()
            }
            WindowEvent::Resized(size) => {
                if let Some(g) = &mut self.gfx
                    && size.width > 0
                    && size.height > 0
                {
                    g.config.width = size.width;
                    g.config.height = size.height;
                    g.surface.configure(&g.device, &g.config);
                }
            }
            WindowEvent::RedrawRequested => {
                let minimised = self
                    .gfx
                    .as_ref()
                    .is_some_and(|g| g.config.width == 0 || g.config.height == 0);
                if !minimised && let Err(e) = self.redraw() {
                    self.error = Some(e);
                    el.exit();
                }
                if self.opts.exit_after.is_some_and(|n| self.frames >= n)
                    || self
                        .opts
                        .bench
                        .is_some_and(|s| self.started.elapsed().as_secs_f64() >= s + 1.0)
                {
                    el.exit();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _el: &ActiveEventLoop) {
        if let Some(g) = &self.gfx {
            g.window.request_redraw();
        }
    }
}

/// Opens the viewer and runs it until the window closes (or `exit_after` / `bench` ends it).
pub fn run(opts: ViewerOptions) -> Result<ViewerReport, ViewerError> {
    let event_loop = EventLoop::new().map_err(|e| ViewerError::NoWindow(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = App::new(opts)?;
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewerError::NoWindow(e.to_string()))?;
    app.finish();
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    Ok(app.report.clone())
}
