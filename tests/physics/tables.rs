//! Speed-dependent linear bearing and seal coefficients: tables against the journal's speed,
//! interpolated (monotone cubic), used by every analysis; bad tables refused by name.

use rotorscope::analysis::modes::modes;
use rotorscope::analysis::transient::{RunSpec, simulate};
use rotorscope::model::Model;
use rotorscope::model::presets;
use rotorscope::model::scenario::parse;
use rotorscope::rpm_to_rad_s;
use rotorscope::solver::assembly::{AssemblyOptions, System};

/// friswell-5-9-1 with an unbalance, its first bearing given `extra` (a table, or more
/// constants).
fn friswell(extra: &str) -> Result<Model, String> {
    friswell_with(1e6, 1e6, extra)
}

/// The same with the first bearing's constant stiffnesses `kxx`, `kyy` (N/m).
fn friswell_with(kxx: f64, kyy: f64, extra: &str) -> Result<Model, String> {
    let src = presets::find("friswell-5-9-1")
        .unwrap()
        .source
        .replace("jp = 0.805082", "jp = 0.805082\neccentricity = 1e-4")
        .replacen(
            "kxx = 1e6\nkyy = 1e6",
            &format!("kxx = {kxx:e}\nkyy = {kyy:e}\n{extra}"),
            1,
        );
    parse("friswell.toml", &src).map_err(|e| e.to_string())
}

fn frequencies(model: &Model, rpm: f64) -> Vec<f64> {
    let sys = System::assemble(model, AssemblyOptions::LINEAR).unwrap();
    modes(model, &sys, &model.rotor_speeds(rpm_to_rad_s(rpm)), Some(6))
        .unwrap()
        .iter()
        .map(|m| m.omega_d)
        .collect()
}

const VARYING: &str = "table = { rpm = [0.0, 2000.0, 4000.0, 6000.0], kxx = [1e6, 1.5e6, 3e6, 3.2e6], kyy = [1e6, 1.2e6, 2e6, 2.5e6], cxx = [100.0, 200.0, 250.0, 260.0] }";

#[test]
fn a_constant_table_is_the_constant_coefficients() {
    let plain = friswell("").unwrap();
    let table = friswell(
        "table = { rpm = [0.0, 3000.0, 8000.0], kxx = [1e6, 1e6, 1e6], kyy = [1e6, 1e6, 1e6] }",
    )
    .unwrap();
    for rpm in [0.0, 1234.0, 4000.0, 8000.0] {
        // Linear analyses: bit for bit.
        assert_eq!(
            frequencies(&plain, rpm),
            frequencies(&table, rpm),
            "{rpm} rpm"
        );
    }
    // The integrator evaluates the table at every step's speed (through the nonlinear
    // elements, not K): the same motion to round-off and the Newton tolerance.
    let mut spec = RunSpec::constant(&plain, 4000.0);
    spec.duration = 0.3;
    let (a, ea) = simulate(&plain, &spec, |_, _| {});
    let (b, eb) = simulate(&table, &spec, |_, _| {});
    assert!(ea.is_none() && eb.is_none());
    let x = |r: &rotorscope::analysis::transient::Record| r.column("shaft:5_x_m").unwrap().to_vec();
    let (xa, xb) = (x(&a), x(&b));
    let peak = xa.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let worst = xa
        .iter()
        .zip(&xb)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9 * peak, "{worst:e} of {peak:e}");
}

#[test]
fn a_table_is_used_at_each_speed_and_reproduces_its_knots() {
    let varying = friswell(VARYING).unwrap();
    let b = &varying.bearings[0];
    // At the knots the interpolation gives the table's own values.
    for (rpm, kxx, kyy, cxx) in [(2000.0, 1.5e6, 1.2e6, 200.0), (4000.0, 3e6, 2e6, 250.0)] {
        let (k, c) = b.coefficients_at(&varying, rpm);
        assert_eq!((k.xx, k.yy, c.xx), (kxx, kyy, cxx));
        // The modes at that speed are those of the constant bearing with those values (to
        // the round-off of the speed's trip through rad/s and back).
        let constant = friswell_with(kxx, kyy, &format!("cxx = {cxx:?}")).unwrap();
        for (a, b) in frequencies(&varying, rpm)
            .iter()
            .zip(frequencies(&constant, rpm))
        {
            assert!((a - b).abs() < 1e-9 * b, "{rpm} rpm: {a} vs {b}");
        }
        // And the integrator's steady motion at that speed is the constant bearing's.
        let mut spec = RunSpec::constant(&varying, rpm);
        spec.duration = 0.3;
        let (a, _) = simulate(&varying, &spec, |_, _| {});
        let (c2, _) = simulate(&constant, &spec, |_, _| {});
        let (xa, xc) = (
            a.column("shaft:5_x_m").unwrap(),
            c2.column("shaft:5_x_m").unwrap(),
        );
        let peak = xc.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let worst = xa
            .iter()
            .zip(xc)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9 * peak, "{rpm} rpm: {worst:e} of {peak:e}");
    }
    // Between knots: monotone (kxx rises from 1.5e6 to 3e6 between 2000 and 4000 rpm).
    let mut last = 0.0;
    for i in 0..=40 {
        let k = b.coefficients_at(&varying, 2000.0 + 50.0 * i as f64).0.xx;
        assert!(k >= last && (1.5e6..=3e6).contains(&k), "{k}");
        last = k;
    }
}

#[test]
fn a_negative_direct_damping_is_reported_as_instability_not_refused() {
    let seal = friswell(
        "table = { rpm = [0.0, 8000.0], cxx = [-3000.0, -3000.0], cyy = [-3000.0, -3000.0] }",
    )
    .unwrap();
    let sys = System::assemble(&seal, AssemblyOptions::LINEAR).unwrap();
    let ms = modes(
        &seal,
        &sys,
        &seal.rotor_speeds(rpm_to_rad_s(3000.0)),
        Some(4),
    )
    .unwrap();
    assert!(
        ms.iter()
            .any(|m| m.damping_ratio < 0.0 && m.log_decrement < 0.0),
        "{ms:?}"
    );
}

#[test]
fn bad_tables_are_refused_by_name() {
    let cases = [
        (
            "table = { rpm = [0.0, 3000.0, 2000.0], kxx = [1e6, 2e6, 3e6] }",
            "table.rpm[3]",
        ),
        ("table = { rpm = [1000.0], kxx = [1e6] }", "at least two"),
        (
            "table = { rpm = [0.0, 3000.0], kxx = [1e6] }",
            "one value per knot",
        ),
        (
            "table = { rpm = [0.0, 3000.0], kxx = [1e6, nan] }",
            "table.kxx[2]",
        ),
        (
            "table = { rpm = [0.0, 3000.0], kzz = [1e6, 2e6] }",
            "unknown field",
        ),
    ];
    for (extra, want) in cases {
        let e = friswell(extra).unwrap_err();
        assert!(e.contains(want), "{extra}: {e}");
    }
    // Outside the table: refused, naming the bearing, its range and the speed (the table is
    // not extrapolated).
    let m = friswell(VARYING).unwrap();
    let e = m.check_speed_tables(1000.0, 7000.0).unwrap_err();
    assert!(
        e.contains("bearing 1") && e.contains("0–6000") && e.contains("not extrapolated"),
        "{e}"
    );
    assert!(m.check_speed_tables(0.0, 6000.0).is_ok());
}
