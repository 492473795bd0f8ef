//! `rotorscope study`: a parameter study. `study STUDY.toml --out DIR` runs its cases here
//! (every core, or one `--shard I/N`) and, when it ran them all, builds the tables;
//! `study merge DIR` builds the tables from whatever cases are finished and names the missing
//! ones; `study slurm STUDY.toml --out DIR` writes the study as a Slurm job array with a merge
//! job after it and, with `--submit`, submits and follows them.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};

use rotorscope::study::merge::{self, case_list};
use rotorscope::study::run::{self, Event, RunOptions};
use rotorscope::study::slurm::{self, Followed, SlurmSpec};
use rotorscope::study::{self, Shard, Study};

use super::interrupt::{self, Interrupted};
use super::outln;

/// Options of `study`.
#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct StudyArgs {
    #[command(subcommand)]
    action: Option<Action>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand)]
enum Action {
    /// Build study.csv, study.json and the figures from the finished cases in DIR; names the
    /// cases that are missing (and fails while any are).
    Merge {
        /// The study's output folder.
        dir: PathBuf,
    },
    /// Write the study as a Slurm job array (one task per shard) and a merge job after it
    /// into DIR/slurm/; with --submit, submit both and follow them until the merge is done.
    Slurm(SlurmArgs),
}

/// `study STUDY.toml --out DIR`.
#[derive(Args)]
struct RunArgs {
    /// The study file (TOML; see docs/study.md).
    #[arg(required = true)]
    study: Option<PathBuf>,
    /// Output folder: DIR/cases/NNNNN/ per case, DIR/study.csv, study.json, figures/.
    #[arg(long, required = true)]
    out: Option<PathBuf>,
    /// Run only shard I of N (0 ≤ I < N): the cases whose number modulo N is I. The tables
    /// are left to `study merge`.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Cases run at once (default: every core).
    #[arg(long)]
    workers: Option<usize>,
}

/// `study slurm`.
#[derive(Args)]
struct SlurmArgs {
    /// The study file.
    study: PathBuf,
    /// Output folder, on a file system every node sees.
    #[arg(long)]
    out: PathBuf,
    /// Array tasks (shards) (default: one per case, at most 100).
    #[arg(long)]
    shards: Option<usize>,
    /// Slurm partition.
    #[arg(long)]
    partition: Option<String>,
    /// Time limit per task, in Slurm's forms (MINUTES, HH:MM:SS, DAYS-HH).
    #[arg(long)]
    time: Option<String>,
    /// CPUs per task; each task runs that many cases at once.
    #[arg(long, default_value_t = 1)]
    cpus_per_task: usize,
    /// Memory per task, e.g. 2G.
    #[arg(long)]
    mem: Option<String>,
    /// Submit the array and the merge job, print their ids and follow them to the end.
    #[arg(long)]
    submit: bool,
}

/// The `study` command.
pub fn run(a: &StudyArgs) -> Result<()> {
    match &a.action {
        Some(Action::Merge { dir }) => merge_cmd(dir),
        Some(Action::Slurm(s)) => slurm_cmd(s),
        None => run_cmd(&a.run),
    }
}

/// Reads the study and checks its analysis's options with the command's own parser.
fn load(path: &Path) -> Result<Study> {
    let s = study::load(path)?;
    check_options(&s)?;
    Ok(s)
}

/// Parses the case command line as `rotorscope` would, so a bad option is an error now,
/// naming the study file, not in every case.
fn check_options(s: &Study) -> Result<()> {
    use clap::Parser;
    let dir = Path::new("DIR");
    let mut argv: Vec<std::ffi::OsString> = vec!["rotorscope".into()];
    argv.extend(s.case_args(&dir.join("scenario.toml"), dir));
    if let Err(e) = super::Cli::try_parse_from(argv) {
        let msg = e.to_string();
        let first = msg
            .lines()
            .find(|l| !l.trim().is_empty())
            .unwrap_or("")
            .trim_start_matches("error: ")
            .to_string();
        bail!(
            "{}: [options] for {}: {first}",
            s.file.display(),
            s.analysis.command()
        );
    }
    Ok(())
}

fn exe() -> Result<PathBuf> {
    std::env::current_exe().context("cannot find the rotorscope program's own path")
}

fn run_cmd(a: &RunArgs) -> Result<()> {
    let (Some(path), Some(out)) = (&a.study, &a.out) else {
        bail!("give the study file and --out DIR");
    };
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let workers = match a.workers {
        Some(0) => bail!("--workers 0: give 1 or more"),
        Some(n) => n,
        None => super::threads(None),
    };
    let s = load(path)?;
    interrupt::stoppable();
    let opts = RunOptions {
        exe: exe()?,
        shard,
        workers,
    };
    let n = s
        .cases
        .iter()
        .filter(|c| shard.is_none_or(|sh| sh.has(c.index)))
        .count();
    outln!(
        "study '{}': {} cases{}, {} at a time, into {}",
        s.name,
        s.cases.len(),
        match shard {
            Some(sh) => format!(" (shard {}/{}: {n} of them)", sh.index, sh.count),
            None => String::new(),
        },
        workers,
        out.display()
    );
    let pb = super::progress_bar(n as u64, "cases");
    let started = std::time::Instant::now();
    let summary = run::run(&s, out, &opts, interrupt::flag(), &|e| {
        pb.inc(1);
        if let Event::Finished(r) = e
            && let Some(err) = &r.error
        {
            pb.suspend(|| eprintln!("failed: {err}"));
        }
    })?;
    pb.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    outln!(
        "{} cases in {secs:.1} s: {} ran ({} ok, {} failed), {} finished earlier{}",
        summary.selected,
        summary.ok + summary.failed,
        summary.ok,
        summary.failed,
        summary.skipped,
        if summary.unfinished > 0 {
            format!(", {} not finished", summary.unfinished)
        } else {
            String::new()
        }
    );
    if summary.unfinished > 0 || interrupt::requested() {
        return Err(Interrupted(format!(
            "{} cases are not finished; run the same command again to continue",
            summary.unfinished
        ))
        .into());
    }
    if shard.is_some() {
        outln!(
            "this shard is done; `rotorscope study merge {}` builds the tables",
            out.display()
        );
        return Ok(());
    }
    merge_cmd(out)
}

fn merge_cmd(dir: &Path) -> Result<()> {
    let kept = dir.join("study.toml");
    if !kept.exists() {
        bail!(
            "{}: no study.toml: not a study's output folder (`rotorscope study STUDY.toml --out {}` makes one)",
            dir.display(),
            dir.display()
        );
    }
    let s = load(&kept)?;
    let merged = merge::gather(&s, dir)?;
    let figures = merge::write(&s, dir, &merged)?;
    let missing = merged.missing();
    let ok = merged.rows.len() - missing.len() - merged.failed();
    outln!(
        "wrote {}/study.csv, study.json and {} figures in figures/: {} cases, {ok} ok, {} failed, {} missing",
        dir.display(),
        figures.len() / 2,
        merged.rows.len(),
        merged.failed(),
        missing.len()
    );
    for r in merged.rows.iter().filter(|r| r.error.is_some()) {
        eprintln!("failed: {}", r.error.as_deref().unwrap_or(""));
    }
    if !missing.is_empty() {
        bail!(
            "the study is incomplete: cases {} are not finished (their rows say missing); run \
             their shards again, or `rotorscope study {} --out {}` to run them here",
            case_list(&missing),
            kept.display(),
            dir.display()
        );
    }
    if merged.failed() > 0 {
        bail!(
            "{} of {} cases failed (listed above and in {}/study.csv)",
            merged.failed(),
            merged.rows.len(),
            dir.display()
        );
    }
    Ok(())
}

fn slurm_cmd(a: &SlurmArgs) -> Result<()> {
    let s = load(&a.study)?;
    let spec = SlurmSpec {
        shards: a.shards.unwrap_or(s.cases.len().min(100)),
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus_per_task: a.cpus_per_task,
        mem: a.mem.clone(),
    };
    spec.check(s.cases.len())?;
    if a.submit {
        for p in ["sbatch", "squeue", "scontrol"] {
            if !slurm::on_path(p) {
                bail!(
                    "--submit: {p} is not on the PATH, so there is no Slurm to submit to here; \
                     run the study on this machine with `rotorscope study {} --out {}`, or \
                     leave out --submit and submit {}/slurm/array.sbatch where Slurm is",
                    a.study.display(),
                    a.out.display(),
                    a.out.display()
                );
            }
        }
    }
    // Absolute paths: the tasks start in whatever folder Slurm gives them.
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let out = std::fs::canonicalize(&a.out)
        .with_context(|| format!("cannot resolve {}", a.out.display()))?;
    let exe = exe()?;
    let array = slurm::array_script(&s, &exe, &out, &spec)?;
    let merge_s = slurm::merge_script(&s, &exe, &out, &spec)?;
    run::claim(&s, &out)?;
    let (ap, mp) = (
        out.join("slurm").join("array.sbatch"),
        out.join("slurm").join("merge.sbatch"),
    );
    rotorscope::report::write_atomic(&ap, array.as_bytes())?;
    rotorscope::report::write_atomic(&mp, merge_s.as_bytes())?;
    outln!(
        "wrote {} ({} tasks for {} cases) and {}",
        ap.display(),
        spec.shards,
        s.cases.len(),
        mp.display()
    );
    if !a.submit {
        outln!(
            "submit with: id=$(sbatch --parsable {}) && sbatch --dependency=afterok:$id --kill-on-invalid-dep=yes {}",
            shlex::try_quote(&ap.display().to_string()).unwrap_or_default(),
            shlex::try_quote(&mp.display().to_string()).unwrap_or_default()
        );
        return Ok(());
    }
    let (id, mid) = slurm::submit(&ap, &mp)?;
    outln!("submitted array job {id} and merge job {mid} (after every task succeeded)");
    interrupt::stoppable();
    let total = s.cases.len();
    let mut last = String::new();
    let followed = slurm::follow(
        &id,
        &mid,
        Duration::from_millis(500),
        &mut |tasks, merge| {
            let done = (0..total)
                .filter(|&c| {
                    run::read_record(&run::case_dir(&out, c)).is_some_and(|r| r.finished())
                })
                .count();
            let line = format!(
                "cases finished {done}/{total}; tasks {}; merge {}",
                tasks.unwrap_or("-"),
                merge.unwrap_or("-")
            );
            if line != last {
                eprintln!("{line}");
                last = line;
            }
        },
        &interrupt::requested,
    );
    match followed {
        None => Err(Interrupted(format!(
            "stopped following; jobs {id} and {mid} go on in Slurm (squeue -j {id},{mid})"
        ))
        .into()),
        Some(Followed::Merged) => {
            outln!(
                "the merge job is done: {}/study.csv, study.json, figures/",
                out.display()
            );
            Ok(())
        }
        Some(Followed::NotMerged(state)) => bail!(
            "the merge job {mid} ended {state}: a task of array {id} failed or was cancelled, \
             so the tables were not built; `rotorscope study merge {}` names the missing cases \
             and the task logs are in {}/slurm/logs/",
            out.display(),
            out.display()
        ),
    }
}
