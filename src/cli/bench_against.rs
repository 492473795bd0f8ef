//! `rotorscope bench --against OTHER`: this build and another one, run alternately on the same
//! machine, each figure's median for both and their ratio.
//!
//! A shared VM's speed moves by tens of percent within minutes, so two builds measured one
//! after the other an hour apart say little; measured in alternate runs (ABBA order, so that a
//! drift during the comparison weighs on both alike), the ratio of each pair is what one build
//! gains over the other. Each run is `EXE bench --json --repeat 1` with the same options in its
//! own process, so that neither build warms the other's caches.

use std::path::Path;
use std::process::{Command, Stdio};

use anyhow::{Result, bail};
use serde::Serialize;

use super::bench::Spread;
use super::outln;

/// A figure read from `bench --json`: its name, unit, where it is and whether more is better.
struct Figure {
    name: &'static str,
    unit: &'static str,
    pointer: &'static str,
    higher_is_better: bool,
}

const FIGURES: [Figure; 6] = [
    Figure {
        name: "Newmark steps/s (paper-study 3000 rpm, 1 thread, median window)",
        unit: "steps/s",
        pointer: "/newmark/steps_per_second",
        higher_is_better: true,
    },
    Figure {
        name: "the sweep's steps/s (the same run, watching a sweep's outputs)",
        unit: "steps/s",
        pointer: "/sweep_step/steps_per_second",
        higher_is_better: true,
    },
    Figure {
        name: "the paper's full sweep",
        unit: "s",
        pointer: "/sweep/seconds",
        higher_is_better: false,
    },
    Figure {
        name: "render + readback (1280x720)",
        unit: "frames/s",
        pointer: "/render/render_readback_fps",
        higher_is_better: true,
    },
    Figure {
        name: "export with PNG (1280x720)",
        unit: "frames/s",
        pointer: "/render/export_png_fps",
        higher_is_better: true,
    },
    Figure {
        name: "viewer under this display (1280x720)",
        unit: "frames/s",
        pointer: "/viewer/fps",
        higher_is_better: true,
    },
];

/// One figure of the comparison.
#[derive(Serialize, Debug)]
pub struct Compared {
    name: &'static str,
    unit: &'static str,
    higher_is_better: bool,
    this: Spread,
    other: Spread,
    /// This build's value over the other's, pair by pair (the runs next to each other).
    ratio: Spread,
}

/// The comparison, as `--json` prints it.
#[derive(Serialize, Debug)]
pub struct Comparison {
    this: String,
    other: String,
    pairs: usize,
    figures: Vec<Compared>,
    /// Figures only one build reported (an older build may lack one).
    missing: Vec<String>,
}

/// One `bench --json` run of `exe` with `args`.
fn run_once(exe: &Path, args: &[String], which: &str) -> Result<serde_json::Value> {
    let out = Command::new(exe)
        .arg("bench")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| anyhow::anyhow!("--against: cannot run {which} {}: {e}", exe.display()))?;
    if !out.status.success() {
        bail!(
            "--against: `{} bench {}` ({which}) failed ({}): {}",
            exe.display(),
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let start = text.find('{').unwrap_or(0);
    serde_json::from_str(&text[start..]).map_err(|e| {
        anyhow::anyhow!(
            "--against: `{} bench --json` ({which}) printed no JSON report: {e}",
            exe.display()
        )
    })
}

/// Runs this executable and `other` alternately, `pairs` times each, with `args` (the options
/// of `bench` to pass on, `--json --repeat 1` among them), and prints or returns the figures.
pub fn compare(other: &Path, args: &[String], pairs: usize, json: bool) -> Result<Comparison> {
    let this = std::env::current_exe()?;
    if !other.is_file() {
        bail!(
            "--against {}: no such file (give the path of another rotorscope executable, e.g. \
             target/release/rotorscope of another checkout)",
            other.display()
        );
    }
    let mut runs: [Vec<serde_json::Value>; 2] = [Vec::new(), Vec::new()];
    for pair in 0..pairs {
        // ABBA: the first of a pair alternates.
        let order = if pair % 2 == 0 { [0, 1] } else { [1, 0] };
        for who in order {
            let (exe, which) = if who == 0 {
                (this.as_path(), "this build")
            } else {
                (other, "the other build")
            };
            if !json {
                eprintln!("pair {} of {pairs}: {which}", pair + 1);
            }
            runs[who].push(run_once(exe, args, which)?);
        }
    }
    let mut figures = Vec::new();
    let mut missing = Vec::new();
    for f in &FIGURES {
        let values = |r: &[serde_json::Value]| -> Vec<Option<f64>> {
            r.iter()
                .map(|v| v.pointer(f.pointer).and_then(serde_json::Value::as_f64))
                .collect()
        };
        let (a, b) = (values(&runs[0]), values(&runs[1]));
        let (has_a, has_b) = (a.iter().all(Option::is_some), b.iter().all(Option::is_some));
        if !has_a && !has_b {
            continue;
        }
        if !(has_a && has_b) {
            let (has, lacks) = if has_a {
                ("this build", "the other build")
            } else {
                ("the other build", "this build")
            };
            missing.push(format!("{} ({has} reported it, {lacks} did not)", f.name));
            continue;
        }
        let (a, b): (Vec<f64>, Vec<f64>) = (
            a.into_iter().flatten().collect(),
            b.into_iter().flatten().collect(),
        );
        if a.iter().chain(&b).any(|x| !x.is_finite() || *x <= 0.0) {
            bail!(
                "--against: {} is not a positive number in every run (this build {a:?}, the \
                 other {b:?})",
                f.name
            );
        }
        let ratio: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x / y).collect();
        figures.push(Compared {
            name: f.name,
            unit: f.unit,
            higher_is_better: f.higher_is_better,
            this: Spread::of(a),
            other: Spread::of(b),
            ratio: Spread::of(ratio),
        });
    }
    let c = Comparison {
        this: this.display().to_string(),
        other: other.display().to_string(),
        pairs,
        figures,
        missing,
    };
    if !json {
        print_comparison(&c)?;
    }
    Ok(c)
}

fn print_comparison(c: &Comparison) -> Result<()> {
    outln!(
        "this build ({}) against {}, {} alternate pairs of runs (ABBA):",
        c.this,
        c.other,
        c.pairs
    );
    for f in &c.figures {
        let better = if f.ratio.median == 1.0 {
            "no difference"
        } else if f.higher_is_better == (f.ratio.median > 1.0) {
            "this build better"
        } else {
            "the other better"
        };
        outln!(
            "  {}: this {} {} ({} to {}), other {} ({} to {}); this/other {:.3} per pair ({:.3} \
             to {:.3}; {}, {})",
            f.name,
            sig(f.this.median),
            f.unit,
            sig(f.this.min),
            sig(f.this.max),
            sig(f.other.median),
            sig(f.other.min),
            sig(f.other.max),
            f.ratio.median,
            f.ratio.min,
            f.ratio.max,
            if f.higher_is_better {
                "higher is better"
            } else {
                "lower is better"
            },
            better
        );
    }
    for m in &c.missing {
        outln!("  not compared: {m}");
    }
    Ok(())
}

/// Four significant digits.
fn sig(x: f64) -> String {
    if x.abs() >= 1000.0 {
        format!("{x:.0}")
    } else {
        format!(
            "{:.*}",
            (3 - x.abs().log10().floor().max(0.0) as usize).min(3),
            x
        )
    }
}
