//! The streaming simulation thread: ordering and no loss when lossless with a slow consumer,
//! bounded memory and counted drops when lossy with a fast producer, clean shutdown, and a
//! failing run's error reaching the consumer.

mod common;

use std::time::Duration;

use rotorscope::model::presets;
use rotorscope::sim::{Delivery, SimConfig, SimMessage, spawn};
use rotorscope::solver::newmark::{Integrator, SpeedProfile};

fn config(delivery: Delivery, frames: Option<u64>) -> SimConfig {
    SimConfig {
        profile: SpeedProfile::Constant { rpm: 1530.0 },
        steps_per_frame: 8,
        frames,
        capacity: 4,
        delivery,
        // x of HP:3 and y of LP:3 (global DOF 4*node + 0/1).
        trace_dofs: vec![4 * 14, 4 * 2 + 1],
    }
}

#[test]
fn lossless_delivery_keeps_every_frame_in_order_for_a_slow_consumer() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model.clone(), config(Delivery::Lossless, Some(60))).unwrap();
    // The same run stepped directly, for comparison.
    let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm: 1530.0 }).unwrap();
    let mut n = 0u64;
    loop {
        match sim.recv().expect("message") {
            SimMessage::Frame(f) => {
                assert_eq!(f.index, n);
                assert_eq!(f.trace_time.len(), 8);
                assert_eq!(f.trace.len(), 8 * (2 + 2));
                for row in 0..8 {
                    integ.step().unwrap();
                    let r = &f.trace[row * 4..row * 4 + 4];
                    assert_eq!(f.trace_time[row], integ.time());
                    assert_eq!(r[0], integ.q()[4 * 14], "traced x, step {row}");
                    assert_eq!(r[1], integ.q()[4 * 2 + 1], "traced y, step {row}");
                    let theta = integ.profile().theta(integ.time());
                    assert_eq!(r[2], model.rotors[0].speed_ratio * theta);
                    assert_eq!(r[3], theta);
                }
                assert_eq!(
                    f.q.as_slice(),
                    integ.q().as_slice(),
                    "frame {n} is the run's state"
                );
                n += 1;
                std::thread::sleep(Duration::from_millis(2));
                sim.recycle(f);
            }
            SimMessage::Finished(total) => {
                assert_eq!(total, 60);
                break;
            }
            SimMessage::Failed(e) => panic!("{e}"),
        }
    }
    assert_eq!(n, 60);
    assert_eq!(sim.dropped(), 0);
}

#[test]
fn a_trace_dof_outside_the_model_is_refused() {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut c = config(Delivery::Lossless, Some(1));
    c.trace_dofs = vec![model.n_dof()];
    let err = spawn(model, c).err().expect("refused");
    assert!(err.to_string().contains("does not exist"), "{err}");
}

#[test]
fn lossy_delivery_never_waits_and_counts_what_it_drops() {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut sim = spawn(model, config(Delivery::Lossy, Some(2000))).unwrap();
    // Hold every frame the pool has: the producer must go on without us.
    let mut held = Vec::new();
    while held.len() < 4 {
        if let Some(SimMessage::Frame(f)) = sim.recv() {
            held.push(f);
        }
    }
    let mut finished = None;
    while finished.is_none() {
        match sim.recv() {
            Some(SimMessage::Finished(n)) => finished = Some(n),
            Some(SimMessage::Frame(_)) => panic!("no frame can exist beyond the pool"),
            Some(SimMessage::Failed(e)) => panic!("{e}"),
            None => break,
        }
    }
    assert_eq!(finished, Some(2000));
    assert_eq!(
        sim.dropped(),
        2000 - 4,
        "every frame beyond the held pool is counted"
    );
    let indices: Vec<u64> = held.iter().map(|f| f.index).collect();
    assert_eq!(indices, vec![0, 1, 2, 3]);
    sim.stop();
    assert!(sim.is_finished());
}

#[test]
fn dropping_the_handle_stops_an_endless_run() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model, config(Delivery::Lossless, None)).unwrap();
    for _ in 0..3 {
        if let Some(SimMessage::Frame(f)) = sim.recv() {
            sim.recycle(f);
        }
    }
    let start = std::time::Instant::now();
    drop(sim);
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "the thread stops promptly"
    );
}

#[test]
fn a_diverging_run_sends_its_error_and_ends() {
    let model = common::unsupported_rotor();
    let mut cfg = config(Delivery::Lossless, None);
    cfg.profile = SpeedProfile::Constant { rpm: 0.0 };
    let sim = spawn(model, cfg).unwrap();
    loop {
        match sim.recv() {
            Some(SimMessage::Frame(f)) => sim.recycle(f),
            Some(SimMessage::Failed(e)) => {
                assert!(e.to_string().contains("diverged"));
                break;
            }
            other => panic!("expected the error, got {other:?}"),
        }
    }
    assert!(sim.recv().is_none(), "nothing follows the error");
}
