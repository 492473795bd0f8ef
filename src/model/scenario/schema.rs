//! The scenario file's TOML schema, read with serde: one struct per table, with the defaults
//! `docs/scenario.md` lists.

use serde::Deserialize;
use toml::Spanned;

fn one() -> f64 {
    1.0
}
fn one_usize() -> usize {
    1
}
fn default_rpm() -> f64 {
    3000.0
}

/// Top level of a scenario file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Short name, shown in outputs.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Operating speed.
    #[serde(default)]
    pub speed: SpeedSpec,
    /// The rotors, in order (`[[rotor]]`).
    pub rotor: Vec<Spanned<RotorSpec>>,
    /// Bearings to ground or between rotors (`[[bearing]]`).
    #[serde(default)]
    pub bearing: Vec<Spanned<BearingSpec>>,
    /// Bearing housings and pedestals (`[[support]]`) that bearings' outer races sit on.
    #[serde(default)]
    pub support: Vec<Spanned<SupportSpec>>,
    /// Gravity.
    #[serde(default)]
    pub gravity: GravitySpec,
    /// Time integration settings.
    #[serde(default)]
    pub integrator: IntegratorSpec,
    /// What to record.
    #[serde(default)]
    pub record: RecordSpec,
}

/// `[speed]`: the reference speed; each rotor turns at `speed_ratio` times it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpeedSpec {
    /// Reference speed, rpm (the paper's ωH).
    #[serde(default = "default_rpm")]
    pub rpm: f64,
}

impl Default for SpeedSpec {
    fn default() -> Self {
        Self { rpm: default_rpm() }
    }
}

/// `[rotor.material]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Young's modulus, Pa.
    #[serde(rename = "E")]
    pub e: f64,
    /// Poisson's ratio (give this or `G`).
    pub nu: Option<f64>,
    /// Shear modulus, Pa (give this or `nu`).
    #[serde(rename = "G")]
    pub g: Option<f64>,
    /// Density, kg/m³.
    pub rho: f64,
}

/// `[rotor.damping]`: Rayleigh damping `C = αM + βK` of the rotor.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct DampingSpec {
    /// Modal damping ratio of the rotor's first mode (paper: 0.005).
    pub xi1: Option<f64>,
    /// Modal damping ratio of the rotor's second mode (paper: 0.01).
    pub xi2: Option<f64>,
    /// Mass-proportional coefficient α, 1/s.
    pub alpha: Option<f64>,
    /// Stiffness-proportional coefficient β, s.
    pub beta: Option<f64>,
}

/// `[[rotor]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotorSpec {
    /// Name, used to refer to the rotor (`"LP"`, `"HP"`).
    pub name: String,
    /// Speed as a multiple of the reference speed; negative for counter-rotation.
    #[serde(default = "one")]
    pub speed_ratio: f64,
    /// Axial position of node 1, m.
    #[serde(default)]
    pub z_start: f64,
    /// Default material of the shaft elements.
    pub material: MaterialSpec,
    /// Rayleigh damping.
    #[serde(default)]
    pub damping: DampingSpec,
    /// Shaft elements in axial order (`[[rotor.element]]`); node i+1 follows element i.
    pub element: Vec<Spanned<ElementSpec>>,
    /// Rigid disks (`[[rotor.disk]]`).
    #[serde(default)]
    pub disk: Vec<Spanned<DiskSpec>>,
}

/// `[[rotor.element]]`: a Timoshenko beam (default) or a bolted joint between consecutive nodes.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElementSpec {
    /// `"beam"` (default) or `"bolted_joint"`.
    #[serde(default)]
    pub kind: ElementKind,
    /// Beam: length, m (> 0). Joint: axial gap for drawing, m (≥ 0, default 0).
    pub length: Option<f64>,
    /// Beam: outer diameter, m.
    pub outer_diameter: Option<f64>,
    /// Beam: inner diameter, m (default 0, solid).
    pub inner_diameter: Option<f64>,
    /// Beam: outer diameter at the right-hand node, m, for a cone (default: `outer_diameter`).
    pub outer_diameter_right: Option<f64>,
    /// Beam: inner diameter at the right-hand node, m, for a cone (default: `inner_diameter`).
    pub inner_diameter_right: Option<f64>,
    /// Number of identical consecutive elements (default 1).
    #[serde(default = "one_usize")]
    pub repeat: usize,
    /// Beam: material override.
    pub material: Option<MaterialSpec>,
    /// Joint: lateral stiffness ks, N/m.
    pub ks: Option<f64>,
    /// Joint: first-stage bending stiffness kθ1, N·m/rad.
    pub k_theta1: Option<f64>,
    /// Joint: second-stage bending stiffness kθ2, N·m/rad.
    pub k_theta2: Option<f64>,
    /// Joint: relative angle at which the preload is overcome Φ0, rad (> 0).
    pub phi0: Option<f64>,
    /// Joint: lateral damping cs, N·s/m.
    pub cs: Option<f64>,
    /// Joint: rotational damping cθ, N·m·s/rad.
    pub c_theta: Option<f64>,
    /// Beam: a second section on the same node pair (a sleeve, a bushing, a hub): its mass
    /// and rotary inertia always, its stiffness only with `stiffness = true`.
    pub sleeve: Option<SleeveSpec>,
}

/// `sleeve = { outer_diameter, inner_diameter, material, stiffness }` of a beam element.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SleeveSpec {
    /// Outer diameter, m.
    pub outer_diameter: f64,
    /// Inner diameter, m (default 0).
    pub inner_diameter: Option<f64>,
    /// Material (default: the element's).
    pub material: Option<MaterialSpec>,
    /// Whether the sleeve also stiffens the shaft (default false: mass only, as a shrunk-on
    /// part that slips or a loose bushing).
    #[serde(default)]
    pub stiffness: bool,
}

/// The kind of a rotor element.
#[derive(Debug, Clone, Copy, Deserialize, Default, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ElementKind {
    /// Timoshenko beam.
    #[default]
    Beam,
    /// Bolted joint (paper eqs. 8–16).
    BoltedJoint,
}

/// `[[rotor.disk]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiskSpec {
    /// Name (`"disk 1"`).
    pub name: String,
    /// Node, 1-based along the rotor.
    pub node: usize,
    /// Mass, kg (> 0).
    pub mass: f64,
    /// Diametral moment of inertia, kg·m².
    pub jd: f64,
    /// Polar moment of inertia, kg·m².
    pub jp: f64,
    /// Mass eccentricity (unbalance m·e), m.
    #[serde(default)]
    pub eccentricity: f64,
    /// Angular position of the unbalance at t = 0, degrees.
    #[serde(default)]
    pub phase_deg: f64,
}

/// `[[bearing]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BearingSpec {
    /// Name (`"bearing 1"`).
    pub name: String,
    /// `"linear"` or `"hertz"`.
    pub kind: BearingKindSpec,
    /// Rotor carrying the inner race (or the journal).
    pub rotor: String,
    /// Node of the inner race, 1-based.
    pub node: usize,
    /// Rotor carrying the outer race; absent for a bearing to ground.
    pub outer_rotor: Option<String>,
    /// Node of the outer race on `outer_rotor`.
    pub outer_node: Option<usize>,
    /// Name of the `[[support]]` the outer race sits on (instead of ground).
    pub support: Option<String>,
    /// Linear: stiffness, N/m.
    pub kxx: Option<f64>,
    /// Linear: stiffness, N/m.
    pub kyy: Option<f64>,
    /// Linear: cross stiffness, N/m.
    pub kxy: Option<f64>,
    /// Linear: cross stiffness, N/m.
    pub kyx: Option<f64>,
    /// Damping, N·s/m (linear bearings; viscous damping in parallel for Hertz bearings).
    pub cxx: Option<f64>,
    /// Damping, N·s/m.
    pub cyy: Option<f64>,
    /// Cross damping, N·s/m.
    pub cxy: Option<f64>,
    /// Cross damping, N·s/m.
    pub cyx: Option<f64>,
    /// Hertz: number of balls.
    pub n_balls: Option<usize>,
    /// Hertz: outer race radius R, m.
    pub outer_race_radius: Option<f64>,
    /// Hertz: inner race radius r, m.
    pub inner_race_radius: Option<f64>,
    /// Hertz: contact stiffness kc, N/m^1.5.
    pub kc: Option<f64>,
    /// Hertz: radial clearance γ0, m (≥ 0).
    pub clearance: Option<f64>,
    /// Hertz: radial displacement of the operating point for linear analyses, m (default 2·γ0 + 1 µm).
    pub linearize_at: Option<f64>,
    /// Mass of the bearing, added to the inner race node, kg (default 0).
    pub mass: Option<f64>,
    /// Linear bearing or seal: coefficients against the journal rotor's speed.
    pub table: Option<TableSpec>,
}

/// `[[support]]`: a bearing housing or pedestal, a point mass on springs and dampers to
/// ground.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupportSpec {
    /// Name, which bearings give as `support`.
    pub name: String,
    /// Mass moving in x and y, kg (> 0).
    pub mass: f64,
    /// Stiffness to ground, N/m.
    pub kxx: f64,
    /// Stiffness to ground, N/m.
    pub kyy: f64,
    /// Cross stiffness, N/m.
    pub kxy: Option<f64>,
    /// Cross stiffness, N/m.
    pub kyx: Option<f64>,
    /// Damping to ground, N·s/m.
    pub cxx: Option<f64>,
    /// Damping to ground, N·s/m.
    pub cyy: Option<f64>,
    /// Cross damping, N·s/m.
    pub cxy: Option<f64>,
    /// Cross damping, N·s/m.
    pub cyx: Option<f64>,
}

/// The kind of a bearing.
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum BearingKindSpec {
    /// Linear stiffness and damping.
    Linear,
    /// Hertzian ball bearing with clearance and cage rotation.
    Hertz,
}

/// `[gravity]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GravitySpec {
    /// Apply gravity (off by default, as in the paper).
    #[serde(default)]
    pub enabled: bool,
    /// Acceleration along −y, m/s².
    #[serde(default = "default_g")]
    pub g: f64,
}

fn default_g() -> f64 {
    9.81
}

impl Default for GravitySpec {
    fn default() -> Self {
        Self {
            enabled: false,
            g: default_g(),
        }
    }
}

/// `[integrator]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegratorSpec {
    /// Time step, s.
    #[serde(default = "default_dt")]
    pub dt: f64,
    /// Simulated duration, s.
    #[serde(default = "one")]
    pub duration: f64,
    /// Newmark γ.
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// Newmark β.
    #[serde(default = "default_beta")]
    pub beta: f64,
    /// Newton tolerance on the relative increment and residual.
    #[serde(default = "default_tol")]
    pub newton_tol: f64,
    /// Newton iteration limit per step.
    #[serde(default = "default_iter")]
    pub max_iterations: usize,
}

fn default_dt() -> f64 {
    6.25e-5
}
fn default_gamma() -> f64 {
    0.5
}
fn default_beta() -> f64 {
    0.25
}
fn default_tol() -> f64 {
    1e-9
}
fn default_iter() -> usize {
    30
}

impl Default for IntegratorSpec {
    fn default() -> Self {
        Self {
            dt: default_dt(),
            duration: 1.0,
            gamma: default_gamma(),
            beta: default_beta(),
            newton_tol: default_tol(),
            max_iterations: default_iter(),
        }
    }
}

/// `[record]`.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RecordSpec {
    /// Nodes to record, as `"ROTOR:NODE"` (e.g. `"HP:3"`); default: every disk's node.
    #[serde(default)]
    pub nodes: Vec<String>,
    /// Record every n-th step (default 1).
    pub stride: Option<usize>,
    /// Which DOF of each node: any of `"x"`, `"y"` (m), `"alpha"`, `"beta"` (rad); default
    /// `["x", "y"]`.
    pub dof: Option<Vec<String>>,
}

/// `table = { rpm = [...], kxx = [...], ... }` of a linear bearing or seal: each coefficient
/// given as a series through the knot speeds (rpm of the rotor carrying the inner race,
/// strictly increasing); a coefficient without a series keeps the bearing's constant.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Knot speeds, rpm.
    pub rpm: Vec<f64>,
    /// N/m.
    pub kxx: Option<Vec<f64>>,
    /// N/m.
    pub kxy: Option<Vec<f64>>,
    /// N/m.
    pub kyx: Option<Vec<f64>>,
    /// N/m.
    pub kyy: Option<Vec<f64>>,
    /// N·s/m.
    pub cxx: Option<Vec<f64>>,
    /// N·s/m.
    pub cxy: Option<Vec<f64>>,
    /// N·s/m.
    pub cyx: Option<Vec<f64>>,
    /// N·s/m.
    pub cyy: Option<Vec<f64>>,
}
