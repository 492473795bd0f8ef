//! What the viewer and the export draw, as plain geometry: the simulation side of the
//! renderer boundary (no GPU, window or UI types here).
//!
//! A [`Scene`] is fed the simulation's [`Frame`]s and keeps a bounded history of the
//! sub-frame samples (orbit trails, the spectrum's sliding window). [`Scene::drawing`] turns
//! the latest state into a [`Drawing`]: shaft centrelines with radii (world metres, the
//! deflection exaggerated), disks, bearing races and balls, orbit traces in µm with
//! once-per-revolution markers, an amplitude spectrum in µm with its excitation lines, and the
//! overlay's text. The renderer (`crate::render`) turns a `Drawing` into GPU buffers.
//!
//! World frame: `X` is the rotor axis (model `z`), `Y` is up (model `y`), `Z = −x`, a proper
//! rotation of the model frame, so the view's whirl direction is the model's.

use std::collections::VecDeque;
use std::f64::consts::TAU;
use std::sync::Arc;

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

use crate::model::{BearingKind, GlobalNode, Model, Segment};
use crate::sim::Frame;

/// Points a shaft element is divided into for drawing (cubic Hermite interpolation of the
/// nodal displacements and slopes, the beam element's own shape functions).
const SUBDIVISIONS: usize = 6;
/// Most points drawn in one orbit trail.
const MAX_TRAIL_POINTS: usize = 600;
/// Longest trail, s (caps the trail at low speed).
const MAX_TRAIL_SECONDS: f64 = 1.0;
/// Apparent size of the largest deflection, as a fraction of the rotor system's length.
const TARGET_DEFLECTION: f64 = 0.05;

/// LP blue, HP orange, then more for further rotors (linear RGB, alpha).
const ROTOR_COLORS: [[f32; 4]; 4] = [
    [0.16, 0.33, 0.75, 1.0],
    [0.90, 0.42, 0.10, 1.0],
    [0.25, 0.60, 0.30, 1.0],
    [0.55, 0.30, 0.65, 1.0],
];

/// Why a scene cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A node was named that the model does not have.
    #[error("{0}")]
    Node(String),
    /// The model cannot be drawn.
    #[error("{0}")]
    Model(String),
}

/// What a scene shows.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneOptions {
    /// Nodes with an orbit panel.
    pub orbit_nodes: Vec<GlobalNode>,
    /// Node whose spectrum is shown.
    pub spectrum_node: GlobalNode,
    /// Full (two-sided, `x + j·y`: forward whirl at positive, backward at negative
    /// frequencies) instead of the half spectrum of `x`.
    pub full_spectrum: bool,
    /// Keep a waterfall of past spectra (one row every [`WATERFALL_INTERVAL`] s).
    pub waterfall: bool,
    /// Revolutions of the node's own rotor kept in an orbit trail.
    pub trail_revolutions: f64,
    /// Length of the spectrum's sliding window, s.
    pub spectrum_window: f64,
    /// The highest reference speed the run reaches, rpm (sizes the spectrum's band).
    pub max_rpm: f64,
    /// Deflection exaggeration; `None` chooses one from the motion.
    pub exaggeration: Option<f64>,
}

impl SceneOptions {
    /// Orbits of the first disk, the first bolted joint and the last disk (the paper's disk
    /// 1, joint and disk 5); the spectrum of the joint (else the first disk).
    pub fn defaults(model: &Model, max_rpm: f64) -> Self {
        let disks: Vec<GlobalNode> = model
            .rotors
            .iter()
            .enumerate()
            .flat_map(|(ri, r)| r.disks.iter().map(move |d| (ri, d.node)))
            .map(|(ri, n)| model.node(ri, n))
            .collect();
        let joint = model.first_joint().map(|(ri, n, _)| model.node(ri, n));
        let mut orbit_nodes = Vec::new();
        for n in [disks.first().copied(), joint, disks.last().copied()]
            .into_iter()
            .flatten()
        {
            if !orbit_nodes.contains(&n) {
                orbit_nodes.push(n);
            }
        }
        if orbit_nodes.is_empty() {
            orbit_nodes.push(model.node(0, model.rotors[0].n_nodes() / 2));
        }
        let spectrum_node = joint.unwrap_or(orbit_nodes[0]);
        Self {
            orbit_nodes,
            spectrum_node,
            full_spectrum: false,
            waterfall: false,
            trail_revolutions: 3.0,
            spectrum_window: 1.0,
            max_rpm,
            exaggeration: None,
        }
    }
}

/// A shaft drawn as a tube along a centreline.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tube {
    /// Centreline points, world m.
    pub points: Vec<[f32; 3]>,
    /// Radius at each point, m.
    pub radius: Vec<f32>,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
    /// Rotation angle of the shaft, rad (the renderer draws stripes that turn with it).
    pub spin: f32,
    /// Drawn see-through (an outer spool around an inner one).
    pub translucent: bool,
}

/// An annular body: a disk, a joint flange or a bearing race.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Annulus {
    /// Centre, world m.
    pub center: [f32; 3],
    /// Unit axis.
    pub axis: [f32; 3],
    /// Inner radius, m.
    pub inner_radius: f32,
    /// Outer radius, m.
    pub outer_radius: f32,
    /// Axial thickness, m.
    pub thickness: f32,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
    /// Rotation angle, rad (stripes), or `None` for a body drawn plain.
    pub spin: Option<f32>,
}

/// A sphere (a bearing ball).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Ball {
    /// Centre, world m.
    pub center: [f32; 3],
    /// Radius, m.
    pub radius: f32,
    /// Colour (linear RGB, alpha).
    pub color: [f32; 4],
}

/// A label attached to a point of the 3D scene.
#[derive(Debug, Clone, PartialEq)]
pub struct Label3d {
    /// Text.
    pub text: String,
    /// Anchor, world m.
    pub at: [f32; 3],
}

/// One orbit panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OrbitPanel {
    /// Title, e.g. `disk 1 (LP:3)`.
    pub title: String,
    /// Trail `(x, y)`, µm, oldest first.
    pub points: Vec<[f32; 2]>,
    /// Once-per-revolution positions of the node's own rotor, µm, oldest first.
    pub markers: Vec<[f32; 2]>,
    /// Half width of the panel's axes, µm.
    pub half_range: f32,
    /// Largest radius along the trail, µm.
    pub peak: f32,
    /// Colour of the node's rotor (linear RGB, alpha).
    pub color: [f32; 4],
}

/// A frequency line in the spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct FreqMarker {
    /// Short label: `fL`, `2fH`, `fH+fL`, `BP1`, ...
    pub label: String,
    /// Frequency, Hz (negative: backward whirl, in a full spectrum).
    pub freq: f32,
}

/// The spectrum panel.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpectrumPanel {
    /// Title.
    pub title: String,
    /// Bin frequencies, Hz, ascending.
    pub freq: Vec<f32>,
    /// Amplitudes, µm.
    pub amplitude: Vec<f32>,
    /// Frequency axis range, Hz.
    pub f_range: [f32; 2],
    /// Excitation lines.
    pub markers: Vec<FreqMarker>,
    /// Whether the window is full yet (otherwise the panel says it is filling).
    pub ready: bool,
    /// Past spectra on the same bins, oldest first (empty unless the waterfall is on).
    pub waterfall: Vec<WaterfallRow>,
}

/// One row of the waterfall.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WaterfallRow {
    /// Time, s.
    pub time: f32,
    /// Reference speed then, rpm.
    pub rpm: f32,
    /// Amplitudes on [`SpectrumPanel::freq`], µm.
    pub amplitude: Vec<f32>,
}

/// Simulated time between waterfall rows, s.
pub const WATERFALL_INTERVAL: f64 = 0.05;
/// Rows in the waterfall.
pub const WATERFALL_ROWS: usize = 60;

/// A vertical scale bar in the 3D view: its two ends (world m) and what length it shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ScaleBar {
    /// Lower end, world m.
    pub from: [f32; 3],
    /// Upper end, world m.
    pub to: [f32; 3],
    /// Its meaning, e.g. `20 µm`.
    pub label: String,
}

/// Everything one picture shows, in plain numbers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Drawing {
    /// Shafts.
    pub tubes: Vec<Tube>,
    /// Disks, joint flanges and bearing races.
    pub bodies: Vec<Annulus>,
    /// Bearing balls.
    pub balls: Vec<Ball>,
    /// Names of the parts (shown in teaching mode).
    pub labels: Vec<Label3d>,
    /// Orbit panels.
    pub orbits: Vec<OrbitPanel>,
    /// The spectrum panel.
    pub spectrum: SpectrumPanel,
    /// Text overlay lines.
    pub overlay: Vec<String>,
    /// The deflection scale bar.
    pub scale_bar: Option<ScaleBar>,
    /// Bounds of the undeflected scene, world m (for the camera).
    pub bounds: [[f32; 3]; 2],
}

/// A part of the machine, as drawn.
#[derive(Debug, Clone)]
struct RotorShape {
    /// Display radius at each node, m.
    radius: Vec<f64>,
    translucent: bool,
}

/// The simulation's state as a scene: feed it frames, ask it for drawings.
pub struct Scene {
    model: Model,
    opts: SceneOptions,
    shapes: Vec<RotorShape>,
    disk_radius: Vec<Vec<f64>>,
    length: f64,
    dt: f64,
    /// Trace row width: orbit x/y pairs, spectrum x/y, then one angle per rotor.
    width: usize,
    trace_dofs: Vec<usize>,
    rows: VecDeque<f64>,
    times: VecDeque<f64>,
    capacity: usize,
    // Latest state.
    q: Vec<f64>,
    time: f64,
    angle: Vec<f64>,
    speed: Vec<f64>,
    joint_k: f64,
    // Automatic scales.
    exaggeration: f64,
    peak: f64,
    orbit_range: Vec<f64>,
    // Spectrum.
    decimation: usize,
    n_fft: usize,
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    buf: Vec<Complex64>,
    scratch: Vec<Complex64>,
    frames: u64,
    waterfall: VecDeque<WaterfallRow>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("model", &self.model.name)
            .field("opts", &self.opts)
            .finish_non_exhaustive()
    }
}

/// The largest `{1, 2, 5}·10^k` not above `x` (`x > 0`).
pub fn nice_floor(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    p * if m >= 5.0 {
        5.0
    } else if m >= 2.0 {
        2.0
    } else {
        1.0
    }
}

/// The smallest `{1, 2, 5}·10^k` not below `x` (`x > 0`).
pub fn nice_ceil(x: f64) -> f64 {
    let p = 10f64.powf(x.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|v| *v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

fn world(z: f64, x: f64, y: f64, e: f64) -> [f32; 3] {
    [z as f32, (y * e) as f32, (-x * e) as f32]
}

fn normalize(v: [f64; 3]) -> [f32; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-30);
    [(v[0] / n) as f32, (v[1] / n) as f32, (v[2] / n) as f32]
}

/// Scales a colour's RGB.
fn shade(c: [f32; 4], k: f32) -> [f32; 4] {
    [c[0] * k, c[1] * k, c[2] * k, c[3]]
}

/// Secant stiffness as a colour: green at the first stage `k1`, red at the second `k2`.
pub fn stiffness_color(k: f64, k1: f64, k2: f64) -> [f32; 4] {
    let t = if (k1 - k2).abs() > 0.0 {
        ((k - k2) / (k1 - k2)).clamp(0.0, 1.0) as f32
    } else {
        1.0
    };
    [
        0.85 * (1.0 - t) + 0.10 * t,
        0.12 * (1.0 - t) + 0.70 * t,
        0.10,
        1.0,
    ]
}

impl Scene {
    /// A scene of `model` stepped with time step `model.integrator.dt`.
    pub fn new(model: &Model, opts: SceneOptions) -> Result<Self, SceneError> {
        let dt = model.integrator.dt;
        if dt.is_nan() || dt <= 0.0 {
            return Err(SceneError::Model(format!(
                "integrator.dt = {dt}: must be > 0"
            )));
        }
        for n in opts.orbit_nodes.iter().chain([&opts.spectrum_node]) {
            if n.rotor >= model.rotors.len() || n.node >= model.rotors[n.rotor].n_nodes() {
                return Err(SceneError::Node(format!("node {n:?} is not in the model")));
            }
        }
        if !opts.spectrum_window.is_finite() || opts.spectrum_window <= 0.0 {
            return Err(SceneError::Model(format!(
                "spectrum window {} s: must be > 0",
                opts.spectrum_window
            )));
        }
        // Display radii: the real ones, except that a rotor lying axially inside an earlier
        // one is drawn as a see-through shell around it.
        let mut shapes: Vec<RotorShape> = Vec::new();
        for (ri, r) in model.rotors.iter().enumerate() {
            let mut radius: Vec<f64> = (0..r.n_nodes())
                .map(|i| 0.5 * r.outer_diameter_at(i))
                .collect();
            let mut translucent = false;
            for (i, rad) in radius.iter_mut().enumerate() {
                let z = r.node_z[i];
                let mut inner: f64 = 0.0;
                for (pj, p) in model.rotors[..ri].iter().enumerate() {
                    let (z0, z1) = (p.node_z[0], p.node_z[p.n_nodes() - 1]);
                    if z >= z0 - 1e-9 && z <= z1 + 1e-9 {
                        for (k, pz) in p.node_z.iter().enumerate() {
                            if (pz - z).abs() <= 0.25 * (z1 - z0) {
                                inner = inner.max(shapes[pj].radius[k]);
                            }
                        }
                    }
                }
                if inner > 0.0 && *rad < 1.35 * inner {
                    *rad = 1.35 * inner;
                    translucent = true;
                }
            }
            // Nodes next to joints carry no beam of their own: take the neighbour's radius.
            for i in 0..radius.len() {
                if radius[i] == 0.0 {
                    radius[i] = radius
                        .get(i.wrapping_sub(1))
                        .copied()
                        .filter(|r| *r > 0.0)
                        .or_else(|| radius.get(i + 1).copied())
                        .unwrap_or(0.01);
                }
            }
            shapes.push(RotorShape {
                radius,
                translucent,
            });
        }
        let disk_radius = model
            .rotors
            .iter()
            .zip(&shapes)
            .map(|(r, s)| {
                r.disks
                    .iter()
                    .map(|d| {
                        let phys = if d.body.mass > 0.0 {
                            (2.0 * d.body.jp / d.body.mass).max(0.0).sqrt()
                        } else {
                            0.0
                        };
                        phys.max(1.8 * s.radius[d.node])
                    })
                    .collect()
            })
            .collect();
        let (z_min, z_max) = model.axial_span();
        let length = (z_max - z_min).max(1e-3);

        let mut trace_dofs = Vec::new();
        for n in opts.orbit_nodes.iter().chain([&opts.spectrum_node]) {
            trace_dofs.push(n.dof());
            trace_dofs.push(n.dof() + 1);
        }
        let width = trace_dofs.len() + model.rotors.len() + 1;

        // The spectrum band: up to the fastest excitation at the top speed, with margin;
        // samples decimated to a rate that resolves it.
        let f_top = model.fastest_excitation_hz(opts.max_rpm.abs().max(1.0)) * 1.25;
        let decimation = ((1.0 / (2.0 * f_top.max(1.0) * dt)).floor() as usize).max(1);
        let n_fft = ((opts.spectrum_window / (dt * decimation as f64)).round() as usize).max(16);
        let trail_rows = (MAX_TRAIL_SECONDS / dt).ceil() as usize;
        let capacity = (n_fft * decimation).max(trail_rows) + 1;
        let fft = FftPlanner::new().plan_fft_forward(n_fft);
        let scratch = vec![Complex64::default(); fft.get_inplace_scratch_len()];
        let window = (0..n_fft)
            .map(|i| 0.5 - 0.5 * (TAU * i as f64 / n_fft as f64).cos())
            .collect();
        Ok(Self {
            model: model.clone(),
            shapes,
            disk_radius,
            length,
            dt,
            width,
            trace_dofs,
            rows: VecDeque::with_capacity(capacity * width),
            times: VecDeque::with_capacity(capacity),
            capacity,
            q: vec![0.0; model.n_dof()],
            time: 0.0,
            angle: vec![0.0; model.rotors.len()],
            speed: vec![0.0; model.rotors.len()],
            joint_k: model
                .first_joint()
                .map(|(_, _, j)| j.k_theta1)
                .unwrap_or(0.0),
            exaggeration: opts.exaggeration.unwrap_or(0.0),
            peak: 0.0,
            orbit_range: vec![0.0; opts.orbit_nodes.len()],
            decimation,
            n_fft,
            fft,
            window,
            buf: vec![Complex64::default(); n_fft],
            scratch,
            frames: 0,
            waterfall: VecDeque::with_capacity(WATERFALL_ROWS),
            opts,
        })
    }

    /// The DOF the simulation must trace at every step ([`crate::sim::SimConfig::trace_dofs`]).
    pub fn trace_dofs(&self) -> &[usize] {
        &self.trace_dofs
    }

    /// The options in use.
    pub fn options(&self) -> &SceneOptions {
        &self.opts
    }

    /// The model drawn.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The deflection exaggeration in use.
    pub fn exaggeration(&self) -> f64 {
        self.exaggeration
    }

    /// Time of the latest frame, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The reference speed in the latest frame, rpm (from the first rotor that turns).
    pub fn reference_rpm(&self) -> Option<f64> {
        let i = self
            .model
            .rotors
            .iter()
            .position(|r| r.speed_ratio != 0.0)?;
        Some(self.speed[i] / self.model.rotors[i].speed_ratio * 60.0 / TAU)
    }

    /// Frames taken in.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Forgets the history (after a restart or a gap in the stream).
    pub fn clear_history(&mut self) {
        self.rows.clear();
        self.times.clear();
        self.waterfall.clear();
    }

    /// Turns the waterfall on or off.
    pub fn set_waterfall(&mut self, on: bool) {
        self.opts.waterfall = on;
        if !on {
            self.waterfall.clear();
        }
    }

    /// Sets the exaggeration (`None`: automatic).
    pub fn set_exaggeration(&mut self, e: Option<f64>) {
        self.opts.exaggeration = e;
        if let Some(e) = e {
            self.exaggeration = e;
        }
    }

    /// Takes in a frame of a simulation traced with [`Scene::trace_dofs`].
    pub fn push(&mut self, frame: &Frame) {
        self.frames += 1;
        self.time = frame.time;
        if frame.q.len() == self.q.len() {
            self.q.copy_from_slice(&frame.q);
        }
        for (a, b) in self.angle.iter_mut().zip(&frame.angle) {
            *a = *b;
        }
        for (a, b) in self.speed.iter_mut().zip(&frame.speed) {
            *a = *b;
        }
        if frame.joint_k > 0.0 {
            self.joint_k = frame.joint_k;
        }
        let w = self.width - 1;
        let n_rows = frame.trace_time.len();
        if frame.trace.len() == n_rows * w {
            // A gap (frames dropped by a lossy stream, or a restart) breaks the history.
            if let (Some(&last), Some(&first)) = (self.times.back(), frame.trace_time.first())
                && (first - last > 1.5 * self.dt || first < last)
            {
                self.clear_history();
            }
            for (i, &t) in frame.trace_time.iter().enumerate() {
                if self.times.len() == self.capacity {
                    self.times.pop_front();
                    self.rows.drain(..self.width);
                }
                self.times.push_back(t);
                self.rows.push_back(t);
                self.rows.extend(&frame.trace[i * w..(i + 1) * w]);
            }
        }
        // Automatic exaggeration from a slowly decaying peak deflection.
        let mut now: f64 = 0.0;
        for node in self.q.chunks_exact(4) {
            now = now.max((node[0] * node[0] + node[1] * node[1]).sqrt());
        }
        self.peak = (self.peak * 0.995).max(now);
        if self.opts.exaggeration.is_none() && self.peak > 0.0 {
            let want = nice_floor(TARGET_DEFLECTION * self.length / self.peak);
            if self.exaggeration <= 0.0
                || want > 2.5 * self.exaggeration
                || want < self.exaggeration / 2.5
            {
                self.exaggeration = want;
            }
        }
        if self.exaggeration <= 0.0 {
            self.exaggeration = 1000.0;
        }
    }

    /// Value `c` of trace row `i` (0 = oldest).
    fn row(&self, i: usize, c: usize) -> f64 {
        self.rows[i * self.width + 1 + c]
    }

    /// Node displacement `(x, y, α, β)`.
    fn dofs(&self, n: GlobalNode) -> [f64; 4] {
        let d = n.dof();
        [self.q[d], self.q[d + 1], self.q[d + 2], self.q[d + 3]]
    }

    /// Deflected centre of a node and its shaft axis direction, world.
    fn node_pose(&self, n: GlobalNode) -> ([f32; 3], [f32; 3]) {
        let e = self.exaggeration;
        let z = self.model.rotors[n.rotor].node_z[n.node];
        let [x, y, a, b] = self.dofs(n);
        // dx/dz = β, dy/dz = −α; world axis (1, dy/dz·e, −dx/dz·e).
        (world(z, x, y, e), normalize([1.0, -a * e, -b * e]))
    }

    /// Fills `out` with the latest state. `info` lines are appended to the overlay.
    pub fn drawing(&mut self, out: &mut Drawing, info: &[String]) {
        let e = self.exaggeration;
        out.tubes
            .resize_with(self.model.rotors.len(), Tube::default);
        out.bodies.clear();
        out.balls.clear();
        out.labels.clear();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let mut grow = |p: [f32; 3], r: f32| {
            for k in 0..3 {
                let (a, b) = if k == 0 { (p[k], p[k]) } else { (-r, r) };
                lo[k] = lo[k].min(a);
                hi[k] = hi[k].max(b);
            }
        };
        for (ri, r) in self.model.rotors.iter().enumerate() {
            let shape = &self.shapes[ri];
            let tube = &mut out.tubes[ri];
            tube.points.clear();
            tube.radius.clear();
            tube.color = ROTOR_COLORS[ri % ROTOR_COLORS.len()];
            if shape.translucent {
                tube.color[3] = 0.45;
            }
            tube.translucent = shape.translucent;
            tube.spin = self.angle[ri].rem_euclid(TAU) as f32;
            for (s, seg) in r.segments.iter().enumerate() {
                let (n1, n2) = (self.model.node(ri, s), self.model.node(ri, s + 1));
                let (a, b) = (self.dofs(n1), self.dofs(n2));
                let (z1, z2) = (r.node_z[s], r.node_z[s + 1]);
                let l = z2 - z1;
                let pieces = match seg {
                    Segment::Beam(_) => SUBDIVISIONS,
                    Segment::Joint { .. } => 1,
                };
                let first = if s == 0 { 0 } else { 1 };
                for k in first..=pieces {
                    let xi = k as f64 / pieces as f64;
                    let (x, y) = if matches!(seg, Segment::Beam(_)) {
                        let h1 = 1.0 - 3.0 * xi * xi + 2.0 * xi * xi * xi;
                        let h2 = l * (xi - 2.0 * xi * xi + xi * xi * xi);
                        let h3 = 3.0 * xi * xi - 2.0 * xi * xi * xi;
                        let h4 = l * (-xi * xi + xi * xi * xi);
                        (
                            h1 * a[0] + h2 * a[3] + h3 * b[0] + h4 * b[3],
                            h1 * a[1] - h2 * a[2] + h3 * b[1] - h4 * b[2],
                        )
                    } else {
                        (a[0] + xi * (b[0] - a[0]), a[1] + xi * (b[1] - a[1]))
                    };
                    let rad = shape.radius[s] + xi * (shape.radius[s + 1] - shape.radius[s]);
                    let p = world(z1 + xi * l, x, y, e);
                    tube.points.push(p);
                    tube.radius.push(rad as f32);
                    grow(p, rad as f32);
                }
            }
            // The first rotor is named a quarter along (clear of the others), the rest at
            // their middle.
            let at = if ri == 0 {
                r.n_nodes() / 4
            } else {
                r.n_nodes() / 2
            };
            out.labels.push(Label3d {
                text: format!("{} rotor", r.name),
                at: [r.node_z[at] as f32, -(1.4 * shape.radius[at]) as f32, 0.0],
            });
            // Disks.
            for (di, d) in r.disks.iter().enumerate() {
                let n = self.model.node(ri, d.node);
                let (c, axis) = self.node_pose(n);
                let ro = self.disk_radius[ri][di];
                grow(c, ro as f32);
                out.bodies.push(Annulus {
                    center: c,
                    axis,
                    inner_radius: shape.radius[d.node] as f32,
                    outer_radius: ro as f32,
                    thickness: (0.018 * self.length) as f32,
                    color: shade(ROTOR_COLORS[ri % ROTOR_COLORS.len()], 0.55),
                    spin: Some(self.angle[ri].rem_euclid(TAU) as f32),
                });
                // Disks at the same place (either side of a joint) share one label.
                let same = r.disks[..di]
                    .iter()
                    .any(|o| (r.node_z[o.node] - r.node_z[d.node]).abs() < 1e-9);
                if let Some(l) = out
                    .labels
                    .iter_mut()
                    .rev()
                    .find(|l| same && (l.at[0] - c[0]).abs() < 1e-6)
                {
                    l.text = format!("{}, {}", l.text, d.name);
                } else {
                    out.labels.push(Label3d {
                        text: d.name.clone(),
                        at: [c[0], c[1] + ro as f32 * 1.1, c[2]],
                    });
                }
            }
            // Bolted joints: a collar coloured by the secant stiffness, standing out of any
            // disk mounted at the joint.
            for (jn, j) in r.joints() {
                let color = stiffness_color(self.joint_k, j.k_theta1, j.k_theta2);
                let rad = shape.radius[jn].max(shape.radius[jn + 1]);
                let mut outer = 1.6 * rad;
                for (di, d) in r.disks.iter().enumerate() {
                    if d.node == jn || d.node == jn + 1 {
                        outer = outer.max(1.15 * self.disk_radius[ri][di]);
                    }
                }
                let (c1, axis) = self.node_pose(self.model.node(ri, jn));
                let (c2, _) = self.node_pose(self.model.node(ri, jn + 1));
                let c = [
                    0.5 * (c1[0] + c2[0]),
                    0.5 * (c1[1] + c2[1]),
                    0.5 * (c1[2] + c2[2]),
                ];
                out.bodies.push(Annulus {
                    center: c,
                    axis,
                    inner_radius: rad as f32,
                    outer_radius: outer as f32,
                    thickness: (0.007 * self.length) as f32,
                    color,
                    spin: None,
                });
                grow(c, outer as f32);
                out.labels.push(Label3d {
                    text: "bolted joint".into(),
                    at: [c[0], c[1] - (1.1 * outer) as f32, c[2]],
                });
            }
        }
        // Bearings: the outer race (fixed, or on the outer rotor), balls at the cage angle.
        for b in &self.model.bearings {
            let inner_r = self.shapes[b.inner.rotor].radius[b.inner.node];
            let (ci, _) = self.node_pose(b.inner);
            let (clearance, n_balls, cage) = match &b.kind {
                BearingKind::Hertz(h) => {
                    let th_i = self.angle[b.inner.rotor];
                    let th_o = b.outer.map(|o| self.angle[o.rotor]).unwrap_or(0.0);
                    (h.clearance, h.n_balls, h.cage_speed(th_i, th_o))
                }
                BearingKind::Linear { .. } => (0.0, 0, 0.0),
            };
            let (co, outer_r) = match b.outer {
                Some(o) => (self.node_pose(o).0, self.shapes[o.rotor].radius[o.node]),
                None => {
                    let z = self.model.rotors[b.inner.rotor].node_z[b.inner.node];
                    (world(z, 0.0, 0.0, e), inner_r * 1.35)
                }
            };
            let gap = (clearance * e).min(0.3 * inner_r);
            let ball_r = 0.5 * (outer_r - inner_r).max(0.2 * inner_r);
            let race_in = inner_r + 2.0 * ball_r + gap;
            let t = (0.02 * self.length) as f32;
            out.bodies.push(Annulus {
                center: co,
                axis: [1.0, 0.0, 0.0],
                inner_radius: race_in as f32,
                outer_radius: (race_in + 0.35 * inner_r) as f32,
                thickness: t,
                color: [0.55, 0.55, 0.58, 1.0],
                spin: None,
            });
            grow(co, (race_in + 0.35 * inner_r) as f32);
            for k in 0..n_balls {
                let a = cage + TAU * k as f64 / n_balls as f64;
                let rr = inner_r + ball_r;
                // Ball centres on the inner race's circle, in the model's x–y plane.
                let (x, y) = (rr * a.cos(), rr * a.sin());
                out.balls.push(Ball {
                    center: [ci[0], ci[1] + y as f32, ci[2] - x as f32],
                    radius: (0.8 * ball_r) as f32,
                    color: [0.80, 0.80, 0.84, 1.0],
                });
            }
            let name = if b.outer.is_some() {
                format!("{} (intershaft)", b.name)
            } else {
                b.name.clone()
            };
            out.labels.push(Label3d {
                text: name,
                at: [co[0], co[1] - (race_in + 0.6 * inner_r) as f32, co[2]],
            });
        }
        out.bounds = [lo, hi];

        // Scale bar: a nice deflection near the largest one, at the left end.
        if self.peak > 0.0 {
            let s = nice_floor(self.peak);
            let z = lo[0] - 0.07 * self.length as f32;
            out.scale_bar = Some(ScaleBar {
                from: [z, 0.0, 0.0],
                to: [z, (s * e) as f32, 0.0],
                label: format_length(s),
            });
        } else {
            out.scale_bar = None;
        }

        self.orbits(out);
        self.spectrum(out);

        out.overlay.clear();
        out.overlay
            .push(format!("{}   t = {:.3} s", self.model.name, self.time));
        let rpm: Vec<String> = self
            .model
            .rotors
            .iter()
            .zip(&self.speed)
            .map(|(r, w)| format!("ω{} = {:.0} rpm", r.name, w * 60.0 / TAU))
            .collect();
        out.overlay.push(rpm.join("   "));
        if self.model.rotors.len() == 2 && self.speed[1] != 0.0 {
            out.overlay.push(format!(
                "ω{}/ω{} = {:.3}",
                self.model.rotors[0].name,
                self.model.rotors[1].name,
                self.model.rotors[0].speed_ratio / self.model.rotors[1].speed_ratio
            ));
        }
        if let Some((p, o)) = out.orbits.first().zip(self.opts.orbit_nodes.first()) {
            out.overlay.push(format!(
                "amplitude {}: {:.2} µm",
                self.model.node_label(*o),
                p.peak
            ));
        }
        if let Some((_, _, j)) = self.model.first_joint() {
            out.overlay.push(format!(
                "joint k = {:.3e} N·m/rad ({})",
                self.joint_k,
                if self.joint_k < j.k_theta1 * (1.0 - 1e-9) {
                    "2nd stage"
                } else {
                    "1st stage"
                }
            ));
        }
        out.overlay.push(format!("deflection ×{}", format_count(e)));
        out.overlay.extend(info.iter().cloned());
    }

    fn orbits(&mut self, out: &mut Drawing) {
        let n_rows = self.times.len();
        out.orbits
            .resize_with(self.opts.orbit_nodes.len(), OrbitPanel::default);
        for k in 0..self.opts.orbit_nodes.len() {
            let node = self.opts.orbit_nodes[k];
            let panel = &mut out.orbits[k];
            panel.points.clear();
            panel.markers.clear();
            let rotor = node.rotor;
            let w = self.speed[rotor].abs();
            let dur = if w > 1e-3 {
                (self.opts.trail_revolutions * TAU / w).min(MAX_TRAIL_SECONDS)
            } else {
                MAX_TRAIL_SECONDS
            };
            let rows = ((dur / self.dt).ceil() as usize).min(n_rows);
            let start = n_rows - rows;
            let step = rows.div_ceil(MAX_TRAIL_POINTS).max(1);
            let angle_c = self.trace_dofs.len() + rotor;
            let mut peak: f64 = 0.0;
            let mut prev_rev = None;
            for i in start..n_rows {
                let (x, y) = (self.row(i, 2 * k) * 1e6, self.row(i, 2 * k + 1) * 1e6);
                peak = peak.max((x * x + y * y).sqrt());
                if (i - start).is_multiple_of(step) || i + 1 == n_rows {
                    panel.points.push([x as f32, y as f32]);
                }
                let rev = (self.row(i, angle_c) / TAU).floor();
                if prev_rev.is_some_and(|p| p != rev) {
                    panel.markers.push([x as f32, y as f32]);
                }
                prev_rev = Some(rev);
            }
            // Axes: a nice half range that grows at once and shrinks only when far too big.
            let want = nice_ceil((peak * 1.1).max(1e-3));
            let cur = self.orbit_range[k];
            if cur <= 0.0 || want > cur || want < 0.45 * cur {
                self.orbit_range[k] = want;
            }
            panel.half_range = self.orbit_range[k] as f32;
            panel.peak = peak as f32;
            panel.color = ROTOR_COLORS[rotor % ROTOR_COLORS.len()];
            let mut names: Vec<&str> = self.model.rotors[rotor]
                .disks
                .iter()
                .filter(|d| d.node == node.node)
                .map(|d| d.name.as_str())
                .collect();
            if self.model.rotors[rotor]
                .joints()
                .any(|(n, _)| n == node.node || n + 1 == node.node)
            {
                names.push("joint");
            }
            panel.title = if names.is_empty() {
                self.model.node_label(node)
            } else {
                format!("{} ({})", names.join(", "), self.model.node_label(node))
            };
        }
    }

    fn spectrum(&mut self, out: &mut Drawing) {
        let sp = &mut out.spectrum;
        let k = self.opts.orbit_nodes.len();
        let n_rows = self.times.len();
        let need = self.n_fft * self.decimation;
        let fs = 1.0 / (self.dt * self.decimation as f64);
        let df = fs / self.n_fft as f64;
        sp.title = format!(
            "{} spectrum of {}, µm (window {:.2} s, Δf {:.2} Hz)",
            if self.opts.full_spectrum { "full" } else { "x" },
            self.model.node_label(self.opts.spectrum_node),
            self.n_fft as f64 / fs,
            df
        );
        sp.freq.clear();
        sp.amplitude.clear();
        sp.ready = n_rows >= need;
        if sp.ready {
            let start = n_rows - need;
            let mut mean = Complex64::default();
            for i in 0..self.n_fft {
                let r = start + i * self.decimation;
                let x = self.row(r, 2 * k);
                let y = if self.opts.full_spectrum {
                    self.row(r, 2 * k + 1)
                } else {
                    0.0
                };
                self.buf[i] = Complex64::new(x, y);
                mean += self.buf[i];
            }
            mean /= self.n_fft as f64;
            let mut gain = 0.0;
            for (b, w) in self.buf.iter_mut().zip(&self.window) {
                *b = (*b - mean) * w;
                gain += w;
            }
            self.fft
                .process_with_scratch(&mut self.buf, &mut self.scratch);
            let n = self.n_fft;
            let half = n / 2;
            let scale = 1e6 / gain;
            if self.opts.full_spectrum {
                // Negative frequencies first, ascending.
                for i in (1..half).rev() {
                    sp.freq.push(-(i as f64 * df) as f32);
                    sp.amplitude.push((self.buf[n - i].norm() * scale) as f32);
                }
                for i in 0..half {
                    sp.freq.push((i as f64 * df) as f32);
                    sp.amplitude.push((self.buf[i].norm() * scale) as f32);
                }
            } else {
                for i in 0..=half {
                    let s = if i == 0 || i == half { 1.0 } else { 2.0 };
                    sp.freq.push((i as f64 * df) as f32);
                    sp.amplitude.push((self.buf[i].norm() * scale * s) as f32);
                }
            }
        }
        // Waterfall: a row every interval of simulated time, the oldest dropped.
        sp.waterfall.clear();
        if self.opts.waterfall {
            if sp.ready
                && self
                    .waterfall
                    .back()
                    .is_none_or(|r| self.time - r.time as f64 >= WATERFALL_INTERVAL)
            {
                let mut row = if self.waterfall.len() == WATERFALL_ROWS {
                    self.waterfall.pop_front().unwrap_or_default()
                } else {
                    WaterfallRow::default()
                };
                row.time = self.time as f32;
                row.rpm = self.reference_rpm().unwrap_or(0.0) as f32;
                row.amplitude.clear();
                row.amplitude.extend_from_slice(&sp.amplitude);
                self.waterfall.push_back(row);
            }
            sp.waterfall.extend(
                self.waterfall
                    .iter()
                    .filter(|r| r.amplitude.len() == sp.amplitude.len())
                    .cloned(),
            );
        }
        // Excitation lines at the current speeds.
        sp.markers.clear();
        let f: Vec<f64> = self.speed.iter().map(|w| w / TAU).collect();
        let names: Vec<String> = self.model.rotors.iter().map(|r| short(&r.name)).collect();
        let mut f_top: f64 = 0.0;
        for (fi, n) in f.iter().zip(&names) {
            sp.markers.push(FreqMarker {
                label: format!("f{n}"),
                freq: *fi as f32,
            });
            sp.markers.push(FreqMarker {
                label: format!("2f{n}"),
                freq: (2.0 * fi) as f32,
            });
            if self.opts.full_spectrum {
                // Backward whirl at the spool's speed shows at the negative frequency.
                sp.markers.push(FreqMarker {
                    label: format!("−f{n}"),
                    freq: -*fi as f32,
                });
            }
            f_top = f_top.max(2.0 * fi.abs());
        }
        if f.len() == 2 && (f[0] - f[1]).abs() > 1e-6 {
            sp.markers.push(FreqMarker {
                label: format!("f{}+f{}", names[1], names[0]),
                freq: (f[0] + f[1]) as f32,
            });
            sp.markers.push(FreqMarker {
                label: format!("f{}−f{}", names[0], names[1]),
                freq: (f[0] - f[1]) as f32,
            });
        }
        let mut bp = 0;
        for b in &self.model.bearings {
            if let BearingKind::Hertz(h) = &b.kind {
                bp += 1;
                let wi = self.speed[b.inner.rotor];
                let wo = b.outer.map(|o| self.speed[o.rotor]).unwrap_or(0.0);
                let fb = h.ball_pass(wi, wo) / TAU;
                let tag = b
                    .name
                    .rsplit(' ')
                    .next()
                    .filter(|s| s.chars().all(|c| c.is_ascii_digit()))
                    .map(str::to_string)
                    .unwrap_or_else(|| bp.to_string());
                sp.markers.push(FreqMarker {
                    label: format!("BP{tag}"),
                    freq: fb as f32,
                });
                f_top = f_top.max(fb);
            }
        }
        let band = (f_top * 1.15).max(5.0).min(0.5 * fs);
        if !self.opts.full_spectrum {
            sp.markers.retain(|m| m.freq > 0.0);
        }
        sp.markers.retain(|m| m.freq.abs() <= band as f32);
        sp.f_range = if self.opts.full_spectrum {
            [-band as f32, band as f32]
        } else {
            [0.0, band as f32]
        };
    }
}

/// `LP` → `L`, `HP` → `H`; other names stay.
fn short(name: &str) -> String {
    match name {
        "LP" => "L".into(),
        "HP" => "H".into(),
        n => n.to_string(),
    }
}

/// A length in m as µm or mm text.
pub fn format_length(m: f64) -> String {
    if m < 1e-3 {
        format!("{} µm", format_count(m * 1e6))
    } else {
        format!("{} mm", format_count(m * 1e3))
    }
}

/// A positive number without trailing zeros (`20000`, `0.5`).
pub fn format_count(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if x >= 1.0 {
        format!("{x:.0}")
    } else {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_numbers_bracket_their_argument() {
        for (x, lo, hi) in [
            (3.7, 2.0, 5.0),
            (1.0, 1.0, 1.0),
            (0.042, 0.02, 0.05),
            (7.1e4, 5e4, 1e5),
            (1.5, 1.0, 2.0),
        ] {
            assert!((nice_floor(x) - lo).abs() < 1e-9 * lo, "floor {x}");
            assert!((nice_ceil(x) - hi).abs() < 1e-9 * hi, "ceil {x}");
        }
    }

    #[test]
    fn stiffness_colour_runs_from_red_to_green() {
        assert_eq!(stiffness_color(1.0, 10.0, 1.0)[0], 0.85);
        assert_eq!(stiffness_color(10.0, 10.0, 1.0)[1], 0.70);
    }
}
