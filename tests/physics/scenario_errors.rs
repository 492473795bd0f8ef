//! Bad scenario input gets an error naming the file, line, field and value, never a panic.

use rotorscope::model::presets;
use rotorscope::model::scenario::{parse, parse_with_overrides};

const BASE: &str = r#"name = "t"
[[rotor]]
name = "A"
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }

[[rotor.element]]
length = 0.1
outer_diameter = 0.02
repeat = 4

[[rotor.disk]]
name = "d"
node = 3
mass = 2.0
jd = 0.01
jp = 0.02

[[bearing]]
name = "b1"
kind = "hertz"
rotor = "A"
node = 1
n_balls = 8
outer_race_radius = 0.06
inner_race_radius = 0.04
kc = 1e10
clearance = 1e-6
"#;

fn err(src: &str) -> String {
    parse("case.toml", src)
        .expect_err("must be rejected")
        .to_string()
}

fn has_all(msg: &str, parts: &[&str]) {
    for p in parts {
        assert!(msg.contains(p), "{msg:?} lacks {p:?}");
    }
}

#[test]
fn the_base_case_is_valid() {
    let m = parse("case.toml", BASE).unwrap();
    assert_eq!(m.n_dof(), 20);
}

#[test]
fn negative_length() {
    let msg = err(&BASE.replace("length = 0.1", "length = -0.1"));
    has_all(
        &msg,
        &[
            "case.toml:6:",
            "rotor[A].element[1].length",
            "-0.1",
            "greater than 0",
        ],
    );
}

#[test]
fn inner_diameter_not_below_outer() {
    let msg = err(&BASE.replace(
        "outer_diameter = 0.02",
        "outer_diameter = 0.02\ninner_diameter = 0.03",
    ));
    has_all(
        &msg,
        &[
            "case.toml:6:",
            "inner_diameter",
            "0.03",
            "below the outer diameter",
        ],
    );
}

#[test]
fn node_that_does_not_exist() {
    let msg = err(&BASE.replace("node = 3", "node = 9"));
    has_all(
        &msg,
        &["case.toml:11:", "disk[d].node", "9", "nodes 1 to 5"],
    );
    let msg = err(&BASE.replace("rotor = \"A\"", "rotor = \"LP\""));
    has_all(
        &msg,
        &[
            "case.toml:18:",
            "bearing[b1].node",
            "\"LP\"",
            "no such rotor",
        ],
    );
}

#[test]
fn disk_of_zero_mass() {
    let msg = err(&BASE.replace("mass = 2.0", "mass = 0.0"));
    has_all(&msg, &["case.toml:11:", "disk[d].mass", "greater than 0"]);
}

#[test]
fn negative_clearance() {
    let msg = err(&BASE.replace("clearance = 1e-6", "clearance = -1e-6"));
    has_all(
        &msg,
        &[
            "case.toml:18:",
            "bearing[b1].clearance",
            "-0.000001",
            "0 or greater",
        ],
    );
}

#[test]
fn joint_with_phi0_not_positive() {
    let joint = "[[rotor.element]]\nkind = \"bolted_joint\"\nks = 1e9\nk_theta1 = 1e6\nk_theta2 = 1e5\nphi0 = 0.0\n\n[[rotor.disk]]";
    let msg = err(&BASE.replacen("[[rotor.disk]]", joint, 1));
    has_all(
        &msg,
        &["case.toml:11:", "element[2].phi0", "= 0", "greater than 0"],
    );
}

#[test]
fn a_mesh_too_fine_for_the_dense_solver_is_refused_before_it_is_built() {
    let limit = rotorscope::model::scenario::MAX_ELEMENTS_PER_ROTOR;
    // 10⁹ elements once asked for ~100 GB and was killed for memory.
    let msg = err(&BASE.replace("repeat = 4", "repeat = 1000000000"));
    has_all(
        &msg,
        &[
            "case.toml:9:",
            "rotor[A].element[1].repeat",
            "1000000000",
            &format!("more than {limit} elements"),
        ],
    );
    // The limit counts every entry: two entries that each fit but not together.
    let two = BASE.replace(
        "repeat = 4",
        &format!(
            "repeat = {}\n\n[[rotor.element]]\nlength = 0.1\nouter_diameter = 0.02\nrepeat = 2",
            limit - 1
        ),
    );
    has_all(
        &err(&two),
        &[
            "case.toml:14:",
            "element[2].repeat",
            "= 2",
            &format!("({} before this entry)", limit - 1),
        ],
    );
    // Exactly the limit is accepted.
    let at = BASE.replace("repeat = 4", &format!("repeat = {limit}"));
    assert_eq!(parse("case.toml", &at).unwrap().n_dof(), 4 * (limit + 1));
}

#[test]
fn unknown_key() {
    let msg = err(&BASE.replace("repeat = 4", "repeat = 4\nlenght = 3"));
    has_all(&msg, &["case.toml:10:", "unknown field", "lenght"]);
}

#[test]
fn time_step_that_cannot_resolve_the_speed() {
    let src = format!("{BASE}\n[speed]\nrpm = 30000\n[integrator]\ndt = 1e-3\n");
    let msg = err(&src);
    has_all(&msg, &["integrator.dt", "0.001", "cannot resolve", "Hz"]);
}

#[test]
fn wrong_type_and_syntax() {
    let msg = err(&BASE.replace("mass = 2.0", "mass = \"heavy\""));
    has_all(&msg, &["case.toml:14:", "expected"]);
    let msg = err(&BASE.replace("name = \"d\"", "name = \"d"));
    has_all(&msg, &["case.toml:12:"]);
}

#[test]
fn overrides_select_by_name_and_report_bad_paths() {
    let m = parse_with_overrides("case.toml", BASE, &["rotor.A.disk.d.node=2".into()]).unwrap();
    assert_eq!(m.rotors[0].disks[0].node, 1);
    let e = parse_with_overrides("case.toml", BASE, &["rotor.B.disk.d.node=2".into()]).unwrap_err();
    has_all(
        &e.to_string(),
        &["--set rotor.B.disk.d.node", "no item named 'B'"],
    );
    // The value is validated like the file's own, with the file's line.
    let e = parse_with_overrides("case.toml", BASE, &["rotor.A.disk.d.node=7".into()]).unwrap_err();
    has_all(&e.to_string(), &["case.toml:11:", "disk[d].node", "7"]);
}

#[test]
fn every_preset_loads_and_unknown_presets_are_named() {
    for p in presets::PRESETS {
        presets::load(p.name, &[]).unwrap_or_else(|e| panic!("{}: {e}", p.name));
    }
    let e = presets::load("paper", &[]).unwrap_err().to_string();
    has_all(&e, &["no such preset", "paper-study"]);
    let p2 = presets::load("paper-study-p2", &[]).unwrap();
    let d1 = p2.rotors[0]
        .disks
        .iter()
        .find(|d| d.name == "disk 1")
        .unwrap();
    assert_eq!(d1.node, 3, "P2 is LP node 4 (0-based 3)");
}

#[test]
fn record_dof_must_be_named() {
    let msg = err(&format!("{BASE}\n[record]\ndof = [\"x\", \"z\"]\n"));
    has_all(&msg, &["record.dof", "\"z\"", "allowed"]);
    let ok = parse(
        "case.toml",
        &format!("{BASE}\n[record]\ndof = [\"beta\"]\n"),
    )
    .unwrap();
    assert_eq!(ok.record.dofs, vec![3]);
}
