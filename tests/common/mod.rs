//! Scenarios shared by several test files.

use rotorscope::model::Model;

/// A shaft with no bearing under gravity, as a scenario file: it falls, and a run of it
/// must diverge.
#[allow(dead_code)]
pub const UNSUPPORTED_ROTOR: &str = r#"
name = "free"
[gravity]
enabled = true
[[rotor]]
name = "R"
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }
[[rotor.element]]
length = 0.1
outer_diameter = 0.02
repeat = 2
[integrator]
dt = 1e-3
duration = 1.0
"#;

/// [`UNSUPPORTED_ROTOR`] as a model.
#[allow(dead_code)]
pub fn unsupported_rotor() -> Model {
    rotorscope::model::scenario::parse("free.toml", UNSUPPORTED_ROTOR)
        .expect("the unsupported-rotor scenario")
}

/// A prescribed motion for drawing tests: every node whirls forward on a circle of radius
/// `A·sin(π s)` (s: the node's fraction along the machine) at the reference speed, with
/// slopes to match.
#[allow(dead_code)]
pub mod whirl {
    use rotorscope::model::Model;
    use rotorscope::sim::Frame;

    /// Whirl radius at mid-span, m.
    pub const A: f64 = 30e-6;

    fn span(model: &Model) -> (f64, f64) {
        let (z0, z1) = model.axial_span();
        (z0, z1 - z0)
    }

    /// The state `(x, y, α, β)` of every DOF at time `t` for whirl speed `w` (rad/s).
    pub fn q(model: &Model, w: f64, t: f64) -> Vec<f64> {
        let (z0, l) = span(model);
        let mut q = vec![0.0; model.n_dof()];
        for r in &model.rotors {
            for (i, z) in r.node_z.iter().enumerate() {
                let s = std::f64::consts::PI * (z - z0) / l;
                let (amp, slope) = (A * s.sin(), A * std::f64::consts::PI / l * s.cos());
                let (c, sn) = ((w * t).cos(), (w * t).sin());
                let d = (r.first_node + i) * 4;
                q[d] = amp * c;
                q[d + 1] = amp * sn;
                // dx/dz = β, dy/dz = −α.
                q[d + 2] = -slope * sn;
                q[d + 3] = slope * c;
            }
        }
        q
    }

    /// A frame of `steps` integration steps ending at step `k·steps`, traced on `dofs`.
    pub fn frame(model: &Model, dofs: &[usize], w: f64, k: u64, steps: usize) -> Frame {
        let dt = model.integrator.dt;
        let t_end = (k as f64 + 1.0) * steps as f64 * dt;
        let mut trace_time = Vec::new();
        let mut trace = Vec::new();
        for s in 0..steps {
            let t = (k as f64 * steps as f64 + s as f64 + 1.0) * dt;
            let q = q(model, w, t);
            trace_time.push(t);
            trace.extend(dofs.iter().map(|&d| q[d]));
            trace.extend(model.rotors.iter().map(|r| r.speed_ratio * w * t));
        }
        Frame {
            index: k,
            generation: 0,
            time_s: t_end,
            angle: model
                .rotors
                .iter()
                .map(|r| r.speed_ratio * w * t_end)
                .collect(),
            speed: model.rotors.iter().map(|r| r.speed_ratio * w).collect(),
            q: q(model, w, t_end),
            joint_k: model
                .first_joint()
                .map(|(_, _, j)| j.k_theta1)
                .unwrap_or(0.0),
            trace_time,
            trace,
        }
    }
}

/// A Jeffcott rotor: a 12 kg disk at mid-span of a 0.8 m, 20 mm shaft of negligible mass on
/// two linear bearings of 1e7 N/m.
#[allow(dead_code)]
pub const JEFFCOTT: &str = r#"
name = "jeffcott"
[[rotor]]
name = "s"
material = { E = 2.1e11, nu = 0.3, rho = 1.0 }
[[rotor.element]]
length = 0.4
outer_diameter = 0.02
repeat = 2
[[rotor.disk]]
name = "disk"
node = 2
mass = 12.0
jd = 0.0
jp = 0.0
eccentricity = 1e-5
[[bearing]]
name = "a"
kind = "linear"
rotor = "s"
node = 1
kxx = 1e7
kyy = 1e7
cxx = 100.0
cyy = 100.0
[[bearing]]
name = "b"
kind = "linear"
rotor = "s"
node = 3
kxx = 1e7
kyy = 1e7
cxx = 100.0
cyy = 100.0
[integrator]
dt = 2e-4
"#;

/// The Jeffcott rotor's natural frequency, Hz, for disk mass `m` (kg) and shaft diameter `d`
/// (m): Timoshenko beam flexibility at mid-span (bending and shear) in series with the two
/// bearings.
#[allow(dead_code)]
pub fn jeffcott_hz(m: f64, d: f64) -> f64 {
    let (l, e, g, kb): (f64, f64, f64, f64) = (0.8, 2.1e11, 2.1e11 / 2.6, 1e7);
    let a = std::f64::consts::PI * d * d / 4.0;
    let i = std::f64::consts::PI * d.powi(4) / 64.0;
    let kappa = 6.0 * 1.3 / (7.0 + 6.0 * 0.3);
    let flex = l.powi(3) / (48.0 * e * i) + l / (4.0 * kappa * g * a) + 1.0 / (2.0 * kb);
    (1.0 / (flex * m)).sqrt() / std::f64::consts::TAU
}
