//! Amplitude spectra: Hann-windowed, amplitude-corrected FFTs (rustfft) of uniformly sampled
//! signals, and the full (two-sided) spectrum of an orbit `x + j·y`, which separates forward
//! (positive frequency) from backward (negative frequency) whirl.

use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

/// A one-sided amplitude spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectrum {
    /// Bin frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Amplitude of a sinusoid at that frequency (same unit as the signal), after removing the
    /// mean and correcting for the Hann window's coherent gain.
    pub amplitude: Vec<f64>,
}

impl Spectrum {
    /// Frequency resolution, Hz.
    pub fn resolution(&self) -> f64 {
        self.freq_hz.get(1).copied().unwrap_or(0.0)
    }

    /// The largest amplitude within `[f_lo, f_hi]` Hz and its frequency.
    pub fn peak_in(&self, f_lo: f64, f_hi: f64) -> Option<(f64, f64)> {
        self.freq_hz
            .iter()
            .zip(&self.amplitude)
            .filter(|(f, _)| **f >= f_lo && **f <= f_hi)
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(f, a)| (*f, *a))
    }

    /// Amplitude interpolated at `f` Hz (nearest bin).
    pub fn at(&self, f: f64) -> f64 {
        let df = self.resolution();
        if df <= 0.0 {
            return 0.0;
        }
        let i = (f / df).round() as usize;
        self.amplitude.get(i).copied().unwrap_or(0.0)
    }
}

fn hann(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect()
}

/// Amplitude spectrum of `signal` sampled every `dt` s: mean removed, Hann window, scaled by
/// `2/Σw` so that a sinusoid of amplitude A on a bin shows A.
pub fn amplitude_spectrum(signal: &[f64], dt: f64) -> Spectrum {
    let n = signal.len();
    if n < 2 {
        return Spectrum {
            freq_hz: Vec::new(),
            amplitude: Vec::new(),
        };
    }
    let mean = signal.iter().sum::<f64>() / n as f64;
    let w = hann(n);
    let gain: f64 = w.iter().sum();
    let mut buf: Vec<Complex64> = signal
        .iter()
        .zip(&w)
        .map(|(x, wi)| Complex64::new((x - mean) * wi, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let half = n / 2 + 1;
    let df = 1.0 / (n as f64 * dt);
    Spectrum {
        freq_hz: (0..half).map(|k| k as f64 * df).collect(),
        amplitude: buf[..half]
            .iter()
            .enumerate()
            .map(|(k, c)| {
                let s = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                    1.0
                } else {
                    2.0
                };
                s * c.norm() / gain
            })
            .collect(),
    }
}

/// Full spectrum of the orbit `x + j·y`: frequencies from −fs/2 to fs/2 (Hz, ascending) and
/// the radius of the circular whirl at each (positive: forward, negative: backward).
pub fn full_spectrum(x: &[f64], y: &[f64], dt: f64) -> Spectrum {
    let n = x.len().min(y.len());
    if n < 2 {
        return Spectrum {
            freq_hz: Vec::new(),
            amplitude: Vec::new(),
        };
    }
    let (mx, my) = (
        x[..n].iter().sum::<f64>() / n as f64,
        y[..n].iter().sum::<f64>() / n as f64,
    );
    let w = hann(n);
    let gain: f64 = w.iter().sum();
    let mut buf: Vec<Complex64> = (0..n)
        .map(|i| Complex64::new((x[i] - mx) * w[i], (y[i] - my) * w[i]))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let df = 1.0 / (n as f64 * dt);
    let mut pairs: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let kk = if k <= n / 2 {
                k as f64
            } else {
                k as f64 - n as f64
            };
            (kk * df, buf[k].norm() / gain)
        })
        .collect();
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    Spectrum {
        freq_hz: pairs.iter().map(|p| p.0).collect(),
        amplitude: pairs.iter().map(|p| p.1).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sinusoid_on_a_bin_shows_its_amplitude() {
        let (n, dt) = (4096, 1e-3);
        let f0 = 50.0 * 1.0 / (n as f64 * dt) * 10.0; // on a bin
        let x: Vec<f64> = (0..n)
            .map(|i| 3.0 + 2.5 * (std::f64::consts::TAU * f0 * i as f64 * dt).sin())
            .collect();
        let s = amplitude_spectrum(&x, dt);
        let (f, a) = s.peak_in(1.0, 400.0).unwrap();
        assert!((f - f0).abs() < 1e-9 && (a - 2.5).abs() < 1e-9, "{f} {a}");
    }

    #[test]
    fn full_spectrum_separates_forward_and_backward_whirl() {
        let (n, dt) = (2048, 1e-3);
        let df = 1.0 / (n as f64 * dt);
        let (ff, fb) = (40.0 * df, 90.0 * df);
        let tau = std::f64::consts::TAU;
        // Forward circle of radius 2 at ff plus backward circle of radius 0.5 at fb.
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                2.0 * (tau * ff * t).cos() + 0.5 * (tau * fb * t).cos()
            })
            .collect();
        let y: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                2.0 * (tau * ff * t).sin() - 0.5 * (tau * fb * t).sin()
            })
            .collect();
        let s = full_spectrum(&x, &y, dt);
        assert!((s.peak_in(0.1, 500.0).unwrap().1 - 2.0).abs() < 1e-9);
        let (f, a) = s.peak_in(-500.0, -0.1).unwrap();
        assert!((f + fb).abs() < 1e-9 && (a - 0.5).abs() < 1e-9);
    }
}
