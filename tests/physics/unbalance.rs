//! The linear unbalance response in the frequency domain, against closed forms and the time
//! integrator's steady state.

use std::f64::consts::TAU;

use rotorscope::analysis::sweep::tone_amplitude;
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::analysis::unbalance::{required_margin, response_peaks, unbalance_response};
use rotorscope::model::scenario::parse;

/// A Jeffcott rotor: a 10 kg disk at the middle of a nearly massless 0.6 m steel shaft on
/// two very stiff bearings, mass-proportional damping α.
const JEFFCOTT: &str = r#"name = "jeffcott"
[[rotor]]
name = "R"
material = { E = 2.1e11, nu = 0.3, rho = 1e-6 }
damping = { alpha = 4.0, beta = 0.0 }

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
kxx = 1e12
kyy = 1e12

[[bearing]]
name = "b2"
kind = "linear"
rotor = "R"
node = 7
kxx = 1e12
kyy = 1e12
"#;

#[test]
fn a_jeffcott_rotor_responds_as_its_closed_form() {
    let model = parse("jeffcott.toml", JEFFCOTT).unwrap();
    let (e, nu, d, l) = (2.1e11, 0.3, 0.02_f64, 0.6_f64);
    let area = std::f64::consts::PI * d * d / 4.0;
    let inertia = std::f64::consts::PI * d.powi(4) / 64.0;
    let g = e / (2.0 * (1.0 + nu));
    // The disk's stiffness: bending and shear of the simply supported shaft (Timoshenko,
    // solid circular section κ = 6(1+ν)/(7+6ν)), in series with the two bearings.
    let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
    let flex = l.powi(3) / (48.0 * e * inertia) + l / (4.0 * kappa * g * area) + 1.0 / (2.0 * 1e12);
    let k = 1.0 / flex;
    let (m, me, phase, c) = (10.0, 10.0 * 1e-4, 20f64.to_radians(), 4.0 * 10.0);
    let wn = (k / m).sqrt();
    let speeds: Vec<f64> = [0.3, 0.8, 0.97, 1.0, 1.03, 1.5, 3.0]
        .iter()
        .map(|r| r * wn * 60.0 / TAU)
        .collect();
    let node = model.node(0, 3);
    let resp = unbalance_response(&model, &speeds, &[node], &[]).unwrap();
    for s in &resp.speeds {
        let w = s.rpm * TAU / 60.0;
        let x = nalgebra::Complex::from_polar(me * w * w, phase)
            / nalgebra::Complex::new(k - m * w * w, c * w);
        let r = &s.spools[0][0];
        assert!(
            (r.x_amplitude_m - x.norm()).abs() < 1e-9 * x.norm(),
            "{} rpm: {} vs {}",
            s.rpm,
            r.x_amplitude_m,
            x.norm()
        );
        let dphase = (r.x.arg() - x.arg() + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
        assert!(
            dphase.abs() < 1e-9,
            "{} rpm: phase off by {dphase:e} rad",
            s.rpm
        );
        // A circular forward orbit: y lags x by 90°, nothing backward.
        assert!((r.y - r.x * nalgebra::Complex::new(0.0, -1.0)).norm() < 1e-9 * x.norm());
        assert!(r.backward_m < 1e-9 * r.forward_m);
        assert!((r.major_m - x.norm()).abs() < 1e-9 * x.norm());
    }
    // The peak, its amplification factor (≈ 1/(2ζ) for light damping) and margins.
    let fine: Vec<f64> = (0..=400)
        .map(|i| (0.5 + i as f64 / 400.0) * wn * 60.0 / TAU)
        .collect();
    let resp = unbalance_response(&model, &fine, &[node], &[]).unwrap();
    let ncrit = wn * 60.0 / TAU;
    let peaks = response_peaks(&resp, Some((1.2 * ncrit, 1.4 * ncrit)));
    assert_eq!(peaks.len(), 1, "{peaks:?}");
    let zeta = c / (2.0 * (k * m).sqrt());
    // The peak of an unbalance response lies at ωn/√(1 − 2ζ²).
    let expect = ncrit / (1.0 - 2.0 * zeta * zeta).sqrt();
    assert!(
        (peaks[0].rpm - expect).abs() < 1e-3 * expect,
        "{} vs {expect}",
        peaks[0].rpm
    );
    let af = peaks[0].amplification_factor.unwrap();
    assert!(
        (af * 2.0 * zeta - 1.0).abs() < 0.02,
        "AF {af}, 1/2ζ = {}",
        1.0 / (2.0 * zeta)
    );
    let margin = peaks[0].margin.as_ref().unwrap();
    assert_eq!(margin.position, "below");
    assert!(
        (margin.actual_percent - 100.0 * (1.2 * ncrit - peaks[0].rpm) / (1.2 * ncrit)).abs() < 1e-9
    );
    assert_eq!(margin.required_percent, required_margin(af, true));
}

#[test]
fn the_api_rule_for_separation_margins() {
    assert_eq!(required_margin(2.4, true), None);
    // 17·(1 − 1/(AF − 1.5)) below the range, capped at 16%; 10 + that above, capped at 26%.
    assert!((required_margin(4.0, true).unwrap() - 17.0 * 0.6).abs() < 1e-12);
    assert!((required_margin(4.0, false).unwrap() - (10.0 + 17.0 * 0.6)).abs() < 1e-12);
    assert_eq!(required_margin(1e6, true), Some(16.0));
    assert_eq!(required_margin(1e6, false), Some(26.0));
}

#[test]
fn the_frequency_domain_response_is_the_integrators_steady_state() {
    // friswell-5-9-1 with damping and an unbalance on disk 2, at a quarter of the step.
    let src = rotorscope::model::presets::find("friswell-5-9-1")
        .unwrap()
        .source
        .replace(
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }",
            "material = { E = 211e9, G = 81.2e9, rho = 7810.0 }\ndamping = { alpha = 20.0, beta = 0.0 }",
        )
        .replace("jp = 0.805082", "jp = 0.805082\neccentricity = 1e-4\nphase_deg = 30.0")
        .replace("dt = 1e-4", "dt = 2.5e-5");
    let model = parse("damped.toml", &src).unwrap();
    for rpm in [700.0, 840.0, 2400.0] {
        let node = model.node(0, 2);
        let resp = unbalance_response(&model, &[rpm], &[node], &[]).unwrap();
        let r = resp.speeds[0].spools[0][0];
        let mut spec = RunSpec::constant(&model, rpm);
        spec.duration = 3.0;
        let (rec, err) = simulate(&model, &spec, |_, _| {});
        assert!(err.is_none());
        let t = rec.column("t_s").unwrap();
        let x = rec.column("shaft:3_x_m").unwrap();
        let dt = model.integrator.dt;
        // The last whole number of periods of the steady state.
        let f = rpm / 60.0;
        let n = ((f * 1.0).floor() / f / dt).round() as usize;
        let tail = &x[x.len() - n..];
        let t0 = t[t.len() - n];
        let amp = tone_amplitude(tail, dt, f);
        assert!(
            (amp - r.x_amplitude_m).abs() < 1e-3 * r.x_amplitude_m,
            "{rpm} rpm: simulate {amp:e}, frequency domain {:e}",
            r.x_amplitude_m
        );
        // Phase: the DFT of the tail against e^{iωt}.
        let w = TAU * f;
        let (mut re, mut im) = (0.0, 0.0);
        for (k, v) in tail.iter().enumerate() {
            let th = w * (t0 + k as f64 * dt);
            re += v * th.cos();
            im += v * th.sin();
        }
        // x = |X| cos(ωt + φ) → Σ x cos = |X| cos φ N/2, Σ x sin = −|X| sin φ N/2.
        let phase = (-im).atan2(re);
        let d = (phase - r.x.arg() + TAU / 2.0).rem_euclid(TAU) - TAU / 2.0;
        assert!(
            d.abs().to_degrees() < 0.5,
            "{rpm} rpm: phase off by {:.3}°",
            d.to_degrees()
        );
    }
}

/// A rigid rotor (a stiff, nearly massless shaft with a central disk) on two identical
/// anisotropic bearings: the disk translates as two independent oscillators, x on 2·kxx and
/// 2·cxx, y on 2·kyy and 2·cyy, and its orbit is the ellipse they make.
#[test]
fn a_rigid_rotor_on_anisotropic_bearings_responds_as_its_closed_form() {
    let src = JEFFCOTT
        .replace("E = 2.1e11", "E = 2.1e16")
        .replace("damping = { alpha = 4.0, beta = 0.0 }\n", "")
        .replace(
            "kxx = 1e12\nkyy = 1e12",
            "kxx = 2e6\nkyy = 5e6\ncxx = 300.0\ncyy = 500.0",
        );
    let model = parse("rigid.toml", &src).unwrap();
    let (m, me, phase) = (10.0, 10.0 * 1e-4, 20f64.to_radians());
    let (kx, ky, cx, cy) = (2.0 * 2e6, 2.0 * 5e6, 2.0 * 300.0, 2.0 * 500.0);
    // The shaft's own flexibility, in series with each bearing pair: 48EI/L³ (+ shear).
    let (e, nu, d, l) = (2.1e16, 0.3, 0.02_f64, 0.6_f64);
    let area = std::f64::consts::PI * d * d / 4.0;
    let inertia = std::f64::consts::PI * d.powi(4) / 64.0;
    let kappa = 6.0 * (1.0 + nu) / (7.0 + 6.0 * nu);
    let shaft_flex =
        l.powi(3) / (48.0 * e * inertia) + l / (4.0 * kappa * e / (2.0 * (1.0 + nu)) * area);
    let i = nalgebra::Complex::new(0.0, 1.0);
    let speeds: Vec<f64> = [300.0, 5000.0, 6041.0, 7000.0, 9000.0, 9549.0, 12000.0].to_vec();
    let node = model.node(0, 3);
    let resp = unbalance_response(&model, &speeds, &[node], &[]).unwrap();
    for s in &resp.speeds {
        let w = s.rpm * TAU / 60.0;
        let f = nalgebra::Complex::from_polar(me * w * w, phase);
        // Each direction: the bearing pair (with its damping) in series with the shaft; the
        // shaft's flexibility is 1e-5 of the bearings', kept exact here.
        let dyn_x = 1.0 / (1.0 / (kx + i * cx * w) + shaft_flex);
        let dyn_y = 1.0 / (1.0 / (ky + i * cy * w) + shaft_flex);
        let x = f / (dyn_x - m * w * w);
        let y = -i * f / (dyn_y - m * w * w);
        let r = &s.spools[0][0];
        assert!(
            (r.x - x).norm() < 1e-6 * x.norm(),
            "{} rpm: x {} vs {x}",
            s.rpm,
            r.x
        );
        assert!(
            (r.y - y).norm() < 1e-6 * y.norm(),
            "{} rpm: y {} vs {y}",
            s.rpm,
            r.y
        );
        // The ellipse: forward and backward circles of the two directions.
        let fw = (x + i * y).norm() / 2.0;
        let bw = (x.conj() + i * y.conj()).norm() / 2.0;
        assert!((r.major_m - (fw + bw)).abs() < 1e-6 * (fw + bw));
        assert!((r.minor_m - (fw - bw).abs()).abs() < 1e-6 * (fw + bw));
    }
    // Between the two bearing resonances (√(kx/m), √(ky/m)) the orbit whirls backward.
    let between = resp.speeds.iter().find(|s| s.rpm == 7000.0).unwrap();
    let r = between.spools[0][0];
    assert!(r.backward_m > r.forward_m, "{r:?}");
}
