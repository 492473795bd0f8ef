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

/// Steps and refactorisations of a run-up of `preset` from `from` to `to` rpm over 0.2 s
/// (after 100 steps): `(allocations, refactorisations)`.
fn allocations_in_a_run_up(preset: &str, from: f64, to: f64) -> (u64, usize) {
    let model = presets::load(preset, &[]).unwrap();
    let profile = SpeedProfile::RunUp {
        from_rpm: from,
        to_rpm: to,
        duration: 0.2,
    };
    let mut integ = Integrator::new(&model, profile).unwrap();
    for _ in 0..100 {
        integ.step().unwrap();
    }
    let steps = (0.2 / integ.dt()) as usize;
    let mut refactors = 0;
    let mut result = Ok(());
    let info = allocation_counter::measure(|| {
        for _ in 0..steps {
            let before = integ.factored_speed();
            if let Err(e) = integ.step() {
                result = Err(e);
                break;
            }
            refactors += usize::from(integ.factored_speed() != before);
        }
    });
    result.unwrap();
    (info.count_total, refactors)
}

#[test]
fn run_ups_refactor_without_allocating() {
    // 1000 → 6000 rpm refactors K̂ at every 2% of speed: about 90 times. The rotor blocks are
    // complex (isotropic) for paper-study; friswell-pedestals has dense support blocks too.
    for (preset, from, to) in [
        ("paper-study", 1000.0, 6000.0),
        ("friswell-pedestals", 500.0, 5000.0),
    ] {
        let (allocs, refactors) = allocations_in_a_run_up(preset, from, to);
        assert!(refactors > 50, "{preset}: {refactors} refactorisations");
        assert_eq!(
            allocs, 0,
            "{preset}: {allocs} allocations in {refactors} refactorisations"
        );
    }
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
    // Constant speed: the table is still evaluated at every step.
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

#[test]
fn watched_steps_on_the_modal_form_do_not_allocate() {
    // A sweep's speed: only a few displacements kept current at each step (the output and
    // the joint's relative rotations), on the modal form; the periodic check of every
    // displacement (every 32 steps) is inside the 5000 steps counted.
    let model = presets::load("paper-study", &[]).unwrap();
    let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm: 3000.0 }).unwrap();
    let watch = [(48, None), (2, Some(6)), (3, Some(7))];
    let mut run = integ.watching(&watch).unwrap();
    assert!(run.is_modal());
    for _ in 0..200 {
        run.step().unwrap();
    }
    let mut result = Ok(());
    let info = allocation_counter::measure(|| {
        for _ in 0..5000 {
            if let Err(e) = run.step() {
                result = Err(e);
                break;
            }
        }
    });
    result.unwrap();
    assert!(run.values()[0].abs() > 0.0, "the output moved");
    assert_eq!(info.count_total, 0);
}
