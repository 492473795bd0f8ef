//! The viewer's Campbell diagram, computed on a worker thread for the model shown and handed
//! to the scene, which draws it beside the 3D view (the same panel as the export's) with the
//! current speed, the critical speeds and the crossing banner. The control panel says when it
//! is being computed or why it failed, and shows or hides it.

use super::*;

/// The viewer's Campbell diagram: being computed on its worker, ready (and given to the
/// scene), or failed (the control panel says why).
pub(super) enum CampbellState {
    Computing(Receiver<Result<Diagram, String>>),
    Ready(Diagram),
    Failed(String),
}

/// The diagram and the ghost of each of its crossings' modes.
pub(super) type Diagram = (Campbell, Vec<Option<crate::scene::ModeGhost>>);

/// Starts computing the Campbell diagram of `model` for runs up to `max_rpm` on a worker
/// thread.
pub(super) fn compute_campbell(model: Model, max_rpm: f64) -> CampbellState {
    let (tx, rx) = bounded(1);
    let started = std::thread::Builder::new()
        .name("rotorscope-campbell".into())
        .spawn(move || {
            let r = campbell_up_to(&model, max_rpm)
                .map_err(|e| e.to_string())
                .map(|c| {
                    let ghosts = crate::analysis::campbell::crossing_modes(&model, &c)
                        .map(|ms| {
                            ms.iter()
                                .zip(&c.crossings)
                                .map(|(m, x)| {
                                    m.as_ref()
                                        .map(|m| crate::scene::mode_ghost(&model, m, x.branch))
                                })
                                .collect()
                        })
                        .unwrap_or_default();
                    (c, ghosts)
                });
            // The viewer may have moved on to another model and dropped the receiver.
            let _ = tx.send(r);
        });
    match started {
        Ok(_) => CampbellState::Computing(rx),
        Err(e) => CampbellState::Failed(format!("cannot start the Campbell worker: {e}")),
    }
}

impl App {
    /// Whether `--exit-after` is due `ahead` frames from now: its frames are drawn, and the
    /// Campbell diagram is in (or failed), so that a scripted last frame shows the whole
    /// picture. A diagram that arrived is first drawn in one frame before the last: the frame
    /// it arrives in draws its still panels whole, the next starts from their backdrop (and
    /// the controls panel's copy) as every later frame at a constant speed does, so that the
    /// last frame is one of those.
    pub(super) fn exit_due(&self, ahead: u64) -> bool {
        let settled = match self.campbell {
            CampbellState::Computing(_) => false,
            // `campbell_frames` counts the frames drawn so far: the frame being drawn
            // (`ahead` 1) is last with one before it, the frame just drawn (`ahead` 0) with
            // one before that.
            CampbellState::Ready(_) => self.campbell_frames + ahead >= 2,
            CampbellState::Failed(_) => true,
        };
        settled
            && self
                .opts
                .exit_after
                .is_some_and(|n| self.frames + ahead >= n)
    }

    /// The reference speed shown, rpm: the simulation's latest, or the target before any
    /// frame has arrived.
    fn current_rpm(&self) -> f64 {
        match self.scene.reference_rpm() {
            Some(r) if self.scene.frames() > 0 => r,
            _ => self.state.target_rpm,
        }
    }

    /// Takes the worker's diagram when it is done and gives it to the scene.
    pub(super) fn poll_campbell(&mut self) {
        if let CampbellState::Computing(rx) = &self.campbell {
            match rx.try_recv() {
                Ok(Ok((c, ghosts))) => {
                    self.scene.set_campbell(Some(c.clone()));
                    self.scene.set_crossing_ghosts(ghosts.clone());
                    self.campbell = CampbellState::Ready((c, ghosts));
                }
                Ok(Err(e)) => self.campbell = CampbellState::Failed(e),
                Err(TryRecvError::Disconnected) => {
                    self.campbell =
                        CampbellState::Failed("the Campbell worker ended without a result".into())
                }
                Err(TryRecvError::Empty) => {}
            }
        }
    }

    /// The Campbell section of the control panel: its state, and whether the panel (and the
    /// crossing banner) is shown.
    pub(super) fn campbell_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(RichText::new("Campbell diagram").strong());
        match &self.campbell {
            CampbellState::Ready((c, _)) => {
                let n = crate::scene::excited_crossings(c).len();
                ui.label(format!(
                    "beside the 3D view: {n} critical speeds up to {:.0} rpm",
                    c.rpm.last().copied().unwrap_or(0.0)
                ));
            }
            CampbellState::Computing(_) => {
                ui.label("computing…");
            }
            CampbellState::Failed(e) => {
                ui.colored_label(
                    Color32::from_rgb(230, 90, 80),
                    format!("not available: {e}"),
                );
            }
        }
        let mut show = self.scene.options().campbell;
        let mut all = self.scene.options().campbell_all_lines;
        ui.horizontal(|ui| {
            ui.checkbox(&mut show, "show");
            ui.checkbox(&mut all, "2× and ball-pass lines");
        });
        self.scene.set_campbell_options(show, all);
        let mut n = self.ghost_mode;
        ui.horizontal(|ui| {
            ui.label("mode ghost");
            ui.add(egui::DragValue::new(&mut n).range(0..=12));
            ui.label(if n == 0 {
                "(the mode being crossed)"
            } else {
                ""
            });
        });
        if n != self.ghost_mode {
            self.ghost_mode = n;
            self.set_ghost_mode(n);
            if n == 0 {
                self.stop_mode_alone();
            }
        }
        let mut alone = self.mode_alone.is_some();
        ui.add_enabled_ui(self.ghost_mode > 0, |ui| {
            ui.checkbox(&mut alone, "animate it alone (the simulation waits)");
        });
        if alone != self.mode_alone.is_some() {
            if alone {
                self.start_mode_alone();
            } else {
                self.stop_mode_alone();
            }
        }
    }

    /// Animates the ghost's mode alone: the simulation pauses, the scene is fed the mode's
    /// motion at its natural frequency (10 µm at its largest translation), slowed 50 times
    /// at about 60 redraws a second.
    pub(super) fn start_mode_alone(&mut self) {
        let Some(g) = self.scene.ghost().cloned() else {
            return;
        };
        let model = &self.state.model;
        let dt = model.integrator.dt;
        let w = self.current_rpm() * std::f64::consts::TAU / 60.0;
        let frames = crate::sim::ModeFrames {
            shape: g.shape.clone(),
            freq_hz: g.freq_hz,
            amplitude_m: 10e-6,
            speed: model.rotors.iter().map(|r| r.speed_ratio * w).collect(),
            dt,
            steps_per_frame: ((1.0 / (60.0 * 50.0 * dt)).ceil() as usize).max(1),
            trace_dofs: self.scene.trace_dofs().to_vec(),
            joint_k: model
                .first_joint()
                .map(|(_, _, j)| j.k_theta1)
                .unwrap_or(0.0),
        };
        self.sim.send(Command::Pause(true));
        self.scene.clear_history();
        self.mode_alone = Some((frames, 0));
        self.state.message = Some((format!("{} alone", g.title), false));
    }

    /// Back to the simulation from a mode animated alone.
    pub(super) fn stop_mode_alone(&mut self) {
        if self.mode_alone.take().is_some() {
            self.scene.clear_history();
            self.sim.send(Command::Pause(self.state.paused));
        }
    }

    /// Draws mode `n` (1-based, at the current speed) as the ghost; 0: the mode being
    /// crossed. A mode that cannot be computed is said in the panel's message line.
    pub(super) fn set_ghost_mode(&mut self, n: usize) {
        if n == 0 {
            self.scene.set_ghost(None);
            return;
        }
        let model = &self.state.model;
        let rpm = self.current_rpm();
        let found = System::assemble(model, AssemblyOptions::LINEAR)
            .map_err(|e| e.to_string())
            .and_then(|sys| {
                crate::analysis::modes::modes(
                    model,
                    &sys,
                    &model.rotor_speeds(rpm * std::f64::consts::TAU / 60.0),
                    Some(n),
                )
                .map_err(|e| e.to_string())
            });
        match found {
            Ok(ms) if ms.len() >= n => {
                let g = crate::scene::mode_ghost(model, &ms[n - 1], n);
                self.scene.set_ghost(Some(g));
            }
            Ok(ms) => {
                self.state.message = Some((
                    format!("mode {n}: the model has {} modes at {rpm:.0} rpm", ms.len()),
                    true,
                ))
            }
            Err(e) => self.state.message = Some((format!("mode {n}: {e}"), true)),
        }
    }
}
