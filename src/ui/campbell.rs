//! The viewer's small Campbell diagram, computed on a worker thread for the model shown, with
//! the current speed and the critical speeds; a worker that fails says so in the panel.

use super::*;

/// The viewer's Campbell diagram: being computed on its worker, ready, or failed (the panel
/// says why).
pub(super) enum CampbellState {
    Computing(Receiver<Result<Campbell, String>>),
    Ready(Campbell),
    Failed(String),
}

/// Starts computing the Campbell diagram of `model` up to `max_rpm` on a worker thread.
pub(super) fn compute_campbell(model: Model, max_rpm: f64) -> CampbellState {
    let (tx, rx) = bounded(1);
    let started = std::thread::Builder::new()
        .name("rotorscope-campbell".into())
        .spawn(move || {
            let r = System::assemble(&model, AssemblyOptions::LINEAR)
                .map_err(|e| e.to_string())
                .and_then(|sys| {
                    let n = 40;
                    let rpm: Vec<f64> = (0..=n).map(|i| max_rpm * i as f64 / n as f64).collect();
                    campbell(&model, &sys, &rpm, 6).map_err(|e| e.to_string())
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
    /// The small Campbell diagram, with the current speed and the critical speeds.
    pub(super) fn campbell_ui(&mut self, ui: &mut egui::Ui) {
        use egui_plot::{Line, Plot, Points, VLine};
        if let CampbellState::Computing(rx) = &self.campbell {
            match rx.try_recv() {
                Ok(Ok(c)) => self.campbell = CampbellState::Ready(c),
                Ok(Err(e)) => self.campbell = CampbellState::Failed(e),
                Err(TryRecvError::Disconnected) => {
                    self.campbell =
                        CampbellState::Failed("the Campbell worker ended without a result".into())
                }
                Err(TryRecvError::Empty) => {}
            }
        }
        ui.label(RichText::new("Campbell diagram").strong());
        let c = match &self.campbell {
            CampbellState::Ready(c) => c,
            CampbellState::Computing(_) => {
                ui.label("computing…");
                return;
            }
            CampbellState::Failed(e) => {
                ui.colored_label(
                    Color32::from_rgb(230, 90, 80),
                    format!("not available: {e}"),
                );
                return;
            }
        };
        let current = self.scene.reference_rpm().unwrap_or(self.state.target_rpm);
        let rpm_max = c.rpm.last().copied().unwrap_or(1.0);
        Plot::new("campbell")
            .height(170.0)
            .allow_drag(false)
            .allow_zoom(false)
            .allow_scroll(false)
            .x_axis_label("ωH (rpm)")
            .y_axis_label("Hz")
            .show(ui, |p| {
                for b in &c.branches {
                    let pts: Vec<[f64; 2]> = c
                        .rpm
                        .iter()
                        .zip(&b.freq_hz)
                        .map(|(r, f)| [*r, *f])
                        .collect();
                    p.line(
                        Line::new(format!("mode {}", b.index + 1), pts)
                            .color(Color32::from_gray(170)),
                    );
                }
                for e in &c.excitations {
                    let pts = vec![[0.0, 0.0], [rpm_max, e.hz_per_rev_s * rpm_max / 60.0]];
                    p.line(
                        Line::new(e.label.clone(), pts)
                            .color(Color32::from_rgb(120, 160, 255))
                            .width(1.0),
                    );
                }
                let crit: Vec<[f64; 2]> = c
                    .crossings
                    .iter()
                    .filter(|x| x.excitation.starts_with("1×"))
                    .map(|x| [x.rpm, x.freq_hz])
                    .collect();
                p.points(
                    Points::new("critical speeds", crit)
                        .radius(3.0)
                        .color(Color32::from_rgb(255, 200, 80)),
                );
                p.vline(VLine::new("now", current).color(Color32::from_rgb(255, 90, 90)));
            });
        // Say when a critical speed is being crossed (within 3%).
        if let Some(x) = c
            .crossings
            .iter()
            .filter(|x| x.excitation.starts_with("1×"))
            .find(|x| (x.rpm - current).abs() < 0.03 * x.rpm.max(1.0))
        {
            ui.label(
                RichText::new(format!(
                    "crossing a critical speed: {:.0} rpm ({} meets a {:?} mode at {:.1} Hz)",
                    x.rpm, x.excitation, x.whirl, x.freq_hz
                ))
                .color(Color32::from_rgb(255, 200, 80)),
            );
        }
    }
}
