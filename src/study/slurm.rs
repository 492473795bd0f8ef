//! A study as a Slurm job array: the sbatch scripts (one array task per shard, each running
//! `rotorscope study DIR/study.toml --out DIR --shard $SLURM_ARRAY_TASK_ID/N`, and a merge job
//! that runs after every task succeeded), their submission with `sbatch --parsable`, and
//! following them with `squeue`/`scontrol` until the merge is done.
//!
//! Safe to hand to a shared cluster: every path and value in a script's body is a single
//! shell word quoted by `shlex`; the `#SBATCH` lines hold only values checked against the
//! characters Slurm's own syntax allows (a job name is reduced to them); the scripts send
//! their output to a log inside the study folder. Nothing is run through a shell here: the
//! Slurm commands are started with their arguments as a list.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use super::{Study, StudyError};

/// What the user asks of Slurm.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SlurmSpec {
    /// Array tasks (shards).
    pub shards: usize,
    /// Partition (`--partition`), if any.
    pub partition: Option<String>,
    /// Time limit per task (`--time`, Slurm's forms: `MM`, `HH:MM:SS`, `D-HH`…).
    pub time: Option<String>,
    /// CPUs per task; each task runs this many cases at once.
    pub cpus_per_task: usize,
    /// Memory per task (`--mem`, e.g. `4G`), if any.
    pub mem: Option<String>,
}

fn flag_err(flag: &str, value: &str, message: &str) -> StudyError {
    StudyError::Flag {
        flag: flag.into(),
        value: value.escape_debug().to_string(),
        message: message.into(),
    }
}

impl SlurmSpec {
    /// Checks every value against what Slurm accepts, for the `#SBATCH` lines.
    pub fn check(&self, cases: usize) -> Result<(), StudyError> {
        if self.shards == 0 || self.shards > cases.max(1) {
            return Err(flag_err(
                "--shards",
                &self.shards.to_string(),
                &format!("give 1 to {} (the study's cases)", cases.max(1)),
            ));
        }
        if self.cpus_per_task == 0 || self.cpus_per_task > 4096 {
            return Err(flag_err(
                "--cpus-per-task",
                &self.cpus_per_task.to_string(),
                "give 1 to 4096",
            ));
        }
        if let Some(p) = &self.partition
            && (p.is_empty()
                || !p
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "_-.,".contains(c)))
        {
            return Err(flag_err(
                "--partition",
                p,
                "a partition name has letters, digits and _ - . (a list: commas)",
            ));
        }
        if let Some(t) = &self.time
            && (t.is_empty()
                || !t
                    .chars()
                    .all(|c| c.is_ascii_digit() || c == ':' || c == '-'))
        {
            return Err(flag_err(
                "--time",
                t,
                "write a Slurm time: MINUTES, HH:MM:SS or DAYS-HH[:MM[:SS]]",
            ));
        }
        if let Some(m) = &self.mem {
            let (digits, unit) =
                m.split_at(m.trim_end_matches(|c: char| c.is_ascii_alphabetic()).len());
            if digits.is_empty()
                || !digits.chars().all(|c| c.is_ascii_digit())
                || !["", "K", "M", "G", "T"].contains(&unit)
            {
                return Err(flag_err(
                    "--mem",
                    m,
                    "write a size: a number with K, M, G or T",
                ));
            }
        }
        Ok(())
    }
}

/// The study's name reduced to what a Slurm job name may safely hold.
pub fn job_name(study: &Study) -> String {
    let s: String = study
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .take(40)
        .collect();
    format!("rotorscope-{s}")
}

/// One shell word for `s`: single-quoted by shlex; a string holding a NUL byte (which no
/// path or argument can hold) is refused.
fn quote(s: &str, what: &str) -> Result<String, StudyError> {
    shlex::try_quote(s)
        .map(|q| q.into_owned())
        .map_err(|e| StudyError::Slurm(format!("{what} cannot be quoted for a script: {e}")))
}

fn header(lines: &mut Vec<String>, name: &str, spec: &SlurmSpec) {
    lines.push("#!/bin/bash".into());
    lines.push(format!("#SBATCH --job-name={name}"));
    // The body sends its output to the study folder; Slurm's own file would land in the
    // submitting folder.
    lines.push("#SBATCH --output=/dev/null".into());
    if let Some(p) = &spec.partition {
        lines.push(format!("#SBATCH --partition={p}"));
    }
    if let Some(t) = &spec.time {
        lines.push(format!("#SBATCH --time={t}"));
    }
    if let Some(m) = &spec.mem {
        lines.push(format!("#SBATCH --mem={m}"));
    }
}

/// The array script: task `$SLURM_ARRAY_TASK_ID` runs its shard of the study kept in `out`,
/// with the program `exe`.
pub fn array_script(
    study: &Study,
    exe: &Path,
    out: &Path,
    spec: &SlurmSpec,
) -> Result<String, StudyError> {
    let mut l = Vec::new();
    header(&mut l, &job_name(study), spec);
    l.push(format!("#SBATCH --array=0-{}", spec.shards - 1));
    l.push(format!("#SBATCH --cpus-per-task={}", spec.cpus_per_task));
    l.push(format!(
        "# rotorscope study '{}': {} cases in {} shards",
        study.name.escape_debug(),
        study.cases.len(),
        spec.shards
    ));
    l.push("set -euo pipefail".into());
    l.push(format!(
        "out={}",
        quote(&out.display().to_string(), "the output folder")?
    ));
    l.push(format!(
        "exe={}",
        quote(&exe.display().to_string(), "the program's path")?
    ));
    l.push("mkdir -p -- \"$out/slurm/logs\"".into());
    l.push("exec >>\"$out/slurm/logs/task-${SLURM_ARRAY_TASK_ID}.log\" 2>&1".into());
    l.push(format!(
        "exec \"$exe\" study \"$out/study.toml\" --out \"$out\" --shard \"${{SLURM_ARRAY_TASK_ID}}/{}\" --workers \"${{SLURM_CPUS_PER_TASK:-1}}\"",
        spec.shards
    ));
    l.push(String::new());
    Ok(l.join("\n"))
}

/// The merge script: builds the study's tables from its cases in `out`.
pub fn merge_script(
    study: &Study,
    exe: &Path,
    out: &Path,
    spec: &SlurmSpec,
) -> Result<String, StudyError> {
    let mut l = Vec::new();
    header(&mut l, &format!("{}-merge", job_name(study)), spec);
    l.push("#SBATCH --cpus-per-task=1".into());
    l.push("set -euo pipefail".into());
    l.push(format!(
        "out={}",
        quote(&out.display().to_string(), "the output folder")?
    ));
    l.push(format!(
        "exe={}",
        quote(&exe.display().to_string(), "the program's path")?
    ));
    l.push("mkdir -p -- \"$out/slurm/logs\"".into());
    l.push("exec >>\"$out/slurm/logs/merge.log\" 2>&1".into());
    l.push("exec \"$exe\" study merge \"$out\"".into());
    l.push(String::new());
    Ok(l.join("\n"))
}

/// Whether `program` is on the PATH.
pub fn on_path(program: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|paths| {
        std::env::split_paths(&paths).any(|d| {
            let p = d.join(program);
            p.is_file()
                && std::fs::metadata(&p)
                    .map(|m| {
                        use std::os::unix::fs::PermissionsExt;
                        m.permissions().mode() & 0o111 != 0
                    })
                    .unwrap_or(false)
        })
    })
}

fn run_slurm(program: &str, args: &[&str]) -> Result<String, StudyError> {
    let out = Command::new(program)
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .map_err(|e| StudyError::Spawn {
            program: program.into(),
            message: e.to_string(),
        })?;
    if !out.status.success() {
        return Err(StudyError::Slurm(format!(
            "{program} {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// Submits the array script and, after it, the merge job (`afterok` on the whole array; it is
/// cancelled if a task fails); returns the two job ids.
pub fn submit(array: &Path, merge: &Path) -> Result<(String, String), StudyError> {
    let array_s = array.display().to_string();
    let id = run_slurm("sbatch", &["--parsable", &array_s])?;
    let id = id.split(';').next().unwrap_or("").trim().to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(StudyError::Slurm(format!(
            "sbatch printed no job id for {array_s} (got '{id}')"
        )));
    }
    let dep = format!("--dependency=afterok:{id}");
    let merge_s = merge.display().to_string();
    let mid = run_slurm(
        "sbatch",
        &["--parsable", &dep, "--kill-on-invalid-dep=yes", &merge_s],
    )?;
    let mid = mid.split(';').next().unwrap_or("").trim().to_string();
    Ok((id, mid))
}

/// A job's state from `scontrol show job` (e.g. PENDING, RUNNING, COMPLETED, CANCELLED), or
/// `None` once Slurm no longer knows it.
pub fn job_state(id: &str) -> Option<String> {
    let text = run_slurm("scontrol", &["-o", "show", "job", id]).ok()?;
    // An array job shows one line per task; the merge job one line.
    let states: Vec<&str> = text
        .lines()
        .filter_map(|l| {
            l.split_whitespace()
                .find_map(|w| w.strip_prefix("JobState="))
        })
        .collect();
    if states.is_empty() {
        return None;
    }
    let active = [
        "PENDING",
        "RUNNING",
        "CONFIGURING",
        "COMPLETING",
        "SUSPENDED",
    ];
    Some(
        states
            .iter()
            .find(|s| active.contains(s))
            .or_else(|| states.iter().find(|s| **s != "COMPLETED"))
            .unwrap_or(&states[0])
            .to_string(),
    )
}

/// How following a submission ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Followed {
    /// The merge job completed.
    Merged,
    /// The merge job ended otherwise (its state): a task failed, or it was cancelled.
    NotMerged(String),
}

/// Polls the array `array` and the merge job `merge` every `every` until the merge job ends,
/// calling `progress` with the tasks' and the merge job's states; stops early (returning
/// `None`) when `stop` says so.
pub fn follow(
    array: &str,
    merge: &str,
    every: Duration,
    progress: &mut dyn FnMut(Option<&str>, Option<&str>),
    stop: &dyn Fn() -> bool,
) -> Option<Followed> {
    let started = Instant::now();
    loop {
        if stop() {
            return None;
        }
        let a = job_state(array);
        let m = job_state(merge);
        progress(a.as_deref(), m.as_deref());
        match m.as_deref() {
            Some("COMPLETED") => return Some(Followed::Merged),
            Some("PENDING" | "RUNNING" | "CONFIGURING" | "COMPLETING" | "SUSPENDED") => {}
            Some(other) => return Some(Followed::NotMerged(other.to_string())),
            // Just submitted, or gone from Slurm's memory after MinJobAge.
            None if started.elapsed() < Duration::from_secs(30) => {}
            None => return Some(Followed::NotMerged("unknown to Slurm".into())),
        }
        std::thread::sleep(every);
    }
}
