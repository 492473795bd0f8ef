//! How the reference speed varies in time: constant, continuing another run's angle, a live
//! ramp, or a linear run-up. Speeds are rpm at the edges (the profile's fields) and rad/s in
//! [`SpeedProfile::omega`]; angles are rad.

/// How the reference speed varies in time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedProfile {
    /// Constant reference speed, rpm.
    Constant {
        /// rpm.
        rpm: f64,
    },
    /// Constant speed, rpm, with the reference rotor at angle `theta0` (rad) at t = 0: a run
    /// that continues another one keeps the unbalance and cage phases.
    ConstantFrom {
        /// rpm.
        rpm: f64,
        /// Angle at t = 0, rad.
        theta0: f64,
    },
    /// From time `t0` (s), where the reference rotor is at angle `theta0` (rad) and speed
    /// `from_rpm`, ramps at `rate` rpm/s (≥ 0) toward `to_rpm` and then holds it; constant
    /// at `from_rpm` before `t0`. Live speed changes continue a run with it, so the angle
    /// (unbalance and cage phases) and the speed stay continuous.
    Ramp {
        /// Start time, s.
        t0: f64,
        /// Angle at `t0`, rad.
        theta0: f64,
        /// Speed at `t0`, rpm.
        from_rpm: f64,
        /// Target speed, rpm.
        to_rpm: f64,
        /// Ramp rate, rpm/s (0: hold `from_rpm`).
        rate: f64,
    },
    /// Linear run-up (or run-down) from `from_rpm` to `to_rpm` over `duration` s, then constant.
    RunUp {
        /// Start speed, rpm.
        from_rpm: f64,
        /// End speed, rpm.
        to_rpm: f64,
        /// Ramp duration, s.
        duration: f64,
    },
}

impl SpeedProfile {
    /// Reference speed at time t, rad/s.
    pub fn omega(&self, t: f64) -> f64 {
        let k = std::f64::consts::TAU / 60.0;
        match *self {
            SpeedProfile::Constant { rpm } | SpeedProfile::ConstantFrom { rpm, .. } => rpm * k,
            SpeedProfile::Ramp { .. } => self.ramp_rpm(t) * k,
            SpeedProfile::RunUp {
                from_rpm,
                to_rpm,
                duration,
            } => {
                let s = (t / duration).clamp(0.0, 1.0);
                (from_rpm + (to_rpm - from_rpm) * s) * k
            }
        }
    }

    /// Angular acceleration at time t, rad/s².
    pub fn alpha(&self, t: f64) -> f64 {
        match *self {
            SpeedProfile::Constant { .. } | SpeedProfile::ConstantFrom { .. } => 0.0,
            SpeedProfile::Ramp {
                t0,
                from_rpm,
                to_rpm,
                rate,
                ..
            } => {
                let end = t0 + self.ramp_time();
                if t >= t0 && t < end && rate > 0.0 {
                    (to_rpm - from_rpm).signum() * rate * std::f64::consts::TAU / 60.0
                } else {
                    0.0
                }
            }
            SpeedProfile::RunUp {
                from_rpm,
                to_rpm,
                duration,
            } => {
                if (0.0..duration).contains(&t) {
                    (to_rpm - from_rpm) * std::f64::consts::TAU / 60.0 / duration
                } else {
                    0.0
                }
            }
        }
    }

    /// Rotation angle `∫₀ᵗ ω dt` of the reference rotor, rad.
    pub fn theta(&self, t: f64) -> f64 {
        match *self {
            SpeedProfile::Constant { .. } => self.omega(0.0) * t,
            SpeedProfile::ConstantFrom { theta0, .. } => theta0 + self.omega(0.0) * t,
            SpeedProfile::Ramp {
                t0,
                theta0,
                from_rpm,
                to_rpm,
                ..
            } => {
                let k = std::f64::consts::TAU / 60.0;
                let tr = self.ramp_time();
                let s = (t - t0).clamp(0.0, tr);
                let ramp = (from_rpm * s + 0.5 * (self.alpha(t0) / k) * s * s) * k;
                let before = (t - t0).min(0.0) * from_rpm * k;
                theta0 + before + ramp + to_rpm * k * (t - t0 - tr).max(0.0)
            }
            SpeedProfile::RunUp { duration, .. } => {
                let w0 = self.omega(0.0);
                let tr = t.min(duration);
                let ramp = w0 * tr + 0.5 * self.alpha(0.0) * tr * tr;
                ramp + self.omega(duration) * (t - tr).max(0.0)
            }
        }
    }

    /// The reference speed, rad/s, when it is the same at every time (a constant-speed
    /// profile); `None` for ramps and run-ups.
    pub fn constant_omega(&self) -> Option<f64> {
        match *self {
            SpeedProfile::Constant { .. } | SpeedProfile::ConstantFrom { .. } => {
                Some(self.omega(0.0))
            }
            _ => None,
        }
    }

    /// The largest speed it reaches, rpm.
    pub fn max_rpm(&self) -> f64 {
        match *self {
            SpeedProfile::Constant { rpm } | SpeedProfile::ConstantFrom { rpm, .. } => rpm,
            SpeedProfile::RunUp {
                from_rpm, to_rpm, ..
            }
            | SpeedProfile::Ramp {
                from_rpm, to_rpm, ..
            } => from_rpm.max(to_rpm),
        }
    }

    /// Duration of a `Ramp`'s ramp, s (0 for other profiles or a zero rate).
    fn ramp_time(&self) -> f64 {
        match *self {
            SpeedProfile::Ramp {
                from_rpm,
                to_rpm,
                rate,
                ..
            } if rate > 0.0 => (to_rpm - from_rpm).abs() / rate,
            _ => 0.0,
        }
    }

    /// A `Ramp`'s speed at `t`, rpm.
    fn ramp_rpm(&self, t: f64) -> f64 {
        match *self {
            SpeedProfile::Ramp {
                t0,
                from_rpm,
                to_rpm,
                rate,
                ..
            } => {
                let s = (t - t0).clamp(0.0, self.ramp_time());
                from_rpm + (to_rpm - from_rpm).signum() * rate * s
            }
            _ => 0.0,
        }
    }
}
