//! Parameter studies: a study file ([`spec`]) names a base model, an analysis with its options,
//! parameters (scenario paths with values, ranges or distributions) and a design ([`design`]:
//! grid, random, Latin hypercube); every case is fixed before the first runs. [`run`] runs the
//! cases (each a rotorscope command in its own process, on a pool of workers, or one shard of
//! them), writes each into `DIR/cases/NNNNN/` with its scenario as run, its outputs, its log
//! and its `case.json`, and skips cases already finished (checked by the case's hash).
//! [`merge`] builds the study's tables and figures from whatever cases are finished, and
//! [`slurm`] writes and submits the same study as a Slurm job array with a merge job after it.
//! Files are written through [`crate::report`].

pub mod collect;
pub mod design;
pub mod merge;
pub mod run;
pub mod slurm;
pub mod spec;

use std::path::PathBuf;

pub use spec::{Analysis, Study, load};

/// What can go wrong in a study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The study file cannot be read.
    #[error("cannot read study file {}: {message}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The study file is not TOML of the study's shape.
    #[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Syntax {
        /// The file.
        file: String,
        /// 1-based line, where known.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A field of the study file has a value that cannot be used.
    #[error("{file}: {field}{}: {message}", if value.is_empty() { String::new() } else { format!(" = {value}") })]
    Field {
        /// The file.
        file: String,
        /// The field.
        field: String,
        /// Its value, as written.
        value: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// The output folder holds another study (or something that is not a study).
    #[error("{}: {message}; nothing was changed there (give another --out)", path.display())]
    Foreign {
        /// The folder.
        path: PathBuf,
        /// What it holds.
        message: String,
    },
    /// A bad `--shard`, `--workers` or Slurm option.
    #[error("{flag} {value}: {message}")]
    Flag {
        /// The flag.
        flag: String,
        /// Its value.
        value: String,
        /// What is allowed.
        message: String,
    },
    /// A file could not be written.
    #[error(transparent)]
    Report(#[from] crate::report::ReportError),
    /// A figure could not be drawn.
    #[error(transparent)]
    Plot(#[from] crate::report::plot::PlotError),
    /// A program the study needs could not be run.
    #[error("cannot run {program}: {message}")]
    Spawn {
        /// The program.
        program: String,
        /// Why.
        message: String,
    },
    /// Slurm refused or lost a job.
    #[error("slurm: {0}")]
    Slurm(String),
    /// Ctrl-C or SIGTERM stopped the study; what finished is kept.
    #[error("the study was stopped; {0}")]
    Interrupted(String),
}

/// Which part of a study's cases one run takes: the cases whose number modulo `count` is
/// `index` (0 ≤ index < count).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, from 0.
    pub index: usize,
    /// Shards in all.
    pub count: usize,
}

impl Shard {
    /// Reads `I/N` (0 ≤ I < N), for the flag `--shard`.
    pub fn parse(s: &str) -> Result<Self, StudyError> {
        let bad = |m: &str| StudyError::Flag {
            flag: "--shard".into(),
            value: s.into(),
            message: m.into(),
        };
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| bad("write I/N: shard I (from 0) of N, e.g. 0/4"))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("I is not a whole number 0 or more"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number 1 or more"))?;
        if n == 0 {
            return Err(bad("N must be 1 or more"));
        }
        if i >= n {
            return Err(bad(&format!(
                "shard {i} does not exist: shards are numbered 0 to {} (as SLURM_ARRAY_TASK_ID)",
                n - 1
            )));
        }
        Ok(Self { index: i, count: n })
    }

    /// Whether case `case` is this shard's.
    pub fn has(&self, case: usize) -> bool {
        case % self.count == self.index
    }
}
