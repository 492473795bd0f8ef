//! The sines and cosines of the angles that turn with the rotors (each rotor's unbalance
//! phase, each ball bearing's cage), step by step.
//!
//! Every such angle is `ratio · θ(t)`, with `θ` the reference rotor's angle (rad). At constant
//! speed it advances by the same `ratio · ω · Δt` every step, so its sine and cosine follow by
//! one rotation (four multiplications) instead of a `sin_cos`; every [`RESYNC`] steps they are
//! evaluated afresh, which bounds the rotations' round-off to about `RESYNC` ulp (1e-14).
//! Under a varying speed each one is evaluated directly.

use super::profile::SpeedProfile;

/// Steps between direct evaluations at constant speed.
pub const RESYNC: u32 = 64;

/// `(sin, cos)` of `ratio · θ` for a few ratios, advanced one time step at a time.
#[derive(Debug, Clone, Default)]
pub struct Turning {
    /// Angle per reference angle of each entry (speed ratio, cage ratio).
    ratios: Vec<f64>,
    /// `(sin, cos)` of each entry's angle at the last step.
    sc: Vec<(f64, f64)>,
    /// `(sin, cos)` of each entry's angle step, at constant speed.
    step_sc: Vec<(f64, f64)>,
    /// Steps since the last direct evaluation (0: evaluate directly next).
    since: u32,
    /// Whether the angle steps are constant (a constant-speed profile).
    constant: bool,
}

impl Turning {
    /// A table of the distinct `ratios`.
    pub fn new(ratios: impl IntoIterator<Item = f64>) -> Self {
        let mut out = Self::default();
        for r in ratios {
            if !out.ratios.contains(&r) {
                out.ratios.push(r);
            }
        }
        out.sc = vec![(0.0, 1.0); out.ratios.len()];
        out.step_sc = vec![(0.0, 1.0); out.ratios.len()];
        out
    }

    /// Starts over under `profile` with time step `dt` (s): the next [`Turning::advance`]
    /// evaluates directly.
    pub fn reset(&mut self, profile: &SpeedProfile, dt: f64) {
        self.since = 0;
        let omega = profile.constant_omega();
        self.constant = omega.is_some();
        if let Some(w) = omega {
            for (sc, r) in self.step_sc.iter_mut().zip(&self.ratios) {
                *sc = (r * w * dt).sin_cos();
            }
        }
    }

    /// Moves to the reference angle `theta` (rad) of the next time step: one step of `dt`
    /// after the last call, or anywhere just after [`Turning::reset`].
    pub fn advance(&mut self, theta: f64) {
        if self.constant && self.since > 0 && self.since < RESYNC {
            for ((s, c), (sd, cd)) in self.sc.iter_mut().zip(&self.step_sc) {
                let (s0, c0) = (*s, *c);
                *s = s0 * cd + c0 * sd;
                *c = c0 * cd - s0 * sd;
            }
            self.since += 1;
        } else {
            for (sc, r) in self.sc.iter_mut().zip(&self.ratios) {
                *sc = (r * theta).sin_cos();
            }
            self.since = 1;
        }
    }

    /// `(sin, cos)` of `ratio · θ` at the last step, `theta` (rad); evaluated from `theta`
    /// when there has been no step since [`Turning::reset`] or `ratio` is not in the table.
    pub fn sin_cos(&self, ratio: f64, theta: f64) -> (f64, f64) {
        match self.ratios.iter().position(|&r| r == ratio) {
            Some(i) if self.since > 0 => self.sc[i],
            _ => (ratio * theta).sin_cos(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_follows_the_direct_angles_at_constant_speed() {
        let profile = SpeedProfile::ConstantFrom {
            rpm: 3000.0,
            theta0: 0.7,
        };
        let dt = 6.25e-5;
        let ratios = [1.0, 1.4, 0.41];
        let mut turning = Turning::new(ratios);
        turning.reset(&profile, dt);
        let mut worst: f64 = 0.0;
        let mut t = 0.0;
        for _ in 0..100_000 {
            t += dt;
            let th = profile.theta(t);
            turning.advance(th);
            for r in ratios {
                let (s, c) = turning.sin_cos(r, th);
                let (se, ce) = (r * th).sin_cos();
                worst = worst.max((s - se).abs()).max((c - ce).abs());
            }
        }
        // About RESYNC rounding errors of one ulp, plus those of θ itself (ulp(θ) ≈ 4e-12 at
        // θ ≈ 3e3 rad, the same for both).
        assert!(worst < 1e-11, "worst difference {worst:e}");
        assert!(worst > 0.0, "no rotation took place");
    }

    #[test]
    fn a_varying_speed_is_evaluated_directly() {
        let profile = SpeedProfile::RunUp {
            from_rpm: 1000.0,
            to_rpm: 5000.0,
            duration: 1.0,
        };
        let dt = 1e-4;
        let mut turning = Turning::new([1.0, 1.4]);
        turning.reset(&profile, dt);
        for k in 1..500 {
            let th = profile.theta(k as f64 * dt);
            turning.advance(th);
            assert_eq!(turning.sin_cos(1.4, th), (1.4 * th).sin_cos());
        }
    }
}
