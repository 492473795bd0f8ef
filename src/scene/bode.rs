//! The Bode strip of a run-up: at every drawing, each spool's synchronous (1×) amplitude of
//! the spectrum node's x over the spectrum's window (the window's samples against that
//! spool's current speed), kept against the reference speed, so that the resonance builds up
//! as the run passes it.

use std::f64::consts::TAU;

use super::{BodeCurve, BodePanel, Drawing, Scene, nice_ceil};

/// Most points the strip keeps (every other one is dropped beyond).
const MAX_POINTS: usize = 4000;

impl Scene {
    /// The 1× amplitude (m) of the spectrum node's x at frequency `f` (Hz) over the last
    /// spectrum window: `2 |Σ w_i x_i e^{−iωt_i}| / Σ w_i` on the decimated samples, Hann
    /// weights `w_i` (the other spool's line, a few Hz away, would leak into a plain sum).
    /// `None` until the window is full.
    pub(super) fn synchronous_amplitude(&self, f: f64) -> Option<f64> {
        let k = self.opts.orbit_nodes.len();
        let n = self.plan.len();
        let need = n * self.decimation;
        let rows = self.times.len();
        if rows < need || n == 0 {
            return None;
        }
        let start = rows - need;
        let (mut re, mut im, mut sum_w) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let r = start + i * self.decimation;
            let (t, x) = (self.times[r], self.row(r, 2 * k));
            let w = 0.5 - 0.5 * (TAU * i as f64 / n as f64).cos();
            let (s, c) = (TAU * f * t).sin_cos();
            re += w * x * c;
            im -= w * x * s;
            sum_w += w;
        }
        Some(2.0 * (re * re + im * im).sqrt() / sum_w.max(1e-30))
    }

    /// Fills the Bode strip of `out` (none unless asked for).
    pub(super) fn bode_panel(&mut self, out: &mut Drawing) {
        let Some([lo, hi]) = self.opts.bode else {
            out.bode = None;
            return;
        };
        let rpm = self.window_rpm().unwrap_or(0.0);
        // Each spool's 1x at its mean speed over the window (the speed the point is drawn at).
        let amps: Option<Vec<f64>> = (0..self.model.rotors.len())
            .map(|ri| {
                self.window_speed(ri)
                    .and_then(|w| self.synchronous_amplitude(w.abs() / TAU))
            })
            .collect();
        if let Some(a) = amps {
            let moved = self
                .bode
                .last()
                .is_none_or(|(r, _)| (rpm - r).abs() >= 1e-3 * rpm.abs().max(1.0));
            if moved {
                if self.bode.len() >= MAX_POINTS {
                    let kept: Vec<_> = self.bode.iter().step_by(2).cloned().collect();
                    self.bode = kept;
                }
                self.bode.push((rpm, a));
            }
        }
        let top = self
            .bode
            .iter()
            .flat_map(|(_, a)| a.iter().copied())
            .fold(0.0_f64, f64::max)
            * 1e6;
        let curves = self
            .model
            .rotors
            .iter()
            .enumerate()
            .filter(|(_, r)| r.speed_ratio != 0.0)
            .map(|(ri, r)| BodeCurve {
                label: format!("1x {}", r.name),
                rotor: ri,
                points: self
                    .bode
                    .iter()
                    .map(|(s, a)| [*s as f32, (a[ri] * 1e6) as f32])
                    .collect(),
            })
            .collect();
        out.bode = Some(BodePanel {
            title: format!(
                "1x of {} x, µm ({} s windows at their mean speed)",
                self.model.node_label(self.opts.spectrum_node),
                crate::scene::format_count(self.opts.spectrum_window)
            ),
            x_label: format!("rpm ({})", self.model.reference_name()),
            rpm_range: [lo as f32, hi as f32],
            amplitude_top: if top > 0.0 {
                nice_ceil(1.1 * top) as f32
            } else {
                1.0
            },
            curves,
            current_rpm: rpm as f32,
        });
    }

    /// The reference speed over the spectrum window, rpm: the reference rotor's mean speed
    /// there (its angle turned over the window's time), which is the window's middle speed in
    /// a linear run-up, where the 1× amplitude is measured. `None` until the window is full.
    fn window_rpm(&self) -> Option<f64> {
        let ri = self
            .model
            .rotors
            .iter()
            .position(|r| r.speed_ratio != 0.0)?;
        Some(self.window_speed(ri)? / self.model.rotors[ri].speed_ratio * 60.0 / TAU)
    }

    /// Rotor `ri`'s mean speed over the spectrum window, rad/s (the angle it turned there
    /// over the window's time). `None` until the window is full.
    fn window_speed(&self, ri: usize) -> Option<f64> {
        let need = self.plan.len() * self.decimation;
        let rows = self.times.len();
        if rows < need || need < 2 {
            return None;
        }
        let (a, b) = (rows - need, rows - 1);
        let c = self.trace_dofs.len() + ri;
        let dt = self.times[b] - self.times[a];
        Some((self.row(b, c) - self.row(a, c)) / dt.max(1e-30))
    }

    /// Forgets the Bode strip's history.
    pub fn clear_bode(&mut self) {
        self.bode.clear();
    }
}
