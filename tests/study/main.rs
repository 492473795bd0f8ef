//! Parameter studies as a user runs them: on this machine (whole, sharded, resumed), on a real
//! single-node Slurm cluster started by the tests, and with bad input.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../common/mod.rs"]
mod common;
mod local;
mod slurm;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Runs rotorscope with `args` (and `env`), in `cwd` if given.
pub fn rotorscope_in(args: &[&str], env: &[(&str, &str)], cwd: Option<&Path>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rotorscope"));
    c.args(args);
    for (k, v) in env {
        c.env(k, v);
    }
    if let Some(d) = cwd {
        c.current_dir(d);
    }
    c.output().expect("run rotorscope")
}

/// Runs rotorscope with `args`.
pub fn rotorscope(args: &[&str]) -> Output {
    rotorscope_in(args, &[], None)
}

/// Standard error (and output) of a run, for messages.
pub fn said(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A fresh folder for test `name`.
pub fn fresh(name: &str) -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("rotorscope-study-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A study of 8 short sweeps (disk 1's node × its eccentricity): about a tenth of a second
/// each. `name` is the study's name, written as a TOML basic string.
pub fn small_sweep_study(name: &str) -> String {
    let name = toml_string(name);
    format!(
        r#"name = {name}
scenario = "paper-study"
analysis = "sweep"
collect = ["peaks:1", "max_amplitude", "joint", "not_steady"]

[options]
from = 1400
to = 1700
step = 50
settle = 0.1
first_settle = 0.5
record = 0.2

[[parameter]]
path = "rotor.LP.disk.disk 1.node"
values = [3, 4]

[[parameter]]
path = "rotor.LP.disk.disk 1.eccentricity"
from = 3e-5
to = 9e-5
count = 4
"#
    )
}

/// `s` as a TOML basic string (quotes, backslashes and control characters escaped).
pub fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// Reads a file as text.
pub fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}
