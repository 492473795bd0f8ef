//! The figures a user pastes into a report, made by the commands themselves (the test build
//! refuses a figure that breaks the figure rules: a legend entry's colour and style shared, an
//! axis without a unit, a legend over the plot), checked for short tick labels in their SVG,
//! and compared with one golden image per figure kind.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::golden::golden;

fn rotorscope(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(args)
        .output()
        .expect("run rotorscope");
    assert!(
        o.status.success(),
        "rotorscope {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir()
        .join(format!("rotorscope-figures-{}", std::process::id()))
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The figure `base` (`.png` and `.svg`): its SVG's numeric texts (tick labels) have at most
/// 6 characters, and its PNG matches the golden image `golden_name`.
fn check(base: &Path, golden_name: &str) {
    let svg = std::fs::read_to_string(base.with_extension("svg"))
        .unwrap_or_else(|e| panic!("{}: {e}", base.display()));
    let ticks: Vec<&str> = svg
        .split("</text>")
        .filter_map(|t| t.rsplit('>').next())
        .map(str::trim)
        .filter(|t| {
            !t.is_empty()
                && t.chars()
                    .all(|c| c.is_ascii_digit() || c == '.' || c == '-')
                && t.chars().any(|c| c.is_ascii_digit())
        })
        .collect();
    assert!(!ticks.is_empty(), "{}: no tick labels", base.display());
    for t in &ticks {
        assert!(t.len() <= 6, "{}: tick label {t:?}", base.display());
    }
    let img = image::open(base.with_extension("png")).unwrap().to_rgba8();
    golden(golden_name, &img);
}

#[test]
fn the_campbell_diagram_follows_the_figure_rules_and_its_golden() {
    let d = dir("campbell");
    rotorscope(&[
        "campbell",
        "--to",
        "6000",
        "--step",
        "100",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&d.join("campbell"), "figure-campbell");
    // Where the lines leave the frame they are named; the legend names every line once.
    let svg = std::fs::read_to_string(d.join("campbell.svg")).unwrap();
    for name in [
        "1x LP",
        "2x HP",
        "BPF bearing 1 = BPF bearing 2",
        "1x critical speeds",
    ] {
        assert!(svg.contains(name), "{name} missing");
    }
    assert!(
        svg.lines().filter(|l| l.trim() == "1x LP").count() >= 2,
        "1x LP in the legend and at the frame"
    );
}

#[test]
fn the_sweep_figures_follow_the_figure_rules_and_their_goldens() {
    let d = dir("sweep");
    rotorscope(&[
        "sweep",
        "--from",
        "1400",
        "--to",
        "1700",
        "--step",
        "25",
        "--settle",
        "0.1",
        "--first-settle",
        "0.5",
        "--record",
        "0.2",
        "--chunks",
        "1",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&d.join("amplitude"), "figure-amplitude");
    check(&d.join("cascade"), "figure-cascade");
    check(&d.join("stiffness"), "figure-stiffness-range");
    let svg = std::fs::read_to_string(d.join("cascade.svg")).unwrap();
    for order in ["1× LP", "2× LP", "1× HP", "2× HP"] {
        assert!(
            svg.contains(order),
            "the cascade's {order} line is not named"
        );
    }
}

#[test]
fn the_run_figures_follow_the_figure_rules_and_their_goldens() {
    let d = dir("run");
    let csv = d.join("run.csv");
    rotorscope(&[
        "simulate",
        "--rpm",
        "1830",
        "--duration",
        "0.6",
        "--stride",
        "2",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let plots = d.join("plots");
    rotorscope(&[
        "plot",
        csv.to_str().unwrap(),
        "--last",
        "0.2",
        "--out",
        plots.to_str().unwrap(),
    ]);
    for (f, g) in [
        ("orbit", "figure-orbits"),
        ("time", "figure-time"),
        ("spectrum", "figure-spectrum"),
        ("full_spectrum", "figure-full-spectrum"),
        ("stiffness", "figure-stiffness-history"),
    ] {
        check(&plots.join(f), g);
    }
    // The titles say the scenario and the speed, not the file's name.
    let svg = std::fs::read_to_string(plots.join("time.svg")).unwrap();
    assert!(
        svg.contains("paper-study, 1830 rpm (HP)"),
        "time.svg's title"
    );
}

#[test]
fn the_unbalance_figures_follow_the_figure_rules_and_their_goldens() {
    let d = dir("unbalance");
    rotorscope(&[
        "unbalance",
        "--step",
        "50",
        "--operating",
        "2400:3000",
        "--out",
        d.to_str().unwrap(),
    ]);
    check(&d.join("bode_amplitude"), "figure-bode");
    check(&d.join("polar"), "figure-polar");
}
