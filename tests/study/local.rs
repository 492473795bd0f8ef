//! Studies on this machine: known answers collected into the table, identical tables from
//! whole, sharded and resumed runs, failed cases recorded, foreign folders left alone, and
//! clear errors for bad input.

use super::common::{JEFFCOTT, jeffcott_hz};
use super::{fresh, read, rotorscope, rotorscope_in, said, small_sweep_study};

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn jeffcott_study(dir: &std::path::Path, masses: &str) -> std::path::PathBuf {
    write(dir, "jeffcott.toml", JEFFCOTT);
    write(
        dir,
        "study.toml",
        &format!(
            r#"name = "jeffcott frequencies"
scenario = "jeffcott.toml"
analysis = "modes"
collect = ["frequencies:1"]

[options]
count = 2

[[parameter]]
path = "rotor.s.disk.disk.mass"
values = {masses}

[[parameter]]
path = "rotor.s.element.1.outer_diameter"
label = "shaft diameter, m"
values = [0.02, 0.025]
"#
        ),
    )
}

/// The table of a grid of Jeffcott rotors holds each one's natural frequency (to 0.1%), the
/// parameters in grid order, and a heat map is drawn for the two parameters.
#[test]
fn a_study_collects_each_jeffcott_rotors_natural_frequency() {
    let dir = fresh("jeffcott");
    let study = jeffcott_study(&dir, "[6.0, 12.0, 24.0]");
    let out = dir.join("out");
    let o = rotorscope(&[
        "study",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let csv = read(&out.join("study.csv"));
    let mut lines = csv.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let (cm, cd, cf) = (
        col("rotor.s.disk.disk.mass"),
        col("rotor.s.element.1.outer_diameter"),
        col("mode1_hz"),
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 6);
    let want_order = [
        (6.0, 0.02),
        (6.0, 0.025),
        (12.0, 0.02),
        (12.0, 0.025),
        (24.0, 0.02),
        (24.0, 0.025),
    ];
    for (r, (m, d)) in rows.iter().zip(want_order) {
        assert_eq!(r[1], "ok");
        assert_eq!(r[cm].parse::<f64>().unwrap(), m);
        assert_eq!(r[cd].parse::<f64>().unwrap(), d);
        let f: f64 = r[cf].parse().unwrap();
        let want = jeffcott_hz(m, d);
        assert!(
            (f / want - 1.0).abs() < 1e-3,
            "m {m}, d {d}: {f} Hz, want {want}"
        );
    }
    assert!(out.join("figures/mode1_hz.png").exists());
    assert!(out.join("figures/mode1_hz.svg").exists());
    // Each case keeps its scenario whole, with its values written in.
    let sc = read(&out.join("cases/00003/scenario.toml"));
    assert!(
        sc.contains("mass = 12.0") && sc.contains("outer_diameter = 0.025"),
        "{sc}"
    );
    assert!(out.join("cases/00003/modes.json").exists());
}

/// Two shards merged, a resumed run and a whole run give the same tables, byte for byte; a
/// resumed run runs only the unfinished case.
#[test]
fn sharded_resumed_and_whole_runs_give_identical_tables() {
    let dir = fresh("shards");
    let study = dir.join("small.toml");
    std::fs::write(&study, small_sweep_study("small")).unwrap();
    let s = study.to_str().unwrap();
    let whole = dir.join("whole");
    let o = rotorscope(&[
        "study",
        s,
        "--out",
        whole.to_str().unwrap(),
        "--workers",
        "2",
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let sharded = dir.join("sharded");
    let sh = sharded.to_str().unwrap();
    for shard in ["0/3", "2/3", "1/3"] {
        let o = rotorscope(&["study", s, "--out", sh, "--shard", shard, "--workers", "1"]);
        assert!(o.status.success(), "{}", said(&o));
        assert!(
            !sharded.join("study.csv").exists(),
            "a shard does not write the tables"
        );
    }
    let o = rotorscope(&["study", "merge", sh]);
    assert!(o.status.success(), "{}", said(&o));
    for f in ["study.csv", "study.json"] {
        assert_eq!(read(&whole.join(f)), read(&sharded.join(f)), "{f}");
    }
    // An interrupted case: its case.json says running, its outputs are gone.
    let case5 = sharded.join("cases/00005");
    let rec =
        read(&case5.join("case.json")).replace("\"status\": \"ok\"", "\"status\": \"running\"");
    std::fs::write(case5.join("case.json"), rec).unwrap();
    std::fs::remove_file(case5.join("sweep.json")).unwrap();
    let log0 = std::fs::metadata(sharded.join("cases/00000/log.txt"))
        .unwrap()
        .modified()
        .unwrap();
    let o = rotorscope(&["study", "merge", sh]);
    assert!(!o.status.success(), "merge with a missing case must fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("cases 5 are not finished"), "{err}");
    assert!(read(&sharded.join("study.csv")).contains("00005,missing"));
    let o = rotorscope(&["study", s, "--out", sh]);
    assert!(o.status.success(), "{}", said(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("1 ran (1 ok, 0 failed), 7 finished earlier"),
        "{text}"
    );
    let log0_after = std::fs::metadata(sharded.join("cases/00000/log.txt"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(log0, log0_after, "a finished case was run again");
    for f in ["study.csv", "study.json"] {
        assert_eq!(
            read(&whole.join(f)),
            read(&sharded.join(f)),
            "{f} after resuming"
        );
    }
}

/// Another study's folder, or another study's case folder, is refused and left as it was.
#[test]
fn another_studys_folders_are_never_overwritten() {
    let dir = fresh("foreign");
    let a = dir.join("a.toml");
    std::fs::write(&a, small_sweep_study("a")).unwrap();
    let b = dir.join("b.toml");
    std::fs::write(
        &b,
        small_sweep_study("a").replace("to = 9e-5", "to = 1.2e-4"),
    )
    .unwrap();
    let out = dir.join("out");
    let o = rotorscope(&["study", a.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", said(&o));
    let before = read(&out.join("study.csv"));
    let o = rotorscope(&["study", b.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("holds another study"), "{err}");
    assert_eq!(before, read(&out.join("study.csv")));
    // A case folder of study a placed in study b's folder.
    let out_b = dir.join("out-b");
    std::fs::create_dir_all(out_b.join("cases")).unwrap();
    let o = rotorscope(&[
        "study",
        b.to_str().unwrap(),
        "--out",
        out_b.to_str().unwrap(),
        "--shard",
        "0/8",
    ]);
    assert!(
        !o.status.success(),
        "a cases/ folder without study.toml is not a study's"
    );
    std::fs::remove_dir_all(out_b.join("cases")).unwrap();
    let o = rotorscope(&[
        "study",
        b.to_str().unwrap(),
        "--out",
        out_b.to_str().unwrap(),
        "--shard",
        "1/8",
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let stray = read(&out.join("cases/00000/case.json"));
    std::fs::create_dir_all(out_b.join("cases/00000")).unwrap();
    std::fs::write(out_b.join("cases/00000/case.json"), &stray).unwrap();
    let o = rotorscope(&[
        "study",
        b.to_str().unwrap(),
        "--out",
        out_b.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("belongs to another study"), "{err}");
    assert_eq!(stray, read(&out_b.join("cases/00000/case.json")));
    assert!(
        !out_b.join("cases/00002").exists(),
        "nothing runs once a foreign folder is found"
    );
}

/// A value the scenario refuses fails its case, named with its parameters; the other cases
/// run, the table records the failure, and the command fails.
#[test]
fn a_failed_case_is_recorded_and_the_study_goes_on() {
    let dir = fresh("failed");
    let study = jeffcott_study(&dir, "[12.0, -1.0]");
    let out = dir.join("out");
    let o = rotorscope(&[
        "study",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success(), "{}", said(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("case 00002 (rotor.s.disk.disk.mass=-1.0"),
        "{err}"
    );
    assert!(err.contains("2 of 4 cases failed"), "{err}");
    let csv = read(&out.join("study.csv"));
    let rows: Vec<&str> = csv.lines().filter(|l| l.starts_with("0000")).collect();
    assert_eq!(rows.len(), 4);
    assert!(rows[0].starts_with("00000,ok,12.0,0.02,"), "{}", rows[0]);
    assert!(
        rows[2].starts_with("00002,failed,-1.0,0.02,"),
        "{}",
        rows[2]
    );
    assert!(rows[2].contains("mass"), "{}", rows[2]);
}

/// Bad input: each is refused with a message naming the file, field or flag and the value,
/// and nothing is written.
#[test]
fn bad_study_input_is_refused_clearly_and_writes_nothing() {
    let dir = fresh("bad");
    let base = small_sweep_study("bad");
    let cases: Vec<(String, &str)> = vec![
        (
            base.replace("rotor.LP.disk.disk 1.node", "rotor.LP.disk.disk 9.node"),
            "parameter[1].path = rotor.LP.disk.disk 9.node: 'disk' has no item named 'disk 9'",
        ),
        (
            base.replace("values = [3, 4]", "values = []"),
            "the list is empty",
        ),
        (
            base.replace("count = 4", "count = 0"),
            "count = 0: rotor.LP.disk.disk 1.eccentricity",
        ),
        (
            base.replace("analysis = \"sweep\"", "analysis = \"sweeep\""),
            "analysis = sweeep",
        ),
        (
            base.replace("step = 50", "stepp = 50"),
            "[options] for sweep: unexpected argument '--stepp'",
        ),
        (base.replace("step = 50", "out = \"x\""), "options.out"),
        (
            base.replace("\"joint\"", "\"critical_speeds\""),
            "sweep does not collect this",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let study = dir.join(format!("s{i}.toml"));
        std::fs::write(&study, text).unwrap();
        let out = dir.join(format!("out{i}"));
        let o = rotorscope(&[
            "study",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "case {i} must fail");
        assert!(err.contains(want), "case {i}: want {want:?} in {err}");
        assert!(
            err.contains(study.to_str().unwrap()),
            "case {i} names the file: {err}"
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists(), "case {i} wrote {}", out.display());
    }
    let good = dir.join("good.toml");
    std::fs::write(&good, &base).unwrap();
    let out = dir.join("out-flags");
    let g = good.to_str().unwrap();
    let o_ = out.to_str().unwrap();
    for (args, want) in [
        (
            vec!["study", g, "--out", o_, "--shard", "3/2"],
            "--shard 3/2: shard 3 does not exist",
        ),
        (
            vec!["study", g, "--out", o_, "--shard", "1/0"],
            "--shard 1/0: N must be 1 or more",
        ),
        (
            vec!["study", g, "--out", o_, "--workers", "0"],
            "--workers 0",
        ),
        (
            vec!["study", "slurm", g, "--out", o_, "--shards", "9"],
            "--shards 9: give 1 to 8",
        ),
        (
            vec!["study", "slurm", g, "--out", o_, "--partition", "a b"],
            "--partition a b",
        ),
        (
            vec!["study", "slurm", g, "--out", o_, "--time", "1h;x"],
            "--time 1h;x",
        ),
        (vec!["study", "merge", o_], "no study.toml"),
    ] {
        let o = rotorscope(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?}");
        assert!(err.contains(want), "{args:?}: want {want:?} in {err}");
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
    // No Slurm on the PATH: say how to run here instead.
    let o = rotorscope_in(
        &["study", "slurm", g, "--out", o_, "--submit"],
        &[("PATH", "/nonexistent")],
        None,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("sbatch is not on the PATH"), "{err}");
    assert!(
        err.contains(&format!("rotorscope study {g} --out {o_}")),
        "{err}"
    );
    assert!(!out.exists());
}

/// Random and Latin-hypercube designs are the same cases on every run (seeded), and a study
/// over three parameters draws a row of scatter panels per quantity.
#[test]
fn seeded_designs_repeat_and_three_parameters_give_scatter_panels() {
    let dir = fresh("lhs");
    std::fs::write(dir.join("jeffcott.toml"), JEFFCOTT).unwrap();
    let text = r#"name = "lhs"
scenario = "jeffcott.toml"
analysis = "modes"
collect = ["frequencies:1"]

[design]
kind = "lhs"
samples = 6
seed = 4

[[parameter]]
path = "rotor.s.disk.disk.mass"
distribution = "uniform"
low = 6.0
high = 24.0

[[parameter]]
path = "rotor.s.element.1.outer_diameter"
distribution = "normal"
mean = 0.02
sd = 0.001

[[parameter]]
path = "bearing.a.kxx"
values = [5e6, 1e7]
"#;
    let study = dir.join("lhs.toml");
    std::fs::write(&study, text).unwrap();
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let o = rotorscope(&[
            "study",
            study.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", said(&o));
    }
    assert_eq!(read(&a.join("study.csv")), read(&b.join("study.csv")));
    let csv = read(&a.join("study.csv"));
    let masses: Vec<f64> = csv
        .lines()
        .filter(|l| l.starts_with("0000"))
        .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
        .collect();
    let mut strata: Vec<usize> = masses.iter().map(|m| ((m - 6.0) / 3.0) as usize).collect();
    strata.sort();
    assert_eq!(
        strata,
        vec![0, 1, 2, 3, 4, 5],
        "one mass per sixth of the range: {masses:?}"
    );
    assert!(a.join("figures/mode1_hz.png").exists());
    assert!(a.join("figures/scatter_matrix.png").exists());
    assert!(a.join("figures/scatter_matrix.svg").exists());
}

/// A case's quantities are the command's own results: case 00005 of the small study (disk 1
/// at node 4, e1 = 5e-5 m) has the peak that `rotorscope sweep` with those values finds.
#[test]
fn a_cases_quantities_are_what_its_command_gives_directly() {
    let dir = fresh("direct");
    let study = dir.join("small.toml");
    std::fs::write(&study, small_sweep_study("small")).unwrap();
    let out = dir.join("out");
    let o = rotorscope(&[
        "study",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let direct = dir.join("direct");
    let o = rotorscope(&[
        "sweep",
        "--from",
        "1400",
        "--to",
        "1700",
        "--step",
        "50",
        "--settle",
        "0.1",
        "--first-settle",
        "0.5",
        "--record",
        "0.2",
        "--chunks",
        "1",
        "--set",
        "rotor.LP.disk.disk 1.node=4",
        "--set",
        "rotor.LP.disk.disk 1.eccentricity=5e-5",
        "--out",
        direct.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let sweep: serde_json::Value = serde_json::from_str(&read(&direct.join("sweep.json"))).unwrap();
    let peak = &sweep["peaks"][0];
    let case: serde_json::Value =
        serde_json::from_str(&read(&out.join("cases/00005/case.json"))).unwrap();
    assert_eq!(case["parameters"][1][1], "5e-5");
    assert_eq!(case["quantities"][0].as_f64(), peak["rpm"].as_f64());
    assert_eq!(
        case["quantities"][1].as_f64(),
        peak["amplitude_m"].as_f64().map(|a| a * 1e6)
    );
    // The case's own sweep.json holds the same rows as the direct run's.
    let mine: serde_json::Value =
        serde_json::from_str(&read(&out.join("cases/00005/sweep.json"))).unwrap();
    assert_eq!(mine["rows"], sweep["rows"]);
    // The last column counts the speeds the sweep marked not steady (0.1 s settles: some are).
    let unsteady = sweep["not_steady_rpm"].as_array().map(Vec::len).unwrap();
    assert!(unsteady > 0, "{sweep}");
    assert_eq!(case["quantities"][6].as_f64(), Some(unsteady as f64));
}

/// An unbalance study of the Jeffcott rotor: its one resonance is at the critical speed (to
/// 0.5%; damping ratio about 0.2%), seen once however many nodes show it, and its amplitude is
/// proportional to the eccentricity (the response is linear).
#[test]
fn an_unbalance_study_finds_the_jeffcott_critical_and_a_linear_amplitude() {
    let dir = fresh("unbalance");
    std::fs::write(dir.join("jeffcott.toml"), JEFFCOTT).unwrap();
    let study = dir.join("ub.toml");
    std::fs::write(
        &study,
        r#"name = "jeffcott unbalance"
scenario = "jeffcott.toml"
analysis = "unbalance"
collect = ["peaks:2"]

[options]
from = 600
to = 1600
step = 5
node = ["s:2", "s:1"]

[[parameter]]
path = "rotor.s.disk.disk.eccentricity"
values = [1e-5, 2e-5]
"#,
    )
    .unwrap();
    let out = dir.join("out");
    let o = rotorscope(&[
        "study",
        study.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", said(&o));
    let csv = read(&out.join("study.csv"));
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .filter(|l| l.starts_with("0000"))
        .map(|l| l.split(',').collect())
        .collect();
    let crit = jeffcott_hz(12.0, 0.02) * 60.0;
    let (r0, a0): (f64, f64) = (rows[0][3].parse().unwrap(), rows[0][4].parse().unwrap());
    let a1: f64 = rows[1][4].parse().unwrap();
    assert!(
        (r0 / crit - 1.0).abs() < 5e-3,
        "peak at {r0} rpm, critical {crit} rpm"
    );
    assert_eq!(rows[0][5], "", "one resonance, one peak: {:?}", rows[0]);
    assert!((a1 / a0 - 2.0).abs() < 1e-9, "amplitudes {a0}, {a1}");
}
