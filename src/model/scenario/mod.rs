//! Scenario files: the TOML schema ([`schema`], read with serde), its validation into a
//! [`Model`] part by part (rotors, bearings, integrator and record settings), and `--set`
//! overrides.
//!
//! Every quantity is SI (m, kg, N, s, rad) except where a field name says otherwise (`rpm`,
//! `phase_deg`). `docs/scenario.md` documents each field with its unit and default. Errors name
//! the file, the line, the field and the value, and say what is allowed.

mod bearing;
mod overrides;
mod rotor;
pub mod schema;
mod settings;

use std::fmt;

pub use overrides::{apply_overrides, parse_with_overrides, value_at};
pub use rotor::MAX_ELEMENTS_PER_ROTOR;
pub use schema::*;

use super::{GlobalNode, Model, Rotor};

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
        let field = field.into();
        // A value without a span of its own (a table's plain key) is found by its name.
        let line = match span.filter(|s| !s.is_empty()) {
            Some(s) => Some(line_of(self.src, s.start)),
            None => self.line_of_key(&field),
        };
        ScenarioError {
            file: self.file.to_string(),
            line,
            field,
            value: value.to_string(),
            message: message.into(),
        }
    }

    /// The line of `key = ...` inside `[table]` for a field `table.key`, if the file has it.
    fn line_of_key(&self, field: &str) -> Option<usize> {
        let (table, key) = field.split_once('.')?;
        let lines: Vec<&str> = self.src.lines().collect();
        let start = lines
            .iter()
            .position(|l| l.trim() == format!("[{table}]"))?;
        lines[start + 1..]
            .iter()
            .take_while(|l| !l.trim_start().starts_with('['))
            .position(|l| {
                l.trim_start()
                    .strip_prefix(key)
                    .is_some_and(|rest| rest.trim_start().starts_with('='))
            })
            .map(|k| start + k + 2)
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

/// Refuses a name that would break the files it ends up in (CSV headers, `#` comment lines):
/// empty, or holding a control character (a newline), a comma or a double quote.
fn check_name(
    ctx: &Ctx,
    span: Option<std::ops::Range<usize>>,
    field: &str,
    name: &str,
) -> Result<(), ScenarioError> {
    if name.trim().is_empty() {
        return Err(ctx.err(span, field, "\"\"", "give a name"));
    }
    if let Some(c) = name
        .chars()
        .find(|c| c.is_control() || *c == ',' || *c == '"')
    {
        return Err(ctx.err(
            span,
            field,
            format!("{name:?}"),
            format!(
                "{c:?} is not allowed in a name (names become CSV column names and comment \
                 lines): use letters, digits, spaces and -_.:()"
            ),
        ));
    }
    Ok(())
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

fn build(spec: &ScenarioFile, ctx: &Ctx) -> Result<Model, ScenarioError> {
    if spec.rotor.is_empty() {
        return Err(ctx.err(None, "rotor", "", "at least one [[rotor]] is required"));
    }
    let rpm = spec.speed.rpm;
    if !rpm.is_finite() || rpm < 0.0 {
        return Err(ctx.err(
            None,
            "speed.rpm",
            rpm,
            "must be a finite number, 0 or greater",
        ));
    }
    check_name(ctx, None, "name", &spec.name)?;
    let g = spec.gravity.g;
    if !(g.is_finite() && g >= 0.0) {
        return Err(ctx.err(
            None,
            "gravity.g",
            g,
            "must be a finite acceleration in m/s², 0 or more (9.81 on Earth)",
        ));
    }
    let mut rotors: Vec<Rotor> = Vec::new();
    let mut node_offset = 0usize;
    for (ri, rs) in spec.rotor.iter().enumerate() {
        let rotor = rotor::build_rotor(ctx, ri, rs, &rotors, node_offset)?;
        node_offset += rotor.n_nodes();
        rotors.push(rotor);
    }
    let mut supports = Vec::new();
    for ss in &spec.support {
        let support = bearing::build_support(ctx, ss, &supports)?;
        supports.push(support);
    }
    let mut bearings = Vec::new();
    for bs in &spec.bearing {
        let bearing = bearing::build_bearing(ctx, bs, &rotors, &supports, &bearings)?;
        bearings.push(bearing);
    }
    bearing::check_supports_connected(ctx, &spec.support, &bearings)?;
    let integrator = settings::integrator(ctx, &spec.integrator)?;
    let dt = integrator.dt;
    let record = settings::record(ctx, &spec.record, &rotors)?;
    let model = Model {
        name: spec.name.clone(),
        description: spec.description.clone(),
        rpm,
        rotors,
        bearings,
        supports,
        gravity: spec.gravity.enabled.then_some(spec.gravity.g),
        integrator,
        record,
    };
    model
        .check_time_step(rpm)
        .map_err(|m| ctx.err(None, "integrator.dt", dt, m))?;
    Ok(model)
}

/// The node `node` (1-based) of the rotor named `rotor`, for the value of `field` at `span`.
fn find_node(
    ctx: &Ctx,
    rotors: &[Rotor],
    span: &std::ops::Range<usize>,
    field: &str,
    rotor: &str,
    node: usize,
) -> Result<GlobalNode, ScenarioError> {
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
}
