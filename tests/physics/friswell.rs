//! Friswell, Penny, Garvey & Lees (2010), Example 5.9.1: published natural frequencies.

use rotorscope::analysis::modes::modes;
use rotorscope::model::presets;
use rotorscope::rpm_to_rad_s;
use rotorscope::solver::assembly::{AssemblyOptions, System};

fn frequencies(rpm: f64) -> Vec<f64> {
    let model = presets::load("friswell-5-9-1", &[]).expect("preset");
    let sys = System::assemble(&model, AssemblyOptions::LINEAR).expect("assemble");
    let w = rpm_to_rad_s(rpm);
    modes(&model, &sys, &[w], Some(5))
        .expect("modes")
        .iter()
        .map(|m| m.omega_d)
        .collect()
}

fn check(got: &[f64], want: &[f64]) {
    for (g, w) in got.iter().zip(want) {
        let rel = (g - w).abs() / w;
        assert!(
            rel < 1e-3,
            "got {got:?}, want {want:?} (off by {:.3}%)",
            rel * 100.0
        );
    }
}

#[test]
fn friswell_5_9_1_at_rest() {
    check(&frequencies(0.0), &[86.66, 86.66, 274.31, 274.31, 716.78]);
}

#[test]
fn friswell_5_9_1_at_4000_rpm() {
    check(
        &frequencies(4000.0),
        &[85.39, 87.80, 251.78, 294.71, 600.18],
    );
}
