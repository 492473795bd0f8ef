//! Every numeric command-line flag against the values that break programs: NaN, ±inf, 0,
//! negative, huge and tiny. Each case runs the real binary under a time limit and must end
//! (no hang), without a panic or an abort, either with an error that names the flag or with
//! success; and a file it leaves under a final name is never a temporary.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const REALS: [&str; 7] = ["nan", "inf", "-inf", "0", "-1", "1e300", "1e-300"];
const COUNTS: [&str; 4] = ["0", "-1", "1e300", "18446744073709551616"];

/// A command, its other flags (short runs), and its numeric flags with their kinds.
struct Case {
    base: &'static [&'static str],
    reals: &'static [&'static str],
    counts: &'static [&'static str],
}

const CASES: &[Case] = &[
    Case {
        base: &["modes", "--preset", "friswell-5-9-1"],
        reals: &["--rpm"],
        counts: &["--count"],
    },
    Case {
        base: &[
            "unbalance",
            "--from",
            "1000",
            "--to",
            "1100",
            "--step",
            "50",
        ],
        reals: &["--from", "--to", "--step", "--shape-at"],
        counts: &[],
    },
    Case {
        base: &[
            "simulate",
            "--preset",
            "friswell-5-9-1",
            "--duration",
            "0.01",
        ],
        reals: &["--rpm", "--duration", "--accuracy"],
        counts: &["--stride"],
    },
    Case {
        base: &[
            "sweep",
            "--from",
            "1500",
            "--to",
            "1510",
            "--step",
            "10",
            "--settle",
            "0.01",
            "--first-settle",
            "0.01",
            "--record",
            "0.1",
        ],
        reals: &[
            "--from",
            "--to",
            "--step",
            "--settle",
            "--first-settle",
            "--record",
            "--fmax",
        ],
        counts: &["--threads", "--chunks"],
    },
    Case {
        base: &[
            "runup",
            "--from",
            "1500",
            "--to",
            "1600",
            "--duration",
            "0.4",
            "--window",
            "0.1",
        ],
        reals: &["--from", "--to", "--duration", "--window"],
        counts: &[],
    },
    Case {
        base: &[
            "campbell",
            "--preset",
            "friswell-5-9-1",
            "--to",
            "1000",
            "--step",
            "500",
        ],
        reals: &["--to", "--step"],
        counts: &["--count"],
    },
    #[cfg(feature = "render")]
    Case {
        base: &[
            "render", "--frames", "2", "--size", "64x48", "--settle", "0", "--no-png", "--gif",
        ],
        reals: &[
            "--rpm",
            "--fps",
            "--slow-motion",
            "--settle",
            "--window",
            "--exaggeration",
        ],
        counts: &["--frames"],
    },
];

/// Runs `args` in `dir` under `limit`; returns (status code, stderr), or panics on a hang.
fn run(args: &[String], dir: &std::path::Path, limit: Duration) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let mut err = String::new();
            use std::io::Read;
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status.code(), err);
        }
        if start.elapsed() > limit {
            // Kill it before failing, so that no stray process outlives the test.
            let _ = child.kill();
            let _ = child.wait();
            panic!("{args:?} did not end within {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `base` with `flag` set to `value` (replacing the base's own value of that flag).
fn with(base: &[&str], flag: &str, value: &str, dir: &std::path::Path) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < base.len() {
        if base[i] == flag {
            i += 2;
            continue;
        }
        out.push(base[i].to_string());
        if base[i] == "--gif" {
            out.push(dir.join("f.gif").to_string_lossy().into_owned());
        }
        i += 1;
    }
    out.push(format!("{flag}={value}"));
    if !out.iter().any(|a| a == "--out") && !matches!(out[0].as_str(), "modes" | "render") {
        out.push("--out".into());
        out.push(
            dir.join(if out[0] == "simulate" {
                "run.csv"
            } else {
                "out"
            })
            .to_string_lossy()
            .into_owned(),
        );
    }
    out
}

#[test]
fn every_numeric_flag_survives_every_bad_value() {
    let dir = std::env::temp_dir().join(format!("rotorscope-flags-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = Vec::new();
    for case in CASES {
        let values = case
            .reals
            .iter()
            .flat_map(|f| REALS.iter().map(move |v| (*f, *v)))
            .chain(
                case.counts
                    .iter()
                    .flat_map(|f| COUNTS.iter().map(move |v| (*f, *v))),
            );
        for (flag, value) in values {
            let args = with(case.base, flag, value, &dir);
            let (code, err) = run(&args, &dir, Duration::from_secs(30));
            let ok = match code {
                Some(0) => true,
                // An error names the flag: ours (1) or clap's (2, a value of the wrong type).
                Some(1 | 2) => err.contains(flag),
                _ => false,
            };
            if !ok || err.contains("panicked") || err.contains("memory allocation") {
                failures.push(format!("{args:?}: status {code:?}: {err}"));
            }
            // Nothing half-written is left under any name.
            for e in walk(&dir) {
                assert!(!e.contains(".tmp-"), "{args:?} left {e}");
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

fn walk(dir: &std::path::Path) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                out.extend(walk(&p));
            } else {
                out.push(p.to_string_lossy().into_owned());
            }
        }
    }
    out
}
