//! Scenario files: the TOML schema, read with serde, and its validation into a [`Model`].
//!
//! Every quantity is SI (m, kg, N, s, rad) except where a field name says otherwise (`rpm`,
//! `phase_deg`). `docs/scenario.md` documents each field with its unit and default. Errors name
//! the file, the line, the field and the value, and say what is allowed.

use std::fmt;

use serde::Deserialize;
use toml::Spanned;

use super::elements::{Coeffs2, Material, RigidDisk, ShaftElement};
use super::{
    Bearing, BearingKind, BoltedJoint, DampingModel, Disk, GlobalNode, HertzBearing,
    IntegratorSettings, Model, RecordSettings, Rotor, Segment,
};

/// An error in a scenario, with where it is and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct ScenarioError {
    /// File name (or preset name) the scenario came from.
    pub file: String,
    /// 1-based line, where known.
    pub line: Option<usize>,
    /// Dotted path of the field, e.g. `rotor[LP].element[3].inner_diameter`.
    pub field: String,
    /// The offending value, as written.
    pub value: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}: ", self.file, l)?,
            None => write!(f, "{}: ", self.file)?,
        }
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else if self.value.is_empty() {
            write!(f, "{}: {}", self.field, self.message)
        } else {
            write!(f, "{} = {}: {}", self.field, self.value, self.message)
        }
    }
}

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

/// Finds the 1-based line of a byte offset.
fn line_of(src: &str, offset: usize) -> usize {
    src[..offset.min(src.len())]
        .bytes()
        .filter(|&b| b == b'\n')
        .count()
        + 1
}

/// Context for validation errors.
struct Ctx<'a> {
    file: &'a str,
    src: &'a str,
}

impl Ctx<'_> {
    fn err(
        &self,
        span: Option<std::ops::Range<usize>>,
        field: impl Into<String>,
        value: impl fmt::Display,
        message: impl Into<String>,
    ) -> ScenarioError {
        ScenarioError {
            file: self.file.to_string(),
            line: span.map(|s| line_of(self.src, s.start)),
            field: field.into(),
            value: value.to_string(),
            message: message.into(),
        }
    }
}

/// Parses and validates a scenario. `file` names the source in error messages.
pub fn parse(file: &str, src: &str) -> Result<Model, ScenarioError> {
    let spec: ScenarioFile = toml::from_str(src).map_err(|e| {
        let line = e.span().map(|s| line_of(src, s.start));
        ScenarioError {
            file: file.to_string(),
            line,
            field: String::new(),
            value: String::new(),
            message: e.message().trim().to_string(),
        }
    })?;
    build(&spec, &Ctx { file, src })
}

fn positive(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    v: f64,
) -> Result<f64, ScenarioError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(
            Some(span.clone()),
            field,
            v,
            "must be a finite number greater than 0",
        ))
    }
}

fn non_negative(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    v: f64,
) -> Result<f64, ScenarioError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ctx.err(
            Some(span.clone()),
            field,
            v,
            "must be a finite number, 0 or greater",
        ))
    }
}

fn finite(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    v: f64,
) -> Result<f64, ScenarioError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ctx.err(Some(span.clone()), field, v, "must be a finite number"))
    }
}

fn required<T: Copy>(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    v: Option<T>,
    why: &str,
) -> Result<T, ScenarioError> {
    v.ok_or_else(|| ctx.err(Some(span.clone()), field, "", format!("is required {why}")))
}

fn material(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    field: &str,
    m: &MaterialSpec,
) -> Result<Material, ScenarioError> {
    let e = positive(ctx, span, &format!("{field}.E"), m.e)?;
    let rho = positive(ctx, span, &format!("{field}.rho"), m.rho)?;
    let g = match (m.nu, m.g) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                Some(span.clone()),
                field,
                "",
                "give either nu or G, not both",
            ));
        }
        (None, None) => {
            return Err(ctx.err(
                Some(span.clone()),
                field,
                "",
                "needs nu (Poisson's ratio) or G (shear modulus, Pa)",
            ));
        }
        (Some(nu), None) => {
            if !(nu > -1.0 && nu < 0.5) {
                return Err(ctx.err(
                    Some(span.clone()),
                    format!("{field}.nu"),
                    nu,
                    "Poisson's ratio must lie in (-1, 0.5)",
                ));
            }
            e / (2.0 * (1.0 + nu))
        }
        (None, Some(g)) => positive(ctx, span, &format!("{field}.G"), g)?,
    };
    Ok(Material { e, g, rho })
}

fn build(spec: &ScenarioFile, ctx: &Ctx) -> Result<Model, ScenarioError> {
    if spec.rotor.is_empty() {
        return Err(ctx.err(None, "rotor", "", "at least one [[rotor]] is required"));
    }
    let whole = 0..0;
    let rpm = spec.speed.rpm;
    if !rpm.is_finite() || rpm < 0.0 {
        return Err(ctx.err(
            None,
            "speed.rpm",
            rpm,
            "must be a finite number, 0 or greater",
        ));
    }
    let mut rotors: Vec<Rotor> = Vec::new();
    let mut node_offset = 0usize;
    for (ri, rs) in spec.rotor.iter().enumerate() {
        let span = rs.span();
        let r = rs.get_ref();
        let rname = format!("rotor[{}]", r.name);
        if rotors.iter().any(|o| o.name == r.name) {
            return Err(ctx.err(
                Some(span),
                format!("rotor[{ri}].name"),
                &r.name,
                "rotor names must be unique",
            ));
        }
        let ratio = finite(ctx, &span, &format!("{rname}.speed_ratio"), r.speed_ratio)?;
        let z_start = finite(ctx, &span, &format!("{rname}.z_start"), r.z_start)?;
        let mat = material(ctx, &span, &format!("{rname}.material"), &r.material)?;
        let damping = damping(ctx, &span, &rname, &r.damping)?;
        if r.element.is_empty() {
            return Err(ctx.err(
                Some(span),
                format!("{rname}.element"),
                "",
                "a rotor needs at least one [[rotor.element]]",
            ));
        }
        let mut segments = Vec::new();
        let mut z = vec![z_start];
        for (ei, es) in r.element.iter().enumerate() {
            let espan = es.span();
            let e = es.get_ref();
            let f = format!("{rname}.element[{}]", ei + 1);
            if e.repeat == 0 {
                return Err(ctx.err(Some(espan), format!("{f}.repeat"), 0, "must be 1 or more"));
            }
            let seg = match e.kind {
                ElementKind::Beam => {
                    for (name, v) in [
                        ("ks", e.ks),
                        ("k_theta1", e.k_theta1),
                        ("k_theta2", e.k_theta2),
                        ("phi0", e.phi0),
                        ("cs", e.cs),
                        ("c_theta", e.c_theta),
                    ] {
                        if v.is_some() {
                            return Err(ctx.err(
                                Some(espan.clone()),
                                format!("{f}.{name}"),
                                "",
                                "only a kind = \"bolted_joint\" element takes this field",
                            ));
                        }
                    }
                    let l = required(ctx, &espan, &format!("{f}.length"), e.length, "(m)")?;
                    let l = positive(ctx, &espan, &format!("{f}.length"), l)?;
                    let od = required(
                        ctx,
                        &espan,
                        &format!("{f}.outer_diameter"),
                        e.outer_diameter,
                        "(m)",
                    )?;
                    let od = positive(ctx, &espan, &format!("{f}.outer_diameter"), od)?;
                    let id = non_negative(
                        ctx,
                        &espan,
                        &format!("{f}.inner_diameter"),
                        e.inner_diameter.unwrap_or(0.0),
                    )?;
                    if id >= od {
                        return Err(ctx.err(
                            Some(espan),
                            format!("{f}.inner_diameter"),
                            id,
                            format!("must be below the outer diameter ({od} m)"),
                        ));
                    }
                    let material = match &e.material {
                        Some(m) => material(ctx, &espan, &format!("{f}.material"), m)?,
                        None => mat,
                    };
                    Segment::Beam(ShaftElement {
                        length: l,
                        outer_diameter: od,
                        inner_diameter: id,
                        material,
                        shear: true,
                        rotary_inertia: true,
                    })
                }
                ElementKind::BoltedJoint => {
                    for (name, present) in [
                        ("outer_diameter", e.outer_diameter.is_some()),
                        ("inner_diameter", e.inner_diameter.is_some()),
                        ("material", e.material.is_some()),
                    ] {
                        if present {
                            return Err(ctx.err(
                                Some(espan.clone()),
                                format!("{f}.{name}"),
                                "",
                                "a bolted joint has no section; describe the joined parts as disks",
                            ));
                        }
                    }
                    let gap =
                        non_negative(ctx, &espan, &format!("{f}.length"), e.length.unwrap_or(0.0))?;
                    let need = |name: &str, v: Option<f64>| -> Result<f64, ScenarioError> {
                        let v =
                            required(ctx, &espan, &format!("{f}.{name}"), v, "for a bolted joint")?;
                        non_negative(ctx, &espan, &format!("{f}.{name}"), v)
                    };
                    let ks = need("ks", e.ks)?;
                    let k1 = need("k_theta1", e.k_theta1)?;
                    let k2 = need("k_theta2", e.k_theta2)?;
                    let phi0 = required(
                        ctx,
                        &espan,
                        &format!("{f}.phi0"),
                        e.phi0,
                        "for a bolted joint (rad)",
                    )?;
                    let phi0 = positive(ctx, &espan, &format!("{f}.phi0"), phi0)?;
                    let cs = non_negative(ctx, &espan, &format!("{f}.cs"), e.cs.unwrap_or(0.0))?;
                    let ct = non_negative(
                        ctx,
                        &espan,
                        &format!("{f}.c_theta"),
                        e.c_theta.unwrap_or(0.0),
                    )?;
                    if e.repeat != 1 {
                        return Err(ctx.err(
                            Some(espan),
                            format!("{f}.repeat"),
                            e.repeat,
                            "a bolted joint cannot be repeated",
                        ));
                    }
                    Segment::Joint {
                        gap,
                        joint: BoltedJoint {
                            ks,
                            k_theta1: k1,
                            k_theta2: k2,
                            phi0,
                            cs,
                            c_theta: ct,
                        },
                    }
                }
            };
            for _ in 0..e.repeat {
                let last = *z.last().unwrap_or(&z_start);
                z.push(last + seg.length());
                segments.push(seg);
            }
        }
        let n_nodes = segments.len() + 1;
        let mut disks = Vec::new();
        for (di, ds) in r.disk.iter().enumerate() {
            let dspan = ds.span();
            let d = ds.get_ref();
            let f = format!("{rname}.disk[{}]", d.name);
            if d.node == 0 || d.node > n_nodes {
                return Err(ctx.err(
                    Some(dspan),
                    format!("{f}.node"),
                    d.node,
                    format!("rotor {} has nodes 1 to {n_nodes}", r.name),
                ));
            }
            if disks.iter().any(|o: &Disk| o.name == d.name) {
                return Err(ctx.err(
                    Some(dspan),
                    format!("{rname}.disk[{}].name", di + 1),
                    &d.name,
                    "disk names must be unique within a rotor",
                ));
            }
            let mass = positive(ctx, &dspan, &format!("{f}.mass"), d.mass)?;
            let jd = non_negative(ctx, &dspan, &format!("{f}.jd"), d.jd)?;
            let jp = non_negative(ctx, &dspan, &format!("{f}.jp"), d.jp)?;
            let ecc = non_negative(ctx, &dspan, &format!("{f}.eccentricity"), d.eccentricity)?;
            let phase = finite(ctx, &dspan, &format!("{f}.phase_deg"), d.phase_deg)?;
            disks.push(Disk {
                name: d.name.clone(),
                node: d.node - 1,
                body: RigidDisk { mass, jd, jp },
                eccentricity: ecc,
                phase: phase.to_radians(),
            });
        }
        rotors.push(Rotor {
            name: r.name.clone(),
            speed_ratio: ratio,
            material: mat,
            damping,
            segments,
            node_z: z,
            disks,
            first_node: node_offset,
        });
        node_offset += n_nodes;
    }

    let find_node = |span: &std::ops::Range<usize>,
                     field: &str,
                     rotor: &str,
                     node: usize|
     -> Result<GlobalNode, ScenarioError> {
        let Some((ri, r)) = rotors.iter().enumerate().find(|(_, r)| r.name == rotor) else {
            let names: Vec<_> = rotors.iter().map(|r| r.name.as_str()).collect();
            return Err(ctx.err(
                Some(span.clone()),
                field,
                format!("\"{rotor}\""),
                format!("no such rotor; the rotors are {}", names.join(", ")),
            ));
        };
        if node == 0 || node > r.n_nodes() {
            return Err(ctx.err(
                Some(span.clone()),
                field,
                node,
                format!("rotor {rotor} has nodes 1 to {}", r.n_nodes()),
            ));
        }
        Ok(GlobalNode {
            rotor: ri,
            node: node - 1,
            index: r.first_node + node - 1,
        })
    };

    let mut bearings = Vec::new();
    for bs in &spec.bearing {
        let span = bs.span();
        let b = bs.get_ref();
        let f = format!("bearing[{}]", b.name);
        if bearings.iter().any(|o: &Bearing| o.name == b.name) {
            return Err(ctx.err(
                Some(span),
                format!("{f}.name"),
                &b.name,
                "bearing names must be unique",
            ));
        }
        let inner = find_node(&span, &format!("{f}.node"), &b.rotor, b.node)?;
        let outer = match (&b.outer_rotor, b.outer_node) {
            (None, None) => None,
            (Some(r), Some(n)) => {
                let o = find_node(&span, &format!("{f}.outer_node"), r, n)?;
                if o.rotor == inner.rotor {
                    return Err(ctx.err(
                        Some(span),
                        format!("{f}.outer_rotor"),
                        format!("\"{r}\""),
                        "a bearing between nodes joins two different rotors",
                    ));
                }
                Some(o)
            }
            _ => {
                return Err(ctx.err(
                    Some(span),
                    format!("{f}.outer_rotor"),
                    "",
                    "give both outer_rotor and outer_node, or neither (a bearing to ground)",
                ));
            }
        };
        let opt = |name: &str, v: Option<f64>| -> Result<f64, ScenarioError> {
            finite(ctx, &span, &format!("{f}.{name}"), v.unwrap_or(0.0))
        };
        let damping = Coeffs2 {
            xx: non_negative(ctx, &span, &format!("{f}.cxx"), b.cxx.unwrap_or(0.0))?,
            xy: opt("cxy", b.cxy)?,
            yx: opt("cyx", b.cyx)?,
            yy: non_negative(ctx, &span, &format!("{f}.cyy"), b.cyy.unwrap_or(0.0))?,
        };
        let mass = non_negative(ctx, &span, &format!("{f}.mass"), b.mass.unwrap_or(0.0))?;
        let hertz_fields = [
            ("n_balls", b.n_balls.is_some()),
            ("outer_race_radius", b.outer_race_radius.is_some()),
            ("inner_race_radius", b.inner_race_radius.is_some()),
            ("kc", b.kc.is_some()),
            ("clearance", b.clearance.is_some()),
            ("linearize_at", b.linearize_at.is_some()),
        ];
        let kind = match b.kind {
            BearingKindSpec::Linear => {
                if let Some((name, _)) = hertz_fields.iter().find(|(_, p)| *p) {
                    return Err(ctx.err(
                        Some(span),
                        format!("{f}.{name}"),
                        "",
                        "only a kind = \"hertz\" bearing takes this field",
                    ));
                }
                let kxx = required(
                    ctx,
                    &span,
                    &format!("{f}.kxx"),
                    b.kxx,
                    "for a linear bearing (N/m)",
                )?;
                let kyy = required(
                    ctx,
                    &span,
                    &format!("{f}.kyy"),
                    b.kyy,
                    "for a linear bearing (N/m)",
                )?;
                BearingKind::Linear {
                    stiffness: Coeffs2 {
                        xx: non_negative(ctx, &span, &format!("{f}.kxx"), kxx)?,
                        xy: opt("kxy", b.kxy)?,
                        yx: opt("kyx", b.kyx)?,
                        yy: non_negative(ctx, &span, &format!("{f}.kyy"), kyy)?,
                    },
                }
            }
            BearingKindSpec::Hertz => {
                for (name, v) in [
                    ("kxx", b.kxx),
                    ("kyy", b.kyy),
                    ("kxy", b.kxy),
                    ("kyx", b.kyx),
                ] {
                    if v.is_some() {
                        return Err(ctx.err(
                            Some(span.clone()),
                            format!("{f}.{name}"),
                            "",
                            "a Hertz bearing's stiffness follows from kc, the balls and the clearance",
                        ));
                    }
                }
                let nb = required(
                    ctx,
                    &span,
                    &format!("{f}.n_balls"),
                    b.n_balls,
                    "for a Hertz bearing",
                )?;
                if nb < 3 {
                    return Err(ctx.err(
                        Some(span),
                        format!("{f}.n_balls"),
                        nb,
                        "needs at least 3 balls",
                    ));
                }
                let ro = required(
                    ctx,
                    &span,
                    &format!("{f}.outer_race_radius"),
                    b.outer_race_radius,
                    "(m)",
                )?;
                let ro = positive(ctx, &span, &format!("{f}.outer_race_radius"), ro)?;
                let ri = required(
                    ctx,
                    &span,
                    &format!("{f}.inner_race_radius"),
                    b.inner_race_radius,
                    "(m)",
                )?;
                let ri = positive(ctx, &span, &format!("{f}.inner_race_radius"), ri)?;
                if ri >= ro {
                    return Err(ctx.err(
                        Some(span),
                        format!("{f}.inner_race_radius"),
                        ri,
                        format!("must be below the outer race radius ({ro} m)"),
                    ));
                }
                let kc = required(ctx, &span, &format!("{f}.kc"), b.kc, "(N/m^1.5)")?;
                let kc = positive(ctx, &span, &format!("{f}.kc"), kc)?;
                let gap = required(ctx, &span, &format!("{f}.clearance"), b.clearance, "(m)")?;
                let gap = non_negative(ctx, &span, &format!("{f}.clearance"), gap)?;
                let lin = b.linearize_at.unwrap_or(2.0 * gap + 1e-6);
                let lin = positive(ctx, &span, &format!("{f}.linearize_at"), lin)?;
                if lin <= gap {
                    return Err(ctx.err(
                        Some(span),
                        format!("{f}.linearize_at"),
                        lin,
                        format!("must exceed the clearance ({gap} m), or the bearing has no stiffness there"),
                    ));
                }
                BearingKind::Hertz(HertzBearing {
                    n_balls: nb,
                    outer_race_radius: ro,
                    inner_race_radius: ri,
                    kc,
                    clearance: gap,
                    linearize_at: lin,
                })
            }
        };
        bearings.push(Bearing {
            name: b.name.clone(),
            inner,
            outer,
            kind,
            damping,
            mass,
        });
    }

    let it = &spec.integrator;
    let dt = positive(ctx, &whole, "integrator.dt", it.dt)?;
    let duration = positive(ctx, &whole, "integrator.duration", it.duration)?;
    if !(it.gamma >= 0.5 && it.gamma.is_finite()) {
        return Err(ctx.err(
            None,
            "integrator.gamma",
            it.gamma,
            "Newmark γ must be at least 0.5 (γ = 0.5: no numerical damping)",
        ));
    }
    let beta_min = 0.25 * (it.gamma + 0.5).powi(2);
    if !(it.beta >= beta_min - 1e-12 && it.beta <= 0.5) {
        return Err(ctx.err(
            None,
            "integrator.beta",
            it.beta,
            format!("Newmark β must lie in [(γ+½)²/4, ½] = [{beta_min}, 0.5] for unconditional stability"),
        ));
    }
    if !(it.newton_tol > 0.0 && it.newton_tol < 1e-2) {
        return Err(ctx.err(
            None,
            "integrator.newton_tol",
            it.newton_tol,
            "must lie in (0, 0.01)",
        ));
    }
    if it.max_iterations == 0 {
        return Err(ctx.err(None, "integrator.max_iterations", 0, "must be 1 or more"));
    }
    let integrator = IntegratorSettings {
        dt,
        duration,
        gamma: it.gamma,
        beta: it.beta,
        newton_tol: it.newton_tol,
        max_iterations: it.max_iterations,
    };

    let mut record_nodes = Vec::new();
    for s in &spec.record.nodes {
        let (r, n) = s.split_once(':').ok_or_else(|| {
            ctx.err(
                None,
                "record.nodes",
                format!("\"{s}\""),
                "write nodes as \"ROTOR:NODE\", e.g. \"HP:3\"",
            )
        })?;
        let n: usize = n.trim().parse().map_err(|_| {
            ctx.err(
                None,
                "record.nodes",
                format!("\"{s}\""),
                "the node after ':' must be a whole number",
            )
        })?;
        record_nodes.push(
            find_node(&(0..0), "record.nodes", r.trim(), n).map_err(|mut e| {
                e.line = None;
                e
            })?,
        );
    }
    let mut dofs = Vec::new();
    for d in spec
        .record
        .dof
        .clone()
        .unwrap_or_else(|| vec!["x".into(), "y".into()])
    {
        let i = ["x", "y", "alpha", "beta"]
            .iter()
            .position(|n| *n == d)
            .ok_or_else(|| {
                ctx.err(
                    None,
                    "record.dof",
                    format!("\"{d}\""),
                    "allowed: \"x\", \"y\", \"alpha\", \"beta\"",
                )
            })?;
        if !dofs.contains(&i) {
            dofs.push(i);
        }
    }
    let stride = spec.record.stride.unwrap_or(1);
    if stride == 0 {
        return Err(ctx.err(None, "record.stride", 0, "must be 1 or more"));
    }

    let model = Model {
        name: spec.name.clone(),
        description: spec.description.clone(),
        rpm,
        rotors,
        bearings,
        gravity: spec.gravity.enabled.then_some(spec.gravity.g),
        integrator,
        record: RecordSettings {
            nodes: record_nodes,
            stride,
            dofs,
        },
    };
    model
        .check_time_step(rpm)
        .map_err(|m| ctx.err(None, "integrator.dt", dt, m))?;
    Ok(model)
}

fn damping(
    ctx: &Ctx,
    span: &std::ops::Range<usize>,
    rname: &str,
    d: &DampingSpec,
) -> Result<DampingModel, ScenarioError> {
    let f = format!("{rname}.damping");
    match (d.xi1, d.xi2, d.alpha, d.beta) {
        (None, None, None, None) => Ok(DampingModel::None),
        (Some(x1), Some(x2), None, None) => {
            for (n, v) in [("xi1", x1), ("xi2", x2)] {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(ctx.err(
                        Some(span.clone()),
                        format!("{f}.{n}"),
                        v,
                        "a damping ratio must lie in [0, 1)",
                    ));
                }
            }
            Ok(DampingModel::Modal { xi1: x1, xi2: x2 })
        }
        (None, None, Some(a), Some(b)) => Ok(DampingModel::Rayleigh {
            alpha: non_negative(ctx, span, &format!("{f}.alpha"), a)?,
            beta: non_negative(ctx, span, &format!("{f}.beta"), b)?,
        }),
        _ => Err(ctx.err(
            Some(span.clone()),
            f,
            "",
            "give either xi1 and xi2 (ratios of the rotor's first two modes) or alpha and beta",
        )),
    }
}

/// Parses a scenario after applying overrides `path=value` (e.g. `rotor.LP.disk.disk 1.node=4`,
/// `speed.rpm=1530`). Path segments are table keys; an array of tables (`rotor`, `disk`,
/// `element`, `bearing`) is indexed by an item's `name` or its 1-based position. The value is
/// read as TOML (a number, `true`, `"text"`); anything else is taken as a string. Overrides are
/// applied with `toml_edit`, which keeps the file's layout, so error lines still point into it.
pub fn parse_with_overrides(
    file: &str,
    src: &str,
    overrides: &[String],
) -> Result<Model, ScenarioError> {
    if overrides.is_empty() {
        return parse(file, src);
    }
    let err = |field: &str, value: &str, message: String| ScenarioError {
        file: file.to_string(),
        line: None,
        field: format!("--set {field}"),
        value: value.to_string(),
        message,
    };
    let mut doc: toml_edit::DocumentMut = src
        .parse()
        .map_err(|e: toml_edit::TomlError| err("", "", e.message().to_string()))?;
    for o in overrides {
        let (path, value) = o.split_once('=').ok_or_else(|| {
            err(
                o,
                "",
                "write overrides as PATH=VALUE, e.g. speed.rpm=1530".into(),
            )
        })?;
        let (path, value) = (path.trim(), value.trim());
        let v: toml_edit::Value = value
            .parse()
            .unwrap_or_else(|_| toml_edit::Value::from(value));
        let segs: Vec<&str> = path.split('.').map(str::trim).collect();
        set_path(doc.as_table_mut(), &segs, v).map_err(|m| err(path, value, m))?;
    }
    parse(file, &doc.to_string())
}

fn set_path(
    table: &mut dyn toml_edit::TableLike,
    segs: &[&str],
    value: toml_edit::Value,
) -> Result<(), String> {
    let Some((first, rest)) = segs.split_first() else {
        return Err("the path is empty".into());
    };
    if rest.is_empty() {
        table.insert(first, toml_edit::Item::Value(value));
        return Ok(());
    }
    if table.get(first).is_none() {
        // A missing table, e.g. `[gravity]` in a file that never wrote it.
        table.insert(first, toml_edit::Item::Table(toml_edit::Table::new()));
    }
    let item = table
        .get_mut(first)
        .ok_or_else(|| format!("there is no '{first}' here to change"))?;
    if let Some(arr) = item.as_array_of_tables_mut() {
        let (sel, rest2) = rest
            .split_first()
            .ok_or_else(|| format!("'{first}' is a list: name an item, e.g. {first}.NAME.field"))?;
        let n = arr.len();
        let pos = arr
            .iter()
            .position(|t| t.get("name").and_then(|v| v.as_str()) == Some(*sel))
            .or_else(|| {
                sel.parse::<usize>()
                    .ok()
                    .filter(|&i| i >= 1 && i <= n)
                    .map(|i| i - 1)
            })
            .ok_or_else(|| {
                format!("'{first}' has no item named '{sel}' (nor a position 1 to {n})")
            })?;
        let t = arr
            .get_mut(pos)
            .ok_or_else(|| format!("'{first}' has no item {sel}"))?;
        return set_path(t, rest2, value);
    }
    let t = item
        .as_table_like_mut()
        .ok_or_else(|| format!("'{first}' is a value, not a table"))?;
    set_path(t, rest, value)
}
