//! The command line as a user meets it: outputs, clear errors, partial results on failure.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::process::Command;

#[path = "common/mod.rs"]
mod common;

fn rotorscope(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(args)
        .output()
        .expect("run rotorscope")
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("rotorscope-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

/// Each case must fail, say what it names, and not panic.
fn assert_refused(cases: &[(&[&str], &str)]) {
    for (args, want) in cases {
        let out = rotorscope(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// A 60 s `simulate` into `out`, interrupted after 1.5 s: it must exit 130.
fn interrupted_simulate(out: &std::path::Path) {
    let done = interrupted(
        &[
            "simulate",
            "--duration",
            "60",
            "--out",
            out.to_str().unwrap(),
        ],
        std::time::Duration::from_millis(1500),
    );
    assert_eq!(
        done.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&done.stderr)
    );
}

/// A JSON file the command wrote, parsed.
/// Fails the test, showing the command's standard error, unless it exited with success.
fn assert_succeeded(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn read_json(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn tmp_dir(name: &str) -> std::path::PathBuf {
    let dir = tmp(name);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn presets_and_modes_json() {
    let out = rotorscope(&["presets"]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("paper-study"));
    let out = rotorscope(&[
        "modes",
        "--preset",
        "friswell-5-9-1",
        "--rpm",
        "0,4000",
        "--json",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let w = v["speeds"][1]["modes"][0]["omega_d_rad_s"]
        .as_f64()
        .unwrap();
    assert!((w - 85.39).abs() < 0.1, "{w}");
    assert_eq!(v["speeds"][1]["modes"][0]["whirl"], "backward");
    let out = rotorscope(&["modes", "--preset", "friswell-5-9-1", "--json", "--shapes"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let shape = v["speeds"][0]["modes"][0]["shape"].as_array().unwrap();
    assert_eq!(shape.len(), 7, "one entry per node");
    // An undamped model is neutrally stable: round-off about ζ = 0 is not an instability.
    let out = rotorscope(&["modes", "--preset", "friswell-5-9-1", "--rpm", "0,4000"]);
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success());
    assert!(
        !text.contains("UNSTABLE") && !text.contains("unstable"),
        "{text}"
    );
    assert!(!text.contains("-0.00000"), "{text}");
    // A model with supports says how much of each mode's energy is in them.
    let out = rotorscope(&[
        "modes",
        "--preset",
        "friswell-pedestals",
        "--json",
        "--shapes",
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m0 = &v["speeds"][0]["modes"][0];
    let total = m0["rotor_share"][0].as_f64().unwrap() + m0["support_share"].as_f64().unwrap();
    assert!((total - 1.0).abs() < 1e-12, "{total}");
    assert_eq!(m0["support_shape"].as_array().unwrap().len(), 2);
}

#[test]
fn check_dt_and_accuracy_say_how_accurate_the_run_is() {
    // The paper's dt at 1530 rpm: the estimate on the console and in the file's header.
    let csv = tmp("checked.csv");
    let out = rotorscope(&[
        "simulate",
        "--rpm",
        "1530",
        "--duration",
        "1.5",
        "--check-dt",
        "--check-window",
        "0.5",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains("time-step error at dt = 6.25e-5 s"),
        "{stderr}"
    );
    let line = |text: &str, what: &str| {
        text.lines()
            .find(|l| l.contains(what))
            .unwrap_or_else(|| panic!("no {what:?} in {text}"))
            .to_string()
    };
    let forces = line(&stderr, "bearing forces:");
    let percent: f64 = forces
        .split_whitespace()
        .nth(2)
        .and_then(|p| p.trim_end_matches('%').parse().ok())
        .unwrap_or_else(|| panic!("{forces}"));
    assert!((1.0..10.0).contains(&percent), "{forces}");
    assert!(forces.contains("observed order"), "{forces}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(line(&text, "# dt_check:").contains("second order observed"));
    assert!(line(&text, "# dt_error_bearing_force:").contains('%'));
    assert!(line(&text, "# dt_error_displacement:").contains('%'));
    // --accuracy picks a finer dt that keeps the output interval, and says why.
    let out = rotorscope(&[
        "simulate",
        "--rpm",
        "1530",
        "--duration",
        "1",
        "--accuracy",
        "1%",
        "--out",
        csv.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let chosen = line(&stderr, "--accuracy 1%: dt = ");
    assert!(
        chosen.contains("the output every 6.25e-5 s as before"),
        "{chosen}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let dt: f64 = line(&text, "# dt_s:")
        .trim_start_matches("# dt_s:")
        .trim()
        .parse()
        .unwrap();
    assert!(
        dt < 6.25e-5 && ((6.25e-5 / dt).round() - 6.25e-5 / dt).abs() < 1e-9,
        "{dt}"
    );
    let rows = text.lines().filter(|l| !l.starts_with('#')).count() - 1;
    assert_eq!(rows, 16001, "the output interval is kept");
    // A sweep's and a run-up's checks go to their JSON; an export's to its overlay.
    let sd = tmp_dir("checked-sweep");
    let out = rotorscope(&[
        "sweep",
        "--from",
        "1400",
        "--to",
        "1700",
        "--check-dt",
        "--out",
        sd.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(line(&stderr, "time-step error at dt").contains("speeds run again"));
    assert!(line(&stderr, "peak at").contains("its speed"), "{stderr}");
    let j: serde_json::Value = read_json(&sd.join("sweep.json"));
    let check = &j["settings"]["dt_check"];
    assert_eq!(check["verdict"]["verdict"], "trusted", "{check}");
    assert!(
        check["peaks"][0]["rpm_error"].as_f64().unwrap().abs() < 5.0,
        "{check}"
    );
    let rd = tmp_dir("checked-runup");
    let out = rotorscope(&[
        "runup",
        "--from",
        "1300",
        "--to",
        "1700",
        "--duration",
        "4",
        "--check-dt",
        "--out",
        rd.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(line(&stderr, "time-step error at dt").contains("windows run again"));
    let j: serde_json::Value = read_json(&rd.join("runup.json"));
    assert!(
        j["settings"]["dt_check"]["points"]
            .as_array()
            .unwrap()
            .len()
            >= 2
    );
    let fd = tmp_dir("checked-render");
    let out = rotorscope(&[
        "render",
        "--rpm",
        "1530",
        "--frames",
        "2",
        "--size",
        "320x200",
        "--check-dt",
        "--out",
        fd.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(line(&stderr, "bearing forces:").contains('%'), "{stderr}");
    // Bad targets, and a response that is not smooth in dt.
    assert_refused(&[
        (&["simulate", "--accuracy", "0%"], "--accuracy 0%"),
        (&["simulate", "--accuracy", "60%"], "below 50%"),
        (&["simulate", "--accuracy", "abc"], "such as 1%"),
        (
            &["simulate", "--check-dt", "--check-window", "0"],
            "--check-window 0",
        ),
        (
            &[
                "simulate",
                "--rpm",
                "3000",
                "--accuracy",
                "0.5%",
                "--out",
                csv.to_str().unwrap(),
            ],
            "not smooth in the time step",
        ),
    ]);
}

#[test]
fn unbalance_writes_the_linear_response_its_figures_and_margins() {
    let dir = tmp_dir("unbalance");
    let out = rotorscope(&[
        "unbalance",
        "--from",
        "1000",
        "--to",
        "3200",
        "--step",
        "10",
        "--node",
        "HP:3",
        "--operating",
        "2400:3000",
        "--shape-at",
        "1514",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_succeeded(&out);
    assert!(
        stdout.contains("Hertz bearings at their tangent stiffness"),
        "{stdout}"
    );
    // The LP unbalance excites the 1514 rpm critical that `campbell` lists, lightly damped
    // (AF near 1/(2ζ) = 100), well below the operating range.
    let line = stdout
        .lines()
        .find(|l| l.starts_with("peak at 151") && l.contains("LP unbalance"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(
        line.contains("AF 10") && line.contains("meets it"),
        "{line}"
    );
    assert!(
        stdout.contains("DOES NOT MEET"),
        "a resonance near the range: {stdout}"
    );
    for f in [
        "unbalance.csv",
        "unbalance.json",
        "bode_amplitude.png",
        "bode_amplitude.svg",
        "bode_phase.png",
        "polar.png",
        "shape_1514rpm.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    let j: serde_json::Value = read_json(&dir.join("unbalance.json"));
    assert_eq!(j["spools"], serde_json::json!(["LP", "HP"]));
    let peaks = j["peaks"].as_array().unwrap();
    assert!(peaks.iter().any(|p| p["margin"]["position"] == "inside"));
    let csv = std::fs::read_to_string(dir.join("unbalance.csv")).unwrap();
    let header = csv.lines().find(|l| !l.starts_with('#')).unwrap();
    assert!(
        header.starts_with("rpm,node,spool,x_amplitude_m,x_phase_deg"),
        "{header}"
    );
    assert!(csv.lines().any(|l| l.contains(",HP:3,sum,")));
    assert_refused(&[
        (
            &["unbalance", "--operating", "100:200", "--from", "300"],
            "inside the swept speeds",
        ),
        (&["unbalance", "--operating", "3000"], "MIN:MAX"),
        (&["unbalance", "--operating", "3000:2000"], "MIN ≤ MAX"),
        (&["unbalance", "--shape-at", "9000"], "--shape-at 9000"),
        (
            &["unbalance", "--to", "100"],
            "--to 100 is below --from 300",
        ),
        (&["unbalance", "--node", "XX:1"], "--node"),
        (
            &["unbalance", "--preset", "friswell-5-9-1"],
            "no disk has an eccentricity",
        ),
    ]);
}

#[test]
fn compare_overlays_a_sweep_and_the_linear_response_and_says_where_they_part() {
    let sw = tmp_dir("cmp-sweep");
    let ub = tmp_dir("cmp-linear");
    let fig = tmp("cmp-figure");
    let run = |args: &[&str]| {
        let out = rotorscope(args);
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    run(&[
        "sweep",
        "--from",
        "1700",
        "--to",
        "2000",
        "--step",
        "20",
        "--out",
        sw.to_str().unwrap(),
    ]);
    run(&[
        "unbalance",
        "--from",
        "1700",
        "--to",
        "2000",
        "--step",
        "5",
        "--node",
        "HP:3",
        "--out",
        ub.to_str().unwrap(),
    ]);
    let said = run(&[
        "compare",
        sw.to_str().unwrap(),
        ub.to_str().unwrap(),
        "--out",
        fig.to_str().unwrap(),
    ]);
    // The hardening Hertz contacts move the 1818 rpm linear resonance up: the curves part
    // there by a large factor.
    let line = said
        .lines()
        .find(|l| l.contains("largest departure"))
        .unwrap_or_else(|| panic!("{said}"));
    let ratio: f64 = line
        .split("amplitude is ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .unwrap();
    assert!(!(0.5..2.0).contains(&ratio), "{line}");
    assert!(fig.with_extension("png").exists() && fig.with_extension("svg").exists());
    // The motion falling off the resonance's upper branch is not steady at the default
    // settle (docs/accuracy.md); the overlay rings those speeds too, one ring each and one in
    // the legend.
    let json: serde_json::Value = read_json(&sw.join("sweep.json"));
    let unsteady = json["not_steady_rpm"].as_array().unwrap().len();
    assert!(unsteady > 0, "{json}");
    // Each peak says whether the speed it was measured at was steady, as that speed's row.
    let peaks = json["peaks"].as_array().unwrap();
    assert!(!peaks.is_empty());
    for p in peaks {
        let row = json["rows"]
            .as_array()
            .unwrap()
            .iter()
            .find(|r| r["half_pp_m"] == p["amplitude_m"])
            .unwrap_or_else(|| panic!("no row for {p}"));
        assert_eq!(p["steady"], row["steady"], "{p}");
    }
    let svg = std::fs::read_to_string(fig.with_extension("svg")).unwrap();
    assert!(svg.contains("not steady"));
    let rings = svg.matches(r#"r="6" opacity="1" fill="none""#).count();
    assert_eq!(rings, unsteady + 1, "{unsteady} speeds not steady");
}

#[test]
fn simulate_writes_csv_and_json_with_provenance() {
    let csv = tmp("run.csv");
    let out = rotorscope(&[
        "simulate",
        "--rpm",
        "1530",
        "--duration",
        "0.05",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_succeeded(&out);
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("# rotorscope "));
    assert!(text.contains("# scenario: paper-study"));
    let header = text.lines().find(|l| !l.starts_with('#')).unwrap();
    assert!(header.starts_with("t_s,speed_LP_rpm,speed_HP_rpm,"));
    assert!(header.contains("joint_HP:3-4_k_secant_Nm_per_rad"));
    let rows = text.lines().filter(|l| !l.starts_with('#')).count() - 1;
    assert_eq!(rows, 801, "0.05 s at 6.25e-5 s plus t = 0");
    let json = tmp("run.json");
    let out = rotorscope(&[
        "simulate",
        "--run-up",
        "900:1200",
        "--duration",
        "0.02",
        "--out",
        json.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let v: serde_json::Value = read_json(&json);
    assert_eq!(v["scenario"], "paper-study");
    let hp = v["data"]["speed_HP_rpm"].as_array().unwrap();
    assert!((hp.last().unwrap().as_f64().unwrap() - 1200.0).abs() < 1e-6);
}

#[test]
fn bad_input_gets_clear_errors() {
    let cases: &[(&[&str], &str)] = &[
        (&["simulate", "--rpm", "-5"], "--rpm -5"),
        (&["simulate", "--run-up", "900-1200"], "FROM:TO"),
        (&["simulate", "--duration", "0"], "--duration"),
        (
            &["simulate", "--rpm", "100000", "--duration", "0.01"],
            "cannot resolve",
        ),
        (&["modes", "--preset", "nope"], "no such preset"),
        (
            &["modes", "--set", "rotor.LP.disk.disk 1.mass=-1"],
            "disk[disk 1].mass",
        ),
        (
            &["simulate", "--duration", "0.01", "--out", "x.txt"],
            "use .csv or .json",
        ),
        (
            &["modes", "/no/such/file.toml"],
            "cannot read scenario file",
        ),
    ];
    assert_refused(cases);
}

#[test]
fn a_failing_run_keeps_what_it_recorded() {
    let csv = tmp("fail.csv");
    let out = rotorscope(&[
        "simulate",
        "--rpm",
        "3000",
        "--duration",
        "0.05",
        "--set",
        "integrator.newton_tol=1e-15",
        "--set",
        "integrator.max_iterations=1",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("Newton did not converge at t = ") && err.contains("recorded before it"),
        "{err}"
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.contains("# status: stopped: Newton did not converge"));
    assert!(text.lines().filter(|l| !l.starts_with('#')).count() >= 2);
}

fn non_white_fraction(path: &std::path::Path) -> f64 {
    let img = image::open(path).unwrap().to_rgb8();
    let n = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    n as f64 / (img.width() * img.height()) as f64
}

#[test]
fn sweep_campbell_and_plot_write_their_files() {
    let dir = tmp("sweep");
    let out = rotorscope(&[
        "sweep",
        "--from",
        "1500",
        "--to",
        "1560",
        "--step",
        "20",
        "--settle",
        "0.05",
        "--first-settle",
        "0.1",
        "--record",
        "0.1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_succeeded(&out);
    let v: serde_json::Value = read_json(&dir.join("sweep.json"));
    assert_eq!(v["rows"].as_array().unwrap().len(), 4);
    assert_eq!(v["complete"], true);
    for f in [
        "sweep.csv",
        "cascade.csv",
        "amplitude.svg",
        "cascade.svg",
        "stiffness.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    assert!(non_white_fraction(&dir.join("amplitude.png")) > 0.01);
    let camp = tmp("campbell");
    let out = rotorscope(&[
        "campbell",
        "--to",
        "3000",
        "--step",
        "100",
        "--out",
        camp.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("excited by 1x LP"));
    assert!(non_white_fraction(&camp.join("campbell.png")) > 0.01);
    let csv = tmp("p.csv");
    assert!(
        rotorscope(&[
            "simulate",
            "--duration",
            "0.1",
            "--out",
            csv.to_str().unwrap()
        ])
        .status
        .success()
    );
    let plots = tmp("plots");
    let out = rotorscope(&[
        "plot",
        csv.to_str().unwrap(),
        "--out",
        plots.to_str().unwrap(),
    ]);
    assert_succeeded(&out);
    for f in ["orbit", "time", "spectrum", "full_spectrum", "stiffness"] {
        assert!(
            non_white_fraction(&plots.join(format!("{f}.png"))) > 0.01,
            "{f}"
        );
    }
    let ru = tmp("runup");
    let out = rotorscope(&[
        "runup",
        "--from",
        "1400",
        "--to",
        "1600",
        "--duration",
        "0.4",
        "--window",
        "0.05",
        "--out",
        ru.to_str().unwrap(),
    ]);
    assert_succeeded(&out);
    let v: serde_json::Value = read_json(&ru.join("runup.json"));
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 8, "0.4 s in 0.05 s windows");
    let first = rows[0]["reference_rpm"].as_f64().unwrap();
    assert!(
        (first - 1412.5).abs() < 0.5,
        "window centred at 0.025 s: {first}"
    );
    // A falling range is a down-sweep; --both wants the range rising.
    let bad = rotorscope(&["sweep", "--both", "--from", "2000", "--to", "1000"]);
    assert!(String::from_utf8_lossy(&bad.stderr).contains("give --to above --from"));
}

#[cfg(feature = "render")]
#[test]
fn render_writes_frames_and_refuses_bad_flags() {
    let dir = tmp("render-frames");
    let gif = tmp("render.gif");
    // Without XDG_RUNTIME_DIR (ssh, cron, containers), as a user meets it: Mesa's
    // device-select layer used to print "error: XDG_RUNTIME_DIR is invalid" twice.
    let out = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .env_remove("XDG_RUNTIME_DIR")
        .env_remove("NODEVICE_SELECT")
        .env_remove("LP_NUM_THREADS")
        .args([
            "render",
            "--run-up",
            "1400:1600:0.05",
            "--frames",
            "3",
            "--size",
            "200x120",
            "--out",
            dir.to_str().unwrap(),
            "--gif",
            gif.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("adapter:"), "prints the adapter: {stderr}");
    assert!(!stderr.contains("error"), "no spurious errors: {stderr}");
    // On llvmpipe (CI's adapter) the rasteriser gets one thread more than the cores.
    if stderr.contains("adapter: llvmpipe") {
        let cores = std::thread::available_parallelism().unwrap().get();
        let want = format!("{} rasteriser threads)", cores + 1);
        assert!(cores < 2 || stderr.contains(&want), "{want}: {stderr}");
        // A user's own choice is kept.
        let mine = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
            .env("LP_NUM_THREADS", "1")
            .args(["render", "--frames", "1", "--size", "64x48"])
            .arg("--out")
            .arg(tmp("render-one-thread"))
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&mine.stderr);
        assert!(mine.status.success(), "{e}");
        assert!(e.contains("1 rasteriser thread)"), "{e}");
    }
    for i in 1..=3 {
        let img = image::open(dir.join(format!("frame_{i:05}.png"))).unwrap();
        assert_eq!((img.width(), img.height()), (200, 120));
    }
    assert!(!dir.join("frame_00004.png").exists());
    assert!(gif.exists());
    // Fewer frames into the same folder: the earlier export's extra frames go, and it says so.
    let again = rotorscope(&[
        "render",
        "--run-up",
        "1400:1600:0.05",
        "--frames",
        "2",
        "--size",
        "200x120",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&again.stderr);
    assert!(again.status.success(), "{stderr}");
    assert!(
        stderr.contains("removed 1 frames of an earlier export"),
        "{stderr}"
    );
    assert!(dir.join("frame_00002.png").exists() && !dir.join("frame_00003.png").exists());
    // The per-frame log: one row per frame of this export.
    let log = std::fs::read_to_string(dir.join("frames.csv")).unwrap();
    assert_eq!(
        log.lines().filter(|l| !l.starts_with('#')).count(),
        3,
        "{log}"
    );
    // One mode alone: its frames, and a log.
    let modes_dir = tmp("render-mode");
    let m = rotorscope(&[
        "render",
        "--mode",
        "2",
        "--frames",
        "2",
        "--size",
        "160x90",
        "--out",
        modes_dir.to_str().unwrap(),
    ]);
    assert!(m.status.success(), "{}", String::from_utf8_lossy(&m.stderr));
    assert!(modes_dir.join("frame_00002.png").exists() && modes_dir.join("frames.csv").exists());
    for (args, needle) in [
        (
            vec!["render", "--mode", "0"],
            "--mode 0: give a mode number",
        ),
        (
            vec!["render", "--mode", "2", "--run-up", "1:2:3"],
            "cannot be used with",
        ),
        (
            vec!["render", "--size", "10x10"],
            "--size 10x10: 10 px is outside 16 to 8192",
        ),
        (
            vec!["render", "--size", "wide"],
            "--size wide: write WIDTHxHEIGHT",
        ),
        (vec!["render", "--run-up", "1:2"], "write FROM:TO:SECONDS"),
        (vec!["render", "--run-up", "1:2:0"], "duration above 0 s"),
        (
            vec!["render", "--orbit", "XX:3"],
            "no rotor 'XX'; the rotors are LP, HP",
        ),
        (
            vec!["render", "--orbit", "HP:99"],
            "rotor HP has nodes 1 to 8",
        ),
        (vec!["render", "--fps", "0"], "--fps 0: give 1 to 240"),
        (vec!["render", "--frames", "0"], "--frames 0"),
        (vec!["render", "--rpm", "90000"], "it needs dt"),
        (
            vec!["render", "--no-png"],
            "--no-png without --gif or --mp4",
        ),
        (
            vec!["render", "--mp4", "movie.gif"],
            "give a name ending in .mp4",
        ),
        (
            vec!["render", "--mp4", "x.mp4", "--size", "201x120"],
            "H.264 needs an even width and height",
        ),
        (
            vec![
                "render",
                "--frames",
                "1",
                "--no-png",
                "--mp4",
                "/proc/no/such/x.mp4",
            ],
            "cannot write /proc/no/such",
        ),
        (
            vec!["render", "--gif", "movie.mp4"],
            "give a name ending in .gif",
        ),
        (
            vec!["render", "--slow-motion", "1e-9"],
            "time steps; at most 1000000",
        ),
        (vec!["render", "--settle", "1e9"], "--settle 1000000000"),
    ] {
        let out = rotorscope(&args);
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} must fail");
        assert!(e.contains(needle), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{args:?}: {e}");
    }
}

#[cfg(feature = "render")]
#[test]
fn render_without_an_adapter_says_what_to_install() {
    // A backend this build does not have: no adapter can be found.
    let out = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(["render", "--frames", "1", "--out"])
        .arg(tmp("no-adapter"))
        .env("WGPU_BACKEND", "metal")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("no graphics adapter found")
            && e.contains("apt-get install mesa-vulkan-drivers"),
        "{e}"
    );
}

/// Runs rotorscope with `args` in the background, sends it SIGINT after `after`, and returns
/// its output.
#[cfg(unix)]
fn interrupted(args: &[&str], after: std::time::Duration) -> std::process::Output {
    let child = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run rotorscope");
    std::thread::sleep(after);
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    child.wait_with_output().expect("wait")
}

#[test]
fn no_answer_is_invented_for_bad_windows_sizes_and_names() {
    let dir = tmp_dir("bad-windows");
    let scenario = dir.join("dup.toml");
    let text = rotorscope::model::presets::find("friswell-5-9-1")
        .unwrap()
        .source;
    std::fs::write(
        &scenario,
        format!("{text}\n[record]\nnodes = [\"shaft:2\", \"shaft:2\"]\n"),
    )
    .unwrap();
    let cases: &[(&[&str], &str)] = &[
        // A record window of no samples gave ±inf amplitudes (now: refused by name).
        (
            &[
                "sweep", "--from", "1500", "--to", "1520", "--record", "1e-5",
            ],
            "--record 1e-5 at --from 1500 rpm: 1e-5 s holds 0 time steps",
        ),
        // A window shorter than a revolution has no 1x amplitude.
        (
            &["runup", "--duration", "0.01", "--window", "0.0025"],
            "revolutions of the slowest rotor",
        ),
        // Absurd sizes are refused before anything is allocated.
        (
            &["sweep", "--step", "1e-12"],
            "--step 1e-12: 5.100e15 speeds",
        ),
        (
            &["campbell", "--step", "1e-9"],
            "--step 1e-9: 6.000e12 speeds",
        ),
        (&["simulate", "--duration", "1e7"], "--duration 10000000 s"),
        // Negative numbers are values, not flags, in every command.
        (
            &["campbell", "--to", "-5"],
            "--to and --step must be positive",
        ),
        (
            &["modes", "--set", "rotor.LP.name=L\nP"],
            "is not allowed in a name",
        ),
        (&["modes", "--set", "gravity.g=nan"], "gravity.g"),
        (&["modes", scenario.to_str().unwrap()], "listed twice"),
        // A tiny element gave modes of garbage; now it is refused by name.
        (
            &[
                "modes",
                "--preset",
                "friswell-5-9-1",
                "--set",
                "rotor.1.element.1.length=1e-12",
            ],
            "element[1].length",
        ),
    ];
    assert_refused(cases);
}

#[test]
fn errors_name_the_line_of_a_table_key_and_say_each_cause_once() {
    let dir = tmp_dir("line-of-key");
    let path = dir.join("coarse.toml");
    let text = rotorscope::model::presets::find("friswell-5-9-1")
        .unwrap()
        .source;
    let text: String = text
        .lines()
        .map(|l| {
            if l.trim_start().starts_with("dt ") || l.trim_start().starts_with("dt=") {
                "dt = -1.0".to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let text = if text.contains("dt = -1.0") {
        text
    } else {
        format!("{text}\n[integrator]\ndt = -1.0\n")
    };
    std::fs::write(&path, &text).unwrap();
    let line = text.lines().position(|l| l.trim() == "dt = -1.0").unwrap() + 1;
    let out = rotorscope(&["modes", path.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!("coarse.toml:{line}: integrator.dt")),
        "{err}"
    );
    assert!(err.contains("integrator.dt"), "{err}");
    // A folder where a file must go: the OS's reason once, with the path.
    let out = rotorscope(&[
        "simulate",
        "--duration",
        "0.01",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("use .csv or .json"), "{err}");
    let as_dir = dir.join("run.csv");
    std::fs::create_dir_all(&as_dir).unwrap();
    let out = rotorscope(&[
        "simulate",
        "--duration",
        "0.01",
        "--out",
        as_dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(as_dir.to_str().unwrap()),
        "names the path: {err}"
    );
    assert_eq!(err.matches("Is a directory").count(), 1, "once: {err}");
}

#[test]
fn a_sweep_whose_speeds_fail_says_so_and_exits_nonzero() {
    let out_dir = tmp("sweep-fails");
    // The free rotor falls: every speed diverges.
    let out = rotorscope(&[
        "sweep",
        "--preset",
        "paper-study",
        "--set",
        "bearing.1.kind=\"linear\"",
        "--from",
        "1500",
        "--to",
        "1500",
        "--step",
        "10",
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    // The check holds for the files too: whatever ran is marked, no NaN row is written.
    if let Ok(text) = std::fs::read_to_string(out_dir.join("sweep.csv")) {
        assert!(!text.contains("NaN"), "{text}");
        assert!(
            text.contains("# INCOMPLETE") || text.contains("failed"),
            "{text}"
        );
        let j: serde_json::Value = read_json(&out_dir.join("sweep.json"));
        assert_eq!(j["complete"], false);
    }
}

#[test]
fn plot_refuses_ragged_nan_and_frozen_time() {
    let dir = tmp_dir("plot-bad");
    let header = "t_s,LP:3_x_m,LP:3_y_m\n";
    let good: String = (0..20)
        .map(|i| format!("{},{},{}\n", i as f64 * 1e-3, 1e-6, 2e-6))
        .collect();
    for (name, body, want) in [
        (
            "ragged.csv",
            format!("{header}{good}0.5,1e-6\n"),
            "has 2 values",
        ),
        ("nan.csv", format!("{header}{good}0.5,NaN,1e-6\n"), "is NaN"),
        (
            "frozen.csv",
            format!("{header}{good}0.0,1e-6,1e-6\n"),
            "does not increase",
        ),
    ] {
        let p = dir.join(name);
        std::fs::write(&p, body).unwrap();
        let out = rotorscope(&[
            "plot",
            p.to_str().unwrap(),
            "--out",
            dir.join("figs").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}");
        assert!(err.contains(want) && err.contains(name), "{name}: {err}");
    }
}

#[test]
fn piped_into_head_ends_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args([
            "modes",
            "--rpm",
            "0,1000,2000,3000,4000,5000",
            "--count",
            "20",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Read one line, then close the pipe as `head -1` does.
    {
        use std::io::BufRead;
        let stdout = child.stdout.take().unwrap();
        let mut line = String::new();
        std::io::BufReader::new(stdout)
            .read_line(&mut line)
            .unwrap();
    }
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}

#[cfg(unix)]
#[test]
fn ctrl_c_keeps_what_finished_marks_it_and_exits_130() {
    // A sweep: the finished speeds are written, the missing ones listed, no peak across them.
    let sweep_dir = tmp("sigint-sweep");
    let out = interrupted(
        &[
            "sweep",
            "--from",
            "1000",
            "--to",
            "3000",
            "--step",
            "10",
            "--threads",
            "2",
            "--out",
            sweep_dir.to_str().unwrap(),
        ],
        std::time::Duration::from_millis(2500),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    let j: serde_json::Value = read_json(&sweep_dir.join("sweep.json"));
    assert_eq!(j["complete"], false);
    let missing = j["missing_rpm"].as_array().unwrap();
    assert!(!missing.is_empty(), "some speeds were not run");
    let rows = j["rows"].as_array().unwrap();
    assert_eq!(
        rows.len() + missing.len(),
        201,
        "every speed is either a row or missing"
    );
    for p in j["peaks"].as_array().unwrap() {
        let r = p["rpm"].as_f64().unwrap();
        for m in missing {
            assert!(
                (r - m.as_f64().unwrap()).abs() > 10.0,
                "no peak in or next to a gap: {r}"
            );
        }
    }
    let csv = std::fs::read_to_string(sweep_dir.join("sweep.csv")).unwrap();
    assert!(csv.contains("# INCOMPLETE"));
    // The figures say so too, in their titles.
    let svg = std::fs::read_to_string(sweep_dir.join("amplitude.svg")).unwrap();
    assert!(svg.contains("INCOMPLETE"), "the figure's title marks it");
    assert!(
        std::fs::read_dir(&sweep_dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .contains(".tmp"))
    );
    // A long simulate: the samples so far, with a status line that says where it stopped.
    let run = tmp("sigint-run.csv");
    interrupted_simulate(&run);
    let text = std::fs::read_to_string(&run).unwrap();
    assert!(
        text.contains("# status: incomplete: interrupted"),
        "status line"
    );
    let rows = text.lines().filter(|l| !l.starts_with('#')).count();
    assert!(rows > 10, "the samples recorded are kept: {rows}");
    // The same as an Arrow IPC file: readable, its status in the metadata.
    let run = tmp("sigint-run.arrow");
    interrupted_simulate(&run);
    let reader =
        arrow_ipc::reader::FileReader::try_new(std::fs::File::open(&run).unwrap(), None).unwrap();
    assert!(reader.custom_metadata()["status"].starts_with("incomplete: interrupted"));
    let n: usize = reader.map(|b| b.unwrap().num_rows()).sum();
    assert!(n > 10, "the samples recorded are kept: {n}");
    // The same as JSON (streamed through a spill file): valid, its status in the settings,
    // and no temporary left beside it.
    let run = tmp_dir("sigint-json").join("run.json");
    interrupted_simulate(&run);
    let j: serde_json::Value = read_json(&run);
    let status = j["settings"]
        .as_array()
        .unwrap()
        .iter()
        .find(|kv| kv[0] == "status")
        .unwrap();
    assert!(
        status[1]
            .as_str()
            .unwrap()
            .starts_with("incomplete: interrupted")
    );
    let n = j["data"]["t_s"].as_array().unwrap().len();
    assert!(n > 10, "the samples recorded are kept: {n}");
    let left = std::fs::read_dir(run.parent().unwrap()).unwrap().count();
    assert_eq!(left, 1, "only run.json is left");
    // A Campbell diagram: the speeds done, marked incomplete.
    let cd = tmp_dir("sigint-campbell");
    let out = interrupted(
        &["campbell", "--step", "0.25", "--out", cd.to_str().unwrap()],
        std::time::Duration::from_millis(1500),
    );
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = read_json(&cd.join("campbell.json"));
    assert_eq!(j["complete"], false);
    let done = j["campbell"]["rpm"].as_array().unwrap().len();
    assert!(done > 0 && done < 24001, "{done} speeds done");
    assert!(
        std::fs::read_to_string(cd.join("campbell.csv"))
            .unwrap()
            .contains("# INCOMPLETE")
    );
    // A run-up: the windows done, marked incomplete.
    let ru = tmp_dir("sigint-runup");
    let out = interrupted(
        &["runup", "--duration", "600", "--out", ru.to_str().unwrap()],
        std::time::Duration::from_millis(2000),
    );
    assert_eq!(
        out.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = read_json(&ru.join("runup.json"));
    assert_eq!(j["complete"], false);
    assert!(
        !j["rows"].as_array().unwrap().is_empty(),
        "the windows done are kept"
    );
}

#[cfg(all(unix, feature = "render"))]
#[test]
fn ctrl_c_during_an_export_keeps_whole_frames() {
    let dir = tmp_dir("sigint-render");
    let out = interrupted(
        &[
            "render",
            "--frames",
            "100000",
            "--size",
            "96x64",
            "--settle",
            "0",
            "--out",
            dir.to_str().unwrap(),
        ],
        std::time::Duration::from_millis(4000),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{err}");
    assert!(
        err.contains("frames were written (whole) before the stop"),
        "{err}"
    );
    let names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(!names.is_empty(), "some frames were written");
    let mut frames = 0;
    for n in &names {
        assert!(!n.contains(".tmp"), "no temporary is left: {n}");
        if n == "frames.csv" {
            continue;
        }
        let img = image::open(dir.join(n)).unwrap();
        assert_eq!((img.width(), img.height()), (96, 64), "{n} is whole");
        frames += 1;
    }
    // The per-frame log is written whole too, a row per frame, and says it stopped.
    let log = std::fs::read_to_string(dir.join("frames.csv")).unwrap();
    let rows = log.lines().filter(|l| !l.starts_with('#')).count() - 1;
    assert_eq!(rows, frames, "{log}");
    assert!(
        log.trim_end()
            .ends_with(&format!("# incomplete: interrupted after {frames} frames")),
        "{log}"
    );
}

#[test]
fn simulate_streams_arrow_ipc_with_the_csv_values_and_a_status() {
    use arrow_array::Float64Array;
    let csv = tmp("arrow-run.csv");
    let arrow = tmp("arrow-run.arrow");
    for out in [&csv, &arrow] {
        let r = rotorscope(&[
            "simulate",
            "--duration",
            "0.3",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let reader =
        arrow_ipc::reader::FileReader::try_new(std::fs::File::open(&arrow).unwrap(), None).unwrap();
    let meta = reader.custom_metadata().clone();
    assert_eq!(meta.get("status").map(String::as_str), Some("complete"));
    assert!(meta["scenario"].starts_with("paper-study"));
    let schema = reader.schema();
    let batches: Vec<_> = reader.map(|b| b.unwrap()).collect();
    // The same samples as the CSV, to the last bit ({:e} prints the shortest exact form).
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let names: Vec<&str> = schema.fields().iter().map(|f| f.name().as_str()).collect();
    assert_eq!(header, names);
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    let n: usize = batches.iter().map(|b| b.num_rows()).sum();
    assert_eq!(n, rows.len());
    let mut i = 0;
    for b in &batches {
        for r in 0..b.num_rows() {
            for (j, want) in rows[i].iter().enumerate() {
                let col = b.column(j).as_any().downcast_ref::<Float64Array>().unwrap();
                assert_eq!(col.value(r).to_bits(), want.to_bits(), "row {i} column {j}");
            }
            i += 1;
        }
    }
}

/// `sweep` of paper-study from `from` to `to` rpm by 20 with short windows (settle 0.1 s,
/// first settle 0.2 s, record 0.1 s), and `extra` flags.
fn short_sweep(from: &str, to: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        "--from",
        from,
        "--to",
        to,
        "--step",
        "20",
        "--settle",
        "0.1",
        "--first-settle",
        "0.2",
        "--record",
        "0.1",
    ];
    args.extend_from_slice(extra);
    rotorscope(&args)
}

#[test]
fn a_down_sweep_and_both_directions_are_written() {
    let dir = tmp_dir("both");
    let out = short_sweep("1520", "1480", &["--chunks", "1", "--both"]);
    // --both wants the range rising.
    assert!(!out.status.success());
    let down = dir.join("down");
    let out = short_sweep("1480", "1520", &["--both", "--out", dir.to_str().unwrap()]);
    assert_succeeded(&out);
    let v: serde_json::Value = read_json(&down.join("sweep.json"));
    let text = v.to_string();
    assert!(
        text.contains("down (speeds run from the highest)"),
        "{text}"
    );
    let csv = std::fs::read_to_string(dir.join("both.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows[0], "rpm,up_half_pp_m,down_half_pp_m,two_responses");
    assert_eq!(rows.len(), 4, "{csv}");
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        assert!(f[1].parse::<f64>().unwrap() > 0.0 && f[2].parse::<f64>().unwrap() > 0.0);
    }
    assert!(dir.join("both.png").exists() && dir.join("up/sweep.csv").exists());
    // Each direction is one unbroken sweep (the two ran side by side): the rows of a plain
    // `sweep --chunks 1` each way.
    let rows = |p: &std::path::Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_string)
            .collect()
    };
    for (name, from, to) in [("up", "1480", "1520"), ("down", "1520", "1480")] {
        let direct = tmp_dir(&format!("both-direct-{name}"));
        let out = short_sweep(
            from,
            to,
            &["--chunks", "1", "--out", direct.to_str().unwrap()],
        );
        assert!(out.status.success());
        assert_eq!(
            rows(&dir.join(name).join("sweep.csv")),
            rows(&direct.join("sweep.csv")),
            "{name}"
        );
        let v: serde_json::Value = read_json(&dir.join(name).join("sweep.json"));
        assert_eq!(v["settings"]["chunks"], 1, "{name}");
    }
}

/// `bench --viewer` needs a display to open the viewer on; without one it says so, and how to
/// run it under Xvfb, before it measures anything.
#[test]
fn bench_viewer_without_a_display_says_how_to_run_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_rotorscope"))
        .args(["bench", "--viewer", "--no-render", "--seconds", "60"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("run rotorscope");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(
        err.contains("--viewer: no display") && err.contains("xvfb-run"),
        "{err}"
    );
    // Refused up front: the 60 s step benchmark never ran.
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
}

/// `bench --json` times the sweep's step beside the plain one: paper-study's sweep watches its
/// output and the joint's two relative rotations, and every block of paper-study has a modal
/// form at 3000 rpm, so the sweep's steps are the modal ones; the text report says so too.
#[test]
fn bench_times_the_sweeps_modal_step_beside_the_plain_one() {
    let out = rotorscope(&["bench", "--json", "--no-render", "--seconds", "0.1"]);
    assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value = serde_json::from_str(&text[text.find('{').unwrap()..]).unwrap();
    let w = &v["sweep_step"];
    assert_eq!(w["modal"], true, "{v}");
    assert_eq!(w["watched"], 3, "{v}");
    assert!(w["steps"].as_u64().unwrap() >= 2000, "{v}");
    let (sps, us) = (
        w["steps_per_second"].as_f64().unwrap(),
        w["microseconds_per_step"].as_f64().unwrap(),
    );
    assert!(sps > 0.0 && (sps * us - 1e6).abs() <= 1e-6 * 1e6, "{v}");
    let best = w["best_microseconds_per_step"].as_f64().unwrap();
    let worst = w["worst_microseconds_per_step"].as_f64().unwrap();
    assert!(best <= us && us <= worst, "{v}");
    let out = rotorscope(&["bench", "--no-render", "--seconds", "0.1"]);
    assert_succeeded(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains(
            "the sweep's step (the same run watching 3 displacements, on the modal form)"
        ),
        "{text}"
    );
}

/// Writes an executable shell script standing in for another rotorscope build.
fn fake_build(name: &str, body: &str) -> std::path::PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = tmp(name);
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

/// `rotorscope bench --against OTHER --seconds 0.2` with `extra` options.
fn bench_against(other: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "bench",
        "--against",
        other.to_str().unwrap(),
        "--seconds",
        "0.2",
    ];
    args.extend_from_slice(extra);
    rotorscope(&args)
}

/// `bench --against OTHER` runs both builds alternately and divides pair by pair: against a
/// stand-in build that always reports 1000 steps/s, every ratio is this build's own figure
/// over 1000, this build is the better one, and a figure only the other reports is named as
/// not compared.
#[test]
fn bench_against_another_build_compares_pair_by_pair() {
    let other = fake_build(
        "fake-rotorscope",
        r#"echo '{"newmark": {"steps_per_second": 1000.0}, "render": {"export_png_fps": 50.0}}'"#,
    );
    let out = bench_against(&other, &["--no-render", "--repeat", "3", "--json"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_succeeded(&out);
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["pairs"], 3);
    let steps = &v["figures"][0];
    assert!(steps["name"].as_str().unwrap().contains("steps/s"), "{v}");
    assert_eq!(steps["this"]["runs"], 3);
    assert_eq!(steps["other"]["median"], 1000.0);
    for k in ["median", "min", "max"] {
        let this = steps["this"][k].as_f64().unwrap();
        let ratio = steps["ratio"][k].as_f64().unwrap();
        assert!(this > 1000.0, "{v}");
        assert!((ratio - this / 1000.0).abs() <= 1e-12 * ratio, "{k}: {v}");
    }
    assert_eq!(v["figures"].as_array().unwrap().len(), 1, "{v}");
    let missing: Vec<&str> = v["missing"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    assert_eq!(missing.len(), 2, "{v}");
    assert!(
        missing
            .iter()
            .any(|m| m.contains("export with PNG") && m.contains("the other build reported it")),
        "{v}"
    );
    // The stand-in knows nothing of the sweep's step, which this build measures.
    assert!(
        missing
            .iter()
            .any(|m| m.contains("the sweep's steps/s") && m.contains("this build reported it")),
        "{v}"
    );
    // Without --json, the comparison reads as a sentence per figure.
    let out = bench_against(&other, &["--no-render", "--repeat", "1"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("this/other") && text.contains("this build better"),
        "{text}"
    );
}

/// `bench --against` with no such file, or a build that fails, says which and why.
#[test]
fn bench_against_a_missing_or_failing_build_says_which() {
    let failing = fake_build(
        "failing-rotorscope",
        "echo 'boom: no such option' >&2; exit 2",
    );
    let cases: [(std::path::PathBuf, &str, &str); 3] = [
        (
            tmp("no-such-rotorscope"),
            "--no-render",
            "no-such-rotorscope: no such file",
        ),
        // Which build failed, and its own message.
        (
            failing.clone(),
            "--no-render",
            "(the other build) failed (exit status: 2): boom: no such option",
        ),
        (
            failing,
            "--check-dt",
            "run --check-dt and --study without it",
        ),
    ];
    for (other, flag, want) in cases {
        let out = bench_against(&other, &[flag]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag} against {other:?} must fail");
        assert!(err.contains(want), "{flag} against {other:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// `sweep` on one thread and on three writes the same files to the byte (its two default
/// chunks decide the numbers, not the cores), and says where the chunks start from rest, on
/// the console and in sweep.json.
#[test]
fn a_sweep_writes_the_same_numbers_on_any_number_of_threads() {
    let run = |threads: &str| {
        let dir = tmp_dir(&format!("sweep-threads-{threads}"));
        let out = short_sweep(
            "1400",
            "1500",
            &["--threads", threads, "--out", dir.to_str().unwrap()],
        );
        assert_succeeded(&out);
        (dir, String::from_utf8_lossy(&out.stdout).into_owned())
    };
    let (one, said) = run("1");
    let (three, _) = run("3");
    assert!(
        said.contains("1 thread; 2 chunks, each from rest at 1400, 1460 rpm"),
        "{said}"
    );
    for f in ["sweep.csv", "cascade.csv", "sweep.json"] {
        let (a, b) = (
            std::fs::read(one.join(f)).unwrap(),
            std::fs::read(three.join(f)).unwrap(),
        );
        assert!(a == b, "{f} differs between 1 and 3 threads");
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(one.join("sweep.json")).unwrap()).unwrap();
    assert_eq!(
        j["settings"]["chunk_starts_rpm"],
        serde_json::json!([1400.0, 1460.0])
    );
}

#[test]
fn a_sweep_says_which_speeds_were_not_steady_in_its_tables_figure_and_console() {
    let dir = tmp_dir("steady");
    let crit = common::jeffcott_hz(12.0, 0.02) * 60.0;
    let run = |name: &str, text: &str, rpm: f64, settle: &str| {
        let scenario = dir.join(format!("{name}.toml"));
        std::fs::write(&scenario, text).unwrap();
        let out_dir = dir.join(name);
        let rpm = rpm.to_string();
        let out = rotorscope(&[
            "sweep",
            scenario.to_str().unwrap(),
            "--from",
            &rpm,
            "--to",
            &rpm,
            "--step",
            "1",
            "--no-continuation",
            "--first-settle",
            settle,
            "--record",
            "1",
            "--out",
            out_dir.to_str().unwrap(),
        ]);
        assert_succeeded(&out);
        let json: serde_json::Value = read_json(&out_dir.join("sweep.json"));
        let csv = std::fs::read_to_string(out_dir.join("sweep.csv")).unwrap();
        let svg = std::fs::read_to_string(out_dir.join("amplitude.svg")).unwrap();
        (
            String::from_utf8_lossy(&out.stdout).to_string(),
            json,
            csv,
            svg,
        )
    };
    // The Jeffcott rotor at its critical speed from rest, recorded at once: its amplitude grows
    // linearly (tests/physics/analyses.rs), the window's second half twice the first.
    let (stdout, json, csv, svg) = run("building", common::JEFFCOTT, crit, "0");
    assert!(stdout.contains("1 of 1 speeds not steady"), "{stdout}");
    assert_eq!(
        json["not_steady_rpm"].as_array().map(Vec::len),
        Some(1),
        "{json}"
    );
    assert_eq!(json["steady_tolerance"], 0.1);
    let row = &json["rows"][0];
    assert_eq!(row["steady"], false);
    let halves: Vec<f64> = row["half_pp_halves_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(halves[1] > 1.8 * halves[0], "{halves:?}");
    let header = csv
        .lines()
        .find(|l| l.starts_with("reference_rpm"))
        .unwrap();
    let col = header
        .split(',')
        .position(|h| h == "s:2_x_half_pp_change")
        .unwrap_or_else(|| panic!("no change column in {header}"));
    let change: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .nth(col)
        .unwrap()
        .parse()
        .unwrap();
    assert!((change - 0.5).abs() < 0.04, "{change}");
    assert!(csv.contains("# steady: half_pp_change"), "{csv}");
    // The figure rings the speed, and its legend says what a ring means.
    assert!(svg.contains("not steady"), "no legend entry");
    assert_eq!(
        svg.matches(r#"r="6" opacity="1" fill="none""#).count(),
        2,
        "ring and legend"
    );
    // Damped (5%) and settled for 3 s at half the critical speed: steady, and nothing says
    // otherwise.
    let damped = common::JEFFCOTT.replace(
        "material = { E = 2.1e11, nu = 0.3, rho = 1.0 }",
        &format!(
            "material = {{ E = 2.1e11, nu = 0.3, rho = 1.0 }}\ndamping = {{ alpha = {}, beta = 0.0 }}",
            2.0 * 0.05 * std::f64::consts::TAU * crit / 60.0
        ),
    );
    let (stdout, json, csv, svg) = run("settled", &damped, 0.5 * crit, "3");
    assert!(!stdout.contains("not steady"), "{stdout}");
    assert_eq!(
        json["not_steady_rpm"].as_array().map(Vec::len),
        Some(0),
        "{json}"
    );
    assert_eq!(json["rows"][0]["steady"], true);
    assert!(csv.contains("(0 of 1)"), "{csv}");
    assert!(!svg.contains("not steady"));
}
