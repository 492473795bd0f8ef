//! Supports with mass (`[[support]]`: bearing housings, pedestals): a rotor on pedestals
//! against the two-degree-of-freedom closed form, stiff supports against grounded bearings,
//! the time integrator's steady state against the frequency domain, a Hertz bearing on a
//! support, and the errors of a badly written support.

use std::f64::consts::TAU;

use nalgebra::Complex;
use rotorscope::analysis::modes::modes;
use rotorscope::analysis::sweep::tone_amplitude;
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::analysis::unbalance::unbalance_response;
use rotorscope::model::presets;
use rotorscope::model::scenario::{parse, parse_with_overrides};
use rotorscope::solver::assembly::{AssemblyOptions, System};

/// A Jeffcott rotor (a 10 kg disk at the middle of a nearly massless 0.6 m steel shaft of
/// density `rho`) whose two bearings sit on identical pedestals; rotor mass-proportional
/// damping α.
fn on_pedestals(alpha: f64, cs: f64, rho: f64) -> String {
    format!(
        r#"name = "jeffcott on pedestals"
[[rotor]]
name = "R"
material = {{ E = 2.1e11, nu = 0.3, rho = {rho:e} }}
damping = {{ alpha = {alpha}, beta = 0.0 }}

[[rotor.element]]
length = 0.1
outer_diameter = 0.02
repeat = 6

[[rotor.disk]]
name = "disk"
node = 4
mass = 10.0
jd = 0.05
jp = 0.1
eccentricity = 1e-4
phase_deg = 20.0

[[bearing]]
name = "b1"
kind = "linear"
rotor = "R"
node = 1
kxx = 1e6
kyy = 1e6
support = "p1"

[[bearing]]
name = "b2"
kind = "linear"
rotor = "R"
node = 7
kxx = 1e6
kyy = 1e6
support = "p2"

[[support]]
name = "p1"
mass = 3.0
kxx = 2e6
kyy = 2e6
cxx = {cs}
cyy = {cs}

[[support]]
name = "p2"
mass = 3.0
kxx = 2e6
kyy = 2e6
cxx = {cs}
cyy = {cs}
"#
    )
}

/// The disk's stiffness to the bearings' nodes (bending and shear of the simply supported
/// shaft, Timoshenko, κ = 6(1+ν)/(7+6ν)) in series with the two bearings, N/m.
fn rotor_stiffness() -> f64 {
    let (e, nu, d, l) = (2.1e11, 0.3, 0.02_f64, 0.6_f64);
    let area = std::f64::consts::PI * d * d / 4.0;
    let inertia = std::f64::consts::PI * d.powi(4) / 64.0;
    let g = e / (2.0 * (1.0 + nu));
    let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
    let flex = l.powi(3) / (48.0 * e * inertia) + l / (4.0 * kappa * g * area);
    1.0 / (flex + 1.0 / (2.0 * 1e6))
}

/// By symmetry the disk translates without tilting, on `k1` to the two pedestals moving
/// together (mass 2·3 kg, 2·2 MN/m and 2·cs to ground): a two-degree-of-freedom system.
#[test]
fn a_rotor_on_pedestals_is_the_two_dof_closed_form() {
    let (m1, k1) = (10.0, rotor_stiffness());
    let (m2, k2) = (2.0 * 3.0, 2.0 * 2e6);
    // Undamped natural frequencies: m1 m2 λ² − (m1 (k1 + k2) + m2 k1) λ + k1 k2 = 0, λ = ω².
    let (a, b, c) = (m1 * m2, m1 * (k1 + k2) + m2 * k1, k1 * k2);
    let disc = (b * b - 4.0 * a * c).sqrt();
    let expect = [
        ((b - disc) / (2.0 * a)).sqrt(),
        ((b + disc) / (2.0 * a)).sqrt(),
    ];
    // The eigenvalue problem is solved on a shaft of 1 kg/m³ (0.19 g, 2e-5 of the disk: hence
    // the 1e-4): a lighter one puts its own modes ten decades above these and the
    // eigensolver's round-off on the low modes grows past the comparison.
    let model = parse("pedestals.toml", &on_pedestals(0.0, 0.0, 1.0)).unwrap();
    assert_eq!(model.n_dof(), 7 * 4 + 2 * 2);
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
    for rpm in [0.0, 3000.0] {
        let w = rpm * TAU / 60.0;
        let ms = modes(&model, &sys, &[w], None).unwrap();
        for wn in expect {
            let closest = ms
                .iter()
                .map(|m| (m.omega_n - wn).abs() / wn)
                .fold(f64::INFINITY, f64::min);
            assert!(
                closest < 1e-4,
                "{rpm} rpm: no mode at the closed form's {wn} rad/s (closest {closest:e})"
            );
        }
    }

    // The damped unbalance response of the disk and of a pedestal.
    let (alpha, cs) = (4.0, 150.0);
    let model = parse("pedestals.toml", &on_pedestals(alpha, cs, 1e-6)).unwrap();
    let (me, phase) = (10.0 * 1e-4, 20f64.to_radians());
    let rpms: Vec<f64> = [0.3, 0.9, 1.0, 1.1, 2.0, 3.0, 5.0]
        .iter()
        .map(|r| r * expect[0] * 60.0 / TAU)
        .collect();
    let node = model.node(0, 3);
    let resp = unbalance_response(&model, &rpms, &[node], &rpms).unwrap();
    let i = Complex::new(0.0, 1.0);
    for (s, (_, full)) in resp.speeds.iter().zip(&resp.shapes) {
        let w = s.rpm * TAU / 60.0;
        let f = Complex::from_polar(me * w * w, phase);
        // [k1 − m1ω² + iωαm1, −k1; −k1, k1 + k2 − m2ω² + iω·2cs] [X; S] = [F; 0]
        let a11 = Complex::new(k1 - m1 * w * w, alpha * m1 * w);
        let a22 = Complex::new(k1 + k2 - m2 * w * w, 2.0 * cs * w);
        let det = a11 * a22 - k1 * k1;
        let (x, sup) = (f * a22 / det, f * k1 / det);
        let r = &s.spools[0][0];
        assert!(
            (r.x - x).norm() < 1e-9 * x.norm(),
            "{} rpm: disk {} vs closed form {}",
            s.rpm,
            r.x,
            x
        );
        let d = model.support_dof(0);
        let got = full[0][d];
        assert!(
            (got - sup).norm() < 1e-9 * sup.norm(),
            "{} rpm: pedestal {got} vs closed form {sup}",
            s.rpm
        );
        // Isotropic: a circular forward orbit, y lagging x by 90°.
        assert!((full[0][d + 1] + i * got).norm() < 1e-9 * sup.norm());
        // The outputs read each support after the nodes, by its name.
        assert_eq!(resp.nodes, ["R:4", "p1", "p2"]);
        assert!((s.spools[0][1].x - sup).norm() < 1e-9 * sup.norm());
        assert!((s.spools[0][2].x - sup).norm() < 1e-9 * sup.norm());
    }
}

/// As the pedestals stiffen, friswell-5-9-1 on pedestals tends to the book's grounded rotor.
#[test]
fn stiff_supports_tend_to_the_grounded_bearings() {
    let grounded = presets::load("friswell-5-9-1", &[]).unwrap();
    let gsys = System::assemble(&grounded, AssemblyOptions::LINEAR).unwrap();
    let w = 4000.0 * TAU / 60.0;
    let want: Vec<f64> = modes(&grounded, &gsys, &[w], Some(5))
        .unwrap()
        .iter()
        .map(|m| m.omega_d)
        .collect();
    let mut last = f64::INFINITY;
    for k in [1e8, 1e9, 1e10, 1e11, 1e12] {
        // The book's bearings are undamped.
        let set: Vec<String> = ["1", "2"]
            .iter()
            .flat_map(|p| {
                [
                    format!("support.pedestal {p}.kxx={k:e}"),
                    format!("support.pedestal {p}.kyy={k:e}"),
                    format!("bearing.bearing {p}.cxx=0"),
                    format!("bearing.bearing {p}.cyy=0"),
                ]
            })
            .collect();
        let model = presets::load("friswell-pedestals", &set).unwrap();
        let sys = System::assemble(&model, AssemblyOptions::LINEAR).unwrap();
        let got = modes(&model, &sys, &[w], Some(5)).unwrap();
        let err = want
            .iter()
            .zip(&got)
            .map(|(a, m)| (m.omega_d - a).abs() / a)
            .fold(0.0, f64::max);
        assert!(
            err < last / 5.0,
            "k = {k:e}: error {err:e} did not fall from {last:e}"
        );
        last = err;
    }
    assert!(last < 1e-5, "{last:e}");
}

/// friswell-pedestals with rotor damping: the time integrator's steady state, disk and
/// pedestal, equals the frequency-domain response within 0.1% and 0.5°.
#[test]
fn the_integrator_on_pedestals_reaches_the_frequency_domain_steady_state() {
    let src = presets::find("friswell-pedestals")
        .unwrap()
        .source
        .replace(
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }",
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }\ndamping = { alpha = 20.0, beta = 0.0 }",
        )
        .replace("dt = 1e-4", "dt = 2.5e-5");
    let model = parse("pedestals.toml", &src).unwrap();
    let node = model.node(0, 2);
    for rpm in [700.0, 2400.0] {
        let resp = unbalance_response(&model, &[rpm], &[node], &[rpm]).unwrap();
        let disk = resp.speeds[0].spools[0][0].x;
        let pedestal = resp.shapes[0].1[0][model.support_dof(0)];
        let mut spec = RunSpec::constant(&model, rpm);
        spec.duration = 3.0;
        let (rec, err) = simulate(&model, &spec, |_, _| {});
        assert!(err.is_none(), "{err:?}");
        let t = rec.column("t_s").unwrap();
        let dt = model.integrator.dt;
        let f = rpm / 60.0;
        let n = ((f * 1.0).floor() / f / dt).round() as usize;
        for (column, want) in [("shaft:3_x_m", disk), ("pedestal 1_x_m", pedestal)] {
            let x = rec.column(column).unwrap();
            let tail = &x[x.len() - n..];
            let t0 = t[t.len() - n];
            let amp = tone_amplitude(tail, dt, f);
            assert!(
                (amp - want.norm()).abs() < 1e-3 * want.norm(),
                "{rpm} rpm {column}: simulate {amp:e}, frequency domain {:e}",
                want.norm()
            );
            let (mut re, mut im) = (0.0, 0.0);
            for (k, v) in tail.iter().enumerate() {
                let th = TAU * f * (t0 + k as f64 * dt);
                re += v * th.cos();
                im += v * th.sin();
            }
            let d = ((-im).atan2(re) - want.arg() + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
            assert!(
                d.abs().to_degrees() < 0.5,
                "{rpm} rpm {column}: phase off by {:.3}°",
                d.to_degrees()
            );
        }
    }
}

/// paper-study's Hertz bearing 1 on a very stiff support runs as on the ground; on a soft one
/// the support carries the bearing's force: the support's recorded motion is not zero and the
/// disk's response changes.
#[test]
fn a_hertz_bearing_on_a_stiff_support_runs_as_on_the_ground() {
    let p = presets::find("paper-study").unwrap();
    let with_support = |k: f64| {
        let src = format!(
            "{}\n[[support]]\nname = \"housing\"\nmass = 2.0\nkxx = {k:e}\nkyy = {k:e}\n",
            p.source
        );
        let set = vec![
            "bearing.bearing 1.support=housing".to_string(),
            "integrator.duration=0.3".to_string(),
        ];
        parse_with_overrides("housing.toml", &src, &set).unwrap()
    };
    let ground = parse_with_overrides(
        "ground.toml",
        p.source,
        &["integrator.duration=0.3".to_string()],
    )
    .unwrap();
    let run = |m: &rotorscope::model::Model| {
        let spec = RunSpec::constant(m, 1530.0);
        let (rec, err) = simulate(m, &spec, |_, _| {});
        assert!(err.is_none(), "{err:?}");
        rec
    };
    let g = run(&ground);
    let stiff = run(&with_support(1e13));
    let soft = run(&with_support(2e7));
    let disk = "LP:3_x_m";
    let gx = g.column(disk).unwrap();
    let scale = gx.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let diff = |r: &rotorscope::analysis::transient::Record| {
        r.column(disk)
            .unwrap()
            .iter()
            .zip(gx)
            .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()))
            / scale
    };
    assert!(diff(&stiff) < 1e-3, "stiff support: {:e}", diff(&stiff));
    assert!(diff(&soft) > 1e-2, "soft support: {:e}", diff(&soft));
    let sx = soft.column("housing_x_m").unwrap();
    let peak = sx.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(peak > 1e-7, "the soft support does not move: {peak:e}");
    // The bearing's force balances the support: |f| ≈ k·|x_s| at the support's low frequency
    // response (its own mode, √(k/m) ≈ 500 Hz, is far above the spool's 1×).
    let fx = soft.column("bearing 1_fx_N").unwrap();
    let fmax = fx[fx.len() / 2..]
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()));
    let xmax = sx[sx.len() / 2..]
        .iter()
        .fold(0.0_f64, |a, v| a.max(v.abs()));
    assert!(
        (fmax / (2e7 * xmax) - 1.0).abs() < 0.2,
        "force {fmax} N vs k·x {} N",
        2e7 * xmax
    );
}

fn err(src: &str) -> String {
    parse("case.toml", src)
        .expect_err("must be rejected")
        .to_string()
}

#[test]
fn a_badly_written_support_is_refused_by_name() {
    let good = on_pedestals(0.0, 0.0, 1e-6);
    parse("case.toml", &good).unwrap();
    for (bad, parts) in [
        (
            good.replace("support = \"p2\"", ""),
            &["support[p2]", "no bearing sits on this support"][..],
        ),
        (
            good.replace("support = \"p2\"", "support = \"p3\""),
            &["bearing[b2].support", "\"p3\"", "the supports are p1, p2"][..],
        ),
        (
            good.replace("mass = 3.0", "mass = 0.0"),
            &["support[p1].mass", "greater than 0"][..],
        ),
        (
            good.replace("kxx = 2e6", "kxx = -2e6"),
            &["support[p1].kxx", "-2000000"][..],
        ),
        (
            good.replace("name = \"p2\"", "name = \"p1\""),
            &["support[p1].name", "unique"][..],
        ),
        (good.replace("mass = 3.0\n", ""), &["case.toml", "mass"][..]),
    ] {
        let msg = err(&bad);
        for p in parts {
            assert!(msg.contains(p), "{msg:?} lacks {p:?}");
        }
        assert!(msg.contains("case.toml"), "{msg}");
    }
}
