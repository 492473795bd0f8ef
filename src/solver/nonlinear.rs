//! The forces that the time integrator keeps out of the linear matrices: Hertz ball bearings
//! (to ground and between rotors), linear bearings between rotors, and the bolted joint's
//! bilinear excess moment.
//!
//! Each acts on one *relative coordinate*, a 2-vector `d = u_a − u_b` between two node pairs of
//! the condensed DOF set (or `d = u_a` to ground): `(x, y)` for bearings, `(α, β)` for the
//! joint. An element returns its internal force `f(d, ḋ)` (acting `+f` on node a and `−f` on
//! node b in the equation `M q̈ + C q̇ + K q + f = F`) and its tangent `∂f/∂d + a1 ∂f/∂ḋ`, where
//! `a1 = γ/(β Δt)` is Newmark's `∂v_{n+1}/∂q_{n+1}`.

use super::kernels::{BALL_LANES, BallTable, hertz_force, hertz_sum};
use crate::model::elements::Coeffs2;
use crate::model::{BoltedJoint, HertzBearing};

/// The directions of a Hertz bearing's balls at the current cage angle, for [`hertz_sum`]:
/// ball i sits at `cage + i·2π/Nb`. Padded to a multiple of [`BALL_LANES`] with balls that
/// never touch (zero direction, infinite clearance). Empty for other elements. The cage angle
/// is set once per time step ([`BallDirs::set_cage`]); each Newton evaluation of that step
/// turns the pitch directions by it as it sums over the balls.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BallDirs {
    cos_pitch: Vec<f64>,
    sin_pitch: Vec<f64>,
    clear: Vec<f64>,
    /// `(sin, cos)` of the cage angle.
    cage: (f64, f64),
}

impl BallDirs {
    /// The table of `bearing`'s balls (sized once).
    pub fn new(bearing: &HertzBearing) -> Self {
        let nb = bearing.n_balls;
        let len = nb.div_ceil(BALL_LANES) * BALL_LANES;
        let pitch = std::f64::consts::TAU / nb as f64;
        let (mut sin_pitch, mut cos_pitch) = (vec![0.0; len], vec![0.0; len]);
        for i in 0..nb {
            (sin_pitch[i], cos_pitch[i]) = (i as f64 * pitch).sin_cos();
        }
        let mut clear = vec![f64::INFINITY; len];
        clear[..nb].fill(bearing.clearance);
        Self {
            cos_pitch,
            sin_pitch,
            clear,
            cage: (0.0, 1.0),
        }
    }

    /// Turns the table to the cage angle whose sine and cosine are `cage_sc`.
    pub fn set_cage(&mut self, cage_sc: (f64, f64)) {
        self.cage = cage_sc;
    }

    /// The balls at the cage angle, as the ball sums read them.
    pub fn table(&self) -> BallTable<'_> {
        BallTable {
            cage: self.cage,
            cos_pitch: &self.cos_pitch,
            sin_pitch: &self.sin_pitch,
            clear: &self.clear,
        }
    }
}

/// What an element is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NlKind {
    /// Hertz ball bearing with clearance; `cage_ratio` is the cage speed per unit reference
    /// speed, and `c` the viscous damping in parallel (N·s/m).
    Hertz {
        /// The bearing.
        bearing: HertzBearing,
        /// Cage angle per radian of the reference rotor.
        cage_ratio: f64,
        /// Viscous damping in parallel, N·s/m.
        c: Coeffs2,
    },
    /// A linear bearing between two rotors.
    Linear {
        /// Stiffness, N/m.
        k: Coeffs2,
        /// Damping, N·s/m.
        c: Coeffs2,
    },
    /// The part of the bolted joint's bending moment beyond its first-stage stiffness kθ1
    /// (kθ1 is in `K`): zero up to Φ0, `(kθ2 − kθ1)(Φ − Φ0)` along the relative angle beyond.
    Joint {
        /// The joint.
        joint: BoltedJoint,
    },
}

/// One nonlinear element on the condensed DOF set.
#[derive(Debug, Clone, PartialEq)]
pub struct NlElement {
    /// Name, for messages.
    pub name: String,
    /// The law.
    pub kind: NlKind,
    /// Indices into the condensed vector of the first node's two coordinates.
    pub a: [usize; 2],
    /// Indices of the second node's two coordinates; `None` for ground.
    pub b: Option<[usize; 2]>,
}

/// Result of evaluating an element.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NlEval {
    /// Internal force on the relative coordinate (N, or N·m for the joint).
    pub f: [f64; 2],
    /// Tangent `∂f/∂d + a1 ∂f/∂ḋ` (N/m, or N·m/rad), row-major.
    pub k: [[f64; 2]; 2],
    /// Joint only: relative angle Φ, rad.
    pub phi: f64,
}

impl NlElement {
    /// The relative coordinate and its rate from the condensed displacement and velocity.
    pub fn relative(&self, u: &[f64], v: &[f64]) -> ([f64; 2], [f64; 2]) {
        let mut d = [u[self.a[0]], u[self.a[1]]];
        let mut dd = [v[self.a[0]], v[self.a[1]]];
        if let Some(b) = self.b {
            d[0] -= u[b[0]];
            d[1] -= u[b[1]];
            dd[0] -= v[b[0]];
            dd[1] -= v[b[1]];
        }
        (d, dd)
    }

    /// The cage's angle per reference rotor angle of a Hertz bearing; `None` for the others.
    pub fn cage_ratio(&self) -> Option<f64> {
        match &self.kind {
            NlKind::Hertz { cage_ratio, .. } => Some(*cage_ratio),
            _ => None,
        }
    }

    /// The ball table this element needs in [`NlElement::eval`]: the balls of a Hertz
    /// bearing, empty for the others.
    pub fn ball_dirs(&self) -> BallDirs {
        match &self.kind {
            NlKind::Hertz { bearing, .. } => BallDirs::new(bearing),
            _ => BallDirs::default(),
        }
    }

    /// Evaluates the element at relative coordinate `d`, rate `dd`, with the balls (of a Hertz
    /// bearing) at the directions of `balls` (from [`NlElement::ball_dirs`], turned to the
    /// step's cage angle by [`BallDirs::set_cage`]) and Newmark's `a1` (1/s).
    pub fn eval(&self, d: [f64; 2], dd: [f64; 2], balls: &BallDirs, a1: f64) -> NlEval {
        match &self.kind {
            NlKind::Hertz { bearing, c, .. } => {
                let [fx, fy, kxx, kxy, kyy] = hertz_sum(d[0], d[1], bearing.kc, balls.table());
                NlEval {
                    f: [
                        fx + c.xx * dd[0] + c.xy * dd[1],
                        fy + c.yx * dd[0] + c.yy * dd[1],
                    ],
                    k: [
                        [kxx + a1 * c.xx, kxy + a1 * c.xy],
                        [kxy + a1 * c.yx, kyy + a1 * c.yy],
                    ],
                    phi: 0.0,
                }
            }
            NlKind::Linear { k, c } => NlEval {
                f: [
                    k.xx * d[0] + k.xy * d[1] + c.xx * dd[0] + c.xy * dd[1],
                    k.yx * d[0] + k.yy * d[1] + c.yx * dd[0] + c.yy * dd[1],
                ],
                k: [
                    [k.xx + a1 * c.xx, k.xy + a1 * c.xy],
                    [k.yx + a1 * c.yx, k.yy + a1 * c.yy],
                ],
                phi: 0.0,
            },
            NlKind::Joint { joint } => joint_excess(joint, d),
        }
    }
}

impl NlElement {
    /// The force of [`NlElement::eval`] alone (the same bits), for Newton's convergence check: a
    /// Hertz bearing skips its tangent sums; the other elements evaluate whole.
    pub fn eval_force(&self, d: [f64; 2], dd: [f64; 2], balls: &BallDirs) -> [f64; 2] {
        match &self.kind {
            NlKind::Hertz { bearing, c, .. } => {
                let [fx, fy] = hertz_force(d[0], d[1], bearing.kc, balls.table());
                [
                    fx + c.xx * dd[0] + c.xy * dd[1],
                    fy + c.yx * dd[0] + c.yy * dd[1],
                ]
            }
            NlKind::Linear { .. } | NlKind::Joint { .. } => self.eval(d, dd, balls, 0.0).f,
        }
    }
}

/// The joint's excess moment over `kθ1·Δθ` and its tangent, at relative rotations `d`.
pub fn joint_excess(j: &BoltedJoint, d: [f64; 2]) -> NlEval {
    let phi = crate::model::joint_angle(d);
    if phi <= j.phi0 {
        return NlEval {
            phi,
            ..NlEval::default()
        };
    }
    let dk = j.k_theta2 - j.k_theta1;
    let n = [d[0] / phi, d[1] / phi];
    let g = dk * (phi - j.phi0); // excess moment magnitude
    let radial = dk; // dg/dΦ
    let hoop = g / phi; // g/Φ
    let mut k = [[0.0; 2]; 2];
    for (r, row) in k.iter_mut().enumerate() {
        for (c, v) in row.iter_mut().enumerate() {
            let nn = n[r] * n[c];
            let id = if r == c { 1.0 } else { 0.0 };
            *v = radial * nn + hoop * (id - nn);
        }
    }
    NlEval {
        f: [g * n[0], g * n[1]],
        k,
        phi,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ball_table_sum_is_the_bearing_law_with_and_without_preload() {
        // 9 balls (three lanes of padding); with clearance, none, and a preload.
        for clearance in [1e-6, 0.0, -2e-6] {
            let b = HertzBearing {
                n_balls: 9,
                outer_race_radius: 0.03,
                inner_race_radius: 0.02,
                kc: 1.3e10,
                clearance,
                linearize_at: 1e-5,
            };
            let mut balls = BallDirs::new(&b);
            for (x, y, cage) in [(3e-6, -2e-6, 0.3), (-7e-6, 1e-6, 2.9), (0.0, 0.0, 1.0)] {
                balls.set_cage(f64::sin_cos(cage));
                let [fx, fy, kxx, kxy, kyy] = hertz_sum(x, y, b.kc, balls.table());
                let (f, k) = b.restoring_force(x, y, cage);
                // Round-off is relative to the balls' own forces, not to their sum (which
                // cancels at the centre of a preloaded bearing).
                let reach = x.abs() + y.abs() + clearance.abs();
                let scale = 9.0 * b.kc * reach.powf(1.5);
                let kscale = 9.0 * 1.5 * b.kc * reach.sqrt();
                assert!(
                    (fx - f[0]).abs() <= 1e-12 * scale && (fy - f[1]).abs() <= 1e-12 * scale,
                    "clearance {clearance}, ({x}, {y}): ({fx}, {fy}) vs {f:?}"
                );
                for (got, want) in [(kxx, k[0][0]), (kxy, k[0][1]), (kyy, k[1][1])] {
                    assert!((got - want).abs() <= 1e-12 * kscale, "{got} vs {want}");
                }
            }
        }
    }

    fn joint() -> BoltedJoint {
        BoltedJoint {
            ks: 1e9,
            k_theta1: 8.73e6,
            k_theta2: 8.73e5,
            phi0: 6e-6,
            cs: 0.0,
            c_theta: 0.0,
        }
    }

    #[test]
    fn joint_moment_is_continuous_at_phi0_and_secant_is_eq_16() {
        let j = joint();
        let below = j.moment(j.phi0 * (1.0 - 1e-12));
        let above = j.moment(j.phi0 * (1.0 + 1e-12));
        assert!((below - above).abs() < 1e-9 * below);
        for phi in [2e-6, 6e-6, 7e-6, 2e-5, 1e-3] {
            let sec = j.moment(phi) / phi;
            let eq16 = if phi > j.phi0 {
                j.k_theta2 - j.phi0 / phi * (j.k_theta2 - j.k_theta1)
            } else {
                j.k_theta1
            };
            assert!((sec - eq16).abs() < 1e-9 * eq16);
            assert!((j.secant_stiffness(phi) - eq16).abs() < 1e-9 * eq16);
        }
    }

    #[test]
    fn joint_excess_plus_linear_part_is_the_bilinear_law() {
        let j = joint();
        for (a, b) in [(3e-6, 1e-6), (1e-5, -4e-6), (-2e-5, 3e-5)] {
            let e = joint_excess(&j, [a, b]);
            let phi = (a * a + b * b).sqrt();
            let total = [j.k_theta1 * a + e.f[0], j.k_theta1 * b + e.f[1]];
            let mag = (total[0] * total[0] + total[1] * total[1]).sqrt();
            assert!((mag - j.moment(phi)).abs() < 1e-9 * j.moment(phi));
            // The tangent matches finite differences.
            let h = 1e-12;
            for c in 0..2 {
                let mut dp = [a, b];
                dp[c] += h;
                let mut dm = [a, b];
                dm[c] -= h;
                let (fp, fm) = (joint_excess(&j, dp).f, joint_excess(&j, dm).f);
                for r in 0..2 {
                    let fd = (fp[r] - fm[r]) / (2.0 * h);
                    assert!(
                        (fd - e.k[r][c]).abs() < 1e-4 * j.k_theta1,
                        "{fd} vs {}",
                        e.k[r][c]
                    );
                }
            }
        }
    }
}
