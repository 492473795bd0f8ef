//! The viewer's state machine, apart from any window: the controls as the user typed them,
//! the model they describe, and the commands a control sends to the simulation. Invalid
//! input is refused with a message naming the field, the value and what is allowed; nothing
//! is sent then.

use crate::model::{DampingModel, Model, Segment, presets, scenario};
use crate::sim::{Command, Pace};
use crate::solver::newmark::SpeedProfile;

/// How the simulation is paced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PaceChoice {
    /// Simulated time runs with the wall clock.
    RealTime,
    /// Slowed down by the slow-motion factor.
    SlowMotion,
    /// As fast as the machine allows.
    Max,
}

/// What the user typed or chose.
#[derive(Debug, Clone, PartialEq)]
pub struct Controls {
    /// Reference (HP) speed, rpm.
    pub rpm: String,
    /// Speed ratio of the first rotor to the second (ωL/ωH).
    pub ratio: String,
    /// Run-up target, rpm.
    pub ramp_to: String,
    /// Run-up rate, rpm/s.
    pub ramp_rate: String,
    /// Pace.
    pub pace: PaceChoice,
    /// Slow-motion factor.
    pub slow_motion: String,
    /// Disk 1 eccentricity, µm.
    pub eccentricity_um: String,
    /// Disk 1 unbalance phase, degrees.
    pub phase_deg: String,
    /// Joint Φ0, µrad.
    pub phi0_urad: String,
    /// Joint first-stage stiffness, N·m/rad.
    pub k_theta1: String,
    /// Joint second-stage stiffness, N·m/rad.
    pub k_theta2: String,
    /// Rayleigh damping ratio of the first mode (every rotor).
    pub xi1: String,
    /// Rayleigh damping ratio of the second mode (every rotor).
    pub xi2: String,
    /// Disk 1's node, 1-based (restarts).
    pub disk1_node: usize,
    /// Preset to load (restarts).
    pub preset: String,
    /// Scenario file to open (restarts).
    pub file: String,
}

/// What a control did.
#[derive(Debug, Default)]
pub struct Outcome {
    /// Commands for the simulation thread, in order.
    pub commands: Vec<Command>,
    /// The model's mesh or nodes changed: the scene must be rebuilt.
    pub rebuild_scene: bool,
    /// The linear model changed: the Campbell diagram must be recomputed.
    pub recompute_campbell: bool,
}

/// A user action.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Go to the typed speed (ramped at the typed rate).
    ApplySpeed,
    /// Start a run-up to the typed target at the typed rate.
    StartRunUp,
    /// Hold the current speed.
    StopRunUp,
    /// Apply the typed speed ratio (live).
    ApplyRatio,
    /// Apply eccentricity, phase, joint and damping (live).
    ApplyPhysics,
    /// Apply the pace.
    ApplyPace,
    /// Pause or resume.
    TogglePause,
    /// Advance one frame (while paused).
    Step,
    /// Start again from rest.
    Restart,
    /// Move disk 1 to this node (1-based; restarts).
    SetDisk1Node(usize),
    /// Load the preset named in the controls (restarts).
    LoadPreset,
    /// Open the scenario file named in the controls (restarts).
    OpenFile,
    /// Split every shaft element into this many (restarts).
    SetMesh(usize),
}

/// The viewer's state.
#[derive(Debug, Clone)]
pub struct ViewerState {
    /// The model now simulated: [`ViewerState::base`] on the chosen mesh.
    pub model: Model,
    /// The model as loaded, with the user's changes, on its own mesh (node numbers in the
    /// controls refer to it).
    pub base: Model,
    /// Mesh refinement: every shaft element of `base` split into this many.
    pub mesh: usize,
    /// Where it came from (preset or file).
    pub origin: String,
    /// The controls.
    pub controls: Controls,
    /// The last message and whether it is an error.
    pub message: Option<(String, bool)>,
    /// Paused.
    pub paused: bool,
    /// Target reference speed, rpm.
    pub target_rpm: f64,
}

/// Parses a number typed into `field`, which must lie in `range` (`unit` for the message).
pub fn parse_field(
    field: &str,
    text: &str,
    unit: &str,
    range: std::ops::RangeInclusive<f64>,
) -> Result<f64, String> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{field}: '{}' is not a number ({unit})", text.trim()))?;
    if !v.is_finite() || !range.contains(&v) {
        return Err(format!(
            "{field}: {v} {unit} is outside {} to {} {unit}",
            range.start(),
            range.end()
        ));
    }
    Ok(v)
}

fn fmt(x: f64) -> String {
    let s = format!("{x}");
    if s.len() > 10 { format!("{x:.4e}") } else { s }
}

/// `(ξ1, ξ2)` of a model's first rotor, if it uses modal damping.
fn modal_damping(model: &Model) -> (f64, f64) {
    match model.rotors.first().map(|r| r.damping) {
        Some(DampingModel::Modal { xi1, xi2 }) => (xi1, xi2),
        _ => (0.0, 0.0),
    }
}

/// The frames the simulation dropped because the window could not take them, told apart:
/// those of the start-up runs, which go as fast as possible so that the transient fades
/// before the chosen pace begins (the window skipping their frames is the plan; their samples
/// are held back for the traces), and those while the chosen pace runs (the window falling
/// behind it). Fed the simulation's running count ([`crate::sim::SimHandle::dropped`]); it is
/// also the viewer's record of whether the start-up run is over ([`Drops::is_paced`]).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Drops {
    /// Dropped in the paced runs before the current one.
    paced_before: u64,
    /// The running count when the current paced run began (`None` while settling).
    mark: Option<u64>,
}

impl Drops {
    /// The chosen pace begins (the start-up run is over), at running count `total`.
    pub fn paced(&mut self, total: u64) {
        if self.mark.is_none() {
            self.mark = Some(total);
        }
    }

    /// A start-up run begins again (a restart), at running count `total`.
    pub fn settling(&mut self, total: u64) {
        if let Some(m) = self.mark.take() {
            self.paced_before += total.saturating_sub(m);
        }
    }

    /// Whether the chosen pace runs (the start-up run is over).
    pub fn is_paced(&self) -> bool {
        self.mark.is_some()
    }

    /// The frames dropped while a chosen pace ran, of running count `total`.
    pub fn while_paced(&self, total: u64) -> u64 {
        self.paced_before + self.mark.map_or(0, |m| total.saturating_sub(m))
    }
}

/// The pace and the steps per frame it needs (about 240 frames per second of wall time).
pub fn pace_steps(pace: Pace, dt: f64) -> usize {
    match pace {
        Pace::Max => 512,
        Pace::SlowMotion(f) => ((1.0 / 240.0) / (f.max(1e-3) * dt))
            .round()
            .clamp(1.0, 512.0) as usize,
    }
}

impl Controls {
    /// The controls showing `model`'s values.
    pub fn from_model(model: &Model, rpm: f64, preset: &str) -> Self {
        let d1 = model.rotors.first().and_then(|r| r.disks.first());
        let joint = model.first_joint().map(|(_, _, j)| j);
        let (xi1, xi2) = modal_damping(model);
        let ratio = if model.rotors.len() >= 2 && model.rotors[1].speed_ratio != 0.0 {
            model.rotors[0].speed_ratio / model.rotors[1].speed_ratio
        } else {
            model.rotors.first().map(|r| r.speed_ratio).unwrap_or(1.0)
        };
        Self {
            rpm: fmt(rpm),
            ratio: fmt(ratio),
            ramp_to: fmt((rpm * 1.5).round()),
            ramp_rate: "100".into(),
            pace: PaceChoice::SlowMotion,
            slow_motion: "50".into(),
            eccentricity_um: fmt(d1.map(|d| d.eccentricity * 1e6).unwrap_or(0.0)),
            phase_deg: fmt(d1.map(|d| d.phase.to_degrees()).unwrap_or(0.0)),
            phi0_urad: fmt(joint.map(|j| j.phi0 * 1e6).unwrap_or(0.0)),
            k_theta1: fmt(joint.map(|j| j.k_theta1).unwrap_or(0.0)),
            k_theta2: fmt(joint.map(|j| j.k_theta2).unwrap_or(0.0)),
            xi1: fmt(xi1),
            xi2: fmt(xi2),
            disk1_node: d1.map(|d| d.node + 1).unwrap_or(1),
            preset: preset.to_string(),
            file: String::new(),
        }
    }
}

impl ViewerState {
    /// A viewer of `model` at `rpm`.
    pub fn new(model: Model, origin: String, rpm: f64) -> Self {
        // The longest preset name in the origin ("paper-study-p2" before "paper-study").
        let preset = presets::PRESETS
            .iter()
            .filter(|p| origin.contains(p.name))
            .max_by_key(|p| p.name.len())
            .map(|p| p.name)
            .unwrap_or(presets::DEFAULT);
        let controls = Controls::from_model(&model, rpm, preset);
        Self {
            base: model.clone(),
            mesh: 1,
            model,
            origin,
            controls,
            message: None,
            paused: false,
            target_rpm: rpm,
        }
    }

    /// The pace the controls ask for.
    pub fn pace(&self) -> Result<Pace, String> {
        Ok(match self.controls.pace {
            PaceChoice::RealTime => Pace::SlowMotion(1.0),
            PaceChoice::Max => Pace::Max,
            PaceChoice::SlowMotion => Pace::SlowMotion(parse_field(
                "slow motion",
                &self.controls.slow_motion,
                "×",
                1.0..=10_000.0,
            )?),
        })
    }

    fn ok(&mut self, m: String) {
        self.message = Some((m, false));
    }

    /// Carries out an action; on invalid input sets an error message and sends nothing.
    pub fn apply(&mut self, a: Action) -> Outcome {
        match self.try_apply(a) {
            Ok(o) => o,
            Err(e) => {
                self.message = Some((e, true));
                Outcome::default()
            }
        }
    }

    /// Restarts with `base` (on the current mesh).
    fn restart_with(&mut self, base: Model, what: String) -> Outcome {
        let profile = SpeedProfile::Constant {
            rpm: self.target_rpm,
        };
        let c = Controls::from_model(&base, self.target_rpm, &self.controls.preset);
        let model = base.refined(self.mesh);
        self.base = base;
        self.controls = Controls {
            pace: self.controls.pace,
            slow_motion: self.controls.slow_motion.clone(),
            file: self.controls.file.clone(),
            ..c
        };
        self.model = model.clone();
        self.ok(format!("{what}: restarted from rest"));
        Outcome {
            commands: vec![Command::Restart(Box::new(model), profile)],
            rebuild_scene: true,
            recompute_campbell: true,
        }
    }

    /// A new speed ratio ωL/ωH from the field: a live model update.
    fn apply_ratio(&mut self) -> Result<Outcome, String> {
        let c = &self.controls;
        let r = parse_field("ωL/ωH", &c.ratio, "", -10.0..=10.0)?;
        if r == 0.0 {
            return Err("ωL/ωH: 0 would stop the LP rotor; give a nonzero ratio".into());
        }
        let mut b = self.base.clone();
        if b.rotors.len() < 2 {
            return Err("ωL/ωH: this model has one rotor".into());
        }
        b.rotors[0].speed_ratio = r * b.rotors[1].speed_ratio;
        b.check_time_step(self.target_rpm)
            .map_err(|e| format!("ωL/ωH: {r}: {e}"))?;
        let m = b.refined(self.mesh);
        self.base = b;
        self.model = m.clone();
        self.ok(format!("ωL/ωH = {r} (live)"));
        Ok(Outcome {
            commands: vec![Command::Update(Box::new(m))],
            recompute_campbell: true,
            ..Outcome::default()
        })
    }

    /// Disk 1's unbalance, the joint and the damping from the fields: a live model update.
    fn apply_physics(&mut self) -> Result<Outcome, String> {
        let c = &self.controls;
        let e = parse_field(
            "disk 1 eccentricity",
            &c.eccentricity_um,
            "µm",
            0.0..=10_000.0,
        )?;
        let ph = parse_field("disk 1 phase", &c.phase_deg, "°", -360.0..=360.0)?;
        let phi0 = parse_field("joint Φ0", &c.phi0_urad, "µrad", 0.0..=1e6)?;
        let k1 = parse_field("joint kθ1", &c.k_theta1, "N·m/rad", 0.0..=1e12)?;
        let k2 = parse_field("joint kθ2", &c.k_theta2, "N·m/rad", 0.0..=1e12)?;
        let xi1 = parse_field("ξ1", &c.xi1, "", 0.0..=0.5)?;
        let xi2 = parse_field("ξ2", &c.xi2, "", 0.0..=0.5)?;
        if k2 > k1 {
            return Err(format!(
                "joint kθ2: {k2} N·m/rad is above kθ1 = {k1}: the second stage is the softer one"
            ));
        }
        let mut m = self.base.clone();
        if let Some(d) = m.rotors.first_mut().and_then(|r| r.disks.first_mut()) {
            d.eccentricity = e * 1e-6;
            d.phase = ph.to_radians();
        }
        for r in &mut m.rotors {
            for s in &mut r.segments {
                if let Segment::Joint { joint, .. } = s {
                    joint.phi0 = phi0 * 1e-6;
                    joint.k_theta1 = k1;
                    joint.k_theta2 = k2;
                }
            }
            if matches!(r.damping, DampingModel::Modal { .. }) {
                r.damping = DampingModel::Modal { xi1, xi2 };
            }
        }
        self.base = m;
        self.model = self.base.refined(self.mesh);
        self.ok("physics updated (live, the motion goes on)".into());
        Ok(Outcome {
            commands: vec![Command::Update(Box::new(self.model.clone()))],
            recompute_campbell: true,
            ..Outcome::default()
        })
    }

    /// Loads the scenario file named in the field: a restart from rest.
    fn open_file(&mut self) -> Result<Outcome, String> {
        let c = &self.controls;
        let path = c.file.trim().to_string();
        if path.is_empty() {
            return Err("scenario file: type a path to a .toml file".into());
        }
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("scenario file {path}: {e}"))?;
        let m = scenario::parse(&path, &text).map_err(|e| e.to_string())?;
        self.origin = path.clone();
        self.target_rpm = m.rpm;
        self.mesh = 1;
        Ok(self.restart_with(m, path))
    }

    fn try_apply(&mut self, a: Action) -> Result<Outcome, String> {
        let c = &self.controls;
        match a {
            Action::ApplySpeed => {
                let rpm = parse_field("ωH", &c.rpm, "rpm", 0.0..=60_000.0)?;
                let rate = parse_field("rate", &c.ramp_rate, "rpm/s", 0.0..=100_000.0)?;
                self.model
                    .check_time_step(rpm)
                    .map_err(|m| format!("ωH: {rpm} rpm: {m}"))?;
                self.target_rpm = rpm;
                self.ok(format!("speed → {rpm} rpm at {rate} rpm/s"));
                Ok(Outcome {
                    commands: vec![Command::Speed { to_rpm: rpm, rate }],
                    ..Outcome::default()
                })
            }
            Action::StartRunUp => {
                let to = parse_field("run-up to", &c.ramp_to, "rpm", 0.0..=60_000.0)?;
                let rate = parse_field("rate", &c.ramp_rate, "rpm/s", 0.001..=100_000.0)?;
                self.model
                    .check_time_step(to)
                    .map_err(|m| format!("run-up to: {to} rpm: {m}"))?;
                self.target_rpm = to;
                self.ok(format!("run-up to {to} rpm at {rate} rpm/s"));
                Ok(Outcome {
                    commands: vec![Command::Speed { to_rpm: to, rate }],
                    ..Outcome::default()
                })
            }
            Action::StopRunUp => {
                self.ok("holding the current speed".into());
                Ok(Outcome {
                    commands: vec![Command::Hold],
                    ..Outcome::default()
                })
            }
            Action::ApplyRatio => self.apply_ratio(),
            Action::ApplyPhysics => self.apply_physics(),
            Action::ApplyPace => {
                let p = self.pace()?;
                let steps = pace_steps(p, self.model.integrator.dt);
                self.ok(match p {
                    Pace::Max => "pace: as fast as possible".into(),
                    Pace::SlowMotion(1.0) => "pace: real time".into(),
                    Pace::SlowMotion(f) => format!("pace: slow motion ×{f}"),
                });
                Ok(Outcome {
                    commands: vec![Command::Pace(p, steps)],
                    ..Outcome::default()
                })
            }
            Action::TogglePause => {
                self.paused = !self.paused;
                self.ok(if self.paused { "paused" } else { "running" }.into());
                Ok(Outcome {
                    commands: vec![Command::Pause(self.paused)],
                    ..Outcome::default()
                })
            }
            Action::Step => {
                if !self.paused {
                    return Err("step: pause first (Space)".into());
                }
                Ok(Outcome {
                    commands: vec![Command::Step],
                    ..Outcome::default()
                })
            }
            Action::Restart => {
                let m = self.base.clone();
                Ok(self.restart_with(m, "restart".into()))
            }
            Action::SetMesh(k) => {
                if !(1..=8).contains(&k) {
                    return Err(format!("mesh: ×{k} is outside ×1 to ×8"));
                }
                self.mesh = k;
                let m = self.base.clone();
                Ok(self.restart_with(m, format!("mesh ×{k}")))
            }
            Action::SetDisk1Node(n) => {
                let mut m = self.base.clone();
                let r = m.rotors.first_mut().ok_or("no rotor")?;
                let nn = r.n_nodes();
                if n == 0 || n > nn {
                    return Err(format!("disk 1 node: {n} is outside 1 to {nn}"));
                }
                let d = r
                    .disks
                    .first_mut()
                    .ok_or("disk 1: the first rotor has no disk")?;
                d.node = n - 1;
                Ok(self.restart_with(m, format!("disk 1 at node {n}")))
            }
            Action::LoadPreset => {
                let name = c.preset.clone();
                let m = presets::load(&name, &[]).map_err(|e| e.to_string())?;
                self.origin = format!("preset {name}");
                self.target_rpm = m.rpm;
                self.mesh = 1;
                Ok(self.restart_with(m, format!("preset {name}")))
            }
            Action::OpenFile => self.open_file(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Drops;

    #[test]
    fn frames_dropped_while_settling_are_not_counted_as_the_paced_views() {
        let mut d = Drops::default();
        // 248 dropped while the start-up ran ahead of the first window frame.
        assert_eq!(d.while_paced(248), 0);
        d.paced(248);
        assert_eq!(d.while_paced(248), 0);
        assert_eq!(d.while_paced(253), 5);
        // A second `paced` (the pace changed) keeps the run's start.
        d.paced(253);
        assert_eq!(d.while_paced(255), 7);
        // A restart: its start-up's 40 are not counted, the paced run after it is.
        d.settling(255);
        assert_eq!(d.while_paced(295), 7);
        d.paced(295);
        assert_eq!(d.while_paced(298), 10);
        d.settling(298);
        d.settling(300);
        assert_eq!(d.while_paced(400), 10);
    }
}
