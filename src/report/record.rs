//! Time records (`simulate`): CSV with `#` comment lines of provenance (for spreadsheets and
//! pandas' `read_csv(comment="#")`) or JSON, written atomically.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::{AtomicFile, ReportError, write_atomic};
use crate::analysis::transient::{Record, RecordSink, SinkError};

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

/// The `#` metadata header of a record's CSV and its column-name line.
fn csv_header(names: &[&str], prov: &Provenance) -> String {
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
        s.push_str(&format!("# {k}: {}\n", super::comment_text(v)));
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
    s.push_str(&names.join(","));
    s.push('\n');
    s
}

/// Writes one CSV data row.
fn csv_row(w: &mut impl Write, values: impl Iterator<Item = f64>) -> std::io::Result<()> {
    for (j, v) in values.enumerate() {
        if j > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{v:e}")?;
    }
    w.write_all(b"\n")
}

/// Renders a record as CSV with a `#` metadata header.
pub fn record_csv(record: &Record, prov: &Provenance) -> String {
    let names: Vec<&str> = record.columns.iter().map(|c| c.name.as_str()).collect();
    let mut out = csv_header(&names, prov).into_bytes();
    for i in 0..record.len() {
        // Writing into memory cannot fail.
        let _ = csv_row(&mut out, record.columns.iter().map(|c| c.values[i]));
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// A record's CSV written as the run computes it, in bounded memory: the rows go to a
/// temporary file beside the target; [`CsvStream::finish`] writes the target whole — the
/// header, with the run's final status, then the rows — and removes the temporary. Nothing
/// appears under the target's name before that.
#[derive(Debug)]
pub struct CsvStream {
    path: PathBuf,
    body: AtomicFile,
    names: Vec<String>,
    rows: usize,
}

impl CsvStream {
    /// Starts a record to be written to `path`.
    pub fn create(path: &Path) -> Result<Self, ReportError> {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "record".into());
        let body = AtomicFile::create(&path.with_file_name(format!(".{name}.rows")))?;
        Ok(Self {
            path: path.to_path_buf(),
            body,
            names: Vec::new(),
            rows: 0,
        })
    }

    /// Samples written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    pub fn column_count(&self) -> usize {
        self.names.len()
    }

    /// Writes the target: `prov`'s header (its settings say how the run ended), then every
    /// row; the temporary goes.
    pub fn finish(mut self, prov: &Provenance) -> Result<(), ReportError> {
        let mut rows = self.body.reopen().map_err(|e| self.body.error(e))?;
        let mut out = AtomicFile::create(&self.path)?;
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        let result = (|| {
            out.writer()
                .write_all(csv_header(&names, prov).as_bytes())?;
            std::io::copy(&mut rows, out.writer())?;
            Ok(())
        })();
        result.map_err(|e| out.error(e))?;
        out.commit(true)
    }
}

impl RecordSink for CsvStream {
    fn columns(&mut self, names: &[String], _rows: usize) -> Result<(), SinkError> {
        self.names = names.to_vec();
        Ok(())
    }

    fn row(&mut self, values: &[f64]) -> Result<(), SinkError> {
        csv_row(self.body.writer(), values.iter().copied())
            .map_err(|e| Box::new(e) as SinkError)?;
        self.rows += 1;
        Ok(())
    }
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
