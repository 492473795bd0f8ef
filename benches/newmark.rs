//! Criterion benchmark of one nonlinear Newmark step of `paper-study` at 3000 rpm (all four
//! Hertz bearings and the bolted joint active). `rotorscope bench` prints the same figure.

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use rotorscope::model::presets;
use rotorscope::solver::newmark::{Integrator, SpeedProfile};

fn newmark_step(c: &mut Criterion) {
    let model = presets::load("paper-study", &[]).expect("preset");
    let mut integ =
        Integrator::new(&model, SpeedProfile::Constant { rpm: 3000.0 }).expect("integrator");
    for _ in 0..4000 {
        integ.step().expect("step");
    }
    c.bench_function("paper-study 3000 rpm: one Newmark step", |b| {
        b.iter(|| integ.step().expect("step"))
    });
}

criterion_group!(benches, newmark_step);
criterion_main!(benches);
