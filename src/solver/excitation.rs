//! The time-varying forcing of the rotors: unbalance (centrifugal and, under acceleration,
//! tangential forces of each disk's mass eccentricity, turning with its rotor) and gravity.

use nalgebra::DVector;
use nalgebra_sparse::CsrMatrix;

use super::profile::SpeedProfile;
use crate::model::{DOF_PER_NODE, Model};

/// Unbalance of one disk.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Unbalance {
    pub(crate) dof: usize,
    pub(crate) ratio: f64,
    pub(crate) me: f64,
    pub(crate) cos_phase: f64,
    pub(crate) sin_phase: f64,
}

/// The unbalance of every disk with an eccentricity, grouped by rotor.
pub(crate) fn unbalances(model: &Model) -> Vec<Unbalance> {
    let mut out = Vec::new();
    for r in &model.rotors {
        for d in &r.disks {
            if d.eccentricity > 0.0 {
                out.push(Unbalance {
                    dof: (r.first_node + d.node) * DOF_PER_NODE,
                    ratio: r.speed_ratio,
                    me: d.body.mass * d.eccentricity,
                    cos_phase: d.phase.cos(),
                    sin_phase: d.phase.sin(),
                });
            }
        }
    }
    out
}

/// The gravity load `M·g` (N, in −y) of the model with mass matrix `m`; zero without gravity.
pub(crate) fn gravity_load(model: &Model, m: &CsrMatrix<f64>) -> DVector<f64> {
    let n = m.nrows();
    let mut gravity = DVector::zeros(n);
    if let Some(g) = model.gravity {
        let mut accel = DVector::zeros(n);
        for i in model.vertical_dofs() {
            accel[i] = -g;
        }
        spmv_add(m, &accel, &mut gravity, 1.0);
    }
    gravity
}

/// `y += alpha · m x` for a sparse `m`.
pub(crate) fn spmv_add(m: &CsrMatrix<f64>, x: &DVector<f64>, y: &mut DVector<f64>, alpha: f64) {
    let (offs, cols, vals) = (m.row_offsets(), m.col_indices(), m.values());
    for (yi, w) in y.iter_mut().zip(offs.windows(2)) {
        let mut s = 0.0;
        for (&c, &v) in cols[w[0]..w[1]].iter().zip(&vals[w[0]..w[1]]) {
            s += v * x[c];
        }
        *yi += alpha * s;
    }
}

/// Adds unbalance and gravity at time t to `f`.
pub(crate) fn add_forcing(
    profile: &SpeedProfile,
    unbalance: &[Unbalance],
    gravity: &DVector<f64>,
    t: f64,
    f: &mut DVector<f64>,
) {
    add_unbalance(profile, unbalance, t, f);
    *f += gravity;
}

/// Adds the unbalance forces (centrifugal and, in a run-up, tangential) at time t to `f`.
pub(crate) fn add_unbalance(
    profile: &SpeedProfile,
    unbalance: &[Unbalance],
    t: f64,
    f: &mut DVector<f64>,
) {
    let th = profile.theta(t);
    add_unbalance_turned(profile, unbalance, t, f, |ratio| (ratio * th).sin_cos());
}

/// [`add_unbalance`] with each rotor's `(sin, cos)` of its angle, by speed ratio, from
/// `sin_cos` (the integrator turns them step by step at constant speed).
pub(crate) fn add_unbalance_turned(
    profile: &SpeedProfile,
    unbalance: &[Unbalance],
    t: f64,
    f: &mut DVector<f64>,
    sin_cos: impl Fn(f64) -> (f64, f64),
) {
    let w = profile.omega(t);
    let al = profile.alpha(t);
    // Disks are grouped by rotor: each rotor's angle is looked up once.
    let mut last = (f64::NAN, 0.0, 1.0);
    for u in unbalance {
        let (wr, ar) = (u.ratio * w, u.ratio * al);
        if u.ratio != last.0 {
            let (s, c) = sin_cos(u.ratio);
            last = (u.ratio, s, c);
        }
        let (s0, c0) = (last.1, last.2);
        // cos(θ+φ), sin(θ+φ)
        let c = c0 * u.cos_phase - s0 * u.sin_phase;
        let s = s0 * u.cos_phase + c0 * u.sin_phase;
        let cent = u.me * wr * wr;
        let tang = u.me * ar;
        f[u.dof] += cent * c - tang * s;
        f[u.dof + 1] += cent * s + tang * c;
    }
}
