//! The simulation thread: advances the coupled system on its own named thread and streams
//! state frames to a consumer (the viewer, an exporter) through a bounded ring buffer.
//!
//! Frames live in a fixed pool sized up front and circulate between two bounded
//! `crossbeam-channel` queues (array-backed ring buffers): filled frames go to the consumer,
//! which hands each one back when done, so the stepping loop never allocates.
//!
//! Policy ([`Delivery`]):
//! - `Lossy` (live viewing): the simulation never waits for the consumer. When no empty frame
//!   is free because the consumer is behind, the frame is dropped and counted
//!   ([`SimHandle::dropped`]); memory stays bounded by the pool. The dropped frames'
//!   sub-frame samples are kept (up to [`SimConfig::trace_backlog`] steps, the consumer's
//!   history) and arrive with the next frame delivered, so orbit trails and spectra stay
//!   gap-free through short stalls and are refilled whole after long ones.
//! - `Lossless` (export): the simulation waits for an empty frame, so every frame reaches the
//!   consumer, in order, and the result does not depend on how fast the consumer is.
//!
//! The thread stops when the run ends, when the handle is dropped or [`SimHandle::stop`] is
//! called, or on a solver error, which is sent as the last message.
//!
//! Live control ([`Command`], through a bounded queue the thread polls between frames):
//! pause and single-step, pace (as fast as possible, or a slow-motion factor of the wall
//! clock: 1 is real time), speed changes as ramps that keep the rotor angle and speed
//! continuous, parameter changes that keep the motion (the integrator is rebuilt from the
//! changed model and the state carried over), and restarts from rest. Each change of model
//! or traced DOF starts a new [`Frame::generation`], so a consumer knows to reset.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, bounded};

use crate::model::{Model, joint_angle_between};
use crate::solver::newmark::{Integrator, SolverError, SpeedProfile};

/// Fewest integration steps of trace samples held for a consumer that is behind
/// ([`SimConfig::trace_backlog`] raises it).
pub const TRACE_BACKLOG: usize = 8192;

/// One state of the system.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Frame {
    /// Sequence number (0, 1, 2, ... over the frames produced, dropped ones included).
    pub index: u64,
    /// Incremented at every restart, model update or change of traced DOF.
    pub generation: u64,
    /// Time, s.
    pub time_s: f64,
    /// Each rotor's rotation angle, rad.
    pub angle: Vec<f64>,
    /// Each rotor's speed, rad/s.
    pub speed: Vec<f64>,
    /// Every DOF `[x, y, α, β]` of every node, m and rad.
    pub q: Vec<f64>,
    /// The first joint's secant bending stiffness (eq. 16), N·m/rad (0 without a joint).
    pub joint_k: f64,
    /// Time of every integration step inside this frame, s (oldest first): the sub-frame
    /// samples that orbit trails and spectra need.
    pub trace_time: Vec<f64>,
    /// Per step, the DOF listed in [`SimConfig::trace_dofs`] (m or rad) followed by each
    /// rotor's angle (rad): `trace_time.len()` rows of [`SimConfig::trace_width`] values.
    pub trace: Vec<f64>,
}

/// How frames are delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Never block the simulation; drop and count frames the consumer cannot take.
    Lossy,
    /// Block the simulation until the consumer frees a frame; no frame is lost.
    Lossless,
}

/// What the simulation thread runs.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Speed profile.
    pub profile: SpeedProfile,
    /// Integration steps per frame.
    pub steps_per_frame: usize,
    /// Frames to produce (`None`: until stopped).
    pub frames: Option<u64>,
    /// Frames in the pool (the ring buffer's capacity).
    pub capacity: usize,
    /// Delivery policy.
    pub delivery: Delivery,
    /// Global DOF indices sampled at every step into [`Frame::trace`].
    pub trace_dofs: Vec<usize>,
    /// How fast simulated time runs.
    pub pace: Pace,
    /// Integration steps of trace samples held for a consumer that is behind (lossy delivery;
    /// at least [`TRACE_BACKLOG`]). A consumer that keeps a history of `n` steps asks for `n`:
    /// the samples dropped when the backlog overflows are then ones that the newer samples would
    /// have pushed out of its history anyway, and the frame that follows refills it whole.
    pub trace_backlog: usize,
}

/// How fast the simulation runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pace {
    /// As fast as the machine (and, lossless, the consumer) allows.
    Max,
    /// Simulated time advances at wall time divided by this factor (1: real time, 50: 50×
    /// slow motion). A simulation that cannot keep up runs as fast as it can.
    SlowMotion(f64),
}

/// A live command to the simulation thread.
#[derive(Debug, Clone)]
pub enum Command {
    /// Pause or resume.
    Pause(bool),
    /// While paused, advance one frame.
    Step,
    /// Change the pace and the integration steps per frame.
    Pace(Pace, usize),
    /// Go to `to_rpm` (reference speed) at `rate` rpm/s (0: at once), from the current
    /// angle and speed.
    Speed {
        /// Target, rpm.
        to_rpm: f64,
        /// Rate, rpm/s.
        rate: f64,
    },
    /// Hold the current speed (ends a run-up).
    Hold,
    /// Continue the motion under a changed model with the same mesh.
    Update(Box<Model>),
    /// Start again from rest at t = 0 with this model and speed profile.
    Restart(Box<Model>, SpeedProfile),
    /// Trace these DOF from now on, holding up to `backlog` steps of their samples for a
    /// consumer that is behind ([`SimConfig::trace_backlog`]).
    Trace {
        /// Global DOF indices.
        dofs: Vec<usize>,
        /// Steps, at least [`TRACE_BACKLOG`].
        backlog: usize,
    },
}

impl SimConfig {
    /// Values per trace row: the traced DOF and then one angle per rotor.
    pub fn trace_width(&self, n_rotors: usize) -> usize {
        self.trace_dofs.len() + n_rotors
    }
}

/// A message from the simulation thread.
#[derive(Debug)]
pub enum SimMessage {
    /// A frame; give it back with [`SimHandle::recycle`].
    Frame(Box<Frame>),
    /// The run ended normally after this many frames.
    Finished(u64),
    /// The solver failed; no more frames follow.
    Failed(SolverError),
}

/// The consumer's side of a running simulation.
pub struct SimHandle {
    rx: Receiver<SimMessage>,
    control: Sender<Command>,
    back: Sender<Box<Frame>>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl SimHandle {
    /// Waits for the next message.
    pub fn recv(&self) -> Option<SimMessage> {
        self.rx.recv().ok()
    }

    /// The next message if one is ready.
    pub fn try_recv(&self) -> Option<SimMessage> {
        self.rx.try_recv().ok()
    }

    /// Sends a live command; `false` if the queue is full or the thread has ended.
    pub fn send(&self, c: Command) -> bool {
        self.control.try_send(c).is_ok()
    }

    /// Hands a frame back to the pool.
    pub fn recycle(&self, frame: Box<Frame>) {
        // The pool's queue holds every frame, so it is never full; if the thread has ended
        // the frame is simply freed.
        let _ = self.back.try_send(frame);
    }

    /// Frames dropped because the consumer was behind (lossy delivery only).
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    /// Asks the thread to stop and waits for it.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        // Unblock a lossless producer waiting for a frame.
        while self.rx.try_recv().is_ok() {}
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }

    /// Whether the thread has ended.
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }
}

impl Drop for SimHandle {
    fn drop(&mut self) {
        self.stop();
    }
}

fn fill(frame: &mut Frame, integ: &Integrator, model: &Model, index: u64, generation: u64) {
    let t = integ.time();
    let p = integ.profile();
    frame.index = index;
    frame.generation = generation;
    frame.time_s = t;
    frame.angle.clear();
    frame.speed.clear();
    for r in &model.rotors {
        frame.angle.push(r.speed_ratio * p.theta(t));
        frame.speed.push(r.speed_ratio * p.omega(t));
    }
    frame.q.clear();
    frame.q.extend_from_slice(integ.q().as_slice());
    frame.joint_k = model.first_joint().map_or(0.0, |(ri, n, j)| {
        let (a, b) = (model.node(ri, n).dof(), model.node(ri, n + 1).dof());
        j.secant_stiffness(joint_angle_between(integ.q().as_slice(), a, b))
    });
}

/// Why the simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The integrator could not be built.
    #[error(transparent)]
    Solver(#[from] SolverError),
    /// A traced DOF does not exist.
    #[error("trace DOF {dof} does not exist: the model has {n_dof} DOF")]
    TraceDof {
        /// The DOF asked for.
        dof: usize,
        /// DOF in the model.
        n_dof: usize,
    },
    /// A command could not be carried out.
    #[error("{0}")]
    Command(String),
    /// The thread could not be started.
    #[error("cannot start the simulation thread: {0}")]
    Thread(std::io::Error),
}

/// Starts the simulation thread ("rotorscope-sim").
pub fn spawn(model: Model, config: SimConfig) -> Result<SimHandle, SimError> {
    if let Some(&dof) = config.trace_dofs.iter().find(|&&d| d >= model.n_dof()) {
        return Err(SimError::TraceDof {
            dof,
            n_dof: model.n_dof(),
        });
    }
    let integ = Integrator::new(&model, config.profile)?;
    let capacity = config.capacity.max(1);
    let (tx, rx) = bounded::<SimMessage>(capacity + 1);
    let (back, pool) = bounded::<Box<Frame>>(capacity);
    let steps = config.steps_per_frame.max(1);
    let width = config.trace_width(model.rotors.len());
    for _ in 0..capacity {
        let f = Frame {
            angle: vec![0.0; model.rotors.len()],
            speed: vec![0.0; model.rotors.len()],
            q: vec![0.0; model.n_dof()],
            trace_time: Vec::with_capacity(steps),
            trace: Vec::with_capacity(steps * width),
            ..Frame::default()
        };
        // The queue was made for `capacity` frames, so there is room for each.
        let _ = back.try_send(Box::new(f));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let dropped = Arc::new(AtomicU64::new(0));
    let (control, commands) = bounded::<Command>(64);
    let mut runner = Runner {
        wall0: Instant::now(),
        sim0: integ.time(),
        trace_time: Vec::new(),
        trace: Vec::new(),
        backlog: config.trace_backlog.max(TRACE_BACKLOG),
        width,
        trace_dofs: config.trace_dofs,
        model,
        integ,
        index: 0,
        generation: 0,
        steps,
        pace: config.pace,
        paused: false,
        step_once: false,
        frames: config.frames,
        delivery: config.delivery,
        tx,
        pool,
        commands,
        stop: stop.clone(),
        dropped: dropped.clone(),
    };
    runner.reset_backlog();
    let thread = std::thread::Builder::new()
        .name("rotorscope-sim".into())
        .spawn(move || runner.run())
        .map_err(SimError::Thread)?;
    Ok(SimHandle {
        rx,
        control,
        back,
        stop,
        dropped,
        thread: Some(thread),
    })
}

/// The simulation thread's state: the integrator and its model, the pace, the sub-frame
/// samples not yet delivered, and its ends of the queues.
struct Runner {
    model: Model,
    integ: Integrator,
    index: u64,
    generation: u64,
    steps: usize,
    trace_dofs: Vec<usize>,
    width: usize,
    pace: Pace,
    paused: bool,
    step_once: bool,
    /// Wall clock and simulated time at the last change of pace.
    wall0: Instant,
    sim0: f64,
    /// Sub-frame samples go here first, then into whichever frame is free.
    trace_time: Vec<f64>,
    trace: Vec<f64>,
    /// Most steps of samples held in `trace_time` / `trace`.
    backlog: usize,
    frames: Option<u64>,
    delivery: Delivery,
    tx: Sender<SimMessage>,
    pool: Receiver<Box<Frame>>,
    commands: Receiver<Command>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
}

/// What the pacing asks of the loop.
enum PaceWait {
    /// Go on and step.
    Step,
    /// Ahead of the clock (or paused): check again.
    Again,
}

impl Runner {
    /// The thread's loop: commands, pace, a frame's steps, delivery; until stopped, the
    /// frames asked for are made, the consumer is gone, or the solver fails.
    fn run(mut self) {
        loop {
            if self.stop.load(Ordering::Relaxed) || self.frames.is_some_and(|n| self.index >= n) {
                // The consumer may have gone already.
                let _ = self.tx.send(SimMessage::Finished(self.index));
                return;
            }
            if let Err(e) = self.commands() {
                let _ = self.tx.send(SimMessage::Failed(e));
                return;
            }
            if let PaceWait::Again = self.pace_wait() {
                continue;
            }
            if let Err(e) = self.advance() {
                let _ = self.tx.send(SimMessage::Failed(e));
                return;
            }
            if !self.deliver() {
                return;
            }
            self.index += 1;
        }
    }

    /// Carries out the commands waiting.
    fn commands(&mut self) -> Result<(), SolverError> {
        while let Ok(c) = self.commands.try_recv() {
            let generation = self.generation;
            self.command(c)?;
            self.width = self.trace_dofs.len() + self.model.rotors.len();
            if self.generation != generation {
                // Samples of another model or width cannot join the new ones. A pause, a pace
                // or a speed change keeps them: the motion goes on without a gap.
                self.reset_backlog();
            }
            self.wall0 = Instant::now();
            self.sim0 = self.integ.time();
        }
        Ok(())
    }

    /// Carries out one command.
    fn command(&mut self, c: Command) -> Result<(), SolverError> {
        match c {
            Command::Pause(p) => self.paused = p,
            Command::Step => self.step_once = true,
            Command::Pace(p, n) => {
                self.pace = p;
                self.steps = n.max(1);
            }
            Command::Speed { .. } | Command::Hold => {
                let t = self.integ.time();
                let p = self.integ.profile();
                let now = p.omega(t) * 60.0 / std::f64::consts::TAU;
                let (to_rpm, rate) = match c {
                    Command::Speed { to_rpm, rate } => (to_rpm, rate),
                    _ => (now, 0.0),
                };
                let from = if rate > 0.0 { now } else { to_rpm };
                let profile = SpeedProfile::Ramp {
                    t0: t,
                    theta0: p.theta(t),
                    from_rpm: from,
                    to_rpm,
                    rate: rate.max(0.0),
                };
                self.integ.set_profile(profile)?;
            }
            Command::Update(m) => {
                let t = self.integ.time();
                let (q, v) = (self.integ.q().clone(), self.integ.v().clone());
                let profile = *self.integ.profile();
                self.integ = Integrator::resume(&m, profile, t, &q, &v)?;
                self.model = *m;
                self.generation += 1;
            }
            Command::Restart(m, profile) => {
                self.integ = Integrator::new(&m, profile)?;
                self.model = *m;
                self.generation += 1;
                if self.trace_dofs.iter().any(|&d| d >= self.model.n_dof()) {
                    self.trace_dofs.clear();
                }
            }
            Command::Trace { dofs, backlog } => {
                if dofs.iter().all(|&x| x < self.model.n_dof()) {
                    self.trace_dofs = dofs;
                    self.generation += 1;
                    self.backlog = backlog.max(TRACE_BACKLOG);
                }
            }
        }
        Ok(())
    }

    /// Empties the held-back samples and sizes their buffers for `backlog` steps of the current
    /// width, so that the stepping loop never grows them (at the start and at every new
    /// generation, never per step).
    fn reset_backlog(&mut self) {
        let steps = self.backlog + self.steps;
        self.trace_time.clear();
        self.trace.clear();
        self.trace_time.reserve(steps);
        self.trace.reserve(steps * self.width);
    }

    /// Waits while paused or ahead of the pace's clock.
    fn pace_wait(&mut self) -> PaceWait {
        if self.paused && !self.step_once {
            std::thread::sleep(Duration::from_millis(2));
            self.wall0 = Instant::now();
            self.sim0 = self.integ.time();
            return PaceWait::Again;
        }
        if let Pace::SlowMotion(f) = self.pace
            && !self.step_once
        {
            let target = self.sim0 + self.wall0.elapsed().as_secs_f64() / f.max(1e-6);
            let ahead = self.integ.time() - target;
            if ahead > 0.0 {
                let wait = (ahead * f).min(0.002);
                std::thread::sleep(Duration::from_secs_f64(wait.max(1e-4)));
                return PaceWait::Again;
            }
            // Far behind (the machine cannot keep up): do not try to catch up.
            if -ahead > 0.25 {
                self.wall0 = Instant::now();
                self.sim0 = self.integ.time();
            }
        }
        self.step_once = false;
        PaceWait::Step
    }

    /// Steps one frame, sampling the traced DOF and the rotor angles at every step.
    fn advance(&mut self) -> Result<(), SolverError> {
        let (steps, width) = (self.steps, self.width);
        // Keep the backlog bounded: forget its oldest steps.
        if self.trace_time.len() + steps > self.backlog {
            let k = (self.trace_time.len() + steps - self.backlog).min(self.trace_time.len());
            self.trace_time.drain(..k);
            self.trace.drain(..k * width);
        }
        for _ in 0..steps {
            self.integ.step()?;
            let t = self.integ.time();
            self.trace_time.push(t);
            let q = self.integ.q();
            self.trace.extend(self.trace_dofs.iter().map(|&d| q[d]));
            let theta = self.integ.profile().theta(t);
            self.trace
                .extend(self.model.rotors.iter().map(|r| r.speed_ratio * theta));
        }
        debug_assert_eq!(self.trace.len(), self.trace_time.len() * width);
        Ok(())
    }

    /// Delivers the frame (lossy: drops and counts it when no frame is free); `false` when
    /// the consumer is gone.
    fn deliver(&mut self) -> bool {
        let frame = match self.delivery {
            Delivery::Lossy => self.pool.try_recv().ok(),
            Delivery::Lossless => loop {
                match self.pool.recv_timeout(Duration::from_millis(50)) {
                    Ok(f) => break Some(f),
                    Err(_) if self.stop.load(Ordering::Relaxed) => break None,
                    Err(_) => continue,
                }
            },
        };
        match frame {
            Some(mut f) => {
                fill(
                    &mut f,
                    &self.integ,
                    &self.model,
                    self.index,
                    self.generation,
                );
                f.trace_time.clear();
                f.trace_time.extend_from_slice(&self.trace_time);
                f.trace.clear();
                f.trace.extend_from_slice(&self.trace);
                self.trace_time.clear();
                self.trace.clear();
                if self.tx.send(SimMessage::Frame(f)).is_err() {
                    return false;
                }
            }
            None if self.delivery == Delivery::Lossy => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            None => {}
        }
        true
    }
}

/// Frames of one mode moving alone, `q(t) = A·Re(φ e^{iωt})` (no simulation): what `render
/// --mode N` shows, with the same sub-frame trace a simulation gives.
#[derive(Debug, Clone)]
pub struct ModeFrames {
    /// The mode shape over every DOF (normalised to a largest translation of 1).
    pub shape: Vec<num_complex::Complex64>,
    /// Its frequency, Hz.
    pub freq_hz: f64,
    /// Largest translation, m.
    pub amplitude_m: f64,
    /// Each rotor's speed meanwhile, rad/s.
    pub speed: Vec<f64>,
    /// Time step of the trace, s.
    pub dt: f64,
    /// Steps per frame.
    pub steps_per_frame: usize,
    /// DOF traced per step ([`SimConfig::trace_dofs`]).
    pub trace_dofs: Vec<usize>,
    /// The joint's stiffness shown, N·m/rad.
    pub joint_k: f64,
}

impl ModeFrames {
    fn q(&self, t: f64, d: usize) -> f64 {
        let p = num_complex::Complex64::from_polar(1.0, std::f64::consts::TAU * self.freq_hz * t);
        self.amplitude_m * (self.shape[d] * p).re
    }

    /// Frame number `k` (from 0).
    pub fn frame(&self, k: u64) -> Frame {
        let n = self.steps_per_frame as u64;
        let t_of = |s: u64| s as f64 * self.dt;
        let end = t_of((k + 1) * n);
        let mut f = Frame {
            index: k,
            generation: 0,
            time_s: end,
            angle: self.speed.iter().map(|w| w * end).collect(),
            speed: self.speed.clone(),
            q: (0..self.shape.len()).map(|d| self.q(end, d)).collect(),
            joint_k: self.joint_k,
            trace_time: Vec::with_capacity(self.steps_per_frame),
            trace: Vec::with_capacity(self.steps_per_frame * (self.trace_dofs.len() + 2)),
        };
        for s in k * n + 1..=(k + 1) * n {
            let t = t_of(s);
            f.trace_time.push(t);
            f.trace
                .extend(self.trace_dofs.iter().map(|&d| self.q(t, d)));
            f.trace.extend(self.speed.iter().map(|w| w * t));
        }
        f
    }
}
