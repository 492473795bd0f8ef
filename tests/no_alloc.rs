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

/// Allocations of recording `duration` s of paper-study into a record, through the
/// time-step check's window tee and snapshot: what is sized up front, nothing per step.
fn allocations_of_a_recorded_run(duration: f64) -> u64 {
    use rotorscope::analysis::accuracy::{Snapshot, WindowTee};
    use rotorscope::analysis::transient::{Record, RunSpec, run_into_observed};
    let model = presets::load("paper-study", &[]).unwrap();
    let mut spec = RunSpec::constant(&model, 1530.0);
    spec.duration = duration;
    let mut integ = Integrator::new(&model, spec.profile).unwrap();
    let never = std::sync::atomic::AtomicBool::new(false);
    let rows = (duration / model.integrator.dt) as usize + 2;
    let mut record = Record::default();
    let mut snap = Snapshot::new(100, integ.q().len());
    let mut result = Ok(None);
    let info = allocation_counter::measure(|| {
        let mut tee = WindowTee::new(&mut record, duration / 2.0, rows / 2 + 2);
        result = run_into_observed(
            &mut integ,
            &model,
            &spec,
            &never,
            &mut |_, _| {},
            &mut tee,
            &mut snap,
        );
        std::hint::black_box(&tee);
    });
    assert!(result.unwrap().is_none());
    assert_eq!(record.len(), rows - 1);
    info.count_total
}

#[test]
fn recording_with_the_time_step_check_allocates_nothing_per_step() {
    // Twice the steps, the same allocations: the setup's, none per step or sample.
    assert_eq!(
        allocations_of_a_recorded_run(0.1),
        allocations_of_a_recorded_run(0.2)
    );
}

#[test]
fn steps_with_speed_dependent_bearings_do_not_allocate() {
    let src = presets::find("friswell-5-9-1")
        .unwrap()
        .source
        .replacen(
            "kxx = 1e6\nkyy = 1e6",
            "kxx = 1e6\nkyy = 1e6\ntable = { rpm = [0.0, 5000.0], kxx = [1e6, 2e6], cxx = [50.0, 80.0] }",
            1,
        );
    let model = rotorscope::model::scenario::parse("t.toml", &src).unwrap();
    // Constant speed: the table is still evaluated at every step (a run-up refactors K̂ as
    // the speed moves, which allocates, tables or not).
    let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm: 3000.0 }).unwrap();
    for _ in 0..200 {
        integ.step().unwrap();
    }
    let info = allocation_counter::measure(|| {
        for _ in 0..2000 {
            integ.step().unwrap();
        }
    });
    assert_eq!(info.count_total, 0);
}
