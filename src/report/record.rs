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
        let body = AtomicFile::create(&hidden_beside(path, "rows"))?;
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

/// Columns written per pass over the spill file when a streamed JSON record is finished:
/// that many temporary text files are open at once.
const JSON_COLUMNS_PER_PASS: usize = 64;

/// A JSON record streamed through disk, in memory that does not grow with the run: the rows
/// go to a binary spill file (8 bytes a value) as they come, and [`JsonStream::finish`] turns
/// them into the column-wise JSON of [`record_json`] (the same text, byte for byte), a group
/// of columns per pass over the spill, before the final name appears.
pub struct JsonStream {
    path: PathBuf,
    spill: AtomicFile,
    names: Vec<String>,
    rows: usize,
}

/// Header of a JSON record: everything before `data`.
#[derive(Serialize)]
struct JsonHead<'a> {
    #[serde(flatten)]
    provenance: &'a Provenance,
    columns: Vec<&'a str>,
}

impl JsonStream {
    /// Starts a record to be written to `path`.
    pub fn create(path: &Path) -> Result<Self, ReportError> {
        let spill = AtomicFile::create(&hidden_beside(path, "spill"))?;
        Ok(Self {
            path: path.to_path_buf(),
            spill,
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

    /// Writes the target: the provenance (its settings say how the run ended), the column
    /// names and every column's values; the temporaries go.
    pub fn finish(mut self, prov: &Provenance) -> Result<(), ReportError> {
        let json_err = |path: &Path| {
            let path = path.to_path_buf();
            move |source| ReportError::Json { path, source }
        };
        let head = serde_json::to_string(&JsonHead {
            provenance: prov,
            columns: self.names.iter().map(String::as_str).collect(),
        })
        .map_err(json_err(&self.path))?;
        // `data` keys in the order serde_json's map gives them (sorted), as record_json.
        let mut order: Vec<usize> = (0..self.names.len()).collect();
        order.sort_by(|&a, &b| self.names[a].cmp(&self.names[b]));
        let mut out = AtomicFile::create(&self.path)?;
        let head = head.strip_suffix('}').unwrap_or(&head);
        out.writer()
            .write_all(format!("{head},\"data\":{{").as_bytes())
            .map_err(|e| out.error(e))?;
        for (g, group) in order.chunks(JSON_COLUMNS_PER_PASS).enumerate() {
            let mut texts = Vec::with_capacity(group.len());
            for &c in group {
                texts.push(AtomicFile::create(&hidden_beside(
                    &self.path,
                    &format!("col{c}"),
                ))?);
            }
            self.spill_pass(group, &mut texts)?;
            for (k, (&c, mut text)) in group.iter().zip(texts).enumerate() {
                let mut values = text.reopen().map_err(|e| text.error(e))?;
                let key = serde_json::to_string(&self.names[c]).map_err(json_err(&self.path))?;
                let sep = if g == 0 && k == 0 { "" } else { "," };
                (|| {
                    out.writer().write_all(format!("{sep}{key}:[").as_bytes())?;
                    std::io::copy(&mut values, out.writer())?;
                    out.writer().write_all(b"]")
                })()
                .map_err(|e| out.error(e))?;
            }
        }
        out.writer().write_all(b"}}").map_err(|e| out.error(e))?;
        out.commit(true)
    }

    /// One pass over the spill: the values of the columns `group` as JSON numbers (`null`
    /// for NaN or ±inf, as serde_json writes them), comma-separated, into `texts`.
    fn spill_pass(&mut self, group: &[usize], texts: &mut [AtomicFile]) -> Result<(), ReportError> {
        let n = self.names.len();
        let file = self.spill.reopen().map_err(|e| self.spill.error(e))?;
        let mut reader = std::io::BufReader::new(file);
        let mut bytes = vec![0u8; 8 * n];
        for r in 0..self.rows {
            std::io::Read::read_exact(&mut reader, &mut bytes).map_err(|e| self.spill.error(e))?;
            for (&c, text) in group.iter().zip(texts.iter_mut()) {
                let mut raw = [0u8; 8];
                raw.copy_from_slice(&bytes[8 * c..8 * c + 8]);
                let v = f64::from_le_bytes(raw);
                let w = text.writer();
                let written = (|| {
                    if r > 0 {
                        w.write_all(b",")?;
                    }
                    serde_json::to_writer(&mut *w, &v).map_err(std::io::Error::other)
                })();
                written.map_err(|e| text.error(e))?;
            }
        }
        Ok(())
    }
}

impl RecordSink for JsonStream {
    fn columns(&mut self, names: &[String], _rows: usize) -> Result<(), SinkError> {
        self.names = names.to_vec();
        Ok(())
    }

    fn row(&mut self, values: &[f64]) -> Result<(), SinkError> {
        let w = self.spill.writer();
        for v in values {
            w.write_all(&v.to_le_bytes())
                .map_err(|e| Box::new(e) as SinkError)?;
        }
        self.rows += 1;
        Ok(())
    }
}

/// A hidden temporary's name beside `path`: `.NAME.WHAT`.
fn hidden_beside(path: &Path, what: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "record".into());
    path.with_file_name(format!(".{name}.{what}"))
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The streamed JSON is `record_json`'s text byte for byte, over more columns than one
    /// pass takes (and names that do not sort in column order), with non-finite values.
    #[test]
    fn streamed_json_equals_the_in_memory_json() {
        let n = 2 * JSON_COLUMNS_PER_PASS + 7;
        let names: Vec<String> = (0..n).map(|c| format!("c{}_m", n - c)).collect();
        let mut record = Record::default();
        let dir = std::env::temp_dir().join(format!("rotorscope-json-{}", std::process::id()));
        let path = dir.join("r.json");
        let mut stream = JsonStream::create(&path).unwrap();
        record.columns(&names, 50).unwrap();
        stream.columns(&names, 50).unwrap();
        let mut row = vec![0.0; n];
        for r in 0..50 {
            for (c, v) in row.iter_mut().enumerate() {
                *v = match (r + c) % 11 {
                    0 => f64::NAN,
                    1 => f64::INFINITY,
                    _ => (r as f64 * 0.37 - c as f64).sin() * 1e-5,
                };
            }
            record.row(&row).unwrap();
            stream.row(&row).unwrap();
        }
        let prov = Provenance {
            scenario: "t \"q\"".into(),
            settings: vec![("status".into(), "complete".into())],
            ..Default::default()
        };
        stream.finish(&prov).unwrap();
        let written = std::fs::read_to_string(&path).unwrap();
        assert_eq!(written, record_json(&record, &prov).unwrap());
        // Only the record is left: the spill and the column files are gone.
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().flatten().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
