//! Running a study's cases: the output folder is claimed for the study (`study.toml` and
//! `base.toml`, or checked against the hash of what is there), every case folder it would
//! touch is checked first (one from another study stops the run before anything is written),
//! then each case runs as a rotorscope command in its own process on a pool of named worker
//! threads. A case's `case.json` says "running" while it runs and "ok" or "failed" when it
//! ends; a finished case whose hash matches is skipped, so an interrupted study continues
//! where it stopped and shards never touch each other's cases.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::design::Case;
use super::{Shard, Study, StudyError, collect, spec};
use crate::report::write_atomic;

/// Exit status of a rotorscope command stopped by Ctrl-C or SIGTERM.
const EXIT_INTERRUPTED: i32 = 130;

/// `case.json`: what a case is and how it ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseRecord {
    /// The study's name.
    pub study: String,
    /// The study's hash (a folder of another study is never overwritten).
    pub study_hash: String,
    /// The case's number, from 0.
    pub case: usize,
    /// The case's hash (scenario, analysis, flags, quantities, version).
    pub case_hash: String,
    /// Each parameter's path and value (as TOML).
    pub parameters: Vec<(String, String)>,
    /// `running`, `ok` or `failed`.
    pub status: String,
    /// Why it failed.
    pub error: Option<String>,
    /// The quantities' column names.
    pub columns: Vec<String>,
    /// The quantities (null where the case has none).
    pub quantities: Vec<Option<f64>>,
    /// The command it ran (after the program's name).
    pub command: Vec<String>,
    /// Wall time, s.
    pub seconds: f64,
}

impl CaseRecord {
    /// Whether the case has ended (ok or failed).
    pub fn finished(&self) -> bool {
        self.status == "ok" || self.status == "failed"
    }
}

/// How a run goes.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The rotorscope program that runs each case.
    pub exe: PathBuf,
    /// Only this shard's cases (all when `None`).
    pub shard: Option<Shard>,
    /// Cases run at once.
    pub workers: usize,
}

/// What happened to one case, as it happens.
#[derive(Debug, Clone)]
pub enum Event {
    /// Finished earlier with the same hash: not run again.
    Skipped(CaseRecord),
    /// Just finished (ok or failed).
    Finished(CaseRecord),
}

/// How a run ended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Summary {
    /// Cases this run was given (its shard).
    pub selected: usize,
    /// Finished earlier, not run again.
    pub skipped: usize,
    /// Ran and ended ok.
    pub ok: usize,
    /// Ran and failed.
    pub failed: usize,
    /// Not finished (stopped).
    pub unfinished: usize,
}

/// The folder of case `case` in the study folder `out`.
pub fn case_dir(out: &Path, case: usize) -> PathBuf {
    out.join("cases").join(format!("{case:05}"))
}

/// Reads a case's `case.json`, if there is one that reads.
pub fn read_record(dir: &Path) -> Option<CaseRecord> {
    let text = std::fs::read_to_string(dir.join("case.json")).ok()?;
    serde_json::from_str(&text).ok()
}

/// Claims `out` for `study`: writes `study.toml` and `base.toml` there, or checks that the
/// study already there is this one (same hash). A folder holding something else is refused.
pub fn claim(study: &Study, out: &Path) -> Result<(), StudyError> {
    let kept = out.join("study.toml");
    if kept.exists() {
        let there = spec::load(&kept)?;
        if there.hash != study.hash {
            return Err(StudyError::Foreign {
                path: out.to_path_buf(),
                message: format!(
                    "it holds another study ('{}', hash {}…; this one is '{}', {}…)",
                    there.name,
                    &there.hash[..12],
                    study.name,
                    &study.hash[..12]
                ),
            });
        }
        return Ok(());
    }
    if out.join("cases").exists() {
        return Err(StudyError::Foreign {
            path: out.to_path_buf(),
            message: "it has a cases/ folder but no study.toml: not a study's folder".into(),
        });
    }
    let relocated = study.relocated_text().map_err(|m| StudyError::Field {
        file: study.file.display().to_string(),
        field: String::new(),
        value: String::new(),
        message: m,
    })?;
    write_atomic(&out.join("base.toml"), study.base.text.as_bytes())?;
    write_atomic(&kept, relocated.as_bytes())?;
    Ok(())
}

/// Checks every case folder the run would touch: a folder with a `case.json` of another study,
/// or with files but no `case.json`, stops the run before anything is written.
fn preflight(study: &Study, out: &Path, cases: &[&Case]) -> Result<(), StudyError> {
    for c in cases {
        let dir = case_dir(out, c.index);
        if !dir.exists() {
            continue;
        }
        match read_record(&dir) {
            Some(r) if r.study_hash != study.hash => {
                return Err(StudyError::Foreign {
                    path: dir,
                    message: format!(
                        "this case folder belongs to another study ('{}', hash {}…)",
                        r.study,
                        r.study_hash.get(..12).unwrap_or("")
                    ),
                });
            }
            Some(_) => {}
            None => {
                let empty = std::fs::read_dir(&dir)
                    .map(|mut d| d.next().is_none())
                    .unwrap_or(false);
                if !empty {
                    return Err(StudyError::Foreign {
                        path: dir,
                        message: "this folder has files but no readable case.json: not a case \
                                  of this study"
                            .into(),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Runs `study`'s cases (its shard) into `out`, `opts.workers` at a time, calling `on_event`
/// as each ends. Stops starting cases when `cancel` is set (a case in progress ends as its
/// command does: Ctrl-C reaches it too).
pub fn run(
    study: &Study,
    out: &Path,
    opts: &RunOptions,
    cancel: &AtomicBool,
    on_event: &(dyn Fn(&Event) + Sync),
) -> Result<Summary, StudyError> {
    if opts.workers == 0 {
        return Err(StudyError::Flag {
            flag: "--workers".into(),
            value: "0".into(),
            message: "give 1 or more".into(),
        });
    }
    let cases: Vec<&Case> = study
        .cases
        .iter()
        .filter(|c| opts.shard.is_none_or(|s| s.has(c.index)))
        .collect();
    claim(study, out)?;
    preflight(study, out, &cases)?;
    let summary = Mutex::new(Summary {
        selected: cases.len(),
        ..Summary::default()
    });
    let first_error: Mutex<Option<StudyError>> = Mutex::new(None);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.workers)
        .thread_name(|i| format!("study-{i}"))
        .build()
        .map_err(|e| StudyError::Spawn {
            program: "worker threads".into(),
            message: e.to_string(),
        })?;
    pool.install(|| {
        cases.par_iter().with_max_len(1).for_each(|c| {
            let stop = cancel.load(Ordering::Relaxed)
                || first_error.lock().map(|e| e.is_some()).unwrap_or(true);
            let result = if stop {
                Ok(None)
            } else {
                run_case(study, out, c, &opts.exe, cancel)
            };
            let mut s = match summary.lock() {
                Ok(s) => s,
                Err(_) => return,
            };
            match result {
                Ok(Some((rec, ran))) => {
                    if !ran {
                        s.skipped += 1;
                        on_event(&Event::Skipped(rec));
                    } else {
                        if rec.status == "ok" {
                            s.ok += 1;
                        } else {
                            s.failed += 1;
                        }
                        on_event(&Event::Finished(rec));
                    }
                }
                Ok(None) => s.unfinished += 1,
                Err(e) => {
                    s.unfinished += 1;
                    if let Ok(mut f) = first_error.lock() {
                        f.get_or_insert(e);
                    }
                }
            }
        })
    });
    if let Some(e) = first_error.into_inner().ok().flatten() {
        return Err(e);
    }
    Ok(summary.into_inner().unwrap_or_default())
}

/// Runs one case; `Ok(None)` when it was stopped before it finished, else its record and
/// whether it ran now (false: finished earlier).
fn run_case(
    study: &Study,
    out: &Path,
    case: &Case,
    exe: &Path,
    cancel: &AtomicBool,
) -> Result<Option<(CaseRecord, bool)>, StudyError> {
    let dir = case_dir(out, case.index);
    let scenario = study.case_scenario(case);
    let text = scenario.clone().unwrap_or_default();
    let case_hash = study.case_hash(&text);
    if let Some(r) = read_record(&dir)
        && r.finished()
        && r.case_hash == case_hash
    {
        return Ok(Some((r, false)));
    }
    let scenario_path = dir.join("scenario.toml");
    let args = study.case_args(&scenario_path, &dir);
    let mut rec = CaseRecord {
        study: study.name.clone(),
        study_hash: study.hash.clone(),
        case: case.index,
        case_hash,
        parameters: study
            .parameters
            .iter()
            .zip(&case.values)
            .map(|(p, v)| (p.path.clone(), v.toml()))
            .collect(),
        status: "running".into(),
        error: None,
        columns: study
            .collect
            .iter()
            .flat_map(|q| q.columns(study.analysis))
            .collect(),
        quantities: Vec::new(),
        command: args
            .iter()
            .map(|a| a.to_string_lossy().into_owned())
            .collect(),
        seconds: 0.0,
    };
    write_record(&dir, &rec)?;
    write_atomic(&scenario_path, text.as_bytes())?;
    let who = || {
        format!(
            "case {:05} ({})",
            case.index,
            study.overrides(case).join(", ")
        )
    };
    // The case's scenario is checked here, so a value the model refuses is reported with the
    // case's parameters, and no process is started for it.
    let checked = scenario.and_then(|t| {
        crate::model::scenario::parse(&scenario_path.display().to_string(), &t)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
    if let Err(m) = checked {
        rec.status = "failed".into();
        rec.error = Some(format!("{}: {m}", who()));
        write_record(&dir, &rec)?;
        return Ok(Some((rec, true)));
    }
    let started = std::time::Instant::now();
    let output = std::process::Command::new(exe)
        .args(&args)
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| StudyError::Spawn {
            program: exe.display().to_string(),
            message: e.to_string(),
        })?;
    rec.seconds = started.elapsed().as_secs_f64();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr),
    );
    let log = if study.analysis == spec::Analysis::Modes {
        if output.status.success() {
            write_atomic(&dir.join("modes.json"), &output.stdout)?;
        }
        stderr.to_string()
    } else {
        format!("{stdout}{stderr}")
    };
    write_atomic(&dir.join("log.txt"), log.as_bytes())?;
    use std::os::unix::process::ExitStatusExt;
    let stopped = output.status.code() == Some(EXIT_INTERRUPTED)
        || output.status.signal().is_some()
        || (!output.status.success() && cancel.load(Ordering::Relaxed));
    if stopped {
        // case.json stays "running": the case runs again next time.
        return Ok(None);
    }
    if output.status.success() {
        match collect::collect(study.analysis, &study.collect, &dir) {
            Ok(q) => {
                rec.status = "ok".into();
                rec.quantities = q;
            }
            Err(m) => {
                rec.status = "failed".into();
                rec.error = Some(format!("{}: its outputs: {m}", who()));
            }
        }
    } else {
        let why = stderr
            .lines()
            .rev()
            .find_map(|l| l.strip_prefix("error: "))
            .map(str::to_string)
            .or_else(|| {
                stderr
                    .lines()
                    .rev()
                    .find(|l| !l.trim().is_empty())
                    .map(str::to_string)
            })
            .unwrap_or_else(|| format!("{}", output.status));
        rec.status = "failed".into();
        rec.error = Some(format!("{}: {why}", who()));
    }
    write_record(&dir, &rec)?;
    Ok(Some((rec, true)))
}

fn write_record(dir: &Path, rec: &CaseRecord) -> Result<(), StudyError> {
    let mut text = serde_json::to_string_pretty(rec).unwrap_or_default();
    text.push('\n');
    write_atomic(&dir.join("case.json"), text.as_bytes())?;
    Ok(())
}
