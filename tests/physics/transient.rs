//! The Newmark–Newton integrator against known answers: energy conservation, second-order
//! convergence, the frequency-domain unbalance response, ball-pass frequencies, the joint's
//! bilinear law, determinism, and clear failures.

use crate::common;

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use rotorscope::analysis::spectrum::amplitude_spectrum;
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::model::{BearingKind, Model, presets};
use rotorscope::rpm_to_rad_s;
use rotorscope::solver::assembly::{AssemblyOptions, System};
use rotorscope::solver::newmark::{Integrator, SolverError, SpeedProfile};

fn friswell(extra: &[&str]) -> Model {
    let set: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    presets::load("friswell-5-9-1", &set).unwrap()
}

/// A free vibration from the first (non-rotating) mode shape, 0.1 mm at its largest, so that
/// only well-resolved low modes are excited.
fn initial_state(model: &Model) -> (DVector<f64>, DVector<f64>) {
    let sys = System::assemble(model, AssemblyOptions::LINEAR).unwrap();
    let (m, k, _) = sys.dense();
    let l = m.clone().cholesky().unwrap().l();
    let linv = l.clone().try_inverse().unwrap();
    let a = &linv * &k * linv.transpose();
    let eig = nalgebra::SymmetricEigen::new((&a + a.transpose()) * 0.5);
    let i = eig.eigenvalues.imin();
    let phi = linv.transpose() * eig.eigenvectors.column(i);
    let q = &phi * (1e-4 / phi.amax());
    (q, DVector::zeros(model.n_dof()))
}

#[test]
fn undamped_average_acceleration_conserves_energy_with_gyroscopics() {
    let model = friswell(&[]);
    let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm: 4000.0 }).unwrap();
    let (q, v) = initial_state(&model);
    integ.set_state(&q, &v).unwrap();
    let e0 = integ.linear_energy();
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        integ.step().unwrap();
        worst = worst.max((integ.linear_energy() - e0).abs() / e0);
    }
    assert!(worst < 1e-10, "energy drift {worst:e}");
}

/// Displacements x, y of the two disks at `t_end`.
fn x_at(model: &Model, dt: f64, t_end: f64) -> DVector<f64> {
    let mut m = model.clone();
    m.integrator.dt = dt;
    let mut integ = Integrator::new(&m, SpeedProfile::Constant { rpm: 4000.0 }).unwrap();
    let (q, v) = initial_state(&m);
    integ.set_state(&q, &v).unwrap();
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        integ.step().unwrap();
    }
    let q = integ.q();
    DVector::from_vec(vec![q[8], q[9], q[16], q[17]])
}

#[test]
fn newmark_converges_at_second_order_in_dt() {
    let model = friswell(&[]);
    let t_end = 0.04;
    let reference = x_at(&model, 0.04 / 25_600.0, t_end);
    let errors: Vec<f64> = [0.04 / 400.0, 0.04 / 800.0, 0.04 / 1600.0]
        .iter()
        .map(|&dt| (x_at(&model, dt, t_end) - &reference).amax())
        .collect();
    for w in errors.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (3.6..4.4).contains(&ratio),
            "error ratio {ratio} (errors {errors:?})"
        );
    }
}

#[test]
fn linear_steady_state_matches_the_harmonic_unbalance_response() {
    // Friswell's rotor with damped bearings and 1e-4 m eccentricity on disk 1, at 3000 rpm.
    let model = friswell(&[
        "bearing.bearing 1.cxx=4000",
        "bearing.bearing 1.cyy=4000",
        "bearing.bearing 2.cxx=4000",
        "bearing.bearing 2.cyy=4000",
        "rotor.shaft.disk.disk 1.eccentricity=1e-4",
        "rotor.shaft.disk.disk 1.phase_deg=30",
        "integrator.dt=5e-5",
    ]);
    let rpm = 3000.0;
    let w = rpm_to_rad_s(rpm);
    // Frequency domain: (K − Ω²M + iΩ(C + ΩG)) Q = F, Fx = m e Ω² e^{iφ}, Fy = −i Fx.
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    let (m, k, c) = sys.dense();
    let g = sys.gyroscopic_dense(&[w]);
    let n = model.n_dof();
    let a = DMatrix::from_fn(n, n, |i, j| {
        Complex64::new(k[(i, j)] - w * w * m[(i, j)], w * (c[(i, j)] + g[(i, j)]))
    });
    let disk = &model.rotors[0].disks[0];
    let dof = disk.node * 4;
    let fx = Complex64::from_polar(disk.body.mass * disk.eccentricity * w * w, disk.phase);
    let mut f = DVector::from_element(n, Complex64::new(0.0, 0.0));
    f[dof] = fx;
    f[dof + 1] = fx * Complex64::new(0.0, -1.0);
    let qf = a.lu().solve(&f).unwrap();
    // Time domain: run 4 s, fit x = A cos Ωt + B sin Ωt over the last 50 revolutions.
    let spec = RunSpec {
        duration: 4.0,
        ..RunSpec::constant(&model, rpm)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none());
    let t = rec.column("t_s").unwrap();
    let label = format!("{}_x_m", model.node_label(model.node(0, disk.node)));
    let x = rec.column(&label).unwrap();
    let start = t.len() - (50.0 * 60.0 / rpm / model.integrator.dt).round() as usize;
    let (mut cc, mut cs, mut ss, mut xc, mut xs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for i in start..t.len() {
        let (s, co) = (w * t[i]).sin_cos();
        cc += co * co;
        cs += co * s;
        ss += s * s;
        xc += x[i] * co;
        xs += x[i] * s;
    }
    let det = cc * ss - cs * cs;
    let (ca, cb) = ((xc * ss - xs * cs) / det, (xs * cc - xc * cs) / det);
    // x = Re(Q e^{iΩt}) = Re(Q) cos − Im(Q) sin.
    let q_time = Complex64::new(ca, -cb);
    let q_freq = qf[dof];
    let amp_err = (q_time.norm() - q_freq.norm()).abs() / q_freq.norm();
    let phase_err = (q_time / q_freq).arg().abs();
    assert!(
        amp_err < 5e-3,
        "amplitude {} vs {} ({amp_err:e})",
        q_time.norm(),
        q_freq.norm()
    );
    assert!(phase_err < 5e-3, "phase off by {phase_err} rad");
}

fn spectrum_peak_near(signal: &[f64], dt: f64, f: f64) -> (f64, f64, f64) {
    let s = amplitude_spectrum(signal, dt);
    let df = s.resolution();
    let (fp, ap) = s.peak_in(f - 3.0 * df, f + 3.0 * df).unwrap();
    // Background: the median amplitude within ±20 bins, the peak's neighbourhood excluded.
    let mut around: Vec<f64> = s
        .freq_hz
        .iter()
        .zip(&s.amplitude)
        .filter(|(ff, _)| (**ff - f).abs() > 4.0 * df && (**ff - f).abs() < 20.0 * df)
        .map(|(_, a)| *a)
        .collect();
    around.sort_by(f64::total_cmp);
    (fp, ap, around[around.len() / 2])
}

#[test]
fn a_loaded_hertz_bearing_shows_its_ball_pass_frequency_without_unbalance() {
    // paper-study without unbalance, under gravity, at 3000 rpm: ground bearing 1 (8 balls,
    // outer race fixed) excites at Nb·ωi·r/(R+r); the intershaft bearing 4 (9 balls) at
    // Nb·(ωL r + ωH R)/(R+r), the mixed cage speed, and not at its fixed-outer-race value.
    let mut set: Vec<String> = ["disk 1", "disk 2"]
        .iter()
        .map(|d| format!("rotor.LP.disk.{d}.eccentricity=0"))
        .collect();
    set.extend(
        ["disk 3", "disk 4"]
            .iter()
            .map(|d| format!("rotor.HP.disk.{d}.eccentricity=0")),
    );
    set.push("gravity.enabled=true".into());
    let model = presets::load("paper-study", &set).unwrap();
    let rpm = 3000.0;
    let spec = RunSpec {
        duration: 1.5,
        record_from: 0.5,
        ..RunSpec::constant(&model, rpm)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none(), "{err:?}");
    let dt = model.integrator.dt;
    let w = rpm_to_rad_s(rpm);
    let bpf = |name: &str, _mixed: bool| {
        let b = model.bearings.iter().find(|b| b.name == name).unwrap();
        let BearingKind::Hertz(h) = &b.kind else {
            panic!()
        };
        let (wi, wo) = model.race_speeds(b, w);
        h.ball_pass(wi, wo) / std::f64::consts::TAU
    };
    let f1 = bpf("bearing 1", true);
    let (fp, ap, bg) = spectrum_peak_near(rec.column("bearing 1_fy_N").unwrap(), dt, f1);
    assert!(
        (fp - f1).abs() <= 1.5 && ap > 20.0 * bg,
        "bearing 1: {fp} Hz ({ap} vs {bg}), want {f1}"
    );
    let f4 = bpf("bearing 4", true);
    let y4 = rec.column("bearing 4_fy_N").unwrap();
    let (fp, ap, bg) = spectrum_peak_near(y4, dt, f4);
    assert!(
        (fp - f4).abs() <= 1.5 && ap > 5.0 * bg,
        "bearing 4: {fp} Hz ({ap} vs {bg}), want {f4}"
    );
}

#[test]
fn an_intershaft_ball_bearing_excites_at_its_mixed_cage_speed_only() {
    // Two rotors on linear bearings, joined by one Hertz intershaft bearing, under gravity and
    // without unbalance: its only line is Nb·(ωi r + ωo R)/(R + r), not Nb·ωi r/(R + r).
    let src = r#"
name = "intershaft"
[gravity]
enabled = true
[[rotor]]
name = "A"
speed_ratio = 1.3
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }
[[rotor.element]]
length = 0.1
outer_diameter = 0.03
repeat = 6
[[rotor]]
name = "B"
z_start = 0.3
material = { E = 2.1e11, nu = 0.3, rho = 7800.0 }
[[rotor.element]]
length = 0.1
outer_diameter = 0.06
inner_diameter = 0.04
repeat = 3
[[rotor.disk]]
name = "b"
node = 2
mass = 5.0
jd = 0.01
jp = 0.02
[[bearing]]
name = "a1"
kind = "linear"
rotor = "A"
node = 1
kxx = 5e7
kyy = 5e7
cxx = 3000.0
cyy = 3000.0
[[bearing]]
name = "a2"
kind = "linear"
rotor = "A"
node = 7
kxx = 5e7
kyy = 5e7
cxx = 3000.0
cyy = 3000.0
[[bearing]]
name = "b1"
kind = "linear"
rotor = "B"
node = 1
kxx = 5e7
kyy = 5e7
cxx = 3000.0
cyy = 3000.0
[[bearing]]
name = "inter"
kind = "hertz"
rotor = "A"
node = 7
outer_rotor = "B"
outer_node = 4
n_balls = 9
outer_race_radius = 0.0751
inner_race_radius = 0.0601
kc = 1.05e9
clearance = 1e-6
[integrator]
dt = 5e-5
"#;
    let model = rotorscope::model::scenario::parse("intershaft.toml", src).unwrap();
    let rpm = 3000.0;
    // Gravity is applied at t = 0: the bearing damping lets that transient die out in the
    // first second, which is not recorded.
    let spec = RunSpec {
        duration: 2.0,
        record_from: 1.0,
        ..RunSpec::constant(&model, rpm)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none(), "{err:?}");
    let b = &model.bearings[3];
    let BearingKind::Hertz(h) = &b.kind else {
        panic!()
    };
    let (wi, wo) = model.race_speeds(b, rpm_to_rad_s(rpm));
    let tau = std::f64::consts::TAU;
    let (mixed, fixed) = (h.ball_pass(wi, wo) / tau, h.ball_pass(wi, 0.0) / tau);
    let y = rec.column("inter_fy_N").unwrap();
    let dt = model.integrator.dt;
    let (fp, ap, bg) = spectrum_peak_near(y, dt, mixed);
    assert!(
        (fp - mixed).abs() <= 1.5 && ap > 20.0 * bg,
        "{fp} Hz ({ap} vs {bg}), want {mixed}"
    );
    let s = amplitude_spectrum(y, dt);
    let df = s.resolution();
    let (_, a_fixed) = s.peak_in(fixed - 3.0 * df, fixed + 3.0 * df).unwrap();
    assert!(
        a_fixed < 0.01 * ap,
        "a line at {fixed} Hz: {a_fixed} vs {ap}"
    );
}

fn joint_run(set: &[&str], rpm: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
    let model = presets::load("paper-study", &set).unwrap();
    let spec = RunSpec {
        duration: 0.3,
        ..RunSpec::constant(&model, rpm)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none(), "{err:?}");
    (
        rec.column("joint_HP:3-4_phi_rad").unwrap().to_vec(),
        rec.column("joint_HP:3-4_k_secant_Nm_per_rad")
            .unwrap()
            .to_vec(),
        rec.column("HP:3_x_m").unwrap().to_vec(),
    )
}

#[test]
fn the_joint_enters_its_second_stage_past_phi0_and_stays_linear_when_k1_equals_k2() {
    let phi0 = 2e-7;
    let set_phi0 = format!("rotor.HP.element.2.phi0={phi0}");
    let (phi, ksec, x_bilinear) = joint_run(&[&set_phi0], 3000.0);
    let (k1, k2) = (8.73e6, 8.73e5);
    let mut switched = 0;
    for (p, k) in phi.iter().zip(&ksec) {
        if *p > phi0 {
            switched += 1;
            let eq16 = k2 - phi0 / p * (k2 - k1);
            assert!((k - eq16).abs() < 1e-9 * k1 && *k < k1);
        } else {
            assert_eq!(*k, k1);
        }
    }
    assert!(
        switched > phi.len() / 10,
        "the joint must pass Φ0 in this run"
    );
    // The same run with kθ2 = kθ1 is linear: it equals a run whose Φ0 is never reached.
    let (_, k_lin, x_lin) = joint_run(&[&set_phi0, "rotor.HP.element.2.k_theta2=8.73e6"], 3000.0);
    assert!(k_lin.iter().all(|&k| k == k1));
    let (_, _, x_never) = joint_run(&["rotor.HP.element.2.phi0=1.0"], 3000.0);
    let scale = x_lin.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for (a, b) in x_lin.iter().zip(&x_never) {
        assert!((a - b).abs() <= 1e-9 * scale);
    }
    // And the softened joint changes the response.
    let diff = x_bilinear
        .iter()
        .zip(&x_lin)
        .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(diff > 1e-3 * scale);
}

#[test]
fn the_same_run_twice_is_bit_identical() {
    let model = presets::load("paper-study", &[]).unwrap();
    let spec = RunSpec {
        duration: 0.2,
        ..RunSpec::constant(&model, 1530.0)
    };
    let (a, _) = simulate(&model, &spec, |_, _| {});
    let (b, _) = simulate(&model, &spec, |_, _| {});
    assert_eq!(a.columns.len(), b.columns.len());
    for (ca, cb) in a.columns.iter().zip(&b.columns) {
        assert!(
            ca.values
                .iter()
                .zip(&cb.values)
                .all(|(x, y)| x.to_bits() == y.to_bits())
        );
    }
}

#[test]
fn newton_failure_says_when_and_where_and_keeps_the_record() {
    let set = vec![
        "integrator.newton_tol=1e-15".into(),
        "integrator.max_iterations=1".into(),
    ];
    let model = presets::load("paper-study", &set).unwrap();
    let spec = RunSpec {
        duration: 0.5,
        ..RunSpec::constant(&model, 3000.0)
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    let Some(SolverError::Newton {
        time,
        step,
        element,
        residual,
        ..
    }) = err.clone()
    else {
        panic!("expected a Newton failure, got {err:?}");
    };
    assert!(
        time > 0.0 && step >= 1 && residual >= 0.0,
        "{time} {step} {residual}"
    );
    assert!(model.bearings.iter().any(|b| b.name == element) || element.starts_with("bolted"));
    assert_eq!(
        rec.len() as u64,
        step,
        "samples up to the failing step are kept"
    );
    let msg = err.unwrap().to_string();
    assert!(
        msg.contains("t = ") && msg.contains(&format!("step {step}")) && msg.contains(&element)
    );
}

#[test]
fn an_unsupported_rotor_diverges_with_a_clear_message() {
    let model = common::unsupported_rotor();
    let spec = RunSpec::constant(&model, 0.0);
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    let msg = err.expect("must diverge").to_string();
    assert!(
        msg.contains("diverged") && msg.contains("R:") && msg.contains("y"),
        "{msg}"
    );
    assert!(!rec.is_empty());
}

#[test]
fn a_run_up_passes_the_speed_range_and_refactors_consistently() {
    // Constant speed and a run-up that ends at the same speed agree on the gyroscopic matrix:
    // a run-up of zero span is the constant-speed run.
    let model = presets::load("paper-study", &[]).unwrap();
    let spec_c = RunSpec {
        duration: 0.1,
        ..RunSpec::constant(&model, 2000.0)
    };
    let spec_r = RunSpec {
        profile: SpeedProfile::RunUp {
            from_rpm: 2000.0,
            to_rpm: 2000.0,
            duration: 0.1,
        },
        ..spec_c.clone()
    };
    let (a, _) = simulate(&model, &spec_c, |_, _| {});
    let (b, _) = simulate(&model, &spec_r, |_, _| {});
    // Not to the last bit: at constant speed the unbalance and cage angles are turned by a
    // fixed rotation per step (`solver::turning`), under a run-up evaluated directly, which
    // differs by round-off (1e-14 in a sine). A gyroscopic matrix off by even 0.1% of the
    // speed would move the response by far more than 1e-9 of its peak.
    let (xa, xb) = (a.column("HP:3_x_m").unwrap(), b.column("HP:3_x_m").unwrap());
    assert_eq!(xa.len(), xb.len());
    let peak = xa.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let worst = xa
        .iter()
        .zip(xb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(peak > 0.0 && worst <= 1e-9 * peak, "{worst:e} of {peak:e}");
    // A real run-up: the speed column ramps linearly, and the run completes.
    let spec = RunSpec {
        profile: SpeedProfile::RunUp {
            from_rpm: 900.0,
            to_rpm: 2400.0,
            duration: 0.5,
        },
        duration: 0.5,
        ..spec_c
    };
    let (rec, err) = simulate(&model, &spec, |_, _| {});
    assert!(err.is_none(), "{err:?}");
    let hp = rec.column("speed_HP_rpm").unwrap();
    let t = rec.column("t_s").unwrap();
    for (s, t) in hp.iter().zip(t) {
        assert!((s - (900.0 + 1500.0 * t / 0.5)).abs() < 1e-6);
    }
}

#[test]
fn recorded_dof_are_the_ones_asked_for() {
    let model = presets::load("friswell-5-9-1", &["record.dof=[\"x\", \"beta\"]".into()]).unwrap();
    let spec = RunSpec {
        duration: 0.01,
        ..RunSpec::constant(&model, 1000.0)
    };
    let (rec, _) = simulate(&model, &spec, |_, _| {});
    assert!(rec.column("shaft:3_x_m").is_some() && rec.column("shaft:3_beta_rad").is_some());
    assert!(rec.column("shaft:3_y_m").is_none());
}

#[test]
fn a_ramp_profile_integrates_its_speed_into_a_continuous_angle() {
    use rotorscope::solver::newmark::SpeedProfile;
    let p = SpeedProfile::Ramp {
        t0: 0.5,
        theta0: 3.0,
        from_rpm: 1200.0,
        to_rpm: 900.0,
        rate: 600.0,
    };
    let k = std::f64::consts::TAU / 60.0;
    assert!((p.omega(0.2) - 1200.0 * k).abs() < 1e-12);
    assert!((p.omega(0.75) - 1050.0 * k).abs() < 1e-9);
    assert!((p.omega(2.0) - 900.0 * k).abs() < 1e-12);
    assert!((p.alpha(0.75) + 600.0 * k).abs() < 1e-12);
    assert_eq!(p.alpha(1.5), 0.0);
    assert!((p.theta(0.5) - 3.0).abs() < 1e-12);
    // θ(b) − θ(a) = ∫ω dt (Simpson, fine steps) across the kinks at 0.5 s and 1.0 s.
    let (a, b, n) = (0.1, 1.7, 16_000);
    let h = (b - a) / n as f64;
    let mut s = p.omega(a) + p.omega(b);
    for i in 1..n {
        s += if i % 2 == 1 { 4.0 } else { 2.0 } * p.omega(a + i as f64 * h);
    }
    let integral = s * h / 3.0;
    assert!((p.theta(b) - p.theta(a) - integral).abs() < 1e-6);
}

#[test]
fn a_resumed_integrator_continues_the_run() {
    use rotorscope::solver::newmark::{Integrator, SpeedProfile};
    let model = rotorscope::model::presets::load("paper-study", &[]).unwrap();
    let profile = SpeedProfile::Constant { rpm: 1530.0 };
    let mut whole = Integrator::new(&model, profile).unwrap();
    for _ in 0..3000 {
        whole.step().unwrap();
    }
    let (q, v, t) = (whole.q().clone(), whole.v().clone(), whole.time());
    let mut resumed = Integrator::resume(&model, profile, t, &q, &v).unwrap();
    for _ in 0..2000 {
        whole.step().unwrap();
        resumed.step().unwrap();
    }
    assert!((whole.time() - resumed.time()).abs() < 1e-12);
    let scale = whole.q().amax();
    let diff = (whole.q() - resumed.q()).amax();
    assert!(
        diff < 1e-3 * scale,
        "resumed run differs by {diff} (scale {scale})"
    );
}
