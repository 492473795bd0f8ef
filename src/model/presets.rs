//! Presets compiled into the binary; each is also a file in `assets/scenarios/`.
//!
//! A preset is a base scenario file plus optional overrides (`path = value`, the same syntax as
//! the CLI's `--set`), so the paper's variants (disk 1 at P2/P3, larger eccentricity) share one
//! file.

use super::Model;
use super::scenario::{ScenarioError, parse_with_overrides};

/// One embedded preset.
#[derive(Debug, Clone, Copy)]
pub struct Preset {
    /// Name, as given to `--preset`.
    pub name: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// Asset file it is built from.
    pub file: &'static str,
    /// Its text.
    pub source: &'static str,
    /// Overrides applied to the file.
    pub overrides: &'static [&'static str],
}

const STUDY: &str = include_str!("../../assets/scenarios/paper-study.toml");
const VALIDATION: &str = include_str!("../../assets/scenarios/paper-validation.toml");
const FRISWELL: &str = include_str!("../../assets/scenarios/friswell-5-9-1.toml");
const PEDESTALS: &str = include_str!("../../assets/scenarios/friswell-pedestals.toml");

/// The name of the default preset.
pub const DEFAULT: &str = "paper-study";

/// All presets.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "paper-study",
        summary: "Wen et al. Tables 3-4: disk 1 at P1 (LP node 3), e1 = 3e-5 m, ratio wL/wH = 1.2",
        file: "assets/scenarios/paper-study.toml",
        source: STUDY,
        overrides: &[],
    },
    Preset {
        name: "paper-study-p2",
        summary: "paper-study with disk 1 at P2 (LP node 4)",
        file: "assets/scenarios/paper-study.toml",
        source: STUDY,
        overrides: &["rotor.LP.disk.disk 1.node=4"],
    },
    Preset {
        name: "paper-study-p3",
        summary: "paper-study with disk 1 at P3 (LP node 5)",
        file: "assets/scenarios/paper-study.toml",
        source: STUDY,
        overrides: &["rotor.LP.disk.disk 1.node=5"],
    },
    Preset {
        name: "paper-study-e6",
        summary: "paper-study with e1 = 6e-5 m",
        file: "assets/scenarios/paper-study.toml",
        source: STUDY,
        overrides: &["rotor.LP.disk.disk 1.eccentricity=6e-5"],
    },
    Preset {
        name: "paper-study-e9",
        summary: "paper-study with e1 = 9e-5 m",
        file: "assets/scenarios/paper-study.toml",
        source: STUDY,
        overrides: &["rotor.LP.disk.disk 1.eccentricity=9e-5"],
    },
    Preset {
        name: "paper-validation",
        summary: "Wen et al. Tables 1-2 (after Yang et al.): wL = 278.1, wH = 328.3 rad/s",
        file: "assets/scenarios/paper-validation.toml",
        source: VALIDATION,
        overrides: &[],
    },
    Preset {
        name: "paper-validation-2",
        summary: "paper-validation at the second speed pair: wL = 252.6, wH = 301.2 rad/s",
        file: "assets/scenarios/paper-validation.toml",
        source: VALIDATION,
        overrides: &["speed.rpm=2876.254", "rotor.LP.speed_ratio=0.838645"],
    },
    Preset {
        name: "friswell-5-9-1",
        summary: "Friswell et al. (2010) Example 5.9.1: two-disk rotor on 1 MN/m bearings",
        file: "assets/scenarios/friswell-5-9-1.toml",
        source: FRISWELL,
        overrides: &[],
    },
    Preset {
        name: "friswell-pedestals",
        summary: "friswell-5-9-1 with each bearing on a 20 kg anisotropic pedestal (an example of [[support]])",
        file: "assets/scenarios/friswell-pedestals.toml",
        source: PEDESTALS,
        overrides: &[],
    },
];

/// Finds a preset by name.
pub fn find(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

/// Loads a preset, with extra overrides (e.g. from `--set`).
pub fn load(name: &str, extra: &[String]) -> Result<Model, ScenarioError> {
    let p = find(name).ok_or_else(|| ScenarioError {
        file: name.to_string(),
        line: None,
        field: "--preset".into(),
        value: name.into(),
        message: format!(
            "no such preset; the presets are {}",
            PRESETS
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    })?;
    let mut all: Vec<String> = p.overrides.iter().map(|s| s.to_string()).collect();
    all.extend(extra.iter().cloned());
    parse_with_overrides(&format!("preset {} ({})", p.name, p.file), p.source, &all)
}
