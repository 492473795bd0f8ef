//! The streaming simulation thread: ordering and no loss when lossless with a slow consumer,
//! bounded memory and counted drops when lossy with a fast producer, clean shutdown, and a
//! failing run's error reaching the consumer.

use crate::common;

use std::time::Duration;

use rotorscope::model::presets;
use rotorscope::sim::{Command, Delivery, Pace, SimConfig, SimMessage, spawn};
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
        pace: Pace::Max,
        trace_backlog: 0,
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
    cfg.trace_dofs = vec![0, 1];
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

fn next_frame(sim: &rotorscope::sim::SimHandle) -> Box<rotorscope::sim::Frame> {
    match sim.recv().expect("message") {
        SimMessage::Frame(f) => f,
        SimMessage::Finished(n) => panic!("finished after {n} frames"),
        SimMessage::Failed(e) => panic!("{e}"),
    }
}

#[test]
fn a_paced_simulation_never_runs_ahead_of_the_wall_clock() {
    let model = presets::load("paper-study", &[]).unwrap();
    let mut c = config(Delivery::Lossy, None);
    c.pace = Pace::SlowMotion(20.0);
    c.capacity = 64;
    let start = std::time::Instant::now();
    let sim = spawn(model, c).unwrap();
    let mut last = 0.0;
    while start.elapsed() < Duration::from_millis(300) {
        let f = next_frame(&sim);
        // Simulated time may not pass wall time / 20 by more than one frame (8 steps).
        let allowed = start.elapsed().as_secs_f64() / 20.0 + 8.0 * 6.25e-5 + 1e-9;
        assert!(
            f.time_s <= allowed,
            "t = {} s after {:?}",
            f.time_s,
            start.elapsed()
        );
        last = f.time_s;
        sim.recycle(f);
    }
    assert!(last > 0.0, "it ran");
}

#[test]
fn pause_stops_the_frames_and_step_advances_exactly_one() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model, config(Delivery::Lossless, None)).unwrap();
    let f = next_frame(&sim);
    sim.recycle(f);
    assert!(sim.send(Command::Pause(true)));
    // Let the thread see the pause, then drain what it made before.
    std::thread::sleep(Duration::from_millis(50));
    while let Some(m) = sim.try_recv() {
        if let SimMessage::Frame(f) = m {
            sim.recycle(f);
        }
    }
    std::thread::sleep(Duration::from_millis(100));
    assert!(sim.try_recv().is_none(), "no frames while paused");
    let before = sim.dropped();
    assert!(sim.send(Command::Step));
    let f = next_frame(&sim);
    let t = f.time_s;
    sim.recycle(f);
    std::thread::sleep(Duration::from_millis(100));
    assert!(sim.try_recv().is_none(), "one step gives one frame");
    assert_eq!(sim.dropped(), before);
    assert!(sim.send(Command::Pause(false)));
    let f = next_frame(&sim);
    assert!(
        (f.time_s - t - 8.0 * 6.25e-5).abs() < 1e-9,
        "resumes where it stopped"
    );
}

#[test]
fn a_speed_change_ramps_with_a_continuous_rotor_angle() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model, config(Delivery::Lossless, None)).unwrap();
    let mut f = next_frame(&sim);
    for _ in 0..10 {
        sim.recycle(f);
        f = next_frame(&sim);
    }
    assert!(sim.send(Command::Speed {
        to_rpm: 1600.0,
        rate: 2000.0
    }));
    let hp = |f: &rotorscope::sim::Frame| f.speed[1] * 60.0 / std::f64::consts::TAU;
    let mut prev = f;
    let mut reached = false;
    for _ in 0..200 {
        let g = next_frame(&sim);
        let dt = g.time_s - prev.time_s;
        // The angle advances by the mean speed over the frame: no jump.
        let mean = 0.5 * (g.speed[1] + prev.speed[1]);
        assert!(
            (g.angle[1] - prev.angle[1] - mean * dt).abs() < 1e-6,
            "angle jumps at t = {}",
            g.time_s
        );
        // The speed moves at 2000 rpm/s at most.
        assert!((hp(&g) - hp(&prev)).abs() <= 2000.0 * dt + 1e-6);
        reached |= (hp(&g) - 1600.0).abs() < 1e-9;
        sim.recycle(prev);
        prev = g;
    }
    assert!(reached, "reached 1600 rpm (now {})", hp(&prev));
}

#[test]
fn a_live_update_keeps_the_motion_and_a_restart_starts_from_rest() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model.clone(), config(Delivery::Lossless, None)).unwrap();
    let mut f = next_frame(&sim);
    for _ in 0..50 {
        sim.recycle(f);
        f = next_frame(&sim);
    }
    assert_eq!(f.generation, 0);
    let mut changed = model.clone();
    changed.rotors[0].disks[0].eccentricity *= 2.0;
    assert!(sim.send(Command::Update(Box::new(changed.clone()))));
    let mut g = next_frame(&sim);
    while g.generation == 0 {
        sim.recycle(f);
        f = g;
        g = next_frame(&sim);
    }
    assert_eq!(g.generation, 1);
    assert!(
        (g.time_s - f.time_s - 8.0 * 6.25e-5).abs() < 1e-9,
        "time goes on"
    );
    let jump =
        g.q.iter()
            .zip(&f.q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
    let size = f.q.iter().map(|a| a.abs()).fold(0.0, f64::max);
    assert!(
        jump < 0.5 * size,
        "the state carries over: jump {jump} vs {size}"
    );
    assert!(sim.send(Command::Restart(
        Box::new(changed),
        SpeedProfile::Constant { rpm: 1530.0 }
    )));
    let mut h = next_frame(&sim);
    while h.generation == 1 {
        sim.recycle(h);
        h = next_frame(&sim);
    }
    assert_eq!(h.generation, 2);
    assert!(
        (h.time_s - 8.0 * 6.25e-5).abs() < 1e-12,
        "restarted at t = {}",
        h.time_s
    );
}

#[test]
fn samples_of_dropped_frames_arrive_with_the_next_frame() {
    let model = presets::load("paper-study", &[]).unwrap();
    let sim = spawn(model, config(Delivery::Lossy, None)).unwrap();
    // Hold the whole pool for a while: frames are dropped...
    let mut held = Vec::new();
    while held.len() < 4 {
        if let Some(SimMessage::Frame(f)) = sim.recv() {
            held.push(f);
        }
    }
    while sim.dropped() < 20 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let last_held = held.last().unwrap().trace_time.last().copied().unwrap();
    for f in held {
        sim.recycle(f);
    }
    // ...but the next frame carries their steps: its trace starts one step after the last
    // sample delivered, with no gap.
    let f = next_frame(&sim);
    let dt = 6.25e-5;
    assert!(
        f.trace_time.len() > 20 * 8,
        "{} samples",
        f.trace_time.len()
    );
    assert!(f.trace_time.len() <= rotorscope::sim::TRACE_BACKLOG);
    assert!(
        f.trace_time
            .windows(2)
            .all(|w| (w[1] - w[0] - dt).abs() < 1e-9)
    );
    if f.trace_time.len() < rotorscope::sim::TRACE_BACKLOG {
        assert!((f.trace_time[0] - last_held - dt).abs() < 1e-9);
    }
    assert_eq!(f.trace.len(), f.trace_time.len() * 4);
}

/// A consumer far behind a lossy stream loses none of the history it keeps: the stream holds
/// back the scene's whole history (`trace_backlog`), and a change of pace does not throw the
/// held samples away, so that after a stall of more than a whole spectrum window the next frame
/// refills the scene and its spectrum is ready at once. (The viewer, whose first frames take
/// long, showed "filling the window…" for a minute at its default 50× slow motion: 8 192 steps
/// were held back for a 16 000-step window, and its switch to the slow pace cleared them.)
#[test]
fn after_a_long_stall_the_next_frame_refills_the_scenes_history() {
    use rotorscope::scene::{Drawing, Scene, SceneOptions};
    let model = presets::load("paper-study", &[]).unwrap();
    let mut scene = Scene::new(&model, SceneOptions::defaults(&model, 6000.0)).unwrap();
    let need = scene.history_steps();
    assert!(need > rotorscope::sim::TRACE_BACKLOG, "{need} steps");
    let mut c = config(Delivery::Lossy, None);
    c.trace_dofs = scene.trace_dofs().to_vec();
    c.steps_per_frame = 512;
    c.trace_backlog = need;
    let sim = spawn(model, c).unwrap();
    // Hold the whole pool while the simulation runs on through two histories' worth of
    // dropped frames...
    let mut held = Vec::new();
    while held.len() < 4 {
        if let Some(SimMessage::Frame(f)) = sim.recv() {
            held.push(f);
        }
    }
    while sim.dropped() * 512 < 2 * need as u64 {
        std::thread::sleep(Duration::from_millis(1));
    }
    // ...and changes its pace (the same steps a frame) before the consumer catches up: two
    // more frames dropped, so that the loop that read the command has run whole.
    let before = sim.dropped();
    assert!(sim.send(Command::Pace(Pace::Max, 512)));
    while sim.dropped() < before + 2 {
        std::thread::sleep(Duration::from_millis(1));
    }
    for f in held.drain(..) {
        scene.push(&f);
        sim.recycle(f);
    }
    let f = next_frame(&sim);
    assert!(
        f.trace_time.len() >= need,
        "{} steps held back for a history of {need}",
        f.trace_time.len()
    );
    assert!(
        f.trace_time
            .windows(2)
            .all(|w| (w[1] - w[0] - 6.25e-5).abs() < 1e-9)
    );
    scene.push(&f);
    let mut d = Drawing::default();
    scene.drawing(&mut d, &[]);
    assert!(d.spectrum.ready, "the spectrum waits for its window");
    assert!(!d.spectrum.amplitude_um.is_empty());
    sim.recycle(f);
}
