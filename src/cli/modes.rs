//! `rotorscope modes`: damped natural frequencies, damping, whirl and the rotor each mode
//! lives on, at given speeds; a table, or JSON (its form is in the README).

use anyhow::{Result, bail};
use clap::Args;
use serde::Serialize;

use rotorscope::analysis::modes::{Mode, UNSTABLE_DAMPING_RATIO, modes};
use rotorscope::model::Model;
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::{rad_s_to_rpm, rpm_to_rad_s};

use super::Source;
use super::outln;

/// Options of `modes`.
#[derive(Args)]
pub struct ModesArgs {
    #[command(flatten)]
    source: Source,
    /// Reference (HP) speeds, rpm, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    rpm: Vec<f64>,
    /// How many modes per speed.
    #[arg(long, default_value_t = 10)]
    count: usize,
    /// Print JSON (its form is in the README) instead of a table.
    #[arg(long)]
    json: bool,
    /// With --json, include each mode's shape (complex x, y, α, β at every node).
    #[arg(long, requires = "json")]
    shapes: bool,
}

#[derive(Serialize)]
struct ModesReport {
    rotorscope_version: &'static str,
    scenario: String,
    rotors: Vec<String>,
    speeds: Vec<SpeedModes>,
}

#[derive(Serialize)]
struct SpeedModes {
    reference_rpm: f64,
    rotor_rpm: Vec<f64>,
    modes: Vec<ModeOut>,
}

#[derive(Serialize)]
struct ModeOut {
    index: usize,
    freq_hz: f64,
    omega_d_rad_s: f64,
    omega_n_rad_s: f64,
    damping_ratio: f64,
    log_decrement: f64,
    whirl: rotorscope::analysis::modes::Whirl,
    forward_share: f64,
    rotor_share: Vec<f64>,
    /// Kinetic energy share on the supports (only for a model with supports).
    #[serde(skip_serializing_if = "Option::is_none")]
    support_share: Option<f64>,
    dominant_rotor: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    shape: Option<Vec<NodeShape>>,
    /// Each support's complex x, y amplitudes in the same normalisation as `shape`.
    #[serde(skip_serializing_if = "Option::is_none")]
    support_shape: Option<Vec<SupportShape>>,
}

/// One support of a mode shape: complex amplitudes `[re, im]` (m per m).
#[derive(Serialize)]
struct SupportShape {
    support: String,
    x: [f64; 2],
    y: [f64; 2],
}

/// One node of a mode shape: complex amplitudes `[re, im]`, normalised to a largest
/// translation of 1 (x, y in m per m, α, β in rad per m).
#[derive(Serialize)]
struct NodeShape {
    node: String,
    z_m: f64,
    x: [f64; 2],
    y: [f64; 2],
    alpha: [f64; 2],
    beta: [f64; 2],
}

fn node_shapes(model: &Model, m: &Mode) -> Vec<NodeShape> {
    let mut out = Vec::new();
    for (ri, r) in model.rotors.iter().enumerate() {
        for node in 0..r.n_nodes() {
            let o = (r.first_node + node) * 4;
            let c = |k: usize| [m.shape[o + k].re, m.shape[o + k].im];
            out.push(NodeShape {
                node: model.node_label(model.node(ri, node)),
                z_m: r.node_z[node],
                x: c(0),
                y: c(1),
                alpha: c(2),
                beta: c(3),
            });
        }
    }
    out
}

fn support_shapes(model: &Model, m: &Mode) -> Vec<SupportShape> {
    model
        .supports
        .iter()
        .enumerate()
        .map(|(s, sup)| {
            let o = model.support_dof(s);
            let c = |k: usize| [m.shape[o + k].re, m.shape[o + k].im];
            SupportShape {
                support: sup.name.clone(),
                x: c(0),
                y: c(1),
            }
        })
        .collect()
}

fn mode_out(model: &Model, i: usize, m: &Mode, shapes: bool) -> ModeOut {
    let has_supports = !model.supports.is_empty();
    ModeOut {
        index: i + 1,
        freq_hz: m.freq_hz,
        omega_d_rad_s: m.omega_d,
        omega_n_rad_s: m.omega_n,
        damping_ratio: m.damping_ratio,
        log_decrement: m.log_decrement,
        whirl: m.whirl,
        forward_share: m.forward_share,
        rotor_share: m.rotor_share.clone(),
        support_share: has_supports.then_some(m.support_share),
        dominant_rotor: if m.on_supports() {
            "supports".to_string()
        } else {
            model.rotors[m.dominant_rotor].name.clone()
        },
        shape: shapes.then(|| node_shapes(model, m)),
        support_shape: (shapes && has_supports).then(|| support_shapes(model, m)),
    }
}

/// A damping ratio or log decrement of round-off size about 0 (see
/// [`UNSTABLE_DAMPING_RATIO`]) printed as 0, not as `-0.00000`.
fn round_off_to_zero(v: f64) -> f64 {
    if v.abs() < -UNSTABLE_DAMPING_RATIO {
        0.0
    } else {
        v
    }
}

/// The `modes` command.
pub fn run(args: &ModesArgs) -> Result<()> {
    let (source, rpms, count, json, shapes) =
        (&args.source, &args.rpm, args.count, args.json, args.shapes);
    for &r in rpms {
        if !r.is_finite() || r < 0.0 {
            bail!(
                "--rpm: {r} is not a speed; give speeds in rpm, 0 or more, e.g. --rpm 0,1000,4000"
            );
        }
    }
    if count == 0 {
        bail!("--count: 0 modes asked for; give 1 or more");
    }
    let model = source.load()?;
    let lo = rpms.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = rpms.iter().copied().fold(0.0, f64::max);
    if let Err(m) = model.check_speed_tables(lo.min(hi), hi) {
        bail!("--rpm: {m}");
    }
    let system = System::assemble(&model, AssemblyOptions::LINEAR)?;
    let mut report = ModesReport {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: model.name.clone(),
        rotors: model.rotors.iter().map(|r| r.name.clone()).collect(),
        speeds: Vec::new(),
    };
    for &rpm in rpms.iter() {
        let speeds = model.rotor_speeds(rpm_to_rad_s(rpm));
        let ms = modes(&model, &system, &speeds, Some(count))?;
        report.speeds.push(SpeedModes {
            reference_rpm: rpm,
            rotor_rpm: speeds.iter().map(|&w| rad_s_to_rpm(w)).collect(),
            modes: ms
                .iter()
                .enumerate()
                .map(|(i, m)| mode_out(&model, i, m, shapes))
                .collect(),
        });
    }
    if json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    outln!("{} — {}", model.name, model.description);
    for s in &report.speeds {
        let spd: Vec<String> = report
            .rotors
            .iter()
            .zip(&s.rotor_rpm)
            .map(|(n, r)| format!("{n} {r:.0} rpm"))
            .collect();
        outln!();
        outln!("reference {:.0} rpm ({})", s.reference_rpm, spd.join(", "));
        outln!(
            "  {:>3}  {:>10}  {:>10}  {:>9}  {:>8}  {:>5}  {:>7}  {:>6}",
            "#",
            "f (Hz)",
            "wd (rad/s)",
            "zeta",
            "log dec",
            "whirl",
            "fwd",
            "rotor"
        );
        for m in &s.modes {
            outln!(
                "  {:>3}  {:>10.3}  {:>10.3}  {:>9.5}  {:>8.5}  {:>5}  {:>7.3}  {:>6}{}{}",
                m.index,
                m.freq_hz,
                m.omega_d_rad_s,
                round_off_to_zero(m.damping_ratio),
                round_off_to_zero(m.log_decrement),
                m.whirl_label(),
                m.forward_share,
                m.dominant_rotor,
                m.support_share
                    .map(|s| format!("  supports {:>3.0}%", 100.0 * s))
                    .unwrap_or_default(),
                if m.damping_ratio < UNSTABLE_DAMPING_RATIO {
                    "  UNSTABLE (negative damping: the motion grows)"
                } else {
                    ""
                }
            );
        }
    }
    let unstable: Vec<String> = report
        .speeds
        .iter()
        .flat_map(|s| {
            s.modes
                .iter()
                .filter(|m| m.damping_ratio < UNSTABLE_DAMPING_RATIO)
                .map(move |m| format!("mode {} at {} rpm", m.index, s.reference_rpm))
        })
        .collect();
    if !unstable.is_empty() && !json {
        eprintln!(
            "warning: {} unstable (negative damping ratio, negative log decrement): {}",
            unstable.len(),
            unstable.join(", ")
        );
    }
    Ok(())
}

impl ModeOut {
    fn whirl_label(&self) -> &'static str {
        self.whirl.short()
    }
}
