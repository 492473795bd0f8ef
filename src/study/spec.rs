//! The study file (TOML): its shape ([`StudyFile`]), and its reading into a resolved
//! [`Study`] whose base scenario text, analysis flags, parameters and cases are all known, so
//! that every case is fixed before the first one runs. Every error names the file, the field
//! and the value.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::StudyError;
use super::collect::Quantity;
use super::design::{self, Case, Design, Parameter, ParameterFile};
use crate::model::presets;
use crate::model::scenario::{apply_overrides, value_at};

/// Most cases one study may have.
pub const MAX_CASES: usize = 100_000;

/// The analysis each case runs: a rotorscope command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Analysis {
    /// `rotorscope sweep`: amplitude–frequency sweep.
    Sweep,
    /// `rotorscope modes --json`: natural frequencies and damping.
    Modes,
    /// `rotorscope campbell`: Campbell diagram and critical speeds.
    Campbell,
    /// `rotorscope simulate`: a time history.
    Simulate,
    /// `rotorscope unbalance`: the linear unbalance response.
    Unbalance,
}

impl Analysis {
    /// Every analysis, in the order the docs list them.
    pub const ALL: [Analysis; 5] = [
        Analysis::Sweep,
        Analysis::Modes,
        Analysis::Campbell,
        Analysis::Simulate,
        Analysis::Unbalance,
    ];

    /// The command's name.
    pub fn command(self) -> &'static str {
        match self {
            Analysis::Sweep => "sweep",
            Analysis::Modes => "modes",
            Analysis::Campbell => "campbell",
            Analysis::Simulate => "simulate",
            Analysis::Unbalance => "unbalance",
        }
    }

    fn from_name(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.command() == s)
    }
}

/// The study file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudyFile {
    /// The study's name (titles, job names).
    pub name: String,
    /// The base model: a preset's name, or a scenario file (relative to the study file).
    pub scenario: String,
    /// The analysis per case: sweep, modes, campbell, simulate or unbalance.
    pub analysis: String,
    /// The quantities collected per case into the study's table (see [`Quantity`]).
    pub collect: Vec<String>,
    /// The analysis's options: its command's flags without the dashes (`from = 900` is
    /// `--from 900`; `true` is a bare flag; a list repeats the flag).
    #[serde(default)]
    pub options: toml::Table,
    /// How cases are drawn from the parameters (default: the full grid).
    #[serde(default)]
    pub design: Option<DesignFile>,
    /// The parameters.
    #[serde(default, rename = "parameter")]
    pub parameters: Vec<ParameterFile>,
}

/// `[design]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DesignFile {
    /// `grid`, `random` or `lhs` (Latin hypercube).
    pub kind: String,
    /// Cases drawn (random, lhs).
    pub samples: Option<i64>,
    /// Seed of the random draws (random, lhs); 1 when not given.
    pub seed: Option<u64>,
}

/// Where the base model comes from, resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Base {
    /// What to call it in messages: the preset or the file.
    pub origin: String,
    /// The scenario text every case starts from (a preset's own overrides applied).
    pub text: String,
}

/// A study, read and resolved: its cases are fixed.
#[derive(Debug, Clone)]
pub struct Study {
    /// The study file it was read from.
    pub file: PathBuf,
    /// Its text, as read.
    pub file_text: String,
    /// The study's name.
    pub name: String,
    /// The base model.
    pub base: Base,
    /// The analysis.
    pub analysis: Analysis,
    /// The analysis's flags, in the study file's order (the study adds the output place).
    pub args: Vec<String>,
    /// The parameters.
    pub parameters: Vec<Parameter>,
    /// The design.
    pub design: Design,
    /// The quantities collected.
    pub collect: Vec<Quantity>,
    /// Every case.
    pub cases: Vec<Case>,
    /// SHA-256 of what defines the study (base text, analysis, flags, cases, quantities),
    /// hex: the same study read from another place has the same hash.
    pub hash: String,
}

/// Reads and resolves the study file `path`.
pub fn load(path: &Path) -> Result<Study, StudyError> {
    let text = std::fs::read_to_string(path).map_err(|e| StudyError::Read {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    parse(path, &text)
}

/// Resolves the study text `text`, read from `path` (scenario files are found relative to it).
pub fn parse(path: &Path, text: &str) -> Result<Study, StudyError> {
    let file = path.display().to_string();
    let bad = |field: &str, value: &str, message: String| StudyError::Field {
        file: file.clone(),
        field: field.to_string(),
        value: value.to_string(),
        message,
    };
    let sf: StudyFile = toml::from_str(text).map_err(|e| {
        let line = e.span().map(|s| text[..s.start].lines().count().max(1));
        StudyError::Syntax {
            file: file.clone(),
            line,
            message: e.message().to_string(),
        }
    })?;
    if sf.name.trim().is_empty() {
        return Err(bad("name", "", "give the study a name".into()));
    }
    let analysis = Analysis::from_name(&sf.analysis).ok_or_else(|| {
        bad(
            "analysis",
            &sf.analysis,
            format!(
                "not an analysis a study runs; give one of {}",
                Analysis::ALL.map(|a| a.command()).join(", ")
            ),
        )
    })?;
    let base = resolve_base(path, &sf.scenario).map_err(|m| bad("scenario", &sf.scenario, m))?;
    let args = options_to_args(analysis, &sf.options).map_err(|(f, v, m)| bad(&f, &v, m))?;
    if sf.collect.is_empty() {
        return Err(bad(
            "collect",
            "[]",
            format!(
                "name at least one quantity; {} collects {}",
                analysis.command(),
                Quantity::names(analysis)
            ),
        ));
    }
    let collect = sf
        .collect
        .iter()
        .map(|q| Quantity::parse(analysis, q).map_err(|m| bad("collect", &format!("\"{q}\""), m)))
        .collect::<Result<Vec<_>, _>>()?;
    let design = design::design(sf.design.as_ref()).map_err(|(f, v, m)| bad(&f, &v, m))?;
    if sf.parameters.is_empty() {
        return Err(bad(
            "parameter",
            "",
            "a study needs at least one [[parameter]] with a path and its values".into(),
        ));
    }
    let mut parameters = Vec::with_capacity(sf.parameters.len());
    for (i, p) in sf.parameters.iter().enumerate() {
        let field = format!("parameter[{}]", i + 1);
        let param = design::parameter(p, &design).map_err(|(f, v, m)| {
            bad(
                &format!("{field}.{f}"),
                &v,
                format!("{} ({}): {m}", p.path, field),
            )
        })?;
        if let Err(m) = value_at(&base.text, &p.path) {
            // A field the base leaves out (an optional one, e.g. a disk's eccentricity) is a
            // parameter too if the scenario takes it: the base with the first value must read.
            let first = design::cases(std::slice::from_ref(&param), &design)
                .ok()
                .and_then(|c| c.first().map(|c| c.values[0].toml()));
            let readable = first.is_some_and(|v| {
                apply_overrides(&base.origin, &base.text, &[format!("{}={v}", p.path)])
                    .ok()
                    .is_some_and(|t| crate::model::scenario::parse(&base.origin, &t).is_ok())
            });
            if !readable {
                return Err(bad(
                    &format!("{field}.path"),
                    &p.path,
                    format!(
                        "{m} in {}, and the scenario does not take it there (paths as --set \
                         takes them, docs/scenario.md)",
                        base.origin
                    ),
                ));
            }
        }
        if parameters.iter().any(|q: &Parameter| q.path == p.path) {
            return Err(bad(
                &format!("{field}.path"),
                &p.path,
                "this path is already a parameter".into(),
            ));
        }
        parameters.push(param);
    }
    let cases = design::cases(&parameters, &design).map_err(|m| bad("parameter", "", m))?;
    if cases.is_empty() {
        return Err(bad(
            "parameter",
            "",
            "the grid is empty: no case to run".into(),
        ));
    }
    if cases.len() > MAX_CASES {
        return Err(bad(
            "parameter",
            "",
            format!("{} cases; a study has at most {MAX_CASES}", cases.len()),
        ));
    }
    let mut study = Study {
        file: path.to_path_buf(),
        file_text: text.to_string(),
        name: sf.name.trim().to_string(),
        base,
        analysis,
        args,
        parameters,
        design,
        collect,
        cases,
        hash: String::new(),
    };
    study.hash = study_hash(&study);
    Ok(study)
}

/// The base scenario's text: a preset (its own overrides applied) or a file found relative
/// to the study file.
fn resolve_base(study_path: &Path, scenario: &str) -> Result<Base, String> {
    if let Some(p) = presets::find(scenario) {
        let overrides: Vec<String> = p.overrides.iter().map(|s| s.to_string()).collect();
        let text = apply_overrides(p.name, p.source, &overrides).map_err(|e| e.to_string())?;
        return Ok(Base {
            origin: format!("preset {}", p.name),
            text,
        });
    }
    let dir = study_path.parent().unwrap_or(Path::new(""));
    let file = dir.join(scenario);
    let text = std::fs::read_to_string(&file).map_err(|e| {
        format!(
            "neither a preset ({}) nor a readable scenario file ({}: {e})",
            presets::PRESETS
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>()
                .join(", "),
            file.display()
        )
    })?;
    crate::model::scenario::parse(&file.display().to_string(), &text).map_err(|e| e.to_string())?;
    Ok(Base {
        origin: file.display().to_string(),
        text,
    })
}

/// Flags that the study sets itself and a study file may not.
const RESERVED: [&str; 5] = ["out", "scenario", "preset", "set", "json"];

/// The analysis's flags from `[options]`; an error is (field, value, message).
fn options_to_args(
    analysis: Analysis,
    options: &toml::Table,
) -> Result<Vec<String>, (String, String, String)> {
    let mut args = Vec::new();
    for (k, v) in options {
        let field = format!("options.{k}");
        if RESERVED.contains(&k.as_str()) {
            return Err((
                field,
                v.to_string(),
                "the study sets this itself (each case's scenario, and its outputs in the case's \
                 folder)"
                    .into(),
            ));
        }
        if k.is_empty()
            || !k
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            return Err((field, v.to_string(), "not an option name".into()));
        }
        let flag = format!("--{}", k.replace('_', "-"));
        let items: Vec<&toml::Value> = match v {
            toml::Value::Array(a) => a.iter().collect(),
            other => vec![other],
        };
        for item in items {
            match item {
                toml::Value::Boolean(true) => args.push(flag.clone()),
                toml::Value::Boolean(false) => {}
                toml::Value::Integer(i) => args.extend([flag.clone(), i.to_string()]),
                toml::Value::Float(f) if f.is_finite() => {
                    args.extend([flag.clone(), format!("{f:?}")])
                }
                toml::Value::String(s) => args.extend([flag.clone(), s.clone()]),
                other => {
                    return Err((
                        field,
                        other.to_string(),
                        format!(
                            "give a number, text or true for {} {flag}",
                            analysis.command()
                        ),
                    ));
                }
            }
        }
    }
    if analysis == Analysis::Sweep {
        // A case's sweep is one unbroken sweep (each speed continuing from the one before)
        // unless the file cuts it into chunks, and runs on one thread: the study already runs
        // its cases side by side. Neither changes with the machine the case lands on.
        if !options.contains_key("chunks") {
            args.extend(["--chunks".to_string(), "1".to_string()]);
        }
        if !options.contains_key("threads") {
            args.extend(["--threads".to_string(), "1".to_string()]);
        }
    }
    Ok(args)
}

#[derive(serde::Serialize)]
struct HashInput<'a> {
    format: u32,
    base: &'a str,
    analysis: Analysis,
    args: &'a [String],
    parameters: Vec<&'a str>,
    cases: Vec<Vec<String>>,
    collect: Vec<String>,
}

fn study_hash(s: &Study) -> String {
    let input = HashInput {
        format: 1,
        base: &s.base.text,
        analysis: s.analysis,
        args: &s.args,
        parameters: s.parameters.iter().map(|p| p.path.as_str()).collect(),
        cases: s
            .cases
            .iter()
            .map(|c| c.values.iter().map(|v| v.toml()).collect())
            .collect(),
        collect: s.collect.iter().map(|q| q.spec()).collect(),
    };
    // Serialising plain strings and vectors cannot fail.
    let json = serde_json::to_vec(&input).unwrap_or_default();
    hex(&Sha256::digest(&json))
}

/// Lower-case hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

impl Study {
    /// The overrides (`path=value`) of case `case`.
    pub fn overrides(&self, case: &Case) -> Vec<String> {
        self.parameters
            .iter()
            .zip(&case.values)
            .map(|(p, v)| format!("{}={}", p.path, v.toml()))
            .collect()
    }

    /// The scenario text case `case` runs, whole: the base with the case's values written in.
    pub fn case_scenario(&self, case: &Case) -> Result<String, String> {
        let text = apply_overrides(&self.base.origin, &self.base.text, &self.overrides(case))
            .map_err(|e| e.to_string())?;
        // The header names no place, so the same case read from another copy of the study
        // is the same text (and hash).
        Ok(format!(
            "# rotorscope study '{}', case {:05}: {}\n{text}",
            self.name.replace(['\n', '\r'], " "),
            case.index,
            self.overrides(case).join(", ").replace(['\n', '\r'], " ")
        ))
    }

    /// SHA-256 (hex) of what case `case` is: the scenario it runs, the analysis, its flags,
    /// the quantities and the program's version. A finished case with this hash is not run
    /// again.
    pub fn case_hash(&self, scenario_text: &str) -> String {
        let mut h = Sha256::new();
        h.update(env!("CARGO_PKG_VERSION").as_bytes());
        h.update([0]);
        h.update(self.analysis.command().as_bytes());
        for a in &self.args {
            h.update([0]);
            h.update(a.as_bytes());
        }
        for q in &self.collect {
            h.update([1]);
            h.update(q.spec().as_bytes());
        }
        h.update([2]);
        h.update(scenario_text.as_bytes());
        hex(&h.finalize())
    }

    /// The command line (after the program's name) that runs case `case` on its scenario
    /// file `scenario` with outputs in `dir`.
    pub fn case_args(&self, scenario: &Path, dir: &Path) -> Vec<std::ffi::OsString> {
        let mut v: Vec<std::ffi::OsString> = vec![self.analysis.command().into()];
        v.push(scenario.as_os_str().to_owned());
        v.extend(self.args.iter().map(Into::into));
        match self.analysis {
            // `modes` prints; the study keeps its JSON as modes.json.
            Analysis::Modes => v.push("--json".into()),
            Analysis::Simulate => {
                v.push("--out".into());
                v.push(dir.join("run.csv").into_os_string());
            }
            _ => {
                v.push("--out".into());
                v.push(dir.as_os_str().to_owned());
            }
        }
        v
    }

    /// The study file as kept in its output folder: the same study, its base scenario read
    /// from `base.toml` beside it.
    pub fn relocated_text(&self) -> Result<String, String> {
        let mut doc: toml_edit::DocumentMut = self
            .file_text
            .parse()
            .map_err(|e: toml_edit::TomlError| e.to_string())?;
        doc["scenario"] = toml_edit::value("base.toml");
        Ok(format!(
            "# The study as run; its base scenario ({}) is base.toml beside it.\n{doc}",
            self.base.origin.replace(['\n', '\r'], " ")
        ))
    }
}
