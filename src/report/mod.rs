//! Every file rotorscope writes goes through here: the analyses return data, and this module
//! turns it into CSV and JSON with provenance headers, figures (PNG and SVG), and image files
//! (the export's frames, its GIF). Every file is written atomically ([`AtomicFile`]): the
//! bytes go to a temporary file in the same folder, renamed over the target only when
//! complete, so a crash, a full disk or Ctrl-C never leaves a half-written file under its
//! final name.

pub mod arrow;
pub mod campbell;
pub mod frames;
#[cfg(feature = "render")]
pub mod mp4;
pub mod plot;
pub mod points;
pub mod record;
pub mod run_figures;
pub mod study;
pub mod unbalance;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub use record::{CsvStream, JsonStream, Provenance, write_record};

/// An output that could not be written or read back.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// I/O failure.
    #[error("cannot write {path}: {source}")]
    Io {
        /// Target path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// The extension is not one we write.
    #[error("{path}: unknown output format '{ext}'; use .csv or .json")]
    Format {
        /// Target path.
        path: PathBuf,
        /// The extension given.
        ext: String,
    },
    /// JSON serialisation failed.
    #[error("cannot encode {path} as JSON: {source}")]
    Json {
        /// Target path.
        path: PathBuf,
        /// Cause.
        source: serde_json::Error,
    },
    /// An image could not be encoded.
    #[error("cannot encode {path}: {source}")]
    Image {
        /// Target path.
        path: PathBuf,
        /// Cause.
        source: image::ImageError,
    },
    /// An Arrow IPC file could not be written.
    #[error("cannot write {path}: {source}")]
    Arrow {
        /// Target path.
        path: PathBuf,
        /// Cause.
        source: arrow_schema::ArrowError,
    },
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
    /// An input file (a `simulate` CSV, a sweep folder) could not be read.
    #[error("{path}: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        message: String,
    },
}

/// A file being written under a temporary name beside its target; [`AtomicFile::commit`]
/// renames it over the target, and dropping it uncommitted removes the temporary.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    writer: BufWriter<File>,
    committed: bool,
}

impl AtomicFile {
    /// Starts writing `path` (its folder is created if missing).
    pub fn create(path: &Path) -> Result<Self, ReportError> {
        let io = |source| ReportError::Io {
            path: path.to_path_buf(),
            source,
        };
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        std::fs::create_dir_all(dir).map_err(io)?;
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "out".into());
        let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
        let file = File::create(&tmp).map_err(io)?;
        if let Ok(mut t) = TEMPORARIES.lock() {
            t.push(tmp.clone());
        }
        Ok(Self {
            path: path.to_path_buf(),
            tmp,
            writer: BufWriter::new(file),
            committed: false,
        })
    }

    /// The target path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where to write the bytes.
    pub fn writer(&mut self) -> &mut BufWriter<File> {
        &mut self.writer
    }

    /// Flushes what was written and opens the temporary for reading from its start (a file
    /// used as scratch space, never committed).
    pub fn reopen(&mut self) -> std::io::Result<File> {
        self.writer.flush()?;
        File::open(&self.tmp)
    }

    /// A second handle on the temporary, for a writer that must own its output (and seek in
    /// it): what it writes is what [`AtomicFile::commit`] renames into place, as long as
    /// nothing is written through [`AtomicFile::writer`] too.
    pub fn reopen_for_writing(&self) -> std::io::Result<BufWriter<File>> {
        Ok(BufWriter::new(
            std::fs::OpenOptions::new().write(true).open(&self.tmp)?,
        ))
    }

    /// An I/O error about the target.
    pub fn error(&self, source: std::io::Error) -> ReportError {
        ReportError::Io {
            path: self.path.clone(),
            source,
        }
    }

    /// Flushes (and with `durable`, syncs to disk) and renames the file over its target.
    pub fn commit(mut self, durable: bool) -> Result<(), ReportError> {
        let result = (|| {
            self.writer.flush()?;
            if durable {
                self.writer.get_ref().sync_all()?;
            }
            std::fs::rename(&self.tmp, &self.path)
        })();
        result.map_err(|source| self.error(source))?;
        self.committed = true;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            // Not committed: the temporary goes (nothing more can be done if it cannot).
            let _ = std::fs::remove_file(&self.tmp);
        }
        if let Ok(mut t) = TEMPORARIES.lock() {
            t.retain(|p| p != &self.tmp);
        }
    }
}

/// The temporaries of the [`AtomicFile`]s being written, for [`remove_temporaries`].
static TEMPORARIES: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

/// Removes the temporaries of every file still being written: what a process that ends at
/// once (a second Ctrl-C) calls, so that it leaves no `*.tmp-PID` behind. The final names are
/// untouched: they hold complete files or nothing.
pub fn remove_temporaries() {
    if let Ok(t) = TEMPORARIES.lock() {
        for p in t.iter() {
            // Already gone, or never made: nothing to do.
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Writes `bytes` to `path` atomically and durably.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    let mut f = AtomicFile::create(path)?;
    f.writer().write_all(bytes).map_err(|e| f.error(e))?;
    f.commit(true)
}

/// Writes an RGBA image (`size` px, rows top to bottom) as PNG with fast compression and
/// the Paeth filter on every row, atomically (not synced: an export writes many frames).
/// Paeth alone encodes a rendered frame in two thirds of the time of the adaptive choice
/// per row, for files 2–8% larger (1280×720 frame: 1.8 against 2.8 ms, 213 against 207 KB).
pub fn write_png(path: &Path, rgba: &[u8], size: [u32; 2]) -> Result<(), ReportError> {
    use image::ImageEncoder;
    let mut f = AtomicFile::create(path)?;
    let enc = image::codecs::png::PngEncoder::new_with_quality(
        f.writer(),
        image::codecs::png::CompressionType::Fast,
        image::codecs::png::FilterType::Paeth,
    );
    enc.write_image(rgba, size[0], size[1], image::ExtendedColorType::Rgba8)
        .map_err(|source| ReportError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    f.commit(false)
}

/// Removes the frames `frame_NNNNN.png` numbered above `keep` from the folder `dir` (an
/// earlier, longer export into the same folder); returns how many were removed. Nothing else
/// in the folder is touched.
pub fn remove_stale_frames(dir: &Path, keep: u64) -> Result<usize, ReportError> {
    let io = |source| ReportError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(io(e)),
    };
    let mut removed = 0;
    for entry in entries {
        let path = entry.map_err(io)?.path();
        let number = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("frame_"))
            .and_then(|n| n.strip_suffix(".png"))
            .filter(|n| n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|n| n.parse::<u64>().ok());
        if number.is_some_and(|k| k > keep) {
            std::fs::remove_file(&path).map_err(|source| ReportError::Io {
                path: path.clone(),
                source,
            })?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// A figure's speed axis, `reference (NAME) speed{during}, rpm`, NAME the rotor that turns at
/// the reference speed (the HP in the paper).
pub fn speed_axis(model: &crate::model::Model, during: &str) -> String {
    format!("reference ({}) speed{during}, rpm", model.reference_name())
}

/// `text` for a `#` comment line: control characters (a newline would end the comment and
/// break the table under it) written as escapes.
pub fn comment_text(text: &str) -> String {
    if text.chars().any(char::is_control) {
        text.chars()
            .flat_map(|c| {
                if c.is_control() {
                    c.escape_default().collect::<Vec<_>>()
                } else {
                    vec![c]
                }
            })
            .collect()
    } else {
        text.to_string()
    }
}
