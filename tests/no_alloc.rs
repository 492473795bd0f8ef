//! The time-stepping loop does not touch the heap: every buffer is sized when the integrator
//! is built (counted with allocation-counter's global allocator).

// Test code: a failed unwrap is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rotorscope::model::presets;
use rotorscope::solver::newmark::{Integrator, SpeedProfile};

fn allocations_in_steps(preset: &str, rpm: f64, steps: usize) -> u64 {
    let model = presets::load(preset, &[]).unwrap();
    let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm }).unwrap();
    for _ in 0..200 {
        integ.step().unwrap();
    }
    let mut result = Ok(());
    let info = allocation_counter::measure(|| {
        for _ in 0..steps {
            if let Err(e) = integ.step() {
                result = Err(e);
                break;
            }
        }
    });
    result.unwrap();
    info.count_total
}

#[test]
fn nonlinear_steps_do_not_allocate() {
    assert_eq!(allocations_in_steps("paper-study", 3000.0, 5000), 0);
    assert_eq!(allocations_in_steps("paper-study", 1530.0, 5000), 0);
}

#[test]
fn linear_steps_do_not_allocate() {
    assert_eq!(allocations_in_steps("friswell-5-9-1", 4000.0, 5000), 0);
}

#[test]
fn the_counter_sees_allocations() {
    let info = allocation_counter::measure(|| {
        let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
        std::hint::black_box(&v);
    });
    assert!(info.count_total >= 1);
}
