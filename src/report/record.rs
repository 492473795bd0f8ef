//! Time records (`simulate`): CSV with `#` comment lines of provenance (for spreadsheets and
//! pandas' `read_csv(comment="#")`) or JSON, written atomically.

use std::path::Path;

use serde::Serialize;

use super::{ReportError, write_atomic};
use crate::analysis::transient::Record;

/// What every output file says about where it came from.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Provenance {
    /// rotorscope version.
    pub rotorscope_version: String,
    /// Scenario name.
    pub scenario: String,
    /// File or preset it was read from.
    pub source: String,
    /// `--set` overrides applied.
    pub overrides: Vec<String>,
    /// The command and its arguments.
    pub command: String,
    /// Free-form run settings (speed profile, dt, ...).
    pub settings: Vec<(String, String)>,
    /// The scenario file's text.
    pub scenario_text: String,
}

/// Renders a record as CSV with a `#` metadata header.
pub fn record_csv(record: &Record, prov: &Provenance) -> String {
    let mut s = String::new();
    s.push_str(&format!("# rotorscope {}\n", prov.rotorscope_version));
    s.push_str(&format!(
        "# scenario: {} ({})\n",
        prov.scenario, prov.source
    ));
    if !prov.overrides.is_empty() {
        s.push_str(&format!(
            "# overrides: {}\n",
            super::comment_text(&prov.overrides.join("; "))
        ));
    }
    s.push_str(&format!(
        "# command: {}\n",
        super::comment_text(&prov.command)
    ));
    for (k, v) in &prov.settings {
        s.push_str(&format!("# {k}: {v}\n"));
    }
    s.push_str("# units: in each column name (m, N, rad, rpm, s, N*m/rad)\n");
    if !prov.scenario_text.is_empty() {
        s.push_str("# --- scenario file ---\n");
        for line in prov.scenario_text.lines() {
            s.push_str("# ");
            s.push_str(line);
            s.push('\n');
        }
        s.push_str("# --- end of scenario file ---\n");
    }
    let names: Vec<&str> = record.columns.iter().map(|c| c.name.as_str()).collect();
    s.push_str(&names.join(","));
    s.push('\n');
    for i in 0..record.len() {
        for (j, c) in record.columns.iter().enumerate() {
            if j > 0 {
                s.push(',');
            }
            s.push_str(&format!("{:e}", c.values[i]));
        }
        s.push('\n');
    }
    s
}

#[derive(Serialize)]
struct JsonRecord<'a> {
    #[serde(flatten)]
    provenance: &'a Provenance,
    columns: Vec<&'a str>,
    data: serde_json::Map<String, serde_json::Value>,
}

/// Renders a record as JSON: the provenance, the column names and `data: {name: [values]}`.
pub fn record_json(record: &Record, prov: &Provenance) -> Result<String, serde_json::Error> {
    let mut data = serde_json::Map::new();
    for c in &record.columns {
        data.insert(c.name.clone(), serde_json::to_value(&c.values)?);
    }
    let j = JsonRecord {
        provenance: prov,
        columns: record.columns.iter().map(|c| c.name.as_str()).collect(),
        data,
    };
    serde_json::to_string(&j)
}

/// Writes a record to `path`, CSV or JSON by extension, atomically.
pub fn write_record(path: &Path, record: &Record, prov: &Provenance) -> Result<(), ReportError> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    let text = match ext.as_str() {
        "csv" => record_csv(record, prov),
        "json" => record_json(record, prov).map_err(|source| ReportError::Json {
            path: path.to_path_buf(),
            source,
        })?,
        _ => {
            return Err(ReportError::Format {
                path: path.to_path_buf(),
                ext,
            });
        }
    };
    write_atomic(path, text.as_bytes())
}
