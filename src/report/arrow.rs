//! Time records as Arrow IPC files (`.arrow`, Feather v2), the binary columnar format that
//! pandas (`pd.read_feather`), polars (`pl.read_ipc`) and pyarrow read directly: written as the
//! run computes them, a batch of rows at a time, so memory stays flat with the duration. The
//! provenance (scenario, overrides, command, settings, the scenario file) and the run's final
//! status go into the file's footer metadata when it is finished; until then the file exists
//! only under a temporary name.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::builder::Float64Builder;
use arrow_array::{ArrayRef, RecordBatch};
use arrow_ipc::writer::FileWriter;
use arrow_schema::{DataType, Field, Schema};

use super::{AtomicFile, Provenance, ReportError};
use crate::analysis::transient::{RecordSink, SinkError};

/// Rows per record batch.
const BATCH_ROWS: usize = 16_384;

/// A record streamed into an Arrow IPC file.
pub struct ArrowStream {
    path: PathBuf,
    file: Option<AtomicFile>,
    writer: Option<FileWriter<AtomicFile>>,
    schema: Option<Arc<Schema>>,
    builders: Vec<Float64Builder>,
    names: Vec<String>,
    pending: usize,
    rows: usize,
}

impl std::fmt::Debug for ArrowStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ArrowStream")
            .field("path", &self.path)
            .field("rows", &self.rows)
            .finish_non_exhaustive()
    }
}

impl ArrowStream {
    /// Starts a record to be written to `path`.
    pub fn create(path: &Path) -> Result<Self, ReportError> {
        Ok(Self {
            path: path.to_path_buf(),
            file: Some(AtomicFile::create(path)?),
            writer: None,
            schema: None,
            builders: Vec::new(),
            names: Vec::new(),
            pending: 0,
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

    fn arrow_err(&self, source: arrow_schema::ArrowError) -> ReportError {
        ReportError::Arrow {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes the rows gathered into one record batch.
    fn flush_batch(&mut self) -> Result<(), arrow_schema::ArrowError> {
        if self.pending == 0 {
            return Ok(());
        }
        let (Some(writer), Some(schema)) = (self.writer.as_mut(), self.schema.as_ref()) else {
            return Ok(());
        };
        let columns: Vec<ArrayRef> = self
            .builders
            .iter_mut()
            .map(|b| Arc::new(b.finish()) as ArrayRef)
            .collect();
        let batch = RecordBatch::try_new(schema.clone(), columns)?;
        writer.write(&batch)?;
        self.pending = 0;
        Ok(())
    }

    /// Finishes the file: the last rows, then `prov` (whose settings say how the run ended)
    /// in the footer's metadata; then the file takes its name.
    pub fn finish(mut self, prov: &Provenance) -> Result<(), ReportError> {
        if self.writer.is_none() {
            // No columns were announced: an empty record still has its (empty) schema.
            self.start(&[]).map_err(|e| self.arrow_err(e))?;
        }
        self.flush_batch().map_err(|e| self.arrow_err(e))?;
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.write_metadata("rotorscope_version", prov.rotorscope_version.clone());
        writer.write_metadata("scenario", format!("{} ({})", prov.scenario, prov.source));
        writer.write_metadata("overrides", prov.overrides.join("; "));
        writer.write_metadata("command", prov.command.clone());
        for (k, v) in &prov.settings {
            writer.write_metadata(k.clone(), v.clone());
        }
        writer.write_metadata("scenario_file", prov.scenario_text.clone());
        writer.finish().map_err(|e| self.arrow_err(e))?;
        let file = writer.into_inner().map_err(|e| self.arrow_err(e))?;
        file.commit(true)
    }

    fn start(&mut self, names: &[String]) -> Result<(), arrow_schema::ArrowError> {
        let schema = Arc::new(Schema::new(
            names
                .iter()
                .map(|n| Field::new(n, DataType::Float64, false))
                .collect::<Vec<_>>(),
        ));
        let Some(file) = self.file.take() else {
            return Ok(());
        };
        self.writer = Some(FileWriter::try_new(file, &schema)?);
        self.schema = Some(schema);
        self.names = names.to_vec();
        self.builders = names
            .iter()
            .map(|_| Float64Builder::with_capacity(BATCH_ROWS))
            .collect();
        Ok(())
    }
}

impl RecordSink for ArrowStream {
    fn columns(&mut self, names: &[String], _rows: usize) -> Result<(), SinkError> {
        self.start(names).map_err(|e| Box::new(e) as SinkError)
    }

    fn row(&mut self, values: &[f64]) -> Result<(), SinkError> {
        for (b, v) in self.builders.iter_mut().zip(values) {
            b.append_value(*v);
        }
        self.pending += 1;
        self.rows += 1;
        if self.pending == BATCH_ROWS {
            self.flush_batch().map_err(|e| Box::new(e) as SinkError)?;
        }
        Ok(())
    }
}
