//! Assembly of the global matrices `M`, `K`, `C` and `G` from a [`Model`], kept sparse.
//!
//! Global DOF are the rotors' DOF one after the other (LP then HP in the paper), four per node,
//! `[x, y, α, β]`, then two (x, y) per support (bearing housing, pedestal). Each rotor's block holds its shaft elements, disks, bolted joints (their linear
//! part: ks and kθ1) and bearings to ground; bearings between rotors couple the blocks. `G` is
//! stored per unit spin of each rotor, so `Σ_r ω_r G_r` is the gyroscopic matrix at any speeds.
//!
//! Which bearings enter `K` is chosen by [`AssemblyOptions`]: linear analyses (modes, Campbell)
//! put every bearing in, Hertz ones linearised; the time integrator keeps the Hertz bearings and
//! the bearings between rotors out of `K` and treats them as forces on a few DOF, which leaves
//! `K`, `M` and `C` block-diagonal by rotor and support (a support's block holds its mass and
//! its springs and dampers to ground; the bearings on it are forces between blocks).

use nalgebra::{DMatrix, SymmetricEigen};
use nalgebra_sparse::{CooMatrix, CsrMatrix};

use crate::model::elements::Coeffs2;
use crate::model::{
    BearingKind, DOF_PER_NODE, DampingModel, Model, Segment, rayleigh_coefficients,
};

/// Errors while assembling.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AssemblyError {
    /// The mass matrix is not positive definite.
    #[error("the mass matrix of rotor {rotor} is not positive definite (a DOF without mass?)")]
    SingularMass {
        /// Rotor name.
        rotor: String,
    },
    /// Rayleigh damping from modal ratios needs two distinct natural frequencies.
    #[error(
        "rotor {rotor}: Rayleigh damping from xi1, xi2 needs two distinct natural frequencies of \
         the rotor on its bearings, found {found}"
    )]
    RayleighFrequencies {
        /// Rotor name.
        rotor: String,
        /// How many were found.
        found: usize,
    },
}

/// Which elements enter `K` and `C`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AssemblyOptions {
    /// Put Hertz bearings in `K` at their linearised stiffness (linear analyses).
    pub hertz_linearized: bool,
    /// Put linear bearings between rotors in `K` and `C`.
    pub inter_rotor_linear: bool,
}

impl AssemblyOptions {
    /// Everything linear, for modes and Campbell diagrams.
    pub const LINEAR: Self = Self {
        hertz_linearized: true,
        inter_rotor_linear: true,
    };
    /// Rotor blocks only, for the time integrator.
    pub const TRANSIENT: Self = Self {
        hertz_linearized: false,
        inter_rotor_linear: false,
    };
}

/// The assembled linear system.
#[derive(Debug, Clone)]
pub struct System {
    /// Number of DOF.
    pub n_dof: usize,
    /// Mass, kg and kg·m².
    pub m: CsrMatrix<f64>,
    /// Stiffness, N/m and N·m/rad.
    pub k: CsrMatrix<f64>,
    /// Damping (Rayleigh, bearings, joints), N·s/m.
    pub c: CsrMatrix<f64>,
    /// Gyroscopic matrix per rotor, per unit of that rotor's spin (rad/s), kg·m².
    pub g: Vec<CsrMatrix<f64>>,
    /// Rayleigh coefficients (α 1/s, β s) used for each rotor.
    pub rayleigh: Vec<(f64, f64)>,
    /// First DOF and DOF count of each rotor.
    pub rotor_dofs: Vec<(usize, usize)>,
    /// First DOF and DOF count (2) of each support.
    pub support_dofs: Vec<(usize, usize)>,
}

/// Triplet accumulator.
#[derive(Default)]
struct Triplets {
    rows: Vec<usize>,
    cols: Vec<usize>,
    vals: Vec<f64>,
}

impl Triplets {
    fn add(&mut self, r: usize, c: usize, v: f64) {
        if v != 0.0 {
            self.rows.push(r);
            self.cols.push(c);
            self.vals.push(v);
        }
    }

    fn add_dense(&mut self, offset: usize, m: &DMatrix<f64>) {
        for c in 0..m.ncols() {
            for r in 0..m.nrows() {
                self.add(offset + r, offset + c, m[(r, c)]);
            }
        }
    }

    fn into_csr(self, n: usize) -> CsrMatrix<f64> {
        // Sizes and indices are consistent by construction, so this cannot fail; an empty
        // matrix is the fallback that keeps the library free of panics.
        match CooMatrix::try_from_triplets(n, n, self.rows, self.cols, self.vals) {
            Ok(coo) => CsrMatrix::from(&coo),
            Err(_) => CsrMatrix::zeros(n, n),
        }
    }
}

/// Dense matrices of one rotor on its own DOF (0-based within the rotor).
struct RotorBlock {
    m: DMatrix<f64>,
    k: DMatrix<f64>,
    c: DMatrix<f64>,
    g: DMatrix<f64>,
}

fn add_2x2(mat: &mut DMatrix<f64>, i: usize, j: usize, k: &Coeffs2, sign: f64) {
    mat[(i, j)] += sign * k.xx;
    mat[(i, j + 1)] += sign * k.xy;
    mat[(i + 1, j)] += sign * k.yx;
    mat[(i + 1, j + 1)] += sign * k.yy;
}

fn rotor_block(model: &Model, ri: usize) -> RotorBlock {
    let r = &model.rotors[ri];
    let n = r.n_dof();
    let mut m = DMatrix::zeros(n, n);
    let mut k = DMatrix::zeros(n, n);
    let mut c = DMatrix::zeros(n, n);
    let mut g = DMatrix::zeros(n, n);
    for (i, seg) in r.segments.iter().enumerate() {
        let o = i * DOF_PER_NODE;
        match seg {
            Segment::Beam(b) => {
                let (me, ke, ge) = (b.mass_matrix(), b.stiffness(), b.gyroscopic());
                for a in 0..8 {
                    for bb in 0..8 {
                        m[(o + a, o + bb)] += me[(a, bb)];
                        k[(o + a, o + bb)] += ke[(a, bb)];
                        g[(o + a, o + bb)] += ge[(a, bb)];
                    }
                }
            }
            Segment::Joint { joint, .. } => {
                // Two-node springs on (x, y) with ks and on (α, β) with kθ1 (the joint's small
                // amplitude stiffness; the bilinear excess is a nonlinear force in transients).
                for (d, kk, cc) in [
                    (0, joint.ks, joint.cs),
                    (1, joint.ks, joint.cs),
                    (2, joint.k_theta1, joint.c_theta),
                    (3, joint.k_theta1, joint.c_theta),
                ] {
                    let (p, q) = (o + d, o + DOF_PER_NODE + d);
                    k[(p, p)] += kk;
                    k[(q, q)] += kk;
                    k[(p, q)] -= kk;
                    k[(q, p)] -= kk;
                    c[(p, p)] += cc;
                    c[(q, q)] += cc;
                    c[(p, q)] -= cc;
                    c[(q, p)] -= cc;
                }
            }
        }
    }
    for sl in &r.sleeves {
        let o = sl.segment * DOF_PER_NODE;
        let (me, ge) = (sl.element.mass_matrix(), sl.element.gyroscopic());
        let ke = sl.stiffness.then(|| sl.element.stiffness());
        for a in 0..8 {
            for bb in 0..8 {
                m[(o + a, o + bb)] += me[(a, bb)];
                g[(o + a, o + bb)] += ge[(a, bb)];
                if let Some(ke) = &ke {
                    k[(o + a, o + bb)] += ke[(a, bb)];
                }
            }
        }
    }
    for d in &r.disks {
        let o = d.node * DOF_PER_NODE;
        let (md, gd) = (d.body.mass_matrix(), d.body.gyroscopic());
        for a in 0..4 {
            for b in 0..4 {
                m[(o + a, o + b)] += md[(a, b)];
                g[(o + a, o + b)] += gd[(a, b)];
            }
        }
    }
    for b in &model.bearings {
        if b.inner.rotor == ri {
            let o = b.inner.node * DOF_PER_NODE;
            m[(o, o)] += b.mass;
            m[(o + 1, o + 1)] += b.mass;
        }
    }
    RotorBlock { m, k, c, g }
}

/// Natural frequencies (rad/s, ascending) of the undamped symmetric problem `K φ = ω² M φ`
/// (the symmetric part of `K` is used).
pub fn undamped_frequencies(m: &DMatrix<f64>, k: &DMatrix<f64>) -> Option<Vec<f64>> {
    let chol = m.clone().cholesky()?;
    let linv = chol.l().try_inverse()?;
    let ks = (k + k.transpose()) * 0.5;
    let a = &linv * ks * linv.transpose();
    let a = (&a + a.transpose()) * 0.5;
    let eig = SymmetricEigen::new(a);
    let mut w: Vec<f64> = eig.eigenvalues.iter().map(|&l| l.max(0.0).sqrt()).collect();
    w.sort_by(f64::total_cmp);
    Some(w)
}

/// The first two distinct values (relative gap above 1e-6) of an ascending list.
fn first_two_distinct(w: &[f64]) -> Option<(f64, f64)> {
    let first = *w.iter().find(|&&x| x > 1e-9)?;
    let second = *w.iter().find(|&&x| x > first * (1.0 + 1e-6))?;
    Some((first, second))
}

impl System {
    /// Assembles the model, speed-dependent bearings at the scenario's reference speed.
    pub fn assemble(model: &Model, opts: AssemblyOptions) -> Result<Self, AssemblyError> {
        Self::assemble_at(model, opts, model.rpm)
    }

    /// [`System::assemble`], a bearing with a speed table taken at reference speed `ref_rpm`
    /// (rpm) in linear analyses. The time integrator's assembly leaves such bearings out of
    /// `K` and `C`: it evaluates them at each step's speed.
    pub fn assemble_at(
        model: &Model,
        opts: AssemblyOptions,
        ref_rpm: f64,
    ) -> Result<Self, AssemblyError> {
        let n = model.n_dof();
        let mut tm = Triplets::default();
        let mut tk = Triplets::default();
        let mut tc = Triplets::default();
        let mut g = Vec::new();
        let mut rayleigh = Vec::new();
        let mut rotor_dofs = Vec::new();
        for (ri, rotor) in model.rotors.iter().enumerate() {
            let blk = rotor_block(model, ri);
            let off = rotor.first_dof();
            // Rayleigh damping from the rotor's own matrices (paper eq. 21: C = αM + βK, with K
            // the rotor's stiffness without its bearings).
            let (alpha, beta) = match rotor.damping {
                DampingModel::None => (0.0, 0.0),
                DampingModel::Rayleigh { alpha, beta } => (alpha, beta),
                DampingModel::Modal { xi1, xi2 } => {
                    // The rotor on its bearings: ground bearings as they are linearised, bearings
                    // to other rotors or on supports as if grounded with the same stiffness.
                    let mut ks = blk.k.clone();
                    for b in &model.bearings {
                        let kb = b.linear_stiffness();
                        for node in [Some(b.inner), b.outer].into_iter().flatten() {
                            if node.rotor == ri {
                                let o = node.node * DOF_PER_NODE;
                                add_2x2(&mut ks, o, o, &kb, 1.0);
                            }
                        }
                    }
                    let w = undamped_frequencies(&blk.m, &ks).ok_or_else(|| {
                        AssemblyError::SingularMass {
                            rotor: rotor.name.clone(),
                        }
                    })?;
                    let (w1, w2) = first_two_distinct(&w).ok_or_else(|| {
                        AssemblyError::RayleighFrequencies {
                            rotor: rotor.name.clone(),
                            found: w.iter().filter(|&&x| x > 1e-9).count().min(1),
                        }
                    })?;
                    let tau = std::f64::consts::TAU;
                    rayleigh_coefficients(w1 / tau, w2 / tau, xi1, xi2)
                }
            };
            if blk.m.clone().cholesky().is_none() {
                return Err(AssemblyError::SingularMass {
                    rotor: rotor.name.clone(),
                });
            }
            let c = &blk.c + &blk.m * alpha + &blk.k * beta;
            tm.add_dense(off, &blk.m);
            tk.add_dense(off, &blk.k);
            tc.add_dense(off, &c);
            let mut tg = Triplets::default();
            tg.add_dense(off, &blk.g);
            g.push(tg.into_csr(n));
            rayleigh.push((alpha, beta));
            rotor_dofs.push((off, rotor.n_dof()));
        }
        let mut support_dofs = Vec::new();
        for (s, sup) in model.supports.iter().enumerate() {
            let j = model.support_dof(s);
            tm.add(j, j, sup.mass);
            tm.add(j + 1, j + 1, sup.mass);
            add_trip(&mut tk, j, j, &sup.stiffness, 1.0);
            add_trip(&mut tc, j, j, &sup.damping, 1.0);
            support_dofs.push((j, 2));
        }
        for b in &model.bearings {
            let i = b.inner.dof();
            let tabled = b.table.is_some();
            let outer = b.outer_dof(model);
            let include_k = match (&b.kind, outer) {
                (BearingKind::Hertz(_), _) => opts.hertz_linearized,
                (BearingKind::Linear { .. }, None) => !tabled || opts.inter_rotor_linear,
                (BearingKind::Linear { .. }, Some(_)) => opts.inter_rotor_linear,
            };
            let include_c = (outer.is_none() && !tabled) || opts.inter_rotor_linear;
            let (kb, cb) = b.coefficients_at(model, ref_rpm);
            let put = |t: &mut Triplets, k: &Coeffs2| match outer {
                None => add_trip(t, i, i, k, 1.0),
                Some(j) => {
                    add_trip(t, i, i, k, 1.0);
                    add_trip(t, j, j, k, 1.0);
                    add_trip(t, i, j, k, -1.0);
                    add_trip(t, j, i, k, -1.0);
                }
            };
            if include_k {
                put(&mut tk, &kb);
            }
            if include_c {
                put(&mut tc, &cb);
            }
        }
        Ok(Self {
            n_dof: n,
            m: tm.into_csr(n),
            k: tk.into_csr(n),
            c: tc.into_csr(n),
            g,
            rayleigh,
            rotor_dofs,
            support_dofs,
        })
    }

    /// This linear system at reference speed `ref_rpm` (rpm): itself, or, where a bearing's
    /// coefficients depend on speed, `model`'s assembled at that speed with this system's
    /// options ([`AssemblyOptions::LINEAR`] for the analyses that call it).
    pub fn at_speed(
        &self,
        model: &Model,
        ref_rpm: f64,
    ) -> Result<std::borrow::Cow<'_, System>, AssemblyError> {
        if model.has_speed_tables() {
            Ok(std::borrow::Cow::Owned(Self::assemble_at(
                model,
                AssemblyOptions::LINEAR,
                ref_rpm,
            )?))
        } else {
            Ok(std::borrow::Cow::Borrowed(self))
        }
    }

    /// Gyroscopic matrix `Σ_r ω_r G_r` at the given rotor speeds (rad/s), dense.
    pub fn gyroscopic_dense(&self, speeds: &[f64]) -> DMatrix<f64> {
        let mut out = DMatrix::zeros(self.n_dof, self.n_dof);
        for (g, &w) in self.g.iter().zip(speeds) {
            out += DMatrix::from(g) * w;
        }
        out
    }

    /// Dense copies of `M`, `K`, `C`.
    pub fn dense(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        (
            DMatrix::from(&self.m),
            DMatrix::from(&self.k),
            DMatrix::from(&self.c),
        )
    }
}

fn add_trip(t: &mut Triplets, i: usize, j: usize, k: &Coeffs2, sign: f64) {
    t.add(i, j, sign * k.xx);
    t.add(i, j + 1, sign * k.xy);
    t.add(i + 1, j, sign * k.yx);
    t.add(i + 1, j + 1, sign * k.yy);
}
