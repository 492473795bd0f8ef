//! The physical model: rotors made of shaft elements and bolted joints, rigid disks, bearings,
//! damping and the integrator settings, validated and in SI units.
//!
//! A [`Model`] is built from a scenario file ([`scenario::parse`]) or an embedded preset
//! ([`presets`]). It holds no matrices: [`crate::solver::assembly`] turns it into the system
//! `M q̈ + (C + Ω G) q̇ + K q = F`.

pub mod elements;
pub mod presets;
pub mod scenario;
pub mod table;

use elements::{Coeffs2, Material, RigidDisk, ShaftElement};

/// Degrees of freedom per node: `[x, y, α, β]`.
pub const DOF_PER_NODE: usize = 4;

/// How a rotor's Rayleigh damping `C = αM + βK` is set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DampingModel {
    /// No structural damping.
    None,
    /// From damping ratios of the rotor's first two distinct natural frequencies (paper eqs. 21–22).
    Modal {
        /// Ratio of the first mode.
        xi1: f64,
        /// Ratio of the second mode.
        xi2: f64,
    },
    /// Given coefficients.
    Rayleigh {
        /// Mass-proportional coefficient, 1/s.
        alpha: f64,
        /// Stiffness-proportional coefficient, s.
        beta: f64,
    },
}

/// Rayleigh coefficients from two natural frequencies (Hz) and damping ratios (paper eq. 22):
/// `α = 4π f1 f2 (ξ1 f2 − ξ2 f1)/(f2² − f1²)`, `β = (ξ2 f2 − ξ1 f1)/(π (f2² − f1²))`.
pub fn rayleigh_coefficients(f1: f64, f2: f64, xi1: f64, xi2: f64) -> (f64, f64) {
    let d = f2 * f2 - f1 * f1;
    let alpha = 4.0 * std::f64::consts::PI * f1 * f2 * (xi1 * f2 - xi2 * f1) / d;
    let beta = (xi2 * f2 - xi1 * f1) / (std::f64::consts::PI * d);
    (alpha, beta)
}

/// The bolted joint between two consecutive nodes of a rotor (paper eqs. 8–16).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoltedJoint {
    /// Lateral stiffness ks, N/m.
    pub ks: f64,
    /// First-stage bending stiffness kθ1, N·m/rad (Φ ≤ Φ0).
    pub k_theta1: f64,
    /// Second-stage bending stiffness kθ2, N·m/rad (Φ > Φ0).
    pub k_theta2: f64,
    /// Relative angle at which the preload is overcome, rad.
    pub phi0: f64,
    /// Lateral damping, N·s/m.
    pub cs: f64,
    /// Rotational damping, N·m·s/rad.
    pub c_theta: f64,
}

/// A number for a message: plain where that is short (`1530`, `0.25`), in exponent form
/// where it is not (`1e300`, `6.25e-5`), so that no message prints 300 digits.
pub fn show(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-3..1e7).contains(&a) {
        let s = format!("{x:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s.is_empty() || s == "-" {
            "0".into()
        } else {
            s.to_string()
        }
    } else {
        let s = format!("{x:.4e}");
        match s.split_once('e') {
            Some((m, e)) => {
                let m = m.trim_end_matches('0').trim_end_matches('.');
                format!("{m}e{e}")
            }
            None => s,
        }
    }
}

/// The magnitude Φ = √(Δα² + Δβ²) of a joint's relative rotation `d` = (Δα, Δβ), rad.
pub fn joint_angle(d: [f64; 2]) -> f64 {
    (d[0] * d[0] + d[1] * d[1]).sqrt()
}

/// A joint's relative rotation Φ (rad) between the nodes whose DOF start at `a` and `b` in
/// `q` (x, y, α, β per node): Φ of (α_a − α_b, β_a − β_b).
pub fn joint_angle_between(q: &[f64], a: usize, b: usize) -> f64 {
    joint_angle([q[a + 2] - q[b + 2], q[a + 3] - q[b + 3]])
}

impl BoltedJoint {
    /// Bending moment magnitude, N·m, at relative angle `phi` (rad): `kθ1 Φ` up to Φ0 and
    /// `kθ1 Φ0 + kθ2 (Φ − Φ0)` beyond; continuous at Φ0.
    pub fn moment(&self, phi: f64) -> f64 {
        if phi <= self.phi0 {
            self.k_theta1 * phi
        } else {
            self.k_theta1 * self.phi0 + self.k_theta2 * (phi - self.phi0)
        }
    }

    /// Secant bending stiffness `M(Φ)/Φ`, N·m/rad: kθ1 up to Φ0 and the paper's eq. 16,
    /// `k̃θ2 = kθ2 − (Φ0/Φ)(kθ2 − kθ1)`, beyond.
    pub fn secant_stiffness(&self, phi: f64) -> f64 {
        if phi <= self.phi0 {
            self.k_theta1
        } else {
            self.k_theta2 - self.phi0 / phi * (self.k_theta2 - self.k_theta1)
        }
    }

    /// Whether the joint's bending law is linear (kθ1 = kθ2).
    pub fn is_linear(&self) -> bool {
        self.k_theta1 == self.k_theta2
    }
}

/// One piece of a rotor between consecutive nodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// A Timoshenko shaft element.
    Beam(ShaftElement),
    /// A bolted joint; `gap` is its axial length for drawing, m.
    Joint {
        /// Axial gap, m.
        gap: f64,
        /// The joint.
        joint: BoltedJoint,
    },
}

impl Segment {
    /// Axial length, m.
    pub fn length(&self) -> f64 {
        match self {
            Segment::Beam(b) => b.length,
            Segment::Joint { gap, .. } => *gap,
        }
    }
}

/// A rigid disk on a rotor.
#[derive(Debug, Clone, PartialEq)]
pub struct Disk {
    /// Name.
    pub name: String,
    /// Node, 0-based within the rotor.
    pub node: usize,
    /// Mass and inertia.
    pub body: RigidDisk,
    /// Mass eccentricity, m.
    pub eccentricity: f64,
    /// Unbalance phase at t = 0, rad.
    pub phase: f64,
}

/// A rotor: a chain of segments with its disks.
#[derive(Debug, Clone, PartialEq)]
pub struct Rotor {
    /// Name.
    pub name: String,
    /// Speed as a multiple of the reference speed (negative: counter-rotating).
    pub speed_ratio: f64,
    /// Default material.
    pub material: Material,
    /// Rayleigh damping.
    pub damping: DampingModel,
    /// Segments in axial order; segment i joins nodes i and i+1 (0-based).
    pub segments: Vec<Segment>,
    /// Axial position of every node, m.
    pub node_z: Vec<f64>,
    /// Disks.
    pub disks: Vec<Disk>,
    /// Second sections on beam segments (sleeves), any number per segment.
    pub sleeves: Vec<Sleeve>,
    /// Global index of this rotor's first node.
    pub first_node: usize,
}

/// A second section on the node pair of a beam segment: its mass, rotary and polar inertia
/// always, its bending and shear stiffness only if `stiffness`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sleeve {
    /// The beam segment it sits on (0-based).
    pub segment: usize,
    /// Its section, as a shaft element of the segment's length.
    pub element: ShaftElement,
    /// Whether it adds stiffness.
    pub stiffness: bool,
}

impl Rotor {
    /// Number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.segments.len() + 1
    }

    /// The bolted joints, with the 0-based index of their first node.
    pub fn joints(&self) -> impl Iterator<Item = (usize, &BoltedJoint)> {
        self.segments
            .iter()
            .enumerate()
            .filter_map(|(i, s)| match s {
                Segment::Joint { joint, .. } => Some((i, joint)),
                Segment::Beam(_) => None,
            })
    }

    /// Global index of the first DOF.
    pub fn first_dof(&self) -> usize {
        self.first_node * DOF_PER_NODE
    }

    /// Number of DOF.
    pub fn n_dof(&self) -> usize {
        self.n_nodes() * DOF_PER_NODE
    }

    /// Outer diameter drawn at node `i` (m): the largest adjacent beam's there (a cone's at
    /// its end on that node, a sleeve's over the segment it sits on).
    pub fn outer_diameter_at(&self, i: usize) -> f64 {
        let mut d: f64 = 0.0;
        for (j, end) in [(i.wrapping_sub(1), 1.0), (i, 0.0)] {
            if let Some(Segment::Beam(b)) = self.segments.get(j) {
                d = d.max(b.diameters_at(end).0);
            }
            for sl in self.sleeves.iter().filter(|sl| sl.segment == j) {
                d = d.max(sl.element.outer_diameter);
            }
        }
        d
    }
}

/// A node anywhere in the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GlobalNode {
    /// Rotor index.
    pub rotor: usize,
    /// Node within the rotor, 0-based.
    pub node: usize,
    /// Global node index; its DOF start at `4 * index`.
    pub index: usize,
}

impl GlobalNode {
    /// Global index of the node's x DOF.
    pub fn dof(&self) -> usize {
        self.index * DOF_PER_NODE
    }
}

/// A Hertzian ball bearing with radial clearance (paper eqs. 1–7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HertzBearing {
    /// Number of balls Nb.
    pub n_balls: usize,
    /// Outer race radius R, m.
    pub outer_race_radius: f64,
    /// Inner race radius r, m.
    pub inner_race_radius: f64,
    /// Contact stiffness kc, N/m^1.5.
    pub kc: f64,
    /// Radial clearance γ0, m.
    pub clearance: f64,
    /// Radial displacement about which linear analyses linearise, m.
    pub linearize_at: f64,
}

impl HertzBearing {
    /// Cage speed, rad/s: `ωcage = (ωi r + ωo R)/(R + r)` (paper eq. 3).
    pub fn cage_speed(&self, omega_inner: f64, omega_outer: f64) -> f64 {
        let (r_o, r_i) = (self.outer_race_radius, self.inner_race_radius);
        (omega_inner * r_i + omega_outer * r_o) / (r_o + r_i)
    }

    /// Ball-pass (varying-compliance) angular frequency `Nb·|ωcage|`, rad/s: the rate at which
    /// balls pass a fixed direction, which is what modulates the bearing force in the fixed frame.
    pub fn ball_pass(&self, omega_inner: f64, omega_outer: f64) -> f64 {
        self.n_balls as f64 * self.cage_speed(omega_inner, omega_outer).abs()
    }

    /// Restoring force on the inner race (N) and its tangent (N/m, `∂F/∂u`, symmetric) for a
    /// relative displacement `(x, y)` of the inner race from the outer race (m), with the cage
    /// (ball 1) at angle `cage` (rad). The force that acts on the inner race is `−f`.
    ///
    /// `δi = x cos θi + y sin θi − γ0`, `fi = kc δi^1.5` for `δi > 0` (paper eqs. 4–7).
    pub fn restoring_force(&self, x: f64, y: f64, cage: f64) -> ([f64; 2], [[f64; 2]; 2]) {
        let pitch = (std::f64::consts::TAU / self.n_balls as f64).sin_cos();
        self.restoring_force_sc(x, y, cage.sin_cos(), pitch)
    }

    /// [`HertzBearing::restoring_force`] with the sine and cosine of the cage angle and of the
    /// ball pitch `2π/Nb` given, so a time step evaluates them once.
    pub fn restoring_force_sc(
        &self,
        x: f64,
        y: f64,
        cage_sc: (f64, f64),
        pitch_sc: (f64, f64),
    ) -> ([f64; 2], [[f64; 2]; 2]) {
        let nb = self.n_balls;
        let (ds, dc) = pitch_sc;
        let (mut s, mut c) = cage_sc;
        let mut f = [0.0; 2];
        let mut k = [[0.0; 2]; 2];
        for _ in 0..nb {
            let delta = x * c + y * s - self.clearance;
            if delta > 0.0 {
                let root = delta.sqrt();
                let fi = self.kc * delta * root;
                let ki = 1.5 * self.kc * root;
                f[0] += fi * c;
                f[1] += fi * s;
                k[0][0] += ki * c * c;
                k[0][1] += ki * c * s;
                k[1][1] += ki * s * s;
            }
            // Rotate (c, s) by one ball pitch without calling sin/cos again.
            let c2 = c * dc - s * ds;
            s = s * dc + c * ds;
            c = c2;
        }
        k[1][0] = k[0][1];
        (f, k)
    }

    /// Linearised radial stiffness, N/m: the tangent at a radial displacement `linearize_at`,
    /// averaged over the cage angle and over the load direction (a rotating load, as from
    /// unbalance), so it is isotropic: `k = ½ · mean(kxx + kyy)`.
    pub fn linearized_stiffness(&self) -> f64 {
        let n = 256;
        let e = self.linearize_at;
        let mut sum = 0.0;
        for i in 0..n {
            let cage = std::f64::consts::TAU * i as f64 / (n as f64 * self.n_balls as f64);
            let (_, k) = self.restoring_force(e, 0.0, cage);
            sum += 0.5 * (k[0][0] + k[1][1]);
        }
        sum / n as f64
    }
}

/// Linear or Hertz bearing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BearingKind {
    /// Linear stiffness, N/m.
    Linear {
        /// Stiffness coefficients.
        stiffness: Coeffs2,
    },
    /// Hertzian ball bearing.
    Hertz(HertzBearing),
}

/// A bearing between a rotor node and ground, or between nodes of two rotors.
#[derive(Debug, Clone, PartialEq)]
pub struct Bearing {
    /// Name.
    pub name: String,
    /// Node of the inner race.
    pub inner: GlobalNode,
    /// Node of the outer race; `None` for ground.
    pub outer: Option<GlobalNode>,
    /// Stiffness law.
    pub kind: BearingKind,
    /// Viscous damping, N·s/m.
    pub damping: Coeffs2,
    /// Bearing mass, kg, added to the inner race node's x and y.
    pub mass: f64,
    /// A linear bearing's or seal's coefficients against its journal's speed; they replace
    /// `kind`'s stiffness and `damping` at every speed.
    pub table: Option<table::SpeedTable>,
    /// Index into [`Model::supports`] of the support (housing, pedestal) the outer race sits
    /// on; `None` with `outer` `None` is a bearing to ground. Never set together with `outer`.
    pub support: Option<usize>,
}

/// A bearing housing or pedestal: a point mass with x and y DOF on springs and dampers to
/// ground, on which the outer races of one or more bearings sit. It does not turn.
#[derive(Debug, Clone, PartialEq)]
pub struct Support {
    /// Name.
    pub name: String,
    /// Mass moving in x and in y, kg.
    pub mass: f64,
    /// Stiffness to ground, N/m.
    pub stiffness: Coeffs2,
    /// Viscous damping to ground, N·s/m.
    pub damping: Coeffs2,
}

impl Bearing {
    /// Stiffness and damping at reference speed `ref_rpm` of `model` (the table's, at the
    /// journal rotor's speed, where there is one), N/m and N·s/m.
    pub fn coefficients_at(&self, model: &Model, ref_rpm: f64) -> (Coeffs2, Coeffs2) {
        match &self.table {
            Some(t) => t.at(model.rotors[self.inner.rotor].speed_ratio * ref_rpm),
            None => (self.linear_stiffness(), self.damping),
        }
    }

    /// Global x DOF of the outer race (y follows): the outer rotor's node or the support;
    /// `None` for a bearing to ground.
    pub fn outer_dof(&self, model: &Model) -> Option<usize> {
        match (self.outer, self.support) {
            (Some(o), _) => Some(o.dof()),
            (None, Some(s)) => Some(model.support_dof(s)),
            (None, None) => None,
        }
    }

    /// Stiffness used by linear analyses, N/m.
    pub fn linear_stiffness(&self) -> Coeffs2 {
        match &self.kind {
            BearingKind::Linear { stiffness } => *stiffness,
            BearingKind::Hertz(h) => Coeffs2::isotropic(h.linearized_stiffness()),
        }
    }
}

/// Newmark settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntegratorSettings {
    /// Time step, s.
    pub dt: f64,
    /// Duration, s.
    pub duration: f64,
    /// Newmark γ.
    pub gamma: f64,
    /// Newmark β.
    pub beta: f64,
    /// Newton tolerance.
    pub newton_tol: f64,
    /// Newton iteration limit.
    pub max_iterations: usize,
}

/// What a run records.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSettings {
    /// Nodes whose x, y are recorded (empty: every disk's node).
    pub nodes: Vec<GlobalNode>,
    /// Record every n-th step.
    pub stride: usize,
    /// DOF of each node to record, as indices into `[x, y, α, β]`.
    pub dofs: Vec<usize>,
}

/// A validated model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// Name.
    pub name: String,
    /// Description.
    pub description: String,
    /// Default reference speed, rpm.
    pub rpm: f64,
    /// Rotors.
    pub rotors: Vec<Rotor>,
    /// Bearings.
    pub bearings: Vec<Bearing>,
    /// Supports (bearing housings, pedestals) with their own x, y DOF, after every rotor's.
    pub supports: Vec<Support>,
    /// Gravity along −y, m/s², when enabled.
    pub gravity: Option<f64>,
    /// Integrator settings.
    pub integrator: IntegratorSettings,
    /// Recording settings.
    pub record: RecordSettings,
}

/// Smallest number of time steps per period of the fastest excitation (rotor speed or ball
/// pass). Average-acceleration Newmark lengthens periods by about (ωΔt)²/12: 3.3% at 10 steps.
/// The paper runs 6.25e-5 s up to 6000 rpm, where bearing 3 passes balls at 980 Hz (16 steps).
pub const MIN_STEPS_PER_PERIOD: f64 = 10.0;

impl Model {
    /// Total number of nodes.
    pub fn n_nodes(&self) -> usize {
        self.rotors.iter().map(Rotor::n_nodes).sum()
    }

    /// Total number of DOF: four per rotor node, then two (x, y) per support.
    pub fn n_dof(&self) -> usize {
        self.n_node_dofs() + 2 * self.supports.len()
    }

    /// Number of the rotors' DOF (four per node); the supports' DOF follow them.
    pub fn n_node_dofs(&self) -> usize {
        self.n_nodes() * DOF_PER_NODE
    }

    /// Global x DOF of support `s` (its y is the next one).
    pub fn support_dof(&self, s: usize) -> usize {
        self.n_node_dofs() + 2 * s
    }

    /// Whether global DOF `dof` is a rotation (a node's α or β), rad; otherwise a
    /// displacement, m.
    pub fn is_rotation(&self, dof: usize) -> bool {
        dof < self.n_node_dofs() && dof % DOF_PER_NODE >= 2
    }

    /// Label of a global DOF, e.g. `HP:3 x` or `support pedestal 1 y`.
    pub fn dof_label(&self, dof: usize) -> String {
        if dof >= self.n_node_dofs() {
            let s = (dof - self.n_node_dofs()) / 2;
            return match self.supports.get(s) {
                Some(sup) => format!("support {} {}", sup.name, ["x", "y"][dof % 2]),
                None => format!("DOF {dof}"),
            };
        }
        let comp = ["x", "y", "alpha", "beta"][dof % DOF_PER_NODE];
        let index = dof / DOF_PER_NODE;
        for r in &self.rotors {
            if (r.first_node..r.first_node + r.n_nodes()).contains(&index) {
                return format!("{}:{} {comp}", r.name, index - r.first_node + 1);
            }
        }
        format!("DOF {dof}")
    }

    /// Global y DOF of every rotor node and every support (where gravity acts).
    pub fn vertical_dofs(&self) -> impl Iterator<Item = usize> + '_ {
        (0..self.n_nodes())
            .map(|i| i * DOF_PER_NODE + 1)
            .chain((0..self.supports.len()).map(|s| self.support_dof(s) + 1))
    }

    /// The bearings whose outer race sits on support `s`.
    pub fn bearings_on_support(&self, s: usize) -> impl Iterator<Item = &Bearing> + '_ {
        self.bearings.iter().filter(move |b| b.support == Some(s))
    }

    /// Spin speed of every rotor (rad/s) at a reference speed (rad/s).
    pub fn rotor_speeds(&self, reference: f64) -> Vec<f64> {
        self.rotors
            .iter()
            .map(|r| r.speed_ratio * reference)
            .collect()
    }

    /// Inner and outer race speeds of a bearing, rad/s.
    pub fn race_speeds(&self, b: &Bearing, reference: f64) -> (f64, f64) {
        let wi = self.rotors[b.inner.rotor].speed_ratio * reference;
        let wo = b
            .outer
            .map(|o| self.rotors[o.rotor].speed_ratio * reference)
            .unwrap_or(0.0);
        (wi, wo)
    }

    /// The fastest excitation frequency (Hz) at a reference speed in rpm: rotor speeds and the
    /// ball-pass frequencies of every Hertz bearing.
    pub fn fastest_excitation_hz(&self, rpm: f64) -> f64 {
        let w = rpm * std::f64::consts::TAU / 60.0;
        let mut f: f64 = 0.0;
        for r in &self.rotors {
            f = f.max((r.speed_ratio * w).abs() / std::f64::consts::TAU);
        }
        for b in &self.bearings {
            if let BearingKind::Hertz(h) = &b.kind {
                let (wi, wo) = self.race_speeds(b, w);
                f = f.max(h.ball_pass(wi, wo) / std::f64::consts::TAU);
            }
        }
        f
    }

    /// Checks that the time step resolves the fastest excitation at `rpm` with at least
    /// [`MIN_STEPS_PER_PERIOD`] steps; the message says what is needed.
    pub fn check_time_step(&self, rpm: f64) -> Result<(), String> {
        let f = self.fastest_excitation_hz(rpm);
        let dt = self.integrator.dt;
        if f > 0.0 && dt * f * MIN_STEPS_PER_PERIOD > 1.0 {
            return Err(format!(
                "the time step cannot resolve the fastest excitation, {} Hz at {} rpm: \
                 it needs dt ≤ {:.3e} s ({MIN_STEPS_PER_PERIOD} steps per period)",
                show(f),
                show(rpm),
                1.0 / (f * MIN_STEPS_PER_PERIOD)
            ));
        }
        Ok(())
    }

    /// Whether a bearing's coefficients depend on speed.
    pub fn has_speed_tables(&self) -> bool {
        self.bearings.iter().any(|b| b.table.is_some())
    }

    /// Refuses reference speeds `lo..=hi` (rpm) that take a bearing's journal outside its
    /// speed table (tables are not extrapolated).
    pub fn check_speed_tables(&self, lo: f64, hi: f64) -> Result<(), String> {
        for b in &self.bearings {
            let Some(t) = &b.table else { continue };
            let r = &self.rotors[b.inner.rotor];
            let (a, z) = t.range();
            for rpm in [lo, hi] {
                let journal = (r.speed_ratio * rpm).abs();
                if journal < a - 1e-9 || journal > z + 1e-9 {
                    return Err(format!(
                        "bearing[{}]: its speed table covers {}–{} rpm of rotor {}, and the \
                         reference speed {} rpm turns it at {} rpm; the table is not \
                         extrapolated (extend it, or stay inside it)",
                        b.name,
                        show(a),
                        show(z),
                        r.name,
                        show(rpm),
                        show(journal)
                    ));
                }
            }
        }
        Ok(())
    }

    /// Name of the rotor whose speed is the reference speed (the first with `speed_ratio`
    /// 1: the HP in the paper), or `reference` where none turns at it; outputs write speeds
    /// as "rpm (NAME)".
    pub fn reference_name(&self) -> &str {
        self.rotors
            .iter()
            .find(|r| r.speed_ratio == 1.0)
            .map_or("reference", |r| r.name.as_str())
    }

    /// Finds a rotor by name.
    pub fn rotor_index(&self, name: &str) -> Option<usize> {
        self.rotors.iter().position(|r| r.name == name)
    }

    /// Global node of a rotor's 0-based node.
    pub fn node(&self, rotor: usize, node: usize) -> GlobalNode {
        GlobalNode {
            rotor,
            node,
            index: self.rotors[rotor].first_node + node,
        }
    }

    /// The nodes a run records: those the scenario names, else every disk's node.
    pub fn recorded_nodes(&self) -> Vec<GlobalNode> {
        if !self.record.nodes.is_empty() {
            return self.record.nodes.clone();
        }
        let mut v: Vec<GlobalNode> = Vec::new();
        for (ri, r) in self.rotors.iter().enumerate() {
            for d in &r.disks {
                let n = self.node(ri, d.node);
                if !v.contains(&n) {
                    v.push(n);
                }
            }
        }
        v
    }

    /// A readable label of a node, e.g. `HP:3`.
    pub fn node_label(&self, n: GlobalNode) -> String {
        format!("{}:{}", self.rotors[n.rotor].name, n.node + 1)
    }

    /// Parses `ROTOR:NODE` (1-based node, e.g. `HP:3`); the error says what is wrong and
    /// what is allowed.
    pub fn parse_node(&self, spec: &str) -> Result<GlobalNode, String> {
        let (r, n) = spec
            .split_once(':')
            .ok_or_else(|| format!("'{spec}': write ROTOR:NODE, e.g. HP:3"))?;
        let ri = self.rotor_index(r.trim()).ok_or_else(|| {
            let names: Vec<_> = self.rotors.iter().map(|r| r.name.as_str()).collect();
            format!(
                "'{spec}': no rotor '{}'; the rotors are {}",
                r.trim(),
                names.join(", ")
            )
        })?;
        let nn = self.rotors[ri].n_nodes();
        match n.trim().parse::<usize>() {
            Ok(n) if (1..=nn).contains(&n) => Ok(self.node(ri, n - 1)),
            _ => Err(format!(
                "'{spec}': rotor {} has nodes 1 to {nn}",
                self.rotors[ri].name
            )),
        }
    }

    /// Axial extent of the machine `(z_min, z_max)`, m: from the first node of any rotor to
    /// the last.
    pub fn axial_span(&self) -> (f64, f64) {
        let lo = self
            .rotors
            .iter()
            .map(|r| r.node_z[0])
            .fold(f64::INFINITY, f64::min);
        let hi = self
            .rotors
            .iter()
            .map(|r| r.node_z[r.n_nodes() - 1])
            .fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }

    /// The same machine on a finer mesh: every shaft element split into `factor` equal
    /// elements (joints stay as they are). Disks, bearings and recorded nodes keep their
    /// places; node numbers change accordingly.
    pub fn refined(&self, factor: usize) -> Model {
        let factor = factor.max(1);
        let mut m = self.clone();
        let mut maps: Vec<Vec<usize>> = Vec::new();
        let mut first = 0;
        for r in &mut m.rotors {
            let mut map = vec![0];
            let mut segments = Vec::new();
            let mut z = vec![r.node_z[0]];
            let mut sleeves = Vec::new();
            for (si, seg) in r.segments.iter().enumerate() {
                match seg {
                    Segment::Beam(b) => {
                        let mut piece = *b;
                        piece.length = b.length / factor as f64;
                        for k in 0..factor {
                            // A cone splits into shorter cones along its taper.
                            if b.taper.is_some() {
                                let (a0, f0) =
                                    (k as f64 / factor as f64, (k + 1) as f64 / factor as f64);
                                let ((od0, id0), (od1, id1)) =
                                    (b.diameters_at(a0), b.diameters_at(f0));
                                piece.outer_diameter = od0;
                                piece.inner_diameter = id0;
                                piece.taper = Some(crate::model::elements::Taper {
                                    outer_diameter: od1,
                                    inner_diameter: id1,
                                });
                            }
                            for sl in r.sleeves.iter().filter(|sl| sl.segment == si) {
                                let mut e = sl.element;
                                e.length = piece.length;
                                sleeves.push(Sleeve {
                                    segment: segments.len(),
                                    element: e,
                                    stiffness: sl.stiffness,
                                });
                            }
                            segments.push(Segment::Beam(piece));
                            let last = z[z.len() - 1];
                            z.push(last + piece.length);
                        }
                    }
                    Segment::Joint { .. } => {
                        segments.push(*seg);
                        let last = z[z.len() - 1];
                        z.push(last + seg.length());
                    }
                }
                map.push(segments.len());
            }
            r.segments = segments;
            r.sleeves = sleeves;
            r.node_z = z;
            for d in &mut r.disks {
                d.node = map[d.node];
            }
            r.first_node = first;
            first += r.n_nodes();
            maps.push(map);
        }
        let remap = |n: GlobalNode, rotors: &[Rotor]| GlobalNode {
            rotor: n.rotor,
            node: maps[n.rotor][n.node],
            index: rotors[n.rotor].first_node + maps[n.rotor][n.node],
        };
        for b in &mut m.bearings {
            b.inner = remap(b.inner, &m.rotors);
            b.outer = b.outer.map(|o| remap(o, &m.rotors));
        }
        for n in &mut m.record.nodes {
            *n = remap(*n, &m.rotors);
        }
        m
    }

    /// The first bolted joint: rotor index, first node (0-based) and the joint.
    pub fn first_joint(&self) -> Option<(usize, usize, BoltedJoint)> {
        self.rotors
            .iter()
            .enumerate()
            .find_map(|(ri, r)| r.joints().next().map(|(n, j)| (ri, n, *j)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bearing() -> HertzBearing {
        HertzBearing {
            n_balls: 8,
            outer_race_radius: 0.0639,
            inner_race_radius: 0.0401,
            kc: 13.34e9,
            clearance: 1e-6,
            linearize_at: 3e-6,
        }
    }

    #[test]
    fn hertz_force_under_a_static_displacement_matches_a_hand_calculation() {
        // x = 5 µm, cage at 0: balls at 0°, ±45°, ±90°, ... Loaded: 0° (δ = 4 µm) and ±45°
        // (δ = 5 cos 45° − 1 = 2.5355 µm); 90° and beyond are unloaded.
        let b = bearing();
        let (f, k) = b.restoring_force(5e-6, 0.0, 0.0);
        let d0: f64 = 4e-6;
        let d45: f64 = 5e-6 * std::f64::consts::FRAC_1_SQRT_2 - 1e-6;
        let c45 = std::f64::consts::FRAC_1_SQRT_2;
        let fx = b.kc * d0.powf(1.5) + 2.0 * b.kc * d45.powf(1.5) * c45;
        assert!((f[0] - fx).abs() < 1e-9 * fx, "{} vs {fx}", f[0]);
        assert!(f[1].abs() < 1e-9 * fx);
        let kxx = 1.5 * b.kc * (d0.sqrt() + 2.0 * d45.sqrt() * c45 * c45);
        assert!((k[0][0] - kxx).abs() < 1e-9 * kxx);
    }

    #[test]
    fn hertz_force_is_zero_inside_the_clearance() {
        let b = bearing();
        for a in 0..16 {
            let ang = a as f64 * 0.4;
            let (f, k) = b.restoring_force(0.99e-6 * ang.cos(), 0.99e-6 * ang.sin(), 0.3 * ang);
            assert_eq!(f, [0.0, 0.0]);
            assert_eq!(k, [[0.0; 2]; 2]);
        }
    }

    #[test]
    fn hertz_force_is_periodic_in_the_ball_pitch_and_matches_its_tangent() {
        let b = bearing();
        let pitch = std::f64::consts::TAU / 8.0;
        for cage in [0.0, 0.1, 0.33] {
            let (f1, _) = b.restoring_force(3e-6, -2e-6, cage);
            let (f2, _) = b.restoring_force(3e-6, -2e-6, cage + pitch);
            assert!((f1[0] - f2[0]).abs() < 1e-9 * f1[0].abs());
            assert!((f1[1] - f2[1]).abs() < 1e-9 * f1[1].abs());
            // Varies within a pitch (the varying-compliance excitation).
            let (f3, _) = b.restoring_force(3e-6, -2e-6, cage + pitch / 2.0);
            assert!((f1[0] - f3[0]).abs() > 1e-3 * f1[0].abs());
        }
        let (f, k) = b.restoring_force(3e-6, 1e-6, 0.2);
        let h = 1e-12;
        let (fx, _) = b.restoring_force(3e-6 + h, 1e-6, 0.2);
        let (fy, _) = b.restoring_force(3e-6, 1e-6 + h, 0.2);
        assert!(((fx[0] - f[0]) / h - k[0][0]).abs() < 1e-3 * k[0][0]);
        assert!(((fy[0] - f[0]) / h - k[0][1]).abs() < 1e-3 * k[0][0]);
    }

    #[test]
    fn cage_speed_mixes_both_races() {
        let b = bearing();
        let (r, big_r) = (b.inner_race_radius, b.outer_race_radius);
        assert!((b.cage_speed(100.0, 0.0) - 100.0 * r / (r + big_r)).abs() < 1e-12);
        assert!((b.cage_speed(100.0, 100.0) - 100.0).abs() < 1e-12);
        assert!((b.ball_pass(100.0, 0.0) - 8.0 * 100.0 * r / (r + big_r)).abs() < 1e-9);
    }
}
