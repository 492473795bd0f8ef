//! The viewer's controls, driven without a window: a control changes what the simulation
//! receives, and invalid values are refused with a message naming the field and value.

use rotorscope::model::presets;
use rotorscope::sim::{Command, Pace};
use rotorscope::ui::state::{Action, PaceChoice, ViewerState};

fn viewer() -> ViewerState {
    let model = presets::load("paper-study", &[]).unwrap();
    ViewerState::new(model, "preset paper-study".into(), 1530.0)
}

#[test]
fn setting_the_speed_sends_a_ramp_to_it() {
    let mut v = viewer();
    v.controls.rpm = "2000".into();
    v.controls.ramp_rate = "250".into();
    let o = v.apply(Action::ApplySpeed);
    match o.commands.as_slice() {
        [Command::Speed { to_rpm, rate }] => {
            assert_eq!(*to_rpm, 2000.0);
            assert_eq!(*rate, 250.0);
        }
        c => panic!("{c:?}"),
    }
    assert_eq!(v.target_rpm, 2000.0);
    assert!(!v.message.as_ref().unwrap().1, "no error");
}

#[test]
fn invalid_speeds_are_refused_with_a_message_and_nothing_is_sent() {
    for (text, needle) in [
        ("abc", "'abc' is not a number"),
        ("-5", "outside 0 to 60000"),
        ("", "'' is not a number"),
    ] {
        let mut v = viewer();
        v.controls.rpm = text.into();
        let o = v.apply(Action::ApplySpeed);
        assert!(o.commands.is_empty(), "{text}: nothing sent");
        let (m, err) = v.message.clone().unwrap();
        assert!(err && m.contains("ωH") && m.contains(needle), "{text}: {m}");
        assert_eq!(v.target_rpm, 1530.0, "{text}: target unchanged");
    }
    // Too fast for the scenario's time step: the solver's own check, named.
    let mut v = viewer();
    v.controls.rpm = "50000".into();
    assert!(v.apply(Action::ApplySpeed).commands.is_empty());
    assert!(v.message.unwrap().0.contains("dt"));
}

#[test]
fn physics_changes_go_live_with_the_new_values() {
    let mut v = viewer();
    v.controls.eccentricity_um = "60".into();
    v.controls.phase_deg = "90".into();
    v.controls.phi0_urad = "12".into();
    v.controls.xi1 = "0.02".into();
    let o = v.apply(Action::ApplyPhysics);
    assert!(!o.rebuild_scene, "live: same mesh, no restart");
    let [Command::Update(m)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    let d = &m.rotors[0].disks[0];
    assert!((d.eccentricity - 60e-6).abs() < 1e-15);
    assert!((d.phase - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    let (_, _, j) = m.first_joint().unwrap();
    assert!((j.phi0 - 12e-6).abs() < 1e-15);
    assert!(matches!(
        m.rotors[1].damping,
        rotorscope::model::DampingModel::Modal { xi1, .. } if (xi1 - 0.02).abs() < 1e-15
    ));
}

#[test]
fn a_softer_first_stage_is_refused() {
    let mut v = viewer();
    v.controls.k_theta2 = "1e8".into();
    assert!(v.apply(Action::ApplyPhysics).commands.is_empty());
    let (m, err) = v.message.unwrap();
    assert!(err && m.contains("kθ2") && m.contains("100000000"), "{m}");
}

#[test]
fn moving_disk_1_restarts_from_rest_with_a_new_scene() {
    let mut v = viewer();
    let o = v.apply(Action::SetDisk1Node(5));
    assert!(o.rebuild_scene);
    let [Command::Restart(m, _)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    assert_eq!(m.rotors[0].disks[0].node, 4, "node 5 (P3) is index 4");
    assert!(v.message.unwrap().0.contains("restarted"));
    let mut v = viewer();
    assert!(v.apply(Action::SetDisk1Node(99)).commands.is_empty());
}

#[test]
fn pace_and_stepping_follow_the_controls() {
    let mut v = viewer();
    v.controls.pace = PaceChoice::SlowMotion;
    v.controls.slow_motion = "10".into();
    match v.apply(Action::ApplyPace).commands.as_slice() {
        // 1/240 s of wall time per frame at 10× slow motion, dt = 62.5 µs: 7 steps.
        [Command::Pace(Pace::SlowMotion(f), 7)] => assert_eq!(*f, 10.0),
        c => panic!("{c:?}"),
    }
    v.controls.slow_motion = "0".into();
    assert!(v.apply(Action::ApplyPace).commands.is_empty());
    // Stepping needs a pause first.
    assert!(v.apply(Action::Step).commands.is_empty());
    assert!(matches!(
        v.apply(Action::TogglePause).commands.as_slice(),
        [Command::Pause(true)]
    ));
    assert!(matches!(
        v.apply(Action::Step).commands.as_slice(),
        [Command::Step]
    ));
}

#[test]
fn the_ratio_changes_the_lp_speed_live() {
    let mut v = viewer();
    v.controls.ratio = "1.5".into();
    let o = v.apply(Action::ApplyRatio);
    let [Command::Update(m)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    assert!((m.rotors[0].speed_ratio / m.rotors[1].speed_ratio - 1.5).abs() < 1e-12);
    v.controls.ratio = "0".into();
    assert!(v.apply(Action::ApplyRatio).commands.is_empty());
}

#[test]
fn a_finer_mesh_restarts_with_the_parts_in_place() {
    let mut v = viewer();
    let o = v.apply(Action::SetMesh(2));
    assert!(o.rebuild_scene);
    let [Command::Restart(m, _)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    assert_eq!(m.n_nodes(), v.base.refined(2).n_nodes());
    assert!(m.n_nodes() > v.base.n_nodes());
    // Live changes after it go to the refined model, with the same DOF.
    v.controls.eccentricity_um = "45".into();
    let o = v.apply(Action::ApplyPhysics);
    let [Command::Update(u)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    assert_eq!(u.n_dof(), m.n_dof());
    assert!((u.rotors[0].disks[0].eccentricity - 45e-6).abs() < 1e-15);
    // Disk 1's node is in the original numbering (P3 = node 5), placed on the fine mesh.
    let o = v.apply(Action::SetDisk1Node(5));
    let [Command::Restart(m, _)] = o.commands.as_slice() else {
        panic!("{:?}", o.commands);
    };
    let z = |m: &rotorscope::model::Model| m.rotors[0].node_z[m.rotors[0].disks[0].node];
    assert!((z(m) - v.base.rotors[0].node_z[4]).abs() < 1e-12);
    assert!(v.apply(Action::SetMesh(0)).commands.is_empty());
}
