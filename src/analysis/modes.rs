//! Complex modes of the linear(ised) system at given rotor speeds.
//!
//! The first-order form `ẋ = A x`, `x = [q, q̇]` (solved scaled as `[q, q̇/s]`), `A = [[0, I], [−M⁻¹K, −M⁻¹(C + Σ ω_r G_r)]]`
//! is solved with faer's dense non-symmetric eigendecomposition. Each oscillatory eigenvalue
//! `λ = −ζωn ± iωd` with `ωd > 0` gives one mode. Whirl is decided over the whole rotor: at
//! every node the orbit `x + iy` splits into a forward circle `|X + iY|/2` and a backward circle
//! `|X − iY|/2`; the forward share is `Σ|X+iY|² / Σ(|X+iY|² + |X−iY|²)` over all nodes, which
//! does not flip for elliptical modes the way a sign at one node does.

use faer::Mat;
use nalgebra::DMatrix;
use num_complex::Complex64;
use serde::Serialize;

use crate::model::{DOF_PER_NODE, Model};
use crate::solver::assembly::System;

/// Damping ratio from which a root is not reported as a mode: stiffness-proportional damping
/// makes the stiff joint's and bearings' local modes overdamped, and the gyroscopic coupling
/// splits those real roots into pairs with a tiny imaginary part that are no vibration modes.
pub const OVERDAMPED: f64 = 0.9;

/// Errors of the modal analysis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModesError {
    /// `M` could not be factored.
    #[error("the mass matrix is not positive definite")]
    SingularMass,
    /// The eigensolver did not converge.
    #[error("the eigenvalue solver did not converge")]
    NoConvergence,
    /// The system at a speed (speed-dependent bearings) did not assemble.
    #[error("the linear model at this speed: {0}")]
    Assembly(String),
}

/// Whirl direction of a mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Whirl {
    /// Forward share above 0.55.
    Forward,
    /// Forward share below 0.45.
    Backward,
    /// In between: a planar or strongly elliptical mode (e.g. a degenerate pair at rest).
    Mixed,
}

impl Whirl {
    /// Classifies a forward share in [0, 1].
    pub fn from_share(share: f64) -> Self {
        if share > 0.55 {
            Whirl::Forward
        } else if share < 0.45 {
            Whirl::Backward
        } else {
            Whirl::Mixed
        }
    }

    /// The word: `forward`, `backward`, `mixed`.
    pub fn word(&self) -> &'static str {
        match self {
            Whirl::Forward => "forward",
            Whirl::Backward => "backward",
            Whirl::Mixed => "mixed",
        }
    }

    /// Short label: `FW`, `BW`, `--`.
    pub fn short(&self) -> &'static str {
        match self {
            Whirl::Forward => "FW",
            Whirl::Backward => "BW",
            Whirl::Mixed => "--",
        }
    }
}

/// One complex mode.
#[derive(Debug, Clone, Serialize)]
pub struct Mode {
    /// Eigenvalue real part, 1/s.
    pub real: f64,
    /// Damped natural frequency ωd = Im λ, rad/s.
    pub omega_d: f64,
    /// Damped natural frequency, Hz.
    pub freq_hz: f64,
    /// Undamped natural frequency |λ|, rad/s.
    pub omega_n: f64,
    /// Damping ratio ζ = −Re λ / |λ|.
    pub damping_ratio: f64,
    /// Logarithmic decrement 2πζ/√(1−ζ²).
    pub log_decrement: f64,
    /// Whirl direction.
    pub whirl: Whirl,
    /// Forward share of the orbit over all nodes, 0..1.
    pub forward_share: f64,
    /// Share of the mode's kinetic energy on each rotor (mass-weighted, translations and
    /// tilts), in rotor order; with [`Mode::support_share`] they add up to 1.
    pub rotor_share: Vec<f64>,
    /// Share of the mode's kinetic energy on the supports (housings, pedestals); 0 without.
    pub support_share: f64,
    /// Index of the rotor with the largest share.
    pub dominant_rotor: usize,
    /// Mode shape over all DOF, normalised to a largest translation of 1 with zero phase.
    #[serde(skip)]
    pub shape: Vec<Complex64>,
}

/// Damping ratio below which a mode is reported unstable. An undamped model's eigenvalues
/// come out of the solver with real parts of round-off size: |ζ| ~ 1e-12 for a single
/// eigenvalue, and up to √ε ≈ 1.5e-8 where a pair is repeated (x and y of an isotropic rotor
/// at rest), which round-off splits into ±√ε. A seal's or a cross-coupled bearing's
/// destabilising effect is orders of magnitude larger (a log decrement of 6e-6 is nothing a
/// machine would show).
pub const UNSTABLE_DAMPING_RATIO: f64 = -1e-6;

impl Mode {
    /// Whether the mode grows: ζ below [`UNSTABLE_DAMPING_RATIO`] (not round-off about 0).
    pub fn is_unstable(&self) -> bool {
        self.damping_ratio < UNSTABLE_DAMPING_RATIO
    }

    /// Whether the supports hold more of the mode's kinetic energy than any rotor (a
    /// pedestal mode).
    pub fn on_supports(&self) -> bool {
        self.rotor_share.iter().all(|&r| self.support_share > r)
    }
}

/// Computes the modes of `system` with rotor speeds `speeds` (rad/s, one per rotor), sorted by
/// damped natural frequency; `count` limits how many are returned.
pub fn modes(
    model: &Model,
    system: &System,
    speeds: &[f64],
    count: Option<usize>,
) -> Result<Vec<Mode>, ModesError> {
    // Speed-dependent bearings: the system at this speed (the reference speed follows from
    // the first turning rotor's).
    let ref_rpm = model
        .rotors
        .iter()
        .zip(speeds)
        .find(|(r, _)| r.speed_ratio != 0.0)
        .map_or(0.0, |(r, w)| {
            w / r.speed_ratio * 60.0 / std::f64::consts::TAU
        });
    let system = system
        .at_speed(model, ref_rpm)
        .map_err(|e| ModesError::Assembly(e.to_string()))?;
    let n = system.n_dof;
    let (m, k, c) = system.dense();
    let damp = c + system.gyroscopic_dense(speeds);
    let chol = m.clone().cholesky().ok_or(ModesError::SingularMass)?;
    let mk = chol.solve(&k);
    let mc = chol.solve(&damp);
    // Scaled state x = [q, q̇/s] with s ≈ the largest natural frequency: the two blocks of A
    // then have similar magnitudes, which keeps the low eigenvalues accurate when stiff
    // bearings or joints put the highest ones many decades above them.
    let s = (0..n)
        .map(|i| mk[(i, i)].abs())
        .fold(0.0_f64, f64::max)
        .sqrt()
        .max(1.0);
    let a = Mat::<f64>::from_fn(2 * n, 2 * n, |i, j| {
        if i < n {
            if j == i + n { s } else { 0.0 }
        } else if j < n {
            -mk[(i - n, j)] / s
        } else {
            -mc[(i - n, j - n)]
        }
    });
    let eig = a.eigen().map_err(|_| ModesError::NoConvergence)?;
    let vals = eig.S().column_vector();
    let vecs = eig.U();
    let mut out = Vec::new();
    for idx in 0..2 * n {
        let l = vals[idx];
        let lam = Complex64::new(l.re, l.im);
        // Keep one of each conjugate pair: the positive frequency. Overdamped (real) roots are
        // not oscillatory modes.
        if lam.im <= 1e-8 * lam.norm().max(1.0) {
            continue;
        }
        let shape: Vec<Complex64> = (0..n)
            .map(|i| {
                let v = vecs[(i, idx)];
                Complex64::new(v.re, v.im)
            })
            .collect();
        let mode = describe(model, &m, lam, shape);
        if mode.damping_ratio < OVERDAMPED {
            out.push(mode);
        }
    }
    out.sort_by(|a, b| a.omega_d.total_cmp(&b.omega_d));
    if let Some(c) = count {
        out.truncate(c);
    }
    Ok(out)
}

/// The mode's kinetic energy on each rotor, `Re(q_rᴴ M_r q_r)` over the rotor's block of the
/// mass matrix `m` (translations and tilts; rotors and supports share no mass), and on the
/// supports, as shares of the whole: `(per rotor, supports)`.
fn kinetic_shares(model: &Model, m: &DMatrix<f64>, shape: &[Complex64]) -> (Vec<f64>, f64) {
    let energy = |o: usize, len: usize| {
        let mut t = 0.0_f64;
        for a in o..o + len {
            for b in o..o + len {
                let mab = m[(a, b)];
                if mab != 0.0 {
                    t += mab * (shape[a].conj() * shape[b]).re;
                }
            }
        }
        t.max(0.0)
    };
    let mut per_rotor: Vec<f64> = model
        .rotors
        .iter()
        .map(|r| energy(r.first_node * DOF_PER_NODE, r.n_nodes() * DOF_PER_NODE))
        .collect();
    let mut supports: f64 = (0..model.supports.len())
        .map(|s| energy(model.support_dof(s), 2))
        .sum();
    let total: f64 = per_rotor.iter().sum::<f64>() + supports;
    if total > 0.0 {
        for s in &mut per_rotor {
            *s /= total;
        }
        supports /= total;
    }
    (per_rotor, supports)
}

fn describe(model: &Model, m: &DMatrix<f64>, lam: Complex64, mut shape: Vec<Complex64>) -> Mode {
    // Normalise: largest translation of a rotor node 1, real.
    let mut big = Complex64::new(0.0, 0.0);
    for node in 0..model.n_nodes() {
        for d in 0..2 {
            let v = shape[node * DOF_PER_NODE + d];
            if v.norm() > big.norm() {
                big = v;
            }
        }
    }
    if big.norm() > 0.0 {
        for v in &mut shape {
            *v /= big;
        }
    }
    let i = Complex64::new(0.0, 1.0);
    let (mut fw, mut bw) = (0.0, 0.0);
    for r in &model.rotors {
        for node in 0..r.n_nodes() {
            let o = (r.first_node + node) * DOF_PER_NODE;
            let (x, y) = (shape[o], shape[o + 1]);
            fw += (x + i * y).norm_sqr();
            bw += (x - i * y).norm_sqr();
        }
    }
    let (per_rotor, support_share) = kinetic_shares(model, m, &shape);
    let dominant_rotor = per_rotor
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
        .unwrap_or(0);
    let share = if fw + bw > 0.0 { fw / (fw + bw) } else { 0.5 };
    let omega_n = lam.norm();
    let zeta = if omega_n > 0.0 {
        -lam.re / omega_n
    } else {
        0.0
    };
    let log_dec = if zeta.abs() < 1.0 {
        std::f64::consts::TAU * zeta / (1.0 - zeta * zeta).sqrt()
    } else {
        f64::INFINITY
    };
    Mode {
        real: lam.re,
        omega_d: lam.im,
        freq_hz: lam.im / std::f64::consts::TAU,
        omega_n,
        damping_ratio: zeta,
        log_decrement: log_dec,
        whirl: Whirl::from_share(share),
        forward_share: share,
        rotor_share: per_rotor,
        support_share,
        dominant_rotor,
        shape,
    }
}

/// Undamped, non-gyroscopic natural frequencies (rad/s) of the whole linear system, ascending.
pub fn undamped_frequencies(system: &System) -> Option<Vec<f64>> {
    let (m, k, _) = system.dense();
    crate::solver::assembly::undamped_frequencies(&m, &k)
}
