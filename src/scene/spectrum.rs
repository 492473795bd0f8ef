//! The spectrum panel: the amplitude spectrum (µm) of the spectrum node's x, or the full
//! spectrum of its orbit x + j·y, over the sliding window of the trace history (decimated to
//! the band that matters, through the one [`SpectrumPlan`] of `analysis::spectrum`), the
//! waterfall of past spectra, and the excitation lines at the current speeds: 1× and 2× of
//! each spool, their sum and difference, and every ball-pass frequency.

use std::f64::consts::TAU;

use super::{
    Drawing, FreqMarker, Scene, SpectrumPanel, WATERFALL_INTERVAL, WATERFALL_ROWS, WaterfallRow,
    short,
};
use crate::model::BearingKind;

impl Scene {
    /// Fills the spectrum panel of `out`.
    pub(super) fn spectrum(&mut self, out: &mut Drawing) {
        let sp = &mut out.spectrum;
        self.spectrum_values(sp);
        self.waterfall_rows(sp);
        self.excitation_markers(sp);
    }

    /// The spectrum of the latest window, once the history fills it.
    fn spectrum_values(&mut self, sp: &mut SpectrumPanel) {
        let k = self.opts.orbit_nodes.len();
        let n_rows = self.times.len();
        let n_fft = self.plan.len();
        let need = n_fft * self.decimation;
        let fs = 1.0 / (self.dt * self.decimation as f64);
        let df = fs / n_fft as f64;
        sp.title = format!(
            "{} spectrum of {}, µm (window {:.2} s, Δf {:.2} Hz)",
            if self.opts.full_spectrum { "full" } else { "x" },
            self.model.node_label(self.opts.spectrum_node),
            n_fft as f64 / fs,
            df
        );
        sp.freq_hz.clear();
        sp.amplitude_um.clear();
        sp.ready = n_rows >= need;
        if !sp.ready {
            return;
        }
        let start = n_rows - need;
        let (rows, width, dec) = (&self.rows, self.width, self.decimation);
        let value = |i: usize, c: usize| rows[(start + i * dec) * width + 1 + c];
        let first_bin = if self.opts.full_spectrum {
            self.plan.full_into(
                |i| (value(i, 2 * k), value(i, 2 * k + 1)),
                &mut self.amplitudes,
            );
            self.plan.first_full_bin()
        } else {
            self.plan
                .half_into(|i| value(i, 2 * k), &mut self.amplitudes);
            0
        };
        for (j, a) in self.amplitudes.iter().enumerate() {
            sp.freq_hz.push(((first_bin + j as i64) as f64 * df) as f32);
            sp.amplitude_um.push((a * 1e6) as f32);
        }
    }

    /// Waterfall: a row every interval of simulated time, the oldest dropped.
    fn waterfall_rows(&mut self, sp: &mut SpectrumPanel) {
        sp.waterfall.clear();
        if !self.opts.waterfall {
            return;
        }
        if sp.ready
            && self
                .waterfall
                .back()
                .is_none_or(|r| self.time - r.time_s as f64 >= WATERFALL_INTERVAL)
        {
            let mut row = if self.waterfall.len() == WATERFALL_ROWS {
                self.waterfall.pop_front().unwrap_or_default()
            } else {
                WaterfallRow::default()
            };
            row.time_s = self.time as f32;
            row.rpm = self.reference_rpm().unwrap_or(0.0) as f32;
            row.amplitude_um.clear();
            row.amplitude_um.extend_from_slice(&sp.amplitude_um);
            self.waterfall.push_back(row);
        }
        sp.waterfall.extend(
            self.waterfall
                .iter()
                .filter(|r| r.amplitude_um.len() == sp.amplitude_um.len())
                .cloned(),
        );
    }

    /// Excitation lines at the current speeds, and the band they set.
    fn excitation_markers(&self, sp: &mut SpectrumPanel) {
        let fs = 1.0 / (self.dt * self.decimation as f64);
        sp.markers.clear();
        let f: Vec<f64> = self.speed.iter().map(|w| w / TAU).collect();
        let names: Vec<String> = self.model.rotors.iter().map(|r| short(&r.name)).collect();
        let mut f_top: f64 = 0.0;
        for (fi, n) in f.iter().zip(&names) {
            sp.markers.push(FreqMarker {
                label: format!("f{n}"),
                freq_hz: *fi as f32,
            });
            sp.markers.push(FreqMarker {
                label: format!("2f{n}"),
                freq_hz: (2.0 * fi) as f32,
            });
            if self.opts.full_spectrum {
                // Backward whirl at the spool's speed shows at the negative frequency.
                sp.markers.push(FreqMarker {
                    label: format!("−f{n}"),
                    freq_hz: -*fi as f32,
                });
            }
            f_top = f_top.max(2.0 * fi.abs());
        }
        if f.len() == 2 && (f[0] - f[1]).abs() > 1e-6 {
            sp.markers.push(FreqMarker {
                label: format!("f{}+f{}", names[1], names[0]),
                freq_hz: (f[0] + f[1]) as f32,
            });
            sp.markers.push(FreqMarker {
                label: format!("f{}−f{}", names[0], names[1]),
                freq_hz: (f[0] - f[1]) as f32,
            });
        }
        let mut bp = 0;
        for b in &self.model.bearings {
            if let BearingKind::Hertz(h) = &b.kind {
                bp += 1;
                let wi = self.speed[b.inner.rotor];
                let wo = b.outer.map(|o| self.speed[o.rotor]).unwrap_or(0.0);
                let fb = h.ball_pass(wi, wo) / TAU;
                let tag = b
                    .name
                    .rsplit(' ')
                    .next()
                    .filter(|s| s.chars().all(|c| c.is_ascii_digit()))
                    .map(str::to_string)
                    .unwrap_or_else(|| bp.to_string());
                sp.markers.push(FreqMarker {
                    label: format!("BP{tag}"),
                    freq_hz: fb as f32,
                });
                f_top = f_top.max(fb);
            }
        }
        let band = (f_top * 1.15).max(5.0).min(0.5 * fs);
        if !self.opts.full_spectrum {
            sp.markers.retain(|m| m.freq_hz > 0.0);
        }
        sp.markers.retain(|m| m.freq_hz.abs() <= band as f32);
        sp.f_range_hz = if self.opts.full_spectrum {
            [-band as f32, band as f32]
        } else {
            [0.0, band as f32]
        };
    }
}
