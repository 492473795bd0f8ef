//! What the viewer and the export draw, as plain geometry: the simulation side of the
//! renderer boundary (no GPU, window or UI types here).
//!
//! A [`Scene`] is fed the simulation's [`Frame`]s ([`Scene::feed`] takes them from the stream,
//! the one consumer loop of the export and the viewer) and keeps a bounded history of the
//! sub-frame samples (orbit trails, the spectrum's sliding window). [`Scene::drawing`] turns
//! the latest state into a [`Drawing`]: shaft centrelines with radii (world metres, the
//! deflection exaggerated), disks, bearing races and balls, orbit traces in µm with
//! once-per-revolution markers, an amplitude spectrum in µm with its excitation lines, and the
//! overlay's text. The renderer (`crate::render`) turns a `Drawing` into GPU buffers.
//!
//! World frame: `X` is the rotor axis (model `z`), `Y` is up (model `y`), `Z = −x`, a proper
//! rotation of the model frame, so the view's whirl direction is the model's.

mod bode;
mod campbell;
mod drawing;
mod ghost;
mod machine;
mod orbits;
mod overlay;
mod spectrum;

use std::collections::VecDeque;
use std::f64::consts::TAU;

pub use campbell::excited_crossings;
pub use drawing::*;
pub use ghost::mode_ghost;
use overlay::short;
pub use overlay::{format_count, format_length};

use crate::analysis::spectrum::SpectrumPlan;
use crate::model::{GlobalNode, Model};
use crate::sim::{Frame, SimHandle, SimMessage};
use crate::solver::newmark::SolverError;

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
    /// Show the Campbell panel (when the scene has a diagram, [`Scene::set_campbell`]).
    pub campbell: bool,
    /// Draw the 2× and ball-pass lines and their crossings in the Campbell panel too.
    pub campbell_all_lines: bool,
    /// Show the Bode strip over this speed range (rpm, ascending): each spool's 1×
    /// amplitude at the spectrum node against speed, built up as a run-up goes.
    pub bode: Option<[f64; 2]>,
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
            campbell: true,
            campbell_all_lines: false,
            bode: None,
        }
    }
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
    // Spectrum: samples decimated by this, transformed by the plan into `amplitudes`.
    decimation: usize,
    plan: SpectrumPlan,
    amplitudes: Vec<f64>,
    frames: u64,
    /// The stream's generation of the frames taken in.
    generation: u64,
    waterfall: VecDeque<WaterfallRow>,
    /// The model's Campbell diagram, when given ([`Scene::set_campbell`]).
    campbell: Option<crate::analysis::campbell::Campbell>,
    watch: campbell::CrossingWatch,
    /// A mode chosen to be drawn as the ghost.
    ghost: Option<ModeGhost>,
    /// The ghost of each crossing of `campbell`.
    crossing_ghosts: Vec<Option<ModeGhost>>,
    /// The Bode strip's history: reference speed (rpm) and each rotor's 1× amplitude (m).
    bode: Vec<(f64, Vec<f64>)>,
}

impl std::fmt::Debug for Scene {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Scene")
            .field("model", &self.model.name)
            .field("opts", &self.opts)
            .finish_non_exhaustive()
    }
}

/// What [`Scene::feed`] took from the stream.
#[derive(Debug)]
pub enum Fed {
    /// A frame was taken in: its index.
    Frame(u64),
    /// Nothing was waiting (only when not waiting).
    Empty,
    /// The run ended after this many frames.
    Finished(u64),
    /// The solver failed; no more frames follow.
    Failed(SolverError),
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
        let shapes = display_shapes(model);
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
            plan: SpectrumPlan::new(n_fft),
            amplitudes: Vec::with_capacity(n_fft + 1),
            frames: 0,
            generation: 0,
            waterfall: VecDeque::with_capacity(WATERFALL_ROWS),
            campbell: None,
            watch: campbell::CrossingWatch::default(),
            ghost: None,
            crossing_ghosts: Vec::new(),
            bode: Vec::new(),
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

    /// What `drawing` (this scene's latest) shows, for a per-frame log.
    pub fn facts(&self, drawing: &Drawing) -> FrameFacts {
        FrameFacts {
            time_s: self.time,
            rotor_rpm: self.speed.iter().map(|w| w * 60.0 / TAU).collect(),
            amplitude_um: drawing.orbits.first().map_or(0.0, |o| o.peak as f64),
            joint: self.model.first_joint().map(|(_, _, j)| {
                let stage = if self.joint_k < j.k_theta1 * (1.0 - 1e-9) {
                    2
                } else {
                    1
                };
                (self.joint_k, stage)
            }),
            exaggeration: self.exaggeration,
            crossing: drawing
                .banner
                .as_ref()
                .filter(|b| b.crossing)
                .map(|b| b.critical),
        }
    }

    /// Frames taken in.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Integration steps of trace history kept (the spectrum's window or the longest trail):
    /// what a lossy stream should hold back for this scene ([`crate::sim::SimConfig::trace_backlog`]).
    pub fn history_steps(&self) -> usize {
        self.capacity
    }

    /// Forgets the history (after a restart or a change of model).
    pub fn clear_history(&mut self) {
        self.clear_trace();
        self.waterfall.clear();
        self.bode.clear();
    }

    /// Forgets the trace rows (trails and the spectrum's window), keeping the rows derived
    /// from them (waterfall, Bode strip).
    fn clear_trace(&mut self) {
        self.rows.clear();
        self.times.clear();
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

    /// Takes the next message of the simulation stream `sim` (waiting for one when `wait`):
    /// a frame is pushed — the history forgotten first when the stream's generation changed
    /// (a restart, a model update, other traced DOF) — and handed back to the pool. The one
    /// consumer loop of the export and the viewer.
    pub fn feed(&mut self, sim: &SimHandle, wait: bool) -> Fed {
        let message = if wait { sim.recv() } else { sim.try_recv() };
        match message {
            Some(SimMessage::Frame(f)) => {
                if f.generation != self.generation {
                    self.generation = f.generation;
                    self.clear_history();
                }
                self.push(&f);
                let index = f.index;
                sim.recycle(f);
                Fed::Frame(index)
            }
            Some(SimMessage::Finished(n)) => Fed::Finished(n),
            Some(SimMessage::Failed(e)) => Fed::Failed(e),
            // A thread that ended without a word has nothing more to send.
            None if wait => Fed::Finished(self.frames),
            None => Fed::Empty,
        }
    }

    /// Takes in a frame of a simulation traced with [`Scene::trace_dofs`].
    pub fn push(&mut self, frame: &Frame) {
        self.frames += 1;
        self.time = frame.time_s;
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
            // A gap (samples dropped by a lossy stream that fell too far behind) breaks the
            // trace: trails and the spectrum's window start again from the frame's samples
            // (a stream that holds back `history_steps` refills them whole). The waterfall's
            // and the Bode strip's rows stay: they are right, only apart in time.
            if let (Some(&last), Some(&first)) = (self.times.back(), frame.trace_time.first())
                && (first - last > 1.5 * self.dt || first < last)
            {
                self.clear_trace();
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
        let nodes = self.model.n_node_dofs().min(self.q.len());
        for node in self.q[..nodes].chunks_exact(4) {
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
        let bounds = self.machine(out);
        out.bounds = [bounds.lo, bounds.hi];
        // Scale bar: a nice deflection near the largest one, at the left end.
        out.scale_bar = (self.peak > 0.0).then(|| {
            let s = nice_floor(self.peak);
            let z = bounds.lo[0] - 0.07 * self.length as f32;
            ScaleBar {
                from: [z, 0.0, 0.0],
                to: [z, (s * self.exaggeration) as f32, 0.0],
                label: format_length(s),
            }
        });
        self.orbits(out);
        self.crossing_banner(out);
        self.campbell_panel(out);
        let ghost = self.ghosts(out);
        self.spectrum(out);
        self.bode_panel(out);
        self.overlay(out, info);
        out.overlay.extend(ghost);
    }
}

/// Display radii of every rotor: the real ones, except that a rotor lying axially inside an
/// earlier one is drawn as a see-through shell around it.
fn display_shapes(model: &Model) -> Vec<RotorShape> {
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
    shapes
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
