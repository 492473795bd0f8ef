//! The control panel: playback, pace, speeds and run-ups, live physics, restarts, what the
//! panels show, teaching mode; every change becomes an [`Action`] for
//! [`state::ViewerState`].

use super::*;

/// A node picker; `true` when the choice changed.
pub(super) fn node_combo_ui(
    ui: &mut egui::Ui,
    id: (&str, usize),
    what: &str,
    slot: &mut GlobalNode,
    nodes: &[GlobalNode],
    model: &Model,
) -> bool {
    let before = *slot;
    egui::ComboBox::from_id_salt(id)
        .selected_text(format!("{what}: {}", node_name(model, *slot)))
        .show_ui(ui, |ui| {
            for n in nodes {
                ui.selectable_value(slot, *n, node_name(model, *n));
            }
        });
    *slot != before
}

pub(super) fn node_name(model: &Model, n: GlobalNode) -> String {
    let mut s = model.node_label(n);
    for d in &model.rotors[n.rotor].disks {
        if d.node == n.node {
            s = format!("{s} ({})", d.name);
        }
    }
    s
}

impl App {
    pub(super) fn teaching_toggle(&mut self) {
        self.opts.teaching = !self.opts.teaching;
    }

    /// The controls panel.
    pub(super) fn controls_ui(&mut self, ui: &mut egui::Ui) {
        let mut actions: Vec<Action> = Vec::new();
        egui::ScrollArea::vertical().show(ui, |ui| {
            self.playback_ui(ui, &mut actions);
            ui.separator();
            self.pace_ui(ui, &mut actions);
            ui.separator();
            self.speed_ui(ui, &mut actions);
            ui.separator();
            self.physics_ui(ui, &mut actions);
            ui.separator();
            self.view_ui(ui);
            ui.separator();
            self.campbell_ui(ui);
            ui.separator();
            self.status_ui(ui);
        });
        for a in actions {
            let o = self.state.apply(a);
            self.send_outcome(o);
        }
    }

    /// The title, the source and play / step / restart.
    fn playback_ui(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        ui.heading("rotorscope");
        ui.label(RichText::new(&self.state.origin).small());
        ui.horizontal(|ui| {
            if ui
                .button(if self.state.paused { "Run" } else { "Pause" })
                .clicked()
            {
                actions.push(Action::TogglePause);
            }
            if ui.button("Step").clicked() {
                actions.push(Action::Step);
            }
            if ui.button("Restart").clicked() {
                actions.push(Action::Restart);
            }
        });
    }

    /// Real time, slow motion or as fast as possible.
    fn pace_ui(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        ui.label(RichText::new("Pace").strong());
        let c = &mut self.state.controls;
        ui.horizontal(|ui| {
            let mut changed = ui
                .radio_value(&mut c.pace, PaceChoice::RealTime, "real time")
                .changed();
            changed |= ui
                .radio_value(&mut c.pace, PaceChoice::SlowMotion, "slow ×")
                .changed();
            ui.add(egui::TextEdit::singleline(&mut c.slow_motion).desired_width(40.0));
            changed |= ui
                .radio_value(&mut c.pace, PaceChoice::Max, "max")
                .changed();
            if changed {
                actions.push(Action::ApplyPace);
            }
        });
        if ui.button("Apply pace").clicked() {
            actions.push(Action::ApplyPace);
        }
    }

    /// ωH, run-ups and their rate, the speed ratio.
    fn speed_ui(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        let c = &mut self.state.controls;
        let model_rotors: Vec<String> = self
            .state
            .model
            .rotors
            .iter()
            .map(|r| r.name.clone())
            .collect();
        ui.label(RichText::new("Speed").strong());
        egui::Grid::new("speed").num_columns(2).show(ui, |ui| {
            ui.label("ωH (rpm)");
            ui.add(egui::TextEdit::singleline(&mut c.rpm).desired_width(70.0));
            ui.end_row();
            if model_rotors.len() >= 2 {
                ui.label(format!("ω{}/ω{} (live)", model_rotors[0], model_rotors[1]));
                ui.add(egui::TextEdit::singleline(&mut c.ratio).desired_width(70.0));
                ui.end_row();
            }
            ui.label("run-up to (rpm)");
            ui.add(egui::TextEdit::singleline(&mut c.ramp_to).desired_width(70.0));
            ui.end_row();
            ui.label("rate (rpm/s)");
            ui.add(egui::TextEdit::singleline(&mut c.ramp_rate).desired_width(70.0));
            ui.end_row();
        });
        ui.horizontal(|ui| {
            if ui.button("Set ωH").clicked() {
                actions.push(Action::ApplySpeed);
            }
            if model_rotors.len() >= 2 && ui.button("Set ratio").clicked() {
                actions.push(Action::ApplyRatio);
            }
        });
        ui.horizontal(|ui| {
            if ui.button("Start run-up").clicked() {
                actions.push(Action::StartRunUp);
            }
            if ui.button("Hold speed").clicked() {
                actions.push(Action::StopRunUp);
            }
        });
    }

    /// Live physics (the motion goes on) and the changes that restart from rest.
    fn physics_ui(&mut self, ui: &mut egui::Ui, actions: &mut Vec<Action>) {
        let c = &mut self.state.controls;
        ui.label(RichText::new("Physics (live: the motion goes on)").strong());
        egui::Grid::new("physics").num_columns(2).show(ui, |ui| {
            for (label, field) in [
                ("disk 1 eccentricity (µm)", &mut c.eccentricity_um),
                ("disk 1 phase (°)", &mut c.phase_deg),
                ("joint Φ0 (µrad)", &mut c.phi0_urad),
                ("joint kθ1 (N·m/rad)", &mut c.k_theta1),
                ("joint kθ2 (N·m/rad)", &mut c.k_theta2),
                ("damping ξ1", &mut c.xi1),
                ("damping ξ2", &mut c.xi2),
            ] {
                ui.label(label);
                ui.add(egui::TextEdit::singleline(field).desired_width(80.0));
                ui.end_row();
            }
        });
        if ui.button("Apply physics").clicked() {
            actions.push(Action::ApplyPhysics);
        }
        ui.label(RichText::new("Restarts from rest").strong());
        let nn = self
            .state
            .model
            .rotors
            .first()
            .map(|r| r.n_nodes())
            .unwrap_or(1);
        let mut node = c.disk1_node;
        egui::ComboBox::from_label("disk 1 node")
            .selected_text(format!("{node}"))
            .show_ui(ui, |ui| {
                for n in 1..=nn {
                    let tag = match n {
                        3 => " (P1)",
                        4 => " (P2)",
                        5 => " (P3)",
                        _ => "",
                    };
                    ui.selectable_value(&mut node, n, format!("{n}{tag}"));
                }
            });
        if node != c.disk1_node {
            actions.push(Action::SetDisk1Node(node));
        }
        let mut mesh = self.state.mesh;
        egui::ComboBox::from_label("mesh (elements per element)")
            .selected_text(format!("×{mesh}"))
            .show_ui(ui, |ui| {
                for k in 1..=4 {
                    ui.selectable_value(&mut mesh, k, format!("×{k}"));
                }
            });
        if mesh != self.state.mesh {
            actions.push(Action::SetMesh(mesh));
        }
        egui::ComboBox::from_label("preset")
            .selected_text(c.preset.clone())
            .show_ui(ui, |ui| {
                for p in presets::PRESETS {
                    ui.selectable_value(&mut c.preset, p.name.to_string(), p.name);
                }
            });
        if ui.button("Load preset").clicked() {
            actions.push(Action::LoadPreset);
        }
        ui.horizontal(|ui| {
            ui.add(
                egui::TextEdit::singleline(&mut c.file)
                    .hint_text("scenario.toml")
                    .desired_width(150.0),
            );
            if ui.button("Open").clicked() {
                actions.push(Action::OpenFile);
            }
        });
    }

    /// What the panels show, the exaggeration, teaching mode, captures and help.
    fn view_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(RichText::new("View").strong());
        let model = &self.state.model;
        let nodes: Vec<GlobalNode> = model
            .rotors
            .iter()
            .enumerate()
            .flat_map(|(ri, r)| (0..r.n_nodes()).map(move |n| (ri, n)))
            .map(|(ri, n)| model.node(ri, n))
            .collect();
        let mut rebuild = false;
        for (k, slot) in self.orbit_choice.iter_mut().enumerate() {
            rebuild |= node_combo_ui(
                ui,
                ("orbit", k),
                &format!("orbit {}", k + 1),
                slot,
                &nodes,
                model,
            );
        }
        rebuild |= node_combo_ui(
            ui,
            ("spectrum", 0),
            "spectrum",
            &mut self.spectrum_choice,
            &nodes,
            model,
        );
        rebuild |= ui
            .checkbox(&mut self.full_spectrum, "full spectrum (forward/backward)")
            .changed();
        ui.horizontal(|ui| {
            rebuild |= ui.checkbox(&mut self.auto_exaggeration, "auto").changed();
            let r = ui.add_enabled(
                !self.auto_exaggeration,
                egui::Slider::new(&mut self.exaggeration, 10.0..=1e6)
                    .logarithmic(true)
                    .text("deflection ×"),
            );
            if r.changed() {
                self.scene.set_exaggeration(Some(self.exaggeration));
            }
        });
        if rebuild {
            if self.auto_exaggeration {
                self.scene.set_exaggeration(None);
            }
            self.rebuild_scene();
        }
        ui.horizontal(|ui| {
            ui.checkbox(&mut self.opts.teaching, "teaching mode");
            if ui.button("Reset view").clicked() {
                self.camera = Camera::default();
            }
        });
        ui.horizontal(|ui| {
            if ui.button("Screenshot").clicked() {
                self.screenshot = true;
            }
            let label = if self.recording.is_some() {
                "Stop recording"
            } else {
                "Record PNGs"
            };
            if ui.button(label).clicked() {
                self.toggle_recording();
            }
            if ui.button("Help").clicked() {
                self.help = !self.help;
            }
        });
    }

    /// Frame counter, frame rate, real-time factor, frames dropped at the chosen pace, adapter,
    /// messages.
    fn status_ui(&mut self, ui: &mut egui::Ui) {
        ui.label(format!(
            "frame {}   {:.0} frames/s   sim {:.2}× real time   dropped {}",
            self.frames,
            self.fps,
            self.rt_factor,
            self.drops.while_paced(self.sim.dropped())
        ));
        if let Some(g) = &self.gfx {
            ui.label(RichText::new(format!("adapter: {}", g.adapter)).small());
        }
        if let Some((m, err)) = &self.state.message {
            ui.label(RichText::new(m).color(if *err {
                Color32::from_rgb(255, 110, 90)
            } else {
                Color32::from_rgb(150, 220, 150)
            }));
        }
        if let Some(e) = &self.sim_error {
            ui.label(RichText::new(e).color(Color32::from_rgb(255, 110, 90)));
        }
    }
}
