//! Amplitude spectra: Hann-windowed, amplitude-corrected FFTs (rustfft) of uniformly sampled
//! signals, and the full (two-sided) spectrum of an orbit `x + j·y`, which separates forward
//! (positive frequency) from backward (negative frequency) whirl.

use std::sync::Arc;

use rustfft::num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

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

/// Samples between fresh evaluations of [`tone`]'s phasor.
pub const TONE_RESYNC: usize = 64;

/// The Hann window of `n` samples, `0.5 − 0.5 cos(2π i/n)`, and its sum (its coherent gain
/// times `n`).
pub fn hann(n: usize) -> (Vec<f64>, f64) {
    let window: Vec<f64> = (0..n)
        .map(|i| 0.5 - 0.5 * (std::f64::consts::TAU * i as f64 / n as f64).cos())
        .collect();
    let gain = window.iter().sum();
    (window, gain)
}

/// Amplitude of a sinusoid at `f` Hz in `x` (sampled every `dt` s), from the DFT at exactly
/// that frequency (off the bins) of `x` less its mean, weighted by `window` (whose sum is
/// `gain`; as long as `x`): a sinusoid of amplitude A at `f` shows A (within the window's
/// leakage from other frequencies). The phasor `e^{−i 2π f dt k}` turns by one rotation a
/// sample and is evaluated afresh every [`TONE_RESYNC`] samples, so that its round-off stays
/// within a few ulp.
pub fn tone(x: &[f64], window: &[f64], gain: f64, dt: f64, f: f64) -> f64 {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let w0 = std::f64::consts::TAU * f * dt;
    let (sd, cd) = w0.sin_cos();
    let (mut re, mut im) = (0.0, 0.0);
    for (k, (xs, ws)) in x
        .chunks(TONE_RESYNC)
        .zip(window.chunks(TONE_RESYNC))
        .enumerate()
    {
        let (mut s, mut c) = (w0 * (k * TONE_RESYNC) as f64).sin_cos();
        for (&xi, &wi) in xs.iter().zip(ws) {
            let v = wi * (xi - mean);
            re += v * c;
            im -= v * s;
            (s, c) = (s * cd + c * sd, c * cd - s * sd);
        }
    }
    2.0 * (re * re + im * im).sqrt() / gain
}

/// A Hann-windowed, amplitude-corrected FFT of a fixed length, planned once and reused (its
/// buffers are sized up front, so a transform does not allocate). Every spectrum in rotorscope
/// — the sweep's and run-up's windows, `plot`, and the live picture — goes through it.
pub struct SpectrumPlan {
    fft: Arc<dyn Fft<f64>>,
    window: Vec<f64>,
    /// Σ w, the window's coherent gain times n.
    gain: f64,
    buf: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl std::fmt::Debug for SpectrumPlan {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SpectrumPlan")
            .field("len", &self.len())
            .finish()
    }
}

impl SpectrumPlan {
    /// A plan for `n` samples (n ≥ 2).
    pub fn new(n: usize) -> Self {
        let n = n.max(2);
        let fft = FftPlanner::new().plan_fft_forward(n);
        let scratch = vec![Complex64::default(); fft.get_inplace_scratch_len()];
        let (window, gain) = hann(n);
        Self {
            fft,
            window,
            gain,
            buf: vec![Complex64::default(); n],
            scratch,
        }
    }

    /// Samples per transform.
    pub fn len(&self) -> usize {
        self.window.len()
    }

    /// Always false: a plan has at least two samples.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Loads `sample(i)` = (x, y) for i in 0..n, removes the mean of each, applies the window
    /// and transforms in place.
    fn transform(&mut self, sample: impl Fn(usize) -> (f64, f64)) {
        let n = self.len();
        let (mut sx, mut sy) = (0.0, 0.0);
        for i in 0..n {
            let (x, y) = sample(i);
            sx += x;
            sy += y;
            self.buf[i] = Complex64::new(x, y);
        }
        let (mx, my) = (sx / n as f64, sy / n as f64);
        for (b, w) in self.buf.iter_mut().zip(&self.window) {
            *b = Complex64::new((b.re - mx) * w, (b.im - my) * w);
        }
        self.fft
            .process_with_scratch(&mut self.buf, &mut self.scratch);
    }

    /// One-sided amplitude spectrum of `x(i)`, i in 0..n: `out[k]` is the amplitude at bin k
    /// (k/(n·dt) Hz), k = 0..=n/2, in the signal's unit; a sinusoid of amplitude A on a bin
    /// shows A (scaled by `2/Σw`, and `1/Σw` at 0 Hz and at Nyquist).
    pub fn half_into(&mut self, x: impl Fn(usize) -> f64, out: &mut Vec<f64>) {
        self.transform(|i| (x(i), 0.0));
        let n = self.len();
        out.clear();
        out.extend(self.buf[..n / 2 + 1].iter().enumerate().map(|(k, c)| {
            let s = if k == 0 || (n.is_multiple_of(2) && k == n / 2) {
                1.0
            } else {
                2.0
            };
            s * c.norm() / self.gain
        }));
    }

    /// Full spectrum of the orbit `x(i) + j·y(i)`: whirl radii in ascending frequency, from
    /// bin −(n−1−n/2) to bin n/2 (negative: backward whirl, positive: forward). The first
    /// entry's bin is [`SpectrumPlan::first_full_bin`].
    pub fn full_into(&mut self, xy: impl Fn(usize) -> (f64, f64), out: &mut Vec<f64>) {
        self.transform(xy);
        let n = self.len();
        out.clear();
        let gain = self.gain;
        out.extend(self.buf[n / 2 + 1..].iter().map(|c| c.norm() / gain));
        out.extend(self.buf[..=n / 2].iter().map(|c| c.norm() / gain));
    }

    /// Amplitude of a sinusoid at `f` Hz in `x` (`len()` samples every `dt` s): [`tone`]
    /// with this plan's window.
    pub fn tone_amplitude(&self, x: &[f64], dt: f64, f: f64) -> f64 {
        debug_assert_eq!(x.len(), self.len());
        tone(x, &self.window, self.gain, dt, f)
    }

    /// The (negative) bin index of the first entry of [`SpectrumPlan::full_into`].
    pub fn first_full_bin(&self) -> i64 {
        let n = self.len() as i64;
        n / 2 + 1 - n
    }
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
    let mut amplitude = Vec::with_capacity(n / 2 + 1);
    SpectrumPlan::new(n).half_into(|i| signal[i], &mut amplitude);
    let df = 1.0 / (n as f64 * dt);
    Spectrum {
        freq_hz: (0..amplitude.len()).map(|k| k as f64 * df).collect(),
        amplitude,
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
    let mut plan = SpectrumPlan::new(n);
    let mut amplitude = Vec::with_capacity(n);
    plan.full_into(|i| (x[i], y[i]), &mut amplitude);
    let df = 1.0 / (n as f64 * dt);
    let k0 = plan.first_full_bin();
    Spectrum {
        freq_hz: (0..amplitude.len())
            .map(|k| (k0 + k as i64) as f64 * df)
            .collect(),
        amplitude,
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::TAU;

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
    fn the_tone_by_rotation_is_the_direct_dft_to_round_off() {
        // 16 000 samples (a sweep's second at its time step), two tones off the bins, an
        // offset: the turned phasor against `sin_cos` at every sample, and the amplitudes read.
        let (n, dt) = (16_000, 6.25e-5);
        let (f1, f2) = (57.123, 83.41);
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * dt;
                4e-6 + 3e-5 * (TAU * f1 * t + 0.3).cos() + 1e-5 * (TAU * f2 * t).sin()
            })
            .collect();
        let direct = |f: f64| {
            let mean = x.iter().sum::<f64>() / n as f64;
            let (mut re, mut im, mut gain) = (0.0, 0.0, 0.0);
            for (i, &xi) in x.iter().enumerate() {
                let w = 0.5 - 0.5 * (TAU * i as f64 / n as f64).cos();
                let (s, c) = (TAU * f * dt * i as f64).sin_cos();
                re += w * (xi - mean) * c;
                im -= w * (xi - mean) * s;
                gain += w;
            }
            2.0 * (re * re + im * im).sqrt() / gain
        };
        let plan = SpectrumPlan::new(n);
        for (f, amp) in [(f1, 3e-5), (f2, 1e-5)] {
            let (turned, exact) = (plan.tone_amplitude(&x, dt, f), direct(f));
            assert!(
                (turned - exact).abs() <= 1e-12 * exact,
                "{f} Hz: {turned:e} against {exact:e}"
            );
            assert!((turned - amp).abs() < 1e-3 * amp, "{f} Hz: {turned:e}");
        }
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
