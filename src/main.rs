//! The `rotorscope` command line: presets, modes, and the analyses built on them.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};
use serde::Serialize;

use rotorscope::analysis::modes::{Mode, modes};
use rotorscope::model::{Model, presets};
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::{rad_s_to_rpm, rpm_to_rad_s};

#[derive(Parser)]
#[command(
    name = "rotorscope",
    version,
    about = "Nonlinear dynamics of a bolted-joint dual-rotor system (Wen et al. 2025)",
    long_about = "Nonlinear dynamics of a bolted-joint dual-rotor system: Timoshenko shafts, rigid \
                  disks, a bilinear bolted joint, Hertzian ball bearings with clearance and an \
                  intershaft bearing. Speeds are given in rpm of the reference (HP) rotor; each \
                  rotor turns at its speed_ratio times it."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where the model comes from.
#[derive(Args, Clone)]
struct Source {
    /// Scenario file (TOML); see docs/scenario.md.
    scenario: Option<PathBuf>,
    /// Embedded preset (see `rotorscope presets`); the default is paper-study.
    #[arg(long, conflicts_with = "scenario")]
    preset: Option<String>,
    /// Override a scenario value, e.g. --set "rotor.LP.disk.disk 1.node=4" (repeatable).
    #[arg(long = "set", value_name = "PATH=VALUE")]
    set: Vec<String>,
}

impl Source {
    fn load(&self) -> Result<Model> {
        if let Some(path) = &self.scenario {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read scenario file {}", path.display()))?;
            let name = path.display().to_string();
            Ok(rotorscope::model::scenario::parse_with_overrides(
                &name, &text, &self.set,
            )?)
        } else {
            let name = self.preset.as_deref().unwrap_or(presets::DEFAULT);
            Ok(presets::load(name, &self.set)?)
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// List the embedded presets.
    Presets,
    /// Damped natural frequencies, damping, whirl and mode location at given speeds.
    Modes {
        #[command(flatten)]
        source: Source,
        /// Reference (HP) speeds, rpm, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "0")]
        rpm: Vec<f64>,
        /// How many modes per speed.
        #[arg(long, default_value_t = 10)]
        count: usize,
        /// Print JSON (see docs/cli.md for the form) instead of a table.
        #[arg(long)]
        json: bool,
    },
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Presets => {
            for p in presets::PRESETS {
                let default = if p.name == presets::DEFAULT {
                    " (default)"
                } else {
                    ""
                };
                println!("{:<20} {}{default}", p.name, p.summary);
            }
            Ok(())
        }
        Command::Modes {
            source,
            rpm,
            count,
            json,
        } => cmd_modes(&source, &rpm, count, json),
    }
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
    dominant_rotor: String,
}

fn mode_out(model: &Model, i: usize, m: &Mode) -> ModeOut {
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
        dominant_rotor: model.rotors[m.dominant_rotor].name.clone(),
    }
}

fn cmd_modes(source: &Source, rpms: &[f64], count: usize, json: bool) -> Result<()> {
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
    let system = System::assemble(&model, AssemblyOptions::LINEAR)?;
    let mut report = ModesReport {
        rotorscope_version: env!("CARGO_PKG_VERSION"),
        scenario: model.name.clone(),
        rotors: model.rotors.iter().map(|r| r.name.clone()).collect(),
        speeds: Vec::new(),
    };
    for &rpm in rpms {
        let speeds = model.rotor_speeds(rpm_to_rad_s(rpm));
        let ms = modes(&model, &system, &speeds, Some(count))?;
        report.speeds.push(SpeedModes {
            reference_rpm: rpm,
            rotor_rpm: speeds.iter().map(|&w| rad_s_to_rpm(w)).collect(),
            modes: ms
                .iter()
                .enumerate()
                .map(|(i, m)| mode_out(&model, i, m))
                .collect(),
        });
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("{} — {}", model.name, model.description);
    for s in &report.speeds {
        let spd: Vec<String> = report
            .rotors
            .iter()
            .zip(&s.rotor_rpm)
            .map(|(n, r)| format!("{n} {r:.0} rpm"))
            .collect();
        println!();
        println!("reference {:.0} rpm ({})", s.reference_rpm, spd.join(", "));
        println!(
            "  {:>3}  {:>10}  {:>10}  {:>9}  {:>8}  {:>5}  {:>7}  {:>6}",
            "#", "f (Hz)", "wd (rad/s)", "zeta", "log dec", "whirl", "fwd", "rotor"
        );
        for m in &s.modes {
            println!(
                "  {:>3}  {:>10.3}  {:>10.3}  {:>9.5}  {:>8.5}  {:>5}  {:>7.3}  {:>6}",
                m.index,
                m.freq_hz,
                m.omega_d_rad_s,
                m.damping_ratio,
                m.log_decrement,
                m.whirl_label(),
                m.forward_share,
                m.dominant_rotor
            );
        }
    }
    Ok(())
}

impl ModeOut {
    fn whirl_label(&self) -> &'static str {
        self.whirl.short()
    }
}
