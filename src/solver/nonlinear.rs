//! The forces that the time integrator keeps out of the linear matrices: Hertz ball bearings
//! (to ground and between rotors), linear bearings between rotors, and the bolted joint's
//! bilinear excess moment.
//!
//! Each acts on one *relative coordinate*, a 2-vector `d = u_a − u_b` between two node pairs of
//! the condensed DOF set (or `d = u_a` to ground): `(x, y)` for bearings, `(α, β)` for the
//! joint. An element returns its internal force `f(d, ḋ)` (acting `+f` on node a and `−f` on
//! node b in the equation `M q̈ + C q̇ + K q + f = F`) and its tangent `∂f/∂d + a1 ∂f/∂ḋ`, where
//! `a1 = γ/(β Δt)` is Newmark's `∂v_{n+1}/∂q_{n+1}`.

use crate::model::elements::Coeffs2;
use crate::model::{BoltedJoint, HertzBearing};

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
        /// Sine and cosine of the ball pitch 2π/Nb.
        pitch_sc: (f64, f64),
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

    /// Sine and cosine of the cage angle at reference rotor angle `theta_ref` (rad); (0, 1) for
    /// elements without a cage.
    pub fn cage_sc(&self, theta_ref: f64) -> (f64, f64) {
        match &self.kind {
            NlKind::Hertz { cage_ratio, .. } => (cage_ratio * theta_ref).sin_cos(),
            _ => (0.0, 1.0),
        }
    }

    /// Evaluates the element at relative coordinate `d`, rate `dd`, cage angle sine and cosine
    /// `cage_sc` (from [`NlElement::cage_sc`]) and Newmark's `a1` (1/s).
    pub fn eval(&self, d: [f64; 2], dd: [f64; 2], cage_sc: (f64, f64), a1: f64) -> NlEval {
        match &self.kind {
            NlKind::Hertz {
                bearing,
                c,
                pitch_sc,
                ..
            } => {
                let (f, k) = bearing.restoring_force_sc(d[0], d[1], cage_sc, *pitch_sc);
                NlEval {
                    f: [
                        f[0] + c.xx * dd[0] + c.xy * dd[1],
                        f[1] + c.yx * dd[0] + c.yy * dd[1],
                    ],
                    k: [
                        [k[0][0] + a1 * c.xx, k[0][1] + a1 * c.xy],
                        [k[1][0] + a1 * c.yx, k[1][1] + a1 * c.yy],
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
