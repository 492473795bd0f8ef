//! Studies on a real single-node Slurm cluster (Debian's slurmctld, slurmd and munge, which
//! `.ci/setup` installs): each test starts the daemons on localhost with a generated
//! configuration (no cgroups; the facts are in ../shared/SLURM.md), runs a study as a job
//! array plus its merge job, and stops the daemons it started, by PID.

use std::io::BufRead;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use super::{fresh, read, rotorscope, rotorscope_in, said, small_sweep_study};

/// One cluster at a time: they share the node's name.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// A running single-node cluster; dropping it stops the daemons it started.
struct Cluster {
    conf: PathBuf,
    /// (pid, process name) of each daemon this cluster started.
    started: Vec<(u32, String)>,
    _guard: std::sync::MutexGuard<'static, ()>,
}

fn run_ok(cmd: &mut Command) -> String {
    let o = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(o.status.success(), "{cmd:?}: {}", said(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn wait_for(what: &str, limit: Duration, mut ok: impl FnMut() -> bool) {
    let t = Instant::now();
    while !ok() {
        assert!(t.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn read_pid(p: &Path) -> Option<u32> {
    std::fs::read_to_string(p).ok()?.trim().parse().ok()
}

/// Whether `pid` is a live process (not gone, not a zombie).
fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next().map(|st| st != "Z"))
            .unwrap_or(false)
    })
}

fn munge_works() -> bool {
    let Ok(mut m) = Command::new("munge")
        .arg("-n")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
    else {
        return false;
    };
    let Some(out) = m.stdout.take() else {
        return false;
    };
    let ok = Command::new("unmunge")
        .stdin(out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    let _ = m.wait();
    ok
}

impl Cluster {
    /// Starts munged (if it is not running), slurmctld and slurmd, with state under `dir`
    /// and ports `port` and `port + 1`.
    fn start(dir: &Path, port: u16) -> Cluster {
        let guard = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let mut started = Vec::new();
        if !munge_works() {
            for (d, mode) in [
                ("/run/munge", 0o755),
                ("/var/lib/munge", 0o700),
                ("/var/log/munge", 0o700),
            ] {
                std::fs::create_dir_all(d).unwrap();
                run_ok(Command::new("chown").args(["munge:munge", d]));
                run_ok(Command::new("chmod").args([format!("{mode:o}"), d.to_string()]));
            }
            run_ok(Command::new("runuser").args(["-u", "munge", "--", "/usr/sbin/munged"]));
            wait_for("munged", Duration::from_secs(10), munge_works);
            if let Some(pid) = read_pid(Path::new("/run/munge/munged.pid")) {
                started.push((pid, "munged".to_string()));
            }
        }
        let host = run_ok(Command::new("hostname").arg("-s"))
            .trim()
            .to_string();
        let node = run_ok(Command::new("slurmd").arg("-C"));
        let node = node.lines().next().unwrap_or("");
        // slurmd -C's line, less ~1 GB of memory, at 127.0.0.1.
        let node: Vec<String> = node
            .split_whitespace()
            .filter(|w| !w.starts_with("UpTime"))
            .map(|w| match w.strip_prefix("RealMemory=") {
                Some(m) => format!(
                    "RealMemory={}",
                    m.parse::<i64>()
                        .unwrap_or(2000)
                        .saturating_sub(1000)
                        .max(500)
                ),
                None => w.to_string(),
            })
            .collect();
        let s = dir.join("slurm");
        std::fs::create_dir_all(s.join("state")).unwrap();
        std::fs::create_dir_all(s.join("spool")).unwrap();
        let conf = s.join("slurm.conf");
        let p = |n: &str| s.join(n).display().to_string();
        let text = format!(
            "ClusterName=rotorscope-test\nSlurmctldHost=localhost\nSlurmctldPort={port}\nSlurmdPort={}\n\
             SlurmUser=root\nSlurmdUser=root\nAuthType=auth/munge\nCredType=cred/munge\n\
             StateSaveLocation={}\nSlurmdSpoolDir={}\nSlurmctldPidFile={}\nSlurmdPidFile={}\n\
             SlurmctldLogFile={}\nSlurmdLogFile={}\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\nMpiDefault=none\n\
             MailProg=/bin/true\nSelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n\
             SchedulerType=sched/backfill\nSchedulerParameters=batch_sched_delay=0,sched_min_interval=0\n\
             ReturnToService=2\nMaxArraySize=10001\nMaxJobCount=100000\n\
             {} NodeAddr=127.0.0.1 State=UNKNOWN\n\
             PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP\n",
            port + 1,
            p("state"),
            p("spool"),
            p("slurmctld.pid"),
            p("slurmd.pid"),
            p("slurmctld.log"),
            p("slurmd.log"),
            node.join(" "),
        );
        std::fs::write(&conf, text).unwrap();
        let c = conf.to_str().unwrap();
        run_ok(Command::new("slurmctld").args(["-f", c]));
        let ctl_pid = s.join("slurmctld.pid");
        wait_for("slurmctld's pid file", Duration::from_secs(15), || {
            read_pid(&ctl_pid).is_some()
        });
        started.push((read_pid(&ctl_pid).unwrap(), "slurmctld".into()));
        run_ok(Command::new("slurmd").args(["-f", c, "-N", &host]));
        let d_pid = s.join("slurmd.pid");
        wait_for("slurmd's pid file", Duration::from_secs(15), || {
            read_pid(&d_pid).is_some()
        });
        started.push((read_pid(&d_pid).unwrap(), "slurmd".into()));
        let cluster = Cluster {
            conf,
            started,
            _guard: guard,
        };
        wait_for("the node to be idle", Duration::from_secs(30), || {
            cluster
                .command("sinfo")
                .args(["-h", "-N", "-o", "%T"])
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        cluster
    }

    /// A Slurm client command with this cluster's configuration.
    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn env(&self) -> [(&'static str, &str); 1] {
        [("SLURM_CONF", self.conf.to_str().unwrap())]
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for (pid, name) in self.started.iter().rev() {
            // Only a process that is still the daemon this cluster started.
            let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
            if comm.trim() == name {
                let _ = Command::new("kill").arg(pid.to_string()).status();
                let t = Instant::now();
                while alive(*pid) && t.elapsed() < Duration::from_secs(10) {
                    std::thread::sleep(Duration::from_millis(100));
                }
            }
        }
    }
}

/// The local run's table of the small study, for comparison.
fn local_table(dir: &Path, study: &Path) -> String {
    let out = dir.join("local");
    let o = rotorscope(&[
        "study",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", said(&o));
    read(&out.join("study.csv"))
}

/// Eight short sweeps as a 4-task array and a merge job: the merged table equals the local
/// run's byte for byte.
#[test]
fn a_study_runs_as_a_slurm_job_array_and_merges_to_the_local_table() {
    let dir = fresh("slurm-array");
    let cluster = Cluster::start(&dir, 16817);
    let study = dir.join("small.toml");
    std::fs::write(&study, small_sweep_study("small")).unwrap();
    let out = dir.join("cluster");
    let o = rotorscope_in(
        &[
            "study",
            "slurm",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shards",
            "4",
            "--submit",
        ],
        &cluster.env(),
        None,
    );
    assert!(o.status.success(), "{}", said(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("submitted array job"), "{text}");
    let script = read(&out.join("slurm/array.sbatch"));
    assert!(script.contains("#SBATCH --array=0-3"), "{script}");
    for t in 0..4 {
        let log = read(&out.join(format!("slurm/logs/task-{t}.log")));
        assert!(
            log.contains(&format!("shard {t}/4: 2 of them")),
            "task {t}: {log}"
        );
    }
    assert_eq!(read(&out.join("study.csv")), local_table(&dir, &study));
    drop(cluster);
}

/// One task killed: the merge job never runs, `study merge` names the missing cases, and
/// running that shard again completes the study with the local run's table.
#[test]
fn a_killed_task_stops_the_merge_and_a_rerun_of_its_shard_completes_the_study() {
    let dir = fresh("slurm-kill");
    let cluster = Cluster::start(&dir, 16827);
    let study = dir.join("slow.toml");
    // Long enough settling that task 1 is still running when it is cancelled.
    std::fs::write(
        &study,
        small_sweep_study("slow").replace("first_settle = 0.5", "first_settle = 20.0"),
    )
    .unwrap();
    let out = dir.join("cluster");
    let mut follow = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args([
            "study",
            "slurm",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shards",
            "4",
            "--submit",
        ])
        .env("SLURM_CONF", &cluster.conf)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(follow.stdout.take().unwrap()).lines();
    let id = loop {
        let l = lines
            .next()
            .expect("rotorscope ended before submitting")
            .unwrap();
        if let Some(rest) = l.strip_prefix("submitted array job ") {
            break rest.split_whitespace().next().unwrap().to_string();
        }
    };
    let task = format!("{id}_1");
    wait_for("task 1 to run", Duration::from_secs(60), || {
        cluster
            .command("squeue")
            .args(["-h", "-j", &task, "-o", "%T"])
            .output()
            .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "RUNNING")
    });
    run_ok(cluster.command("scancel").arg(&task));
    let done = follow.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(!done.status.success(), "{err}");
    assert!(err.contains("the tables were not built"), "{err}");
    assert!(!out.join("study.csv").exists(), "the merge job ran");
    let o = rotorscope(&["study", "merge", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    // Task 1 had cases 1 and 5; the one it was running (and any after it) is missing.
    let merged: serde_json::Value = serde_json::from_str(&read(&out.join("study.json"))).unwrap();
    let missing: Vec<u64> = merged["missing"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(
        !missing.is_empty() && missing.iter().all(|c| [1, 5].contains(c)),
        "{missing:?}"
    );
    let list = missing
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    assert!(
        err.contains(&format!("cases {list} are not finished")),
        "{err}"
    );
    let o = rotorscope(&[
        "study",
        out.join("study.toml").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "1/4",
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let o = rotorscope(&["study", "merge", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", said(&o));
    assert_eq!(read(&out.join("study.csv")), local_table(&dir, &study));
    drop(cluster);
}

/// A study name and an output path full of shell syntax (spaces, quotes, `$(...)`, backticks,
/// a newline) run as plain text: the study completes and nothing but rotorscope ran.
#[test]
fn shell_syntax_in_names_and_paths_cannot_run_a_command() {
    let dir = fresh("slurm-quoting");
    let cluster = Cluster::start(&dir, 16837);
    let marker = dir.join("PWNED");
    let m = marker.display().to_string();
    let name = format!("x' \"$(touch {m})\" `touch {m}`; touch {m}\n#SBATCH --wrap=touch");
    let study = dir.join("evil.toml");
    std::fs::write(
        &study,
        small_sweep_study(&name).replace("values = [3, 4]", "values = [3]"),
    )
    .unwrap();
    let out = dir.join(format!("out dir 'q' \"d\" $(touch {m}) `touch {m}`\nline2"));
    let o = rotorscope_in(
        &[
            "study",
            "slurm",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shards",
            "2",
            "--submit",
        ],
        &cluster.env(),
        None,
    );
    assert!(o.status.success(), "{}", said(&o));
    assert!(!marker.exists(), "a command in a name or path ran");
    let csv = read(&out.join("study.csv"));
    assert_eq!(
        csv.lines().filter(|l| l.starts_with("0000")).count(),
        4,
        "{csv}"
    );
    let script = read(&out.join("slurm/array.sbatch"));
    let sbatch_lines: Vec<&str> = script
        .lines()
        .filter(|l| l.starts_with("#SBATCH"))
        .collect();
    assert!(
        sbatch_lines
            .iter()
            .all(|l| !l.contains("wrap") && !l.contains('$')),
        "{sbatch_lines:?}"
    );
    drop(cluster);
}
