//! Newmark time integration of `M q̈ + (C + Σ ω_r G_r) q̇ + K q + f_nl(q, q̇, t) = F(t)` with
//! Newton iterations on the nonlinear forces, condensed onto the few DOF they touch.
//!
//! Per step, with the effective matrix `K̂ = K + a0 M + a1 C_eff` factored once:
//! 1. `q_lin = K̂⁻¹ R̂` for the linear predictor right-hand side `R̂`;
//! 2. every nonlinear element acts on a 2-vector relative coordinate `d_e = P_e q` (bearing
//!    displacement, joint rotation): 10 coordinates on 14 of the 80 DOF for the paper. With
//!    `W = K̂⁻¹Pᵀ` and `T = P W` precomputed, `q = q_lin − W φ(d)` and Newton solves the small
//!    system `d − d_lin + T φ(d) = 0` with the exact tangent `I + T ∂φ/∂d`: the exact Newton
//!    step of the full system, without refactoring `K̂`;
//! 3. `q`, `q̇`, `q̈` follow from Newmark's formulas.
//!
//! `K̂` is block-diagonal by rotor and support (everything between blocks is in the condensed
//! set), and its blocks are inverted once. An isotropic block (its `M`, `K`, `C_eff` unchanged
//! by a quarter turn about the shaft, as for every rotor of the paper) propagates as a complex
//! matrix on the `x + i y` and `α + i β` pairs: half the memory per step for the same
//! arithmetic. In a run-up the gyroscopic term follows the speed: the difference
//! `(ω − ω_f) G q̇_{n+1}` from the speed `ω_f` at which `K̂` was factored is iterated to
//! convergence inside the step, and `K̂` is refactored when ω has moved by more than 2%.
//! Every buffer is sized in [`Integrator::new`]; [`Integrator::step`] does not allocate, not
//! even when a run-up refactors `K̂` (the inverse is computed into the blocks' own buffers).

use nalgebra::{DMatrix, DVector};

use super::kernels::{
    complex_propagate, gemv_colmajor, jacobian_colmajor, lu_factor_colmajor, lu_solve_colmajor,
    newmark_correct, newmark_predict,
};
use nalgebra_sparse::CsrMatrix;

use super::dense::invert_into;
use super::excitation::{
    Unbalance, add_forcing, add_unbalance_turned, gravity_load, spmv_add, unbalances,
};
pub use super::modal::WatchDof;
use super::modal::{BlockMatrices, Modal, Sources};
pub use super::profile::SpeedProfile;
use super::turning::Turning;
use crate::model::{BearingKind, DOF_PER_NODE, IntegratorSettings, Model};
use crate::solver::assembly::{AssemblyError, AssemblyOptions, System};
use crate::solver::nonlinear::{BallDirs, NlElement, NlEval, NlKind};

/// A run that could not go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// Assembly failed.
    #[error(transparent)]
    Assembly(#[from] AssemblyError),
    /// A state does not fit the model (its mesh changed).
    #[error("cannot carry a state of {state} DOF into a model of {model} DOF")]
    StateSize {
        /// DOF of the state.
        state: usize,
        /// DOF of the model.
        model: usize,
    },
    /// Newton did not converge.
    #[error(
        "Newton did not converge at t = {time:.6} s (step {step}) after {iterations} iterations: \
         residual {residual:.3e} m, last increment {increment:.3e} m, largest at {element}"
    )]
    Newton {
        /// Time, s.
        time: f64,
        /// Step number.
        step: u64,
        /// Iterations used.
        iterations: usize,
        /// Largest residual of the relative coordinates, m (rad for a joint).
        residual: f64,
        /// Largest last Newton increment, m (rad for a joint).
        increment: f64,
        /// The element with the largest residual.
        element: String,
    },
    /// The state became NaN or infinite, or grew past any physical size.
    #[error(
        "the solution diverged at t = {time:.6} s (step {step}): {what} at {location} \
         (is the time step small enough, and the model supported?)"
    )]
    Diverged {
        /// Time, s.
        time: f64,
        /// Step.
        step: u64,
        /// What went wrong.
        what: String,
        /// Where (DOF or element).
        location: String,
    },
    /// A watched displacement names a DOF the model does not have.
    #[error("cannot watch DOF {dof} of a model of {model} DOF")]
    Watch {
        /// The DOF asked for.
        dof: usize,
        /// DOF of the model.
        model: usize,
    },
    /// A matrix that must be invertible was not.
    #[error("the effective stiffness matrix of {rotor} is singular")]
    Singular {
        /// What it belongs to: `rotor NAME`, `support NAME`.
        rotor: String,
    },
}

/// One rotor's diagonal block of `K̂`, inverted, and its one-step propagator.
#[derive(Debug, Clone)]
struct Block {
    offset: usize,
    len: usize,
    inv: DMatrix<f64>,
    /// `q_lin = [K̂⁻¹M | K̂⁻¹C_eff | K̂⁻¹ columns at the forced DOF | K̂⁻¹ gravity] · [z1; z2; F at
    /// forced DOF; 1]` on this block.
    prop: Propagator,
    /// Global DOF with time-varying forcing (unbalance) in this block.
    forced: Vec<usize>,
    /// Right-hand side buffer of the real columns (all of them, or the forced and gravity ones).
    rhs: Vec<f64>,
    /// Work of a refactorisation, sized with the block: `K̂`'s block (then its LU factors),
    /// `K̂⁻¹M`, `K̂⁻¹C_eff` (`len × len`) and `K̂⁻¹` gravity (`len`).
    work: DMatrix<f64>,
    pm: DMatrix<f64>,
    pc: DMatrix<f64>,
    grav: DVector<f64>,
    /// Its rows of `W`, without the zero columns.
    forces: BlockForces,
}

/// A block's rows of `W = K̂⁻¹ Pᵀ` (the response to the elements' forces), only the columns
/// that are not zero there: `K̂` is block diagonal, so an element on one rotor moves none of
/// the other's DOF (its column is exactly zero on that block), and `q_new = q_lin − W φ` skips
/// those products. Each row's sum keeps the order of its other terms (a skipped term was
/// `0·φ`), so the result is the same to the bit. Sized with the block.
#[derive(Debug, Clone)]
struct BlockForces {
    /// The element coordinates (columns of `W`) that move this block, ascending.
    cols: Vec<usize>,
    /// Those columns of `W` on the block's rows, column-major (`len × cols.len()`).
    w: Vec<f64>,
    /// The forces `φ` at `cols`, gathered each step.
    phi: Vec<f64>,
}

impl BlockForces {
    fn sized(len: usize, nr: usize) -> Self {
        Self {
            cols: Vec::with_capacity(nr),
            w: Vec::with_capacity(len * nr),
            phi: Vec::with_capacity(nr),
        }
    }
}

/// How a block's propagator is stored.
#[derive(Debug, Clone)]
enum Propagator {
    /// All of it as one dense real `len × (2·len + forced + 1)` matrix.
    Dense(DMatrix<f64>),
    /// An isotropic block (its `M`, `K` and `C_eff` commute with a quarter turn about the
    /// shaft): `[K̂⁻¹M | K̂⁻¹C_eff]` as `len` complex columns (see
    /// [`complex_propagate`]), half the memory a step streams; the forced and gravity columns
    /// stay real in `tail`.
    Complex {
        cols: Vec<f64>,
        tail: DMatrix<f64>,
        /// Work of [`complex_propagate`]: `len / 2` each.
        yr: Vec<f64>,
        yi: Vec<f64>,
    },
}

impl Block {
    /// A block of `len` DOF at `off` with every buffer sized (for `nr` element coordinates),
    /// its propagator complex if `isotropic`, else dense (filled by
    /// [`Block::fill_propagator`]).
    fn sized(off: usize, len: usize, nr: usize, unbalance: &[Unbalance], isotropic: bool) -> Self {
        let mut forced: Vec<usize> = unbalance
            .iter()
            .flat_map(|u| [u.dof, u.dof + 1])
            .filter(|d| (off..off + len).contains(d))
            .collect();
        forced.sort_unstable();
        forced.dedup();
        let nf = forced.len();
        let (prop, width) = if isotropic {
            let prop = Propagator::Complex {
                cols: vec![0.0; len * len],
                tail: DMatrix::zeros(len, nf + 1),
                yr: vec![0.0; len / 2],
                yi: vec![0.0; len / 2],
            };
            (prop, nf + 1)
        } else {
            let width = 2 * len + nf + 1;
            (Propagator::Dense(DMatrix::zeros(len, width)), width)
        };
        Self {
            offset: off,
            len,
            inv: DMatrix::zeros(len, len),
            prop,
            rhs: vec![0.0; width],
            forced,
            work: DMatrix::zeros(len, len),
            pm: DMatrix::zeros(len, len),
            pc: DMatrix::zeros(len, len),
            grav: DVector::zeros(len),
            forces: BlockForces::sized(len, nr),
        }
    }

    /// Takes this block's nonzero columns of `w` (`n × nr`, column-major); allocates nothing.
    fn fill_forces(&mut self, w: &DMatrix<f64>) {
        let n = w.nrows();
        let f = &mut self.forces;
        f.cols.clear();
        f.w.clear();
        for j in 0..w.ncols() {
            let col = &w.as_slice()[j * n + self.offset..][..self.len];
            if col.iter().any(|&x| x != 0.0) {
                f.cols.push(j);
                f.w.extend_from_slice(col);
            }
        }
        f.phi.clear();
        f.phi.resize(f.cols.len(), 0.0);
    }

    /// `q[block] −= W_block φ` (`phi` and `q` global).
    fn subtract_forces(&mut self, phi: &[f64], q: &mut [f64]) {
        let f = &mut self.forces;
        for (p, &j) in f.phi.iter_mut().zip(&f.cols) {
            *p = phi[j];
        }
        let out = &mut q[self.offset..][..self.len];
        gemv_colmajor(&f.w, self.len, &f.phi, out, -1.0, true);
    }

    /// Writes the propagator from `inv`, `pm`, `pc`, `grav`, in the form the block was sized
    /// with.
    fn fill_propagator(&mut self) {
        let (len, nf) = (self.len, self.forced.len());
        let m = len / 2;
        // The forced and gravity columns: K̂⁻¹ at the forced DOF, then K̂⁻¹ gravity.
        let (inv, grav, forced) = (&self.inv, &self.grav, &self.forced);
        let tail_col = |j: usize, i: usize| {
            if j < nf {
                inv[(i, forced[j] - self.offset)]
            } else {
                grav[i]
            }
        };
        match &mut self.prop {
            Propagator::Complex { cols, tail, .. } => {
                // Complex entry (i, j) (j < len/2: of K̂⁻¹M, else of K̂⁻¹C) is the 2×2 block
                // [[re, −im], [im, re]] at rows 2i, columns 2j; the computed inverse has that
                // form only to round-off, so each block is replaced by the nearest one of that
                // form (the mean of its two representations).
                for (j, col) in cols.chunks_exact_mut(len).enumerate() {
                    let (p, c) = if j < m {
                        (&self.pm, 2 * j)
                    } else {
                        (&self.pc, 2 * (j - m))
                    };
                    for i in 0..m {
                        let r = 2 * i;
                        col[i] = 0.5 * (p[(r, c)] + p[(r + 1, c + 1)]);
                        col[m + i] = 0.5 * (p[(r + 1, c)] - p[(r, c + 1)]);
                    }
                }
                for j in 0..=nf {
                    for i in 0..len {
                        tail[(i, j)] = tail_col(j, i);
                    }
                }
            }
            Propagator::Dense(prop) => {
                for j in 0..2 * len + nf + 1 {
                    for i in 0..len {
                        prop[(i, j)] = if j < len {
                            self.pm[(i, j)]
                        } else if j < 2 * len {
                            self.pc[(i, j - len)]
                        } else {
                            tail_col(j - 2 * len, i)
                        };
                    }
                }
            }
        }
    }

    /// `q_lin` of this block (`out`, `len`) from the block's `z1`, `z2` and the forcing `r`
    /// (global).
    fn propagate(&mut self, z1: &[f64], z2: &[f64], r: &[f64], out: &mut [f64]) {
        let len = self.len;
        let (z1, z2) = (&z1[self.offset..][..len], &z2[self.offset..][..len]);
        let tail = match &self.prop {
            Propagator::Dense(_) => {
                self.rhs[..len].copy_from_slice(z1);
                self.rhs[len..2 * len].copy_from_slice(z2);
                2 * len
            }
            Propagator::Complex { .. } => 0,
        };
        for (x, &d) in self.rhs[tail..].iter_mut().zip(&self.forced) {
            *x = r[d];
        }
        if let Some(g) = self.rhs.last_mut() {
            *g = 1.0;
        }
        match &mut self.prop {
            Propagator::Dense(prop) => {
                gemv_colmajor(prop.as_slice(), len, &self.rhs, out, 1.0, false);
            }
            Propagator::Complex { cols, tail, yr, yi } => {
                complex_propagate(cols, z1, z2, yr, yi, out);
                gemv_colmajor(tail.as_slice(), len, &self.rhs, out, 1.0, true);
            }
        }
    }
}

/// Dense copies of the system matrices and the buffers of a refactorisation, sized when the
/// integrator is built, so that refactoring `K̂` (a run-up, a sweep's next speed) allocates
/// nothing.
#[derive(Debug, Clone)]
struct FactorWork {
    m: DMatrix<f64>,
    k: DMatrix<f64>,
    c_struct: DMatrix<f64>,
    /// `Σ_r ratio_r G_r`, dense.
    g_ref: DMatrix<f64>,
    /// `C_struct + ω G_ref` and `K̂` at the speed being factored.
    c_eff: DMatrix<f64>,
    khat: DMatrix<f64>,
    /// A unit load and its response (`n`), and that response's relative coordinates.
    e: DVector<f64>,
    col: DVector<f64>,
    rel: Vec<f64>,
    /// `K̂⁻¹Pᵀ`, n × 2·elements: the columns each block keeps of it (`Block::forces`).
    w: DMatrix<f64>,
}

/// Whether the `len × len` block of `x` at `off` commutes with a quarter turn about the shaft
/// axis, which turns each DOF pair `(2i, 2i + 1)` (`x, y` or `α, β`) as `(a, b) → (−b, a)`:
/// `X[2i+1][2j+1] = X[2i][2j]` and `X[2i][2j+1] = −X[2i+1][2j]`, to 1e-13 of the block's largest
/// entry. True of every rotor with isotropic supports; false of anisotropic bearings.
fn turns_with_the_shaft(x: &DMatrix<f64>, off: usize, len: usize) -> bool {
    if !len.is_multiple_of(2) || !off.is_multiple_of(2) {
        return false;
    }
    let b = x.view((off, off), (len, len));
    let tol = 1e-13 * b.amax();
    (0..len / 2).all(|i| {
        (0..len / 2).all(|j| {
            let (r, c) = (2 * i, 2 * j);
            (b[(r + 1, c + 1)] - b[(r, c)]).abs() <= tol
                && (b[(r, c + 1)] + b[(r + 1, c)]).abs() <= tol
        })
    })
}

/// Displacements larger than this (m) are taken as divergence.
pub const DIVERGENCE_LIMIT: f64 = 0.1;

/// Rotations larger than this (rad) are taken as divergence: far outside small-angle theory.
pub const ROTATION_LIMIT: f64 = 0.5;

/// Length added to the Newton convergence scale, m: a residual below `tol` times this counts as
/// converged even when every coordinate is near zero.
const NEWTON_LENGTH_FLOOR: f64 = 1e-9;

/// Most passes of the run-up gyroscopic correction within one step.
const GYRO_PASSES: usize = 20;

/// Relative speed change after which `K̂` is refactored in a run-up.
const REFACTOR_SPEED_CHANGE: f64 = 0.02;

/// The Newmark–Newton integrator. Create it with [`Integrator::new`], advance with
/// [`Integrator::step`], read with the accessors.
pub struct Integrator {
    n: usize,
    dt: f64,
    settings: IntegratorSettings,
    c: [f64; 8],
    profile: SpeedProfile,
    m: CsrMatrix<f64>,
    k: CsrMatrix<f64>,
    c_struct: CsrMatrix<f64>,
    /// `Σ_r ratio_r G_r`: gyroscopic matrix per unit reference speed.
    g_ref: CsrMatrix<f64>,
    /// Dense matrices and buffers of [`Integrator::factor`].
    dense: FactorWork,
    omega_factored: f64,
    blocks: Vec<Block>,
    /// First DOF and DOF count of each block of `K̂`: the rotors, then the supports.
    block_dofs: Vec<(usize, usize)>,
    /// "rotor LP", "support pedestal 1": what each block is, for messages.
    block_names: Vec<String>,
    /// The model's DOF labels and kinds, for messages.
    dof_labels: DofLabels,
    unbalance: Vec<Unbalance>,
    gravity: DVector<f64>,
    elements: Vec<NlElement>,
    /// `P K̂⁻¹ Pᵀ`, column-major, (2·elements)².
    t_mat: Vec<f64>,
    // State.
    q: DVector<f64>,
    v: DVector<f64>,
    a: DVector<f64>,
    t: f64,
    step: u64,
    evals: Vec<NlEval>,
    /// The DOF of each relative coordinate `2e + r`: `(a_r, b_r)` of element `e`, `b` `None`
    /// to ground (what [`Integrator::relative_into`] reads).
    rel_dofs: Vec<(usize, Option<usize>)>,
    /// Stacked element forces φ (2 per element).
    phi: DVector<f64>,
    iterations: usize,
    // Work.
    r: DVector<f64>,
    z1: DVector<f64>,
    z2: DVector<f64>,
    qlin: DVector<f64>,
    q_new: DVector<f64>,
    gyro: DVector<f64>,
    tmp: DVector<f64>,
    d: Vec<f64>,
    dlin: Vec<f64>,
    vrel: Vec<f64>,
    rho: Vec<f64>,
    delta: Vec<f64>,
    /// Newton's Jacobian, column-major; its LU factors after a correction.
    jac: Vec<f64>,
    pivots: Vec<usize>,
    /// Each element's ball directions at the step's cage angle (empty but for Hertz bearings).
    balls: Vec<BallDirs>,
    /// Sines and cosines of the rotors' and cages' angles, turned step by step.
    turning: Turning,
    /// The last three converged relative coordinates, newest first.
    history: [Vec<f64>; 3],
    history_len: usize,
    /// Speed-dependent linear bearings: element index, table, journal speed per reference
    /// speed.
    tables: Vec<(usize, crate::model::table::SpeedTable, f64)>,
    /// Keep every block's propagator real and dense even where it could be complex (to compare
    /// the two in tests).
    dense_only: bool,
    /// The mass matrix's Cholesky factor, for the accelerations of a (re)start.
    mass_chol: Option<nalgebra::Cholesky<f64, nalgebra::Dyn>>,
    /// The modal form of the blocks at the speed of the last [`Integrator::watching`] run
    /// (`solver::modal`), kept for the next run at that speed.
    modal: Option<Box<Modal>>,
    /// The speed (rad/s) at which the modal form was last found unfit (not tried again there).
    modal_unfit_at: f64,
    /// The elements' relative coordinates, rates and accelerations (`P q`, `P q̇`, `P q̈`) in a
    /// run on the modal form.
    rel: [Vec<f64>; 3],
}

/// Steps between two checks of every displacement in a [`Watching`] run on the modal form
/// (the elements' coordinates and the watched displacements are checked at every step).
const MODAL_CHECK_EVERY: u64 = 32;

/// A run at constant speed that keeps only some displacements current at each step, from
/// [`Integrator::watching`]. Where every rotor block is isotropic and its Newmark map is well
/// conditioned in its eigenvectors (`solver::modal`), a step costs about half the dense
/// propagator's multiply-adds; elsewhere it is [`Integrator::step`]. The results are those of
/// [`Integrator::step`] to round-off (the convergence tests compare them). When the run is
/// dropped, the integrator's whole state is the run's last.
pub struct Watching<'a> {
    integ: &'a mut Integrator,
    watch: Vec<WatchDof>,
    modal: bool,
    values: Vec<f64>,
}

impl Watching<'_> {
    /// Advances one step of `dt`.
    pub fn step(&mut self) -> Result<(), SolverError> {
        if self.modal {
            self.integ.step_modal()?;
            if let Some(m) = &self.integ.modal {
                self.values.copy_from_slice(m.values());
            }
        } else {
            self.integ.step()?;
            self.read_physical();
        }
        Ok(())
    }

    fn read_physical(&mut self) {
        let q = &self.integ.q;
        for (x, &(p, m)) in self.values.iter_mut().zip(&self.watch) {
            *x = q[p] - m.map(|m| q[m]).unwrap_or(0.0);
        }
    }

    /// The watched displacements `q[plus] − q[minus]` (m, rad) after the last step, in the
    /// order they were given.
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    /// Whether the steps run on the modal form.
    pub fn is_modal(&self) -> bool {
        self.modal
    }
}

impl Drop for Watching<'_> {
    fn drop(&mut self) {
        if self.modal {
            self.integ.materialize();
        }
    }
}

/// What each global DOF is, kept from the model for the error messages of a step.
struct DofLabels {
    n_node_dofs: usize,
    labels: Vec<String>,
}

impl DofLabels {
    fn new(model: &Model) -> Self {
        Self {
            n_node_dofs: model.n_node_dofs(),
            labels: (0..model.n_dof()).map(|d| model.dof_label(d)).collect(),
        }
    }

    fn is_rotation(&self, dof: usize) -> bool {
        dof < self.n_node_dofs && dof % DOF_PER_NODE >= 2
    }
}

/// The nonlinear elements of `model`, each acting on a 2-vector relative coordinate: every
/// Hertz bearing, every linear bearing between two rotors, and every bolted joint that is not
/// linear.
fn nonlinear_elements(model: &Model) -> Vec<NlElement> {
    let mut elements = Vec::new();
    for b in &model.bearings {
        let pair = |d: usize| [d, d + 1];
        let outer = b.outer_dof(model);
        let kind = match (&b.kind, outer) {
            (BearingKind::Hertz(h), _) => {
                let ri = model.rotors[b.inner.rotor].speed_ratio;
                let ro = b
                    .outer
                    .map(|o| model.rotors[o.rotor].speed_ratio)
                    .unwrap_or(0.0);
                NlKind::Hertz {
                    bearing: *h,
                    cage_ratio: h.cage_speed(ri, ro),
                    // Damping of a Hertz bearing to ground is in C already.
                    c: if outer.is_some() {
                        b.damping
                    } else {
                        Default::default()
                    },
                }
            }
            (BearingKind::Linear { stiffness }, Some(_)) => NlKind::Linear {
                k: *stiffness,
                c: b.damping,
            },
            // A speed-dependent bearing to ground is evaluated at each step's speed, here
            // rather than in K (see Integrator::update_tables).
            (BearingKind::Linear { stiffness }, None) if b.table.is_some() => NlKind::Linear {
                k: *stiffness,
                c: b.damping,
            },
            (BearingKind::Linear { .. }, None) => continue,
        };
        elements.push(NlElement {
            name: b.name.clone(),
            kind,
            a: pair(b.inner.dof()),
            b: outer.map(pair),
        });
    }
    for (ri, r) in model.rotors.iter().enumerate() {
        for (node, j) in r.joints() {
            if j.is_linear() {
                continue;
            }
            let a = model.node(ri, node).dof();
            let b = model.node(ri, node + 1).dof();
            elements.push(NlElement {
                name: format!("bolted joint {}:{}-{}", r.name, node + 1, node + 2),
                kind: NlKind::Joint { joint: *j },
                a: [a + 2, a + 3],
                b: Some([b + 2, b + 3]),
            });
        }
    }
    elements
}

impl Integrator {
    /// Prepares a run of `model` under `profile`, starting at rest (q = q̇ = 0) at t = 0.
    pub fn new(model: &Model, profile: SpeedProfile) -> Result<Self, SolverError> {
        let sys = System::assemble(model, AssemblyOptions::TRANSIENT)?;
        let n = sys.n_dof;
        let st = model.integrator;
        let (dt, gamma, beta) = (st.dt, st.gamma, st.beta);
        let c = [
            1.0 / (beta * dt * dt),
            gamma / (beta * dt),
            1.0 / (beta * dt),
            1.0 / (2.0 * beta) - 1.0,
            gamma / beta - 1.0,
            dt * (gamma / (2.0 * beta) - 1.0),
            dt * (1.0 - gamma),
            gamma * dt,
        ];
        let mut g_ref = CsrMatrix::zeros(n, n);
        for (g, r) in sys.g.iter().zip(&model.rotors) {
            g_ref = &g_ref + &(g * r.speed_ratio);
        }

        let elements = nonlinear_elements(model);
        let nr = 2 * elements.len();
        let tables = model
            .bearings
            .iter()
            .filter_map(|b| {
                let t = b.table.clone()?;
                let i = elements.iter().position(|e| e.name == b.name)?;
                Some((i, t, model.rotors[b.inner.rotor].speed_ratio))
            })
            .collect();

        let unbalance = unbalances(model);
        let turning = Turning::new(
            unbalance
                .iter()
                .map(|u| u.ratio)
                .chain(elements.iter().filter_map(NlElement::cage_ratio))
                .collect::<Vec<_>>(),
        );
        let gravity = gravity_load(model, &sys.m);

        let mut me = Self {
            n,
            dt,
            settings: st,
            c,
            profile,
            m: sys.m.clone(),
            k: sys.k.clone(),
            c_struct: sys.c.clone(),
            dense: FactorWork {
                m: DMatrix::from(&sys.m),
                k: DMatrix::from(&sys.k),
                c_struct: DMatrix::from(&sys.c),
                g_ref: DMatrix::from(&g_ref),
                c_eff: DMatrix::zeros(n, n),
                khat: DMatrix::zeros(n, n),
                e: DVector::zeros(n),
                col: DVector::zeros(n),
                rel: vec![0.0; nr],
                w: DMatrix::zeros(n, nr),
            },
            g_ref,
            omega_factored: f64::NAN,
            blocks: Vec::new(),
            dense_only: false,
            block_dofs: sys
                .rotor_dofs
                .iter()
                .chain(&sys.support_dofs)
                .copied()
                .collect(),
            block_names: model
                .rotors
                .iter()
                .map(|r| format!("rotor {}", r.name))
                .chain(model.supports.iter().map(|s| format!("support {}", s.name)))
                .collect(),
            dof_labels: DofLabels::new(model),
            unbalance,
            gravity,
            tables,
            evals: vec![NlEval::default(); elements.len()],
            rel_dofs: elements
                .iter()
                .flat_map(|e| (0..2).map(move |r| (e.a[r], e.b.map(|b| b[r]))))
                .collect(),
            balls: elements.iter().map(NlElement::ball_dirs).collect(),
            turning,
            elements,
            t_mat: vec![0.0; nr * nr],
            q: DVector::zeros(n),
            v: DVector::zeros(n),
            a: DVector::zeros(n),
            t: 0.0,
            step: 0,
            phi: DVector::zeros(nr),
            iterations: 0,
            r: DVector::zeros(n),
            z1: DVector::zeros(n),
            z2: DVector::zeros(n),
            qlin: DVector::zeros(n),
            q_new: DVector::zeros(n),
            gyro: DVector::zeros(n),
            tmp: DVector::zeros(n),
            d: vec![0.0; nr],
            dlin: vec![0.0; nr],
            vrel: vec![0.0; nr],
            rho: vec![0.0; nr],
            delta: vec![0.0; nr],
            jac: vec![0.0; nr * nr],
            pivots: vec![0; nr],
            history: [vec![0.0; nr], vec![0.0; nr], vec![0.0; nr]],
            history_len: 0,
            mass_chol: None,
            modal: None,
            modal_unfit_at: f64::NAN,
            rel: [vec![0.0; nr], vec![0.0; nr], vec![0.0; nr]],
        };
        me.factor(profile.omega(0.0))?;
        me.initial_acceleration()?;
        Ok(me)
    }

    /// Turns every Hertz bearing's ball table to its cage angle at reference rotor angle
    /// `theta` (rad), from [`Turning`]: the step's turned values once [`Turning::advance`]
    /// has moved there, evaluated directly just after a reset.
    fn set_cages(&mut self, theta: f64) {
        for (e, balls) in self.elements.iter().zip(self.balls.iter_mut()) {
            if let Some(r) = e.cage_ratio() {
                balls.set_cage(self.turning.sin_cos(r, theta));
            }
        }
    }

    /// `P x` for the relative coordinates from their DOF pairs (`rel_dofs`):
    /// `out[i] = x[a_i] − x[b_i]`, `x[a_i] − 0` to ground.
    fn relative_into(pairs: &[(usize, Option<usize>)], x: &DVector<f64>, out: &mut [f64]) {
        let x = x.as_slice();
        for (o, &(a, b)) in out.iter_mut().zip(pairs) {
            *o = x[a] - b.map(|b| x[b]).unwrap_or(0.0);
        }
    }

    /// Builds and inverts `K̂` at reference speed `omega` (rad/s), and `W`, `T`. Allocates only
    /// the first time (the blocks' buffers).
    fn factor(&mut self, omega: f64) -> Result<(), SolverError> {
        let (a0, a1) = (self.c[0], self.c[1]);
        let d = &mut self.dense;
        // The same sums, element by element, as the sparse `C + ω G` and `K + a0 M + a1 C_eff`.
        for ((ce, &cs), &g) in d
            .c_eff
            .iter_mut()
            .zip(d.c_struct.iter())
            .zip(d.g_ref.iter())
        {
            *ce = cs + g * omega;
        }
        for (((kh, &k), &m), &c) in d.khat.iter_mut().zip(&d.k).zip(&d.m).zip(&d.c_eff) {
            *kh = k + m * a0 + c * a1;
        }
        let nr = 2 * self.elements.len();
        if self.blocks.len() != self.block_dofs.len() {
            // The form of each block depends on the model only: `C_eff = C + ω G` turns with the
            // shaft at every speed if `C` and `G` do.
            self.blocks = self
                .block_dofs
                .iter()
                .map(|&(off, len)| {
                    let isotropic = !self.dense_only
                        && [&d.m, &d.k, &d.c_struct, &d.g_ref]
                            .iter()
                            .all(|x| turns_with_the_shaft(x, off, len));
                    Block::sized(off, len, nr, &self.unbalance, isotropic)
                })
                .collect();
        }
        for (ri, b) in self.blocks.iter_mut().enumerate() {
            let (off, len) = (b.offset, b.len);
            b.work.copy_from(&d.khat.view((off, off), (len, len)));
            if !invert_into(&mut b.work, &mut b.inv) {
                return Err(SolverError::Singular {
                    rotor: self.block_names[ri].clone(),
                });
            }
            // `K̂⁻¹M` and `K̂⁻¹C_eff` column by column (a library product allocates its packing
            // buffers on every call).
            for (src, dst) in [(&d.m, &mut b.pm), (&d.c_eff, &mut b.pc)] {
                for j in 0..len {
                    let x = &src.as_slice()[(off + j) * self.n + off..][..len];
                    let y = &mut dst.as_mut_slice()[j * len..][..len];
                    gemv_colmajor(b.inv.as_slice(), len, x, y, 1.0, false);
                }
            }
            b.grav.gemv(1.0, &b.inv, &self.gravity.rows(off, len), 0.0);
            b.fill_propagator();
        }
        for (k, el) in self.elements.iter().enumerate() {
            for r in 0..2 {
                d.e.fill(0.0);
                d.e[el.a[r]] = 1.0;
                if let Some(b) = el.b {
                    d.e[b[r]] = -1.0;
                }
                Self::apply_blocks(&self.blocks, &d.e, &mut d.col);
                let j = 2 * k + r;
                for (i, &x) in d.col.iter().enumerate() {
                    d.w[(i, j)] = x;
                }
                Self::relative_into(&self.rel_dofs, &d.col, &mut d.rel);
                for (i, &x) in d.rel.iter().enumerate() {
                    self.t_mat[j * nr + i] = x;
                }
            }
        }
        for b in &mut self.blocks {
            b.fill_forces(&d.w);
        }
        self.omega_factored = omega;
        Ok(())
    }

    fn apply_blocks(blocks: &[Block], x: &DVector<f64>, y: &mut DVector<f64>) {
        for b in blocks {
            let len = b.len;
            let xs = x.rows(b.offset, len);
            let mut ys = y.rows_mut(b.offset, len);
            ys.gemv(1.0, &b.inv, &xs, 0.0);
        }
    }

    fn initial_acceleration(&mut self) -> Result<(), SolverError> {
        self.turning.reset(&self.profile, self.dt);
        // M a0 = F(0) − K q − C q̇ − f_nl(q) at rest: only F(0) remains.
        let mut f = DVector::zeros(self.n);
        add_forcing(&self.profile, &self.unbalance, &self.gravity, 0.0, &mut f);
        self.a = self.mass_solve(&f)?;
        Ok(())
    }

    /// `M⁻¹ f` with the mass matrix's Cholesky factor, computed on the first call and kept
    /// (the mass matrix does not change with speed: a sweep's restarts reuse it).
    fn mass_solve(&mut self, f: &DVector<f64>) -> Result<DVector<f64>, SolverError> {
        let chol = match self.mass_chol.take() {
            Some(chol) => chol,
            None => DMatrix::from(&self.m)
                .cholesky()
                .ok_or(SolverError::Singular {
                    rotor: "the model (its mass matrix, a DOF without mass?)".into(),
                })?,
        };
        let a = chol.solve(f);
        self.mass_chol = Some(chol);
        Ok(a)
    }

    /// Sets the speed-dependent bearings' coefficients at reference speed `omega` (rad/s).
    fn update_tables(&mut self, omega: f64) {
        for (i, table, ratio) in &self.tables {
            let (k, c) = table.at(ratio * omega * 60.0 / std::f64::consts::TAU);
            self.elements[*i].kind = NlKind::Linear { k, c };
        }
    }

    /// Advances one step of `dt`.
    pub fn step(&mut self) -> Result<(), SolverError> {
        let t1 = self.t + self.dt;
        let omega1 = self.profile.omega(t1);
        if !self.tables.is_empty() {
            self.update_tables(omega1);
        }
        if (omega1 - self.omega_factored).abs()
            > REFACTOR_SPEED_CHANGE * self.omega_factored.abs().max(1.0)
        {
            self.factor(omega1)?;
        }
        let [a0, a1, a2, a3, a4, a5, a6, a7] = self.c;
        // z1 = a0 q + a2 v + a3 a;  z2 = a1 q + a4 v + a5 a;  v_{n+1} = a1 q_{n+1} − z2.
        newmark_predict(
            [a0, a1, a2, a3, a4, a5],
            self.q.as_slice(),
            self.v.as_slice(),
            self.a.as_slice(),
            self.z1.as_mut_slice(),
            self.z2.as_mut_slice(),
        );
        // q_lin = K̂⁻¹(F + M z1 + C_eff z2), one dense product per rotor block.
        for b in &self.blocks {
            for &d in &b.forced {
                self.r[d] = 0.0;
            }
        }
        let theta1 = self.profile.theta(t1);
        self.turning.advance(theta1);
        let turning = &self.turning;
        add_unbalance_turned(&self.profile, &self.unbalance, t1, &mut self.r, |r| {
            turning.sin_cos(r, theta1)
        });
        self.set_cages(theta1);
        for b in &mut self.blocks {
            let out = &mut self.qlin.as_mut_slice()[b.offset..b.offset + b.len];
            b.propagate(
                self.z1.as_slice(),
                self.z2.as_slice(),
                self.r.as_slice(),
                out,
            );
        }
        let dw = omega1 - self.omega_factored;
        if dw == 0.0 {
            self.solve_nonlinear(t1)?;
        } else {
            // Gyroscopic speed correction −Δω G_ref v_{n+1}, iterated to convergence: each pass
            // adds K̂⁻¹ of its change to q_lin (a contraction of order Δω·Δt).
            // Start from the Taylor predictor, whose Newmark velocity is close to v_{n+1}.
            let (dt, half_dt2) = (self.dt, 0.5 * self.dt * self.dt);
            for i in 0..self.n {
                self.q_new[i] = self.q[i] + dt * self.v[i] + half_dt2 * self.a[i];
            }
            self.gyro.fill(0.0);
            for pass in 0..GYRO_PASSES {
                for i in 0..self.n {
                    self.tmp[i] = a1 * self.q_new[i] - self.z2[i];
                }
                self.r.fill(0.0);
                spmv_add(&self.g_ref, &self.tmp, &mut self.r, -dw);
                for i in 0..self.n {
                    let d = self.r[i] - self.gyro[i];
                    self.gyro[i] = self.r[i];
                    self.r[i] = d;
                }
                Self::apply_blocks(&self.blocks, &self.r, &mut self.tmp);
                self.qlin += &self.tmp;
                self.solve_nonlinear(t1)?;
                let change = self.tmp.amax();
                if change <= self.settings.newton_tol * (self.q_new.amax() + NEWTON_LENGTH_FLOOR)
                    || pass + 1 == GYRO_PASSES
                {
                    break;
                }
            }
        }
        // Newmark update.
        let small = newmark_correct(
            [a0, a2, a3, a6, a7],
            self.q_new.as_slice(),
            self.q.as_mut_slice(),
            self.v.as_mut_slice(),
            self.a.as_mut_slice(),
            DIVERGENCE_LIMIT,
        );
        self.t = t1;
        self.step += 1;
        // Every entry within the displacement limit is within the rotations' larger one too;
        // only where one is outside (or NaN) does `check_finite` look at which, and say so.
        if !small {
            self.check_finite()?;
        }
        Ok(())
    }

    /// Newton on the elements' relative coordinates; writes `q_new = q_lin − W φ(d)`.
    fn solve_nonlinear(&mut self, t1: f64) -> Result<(), SolverError> {
        let nr = self.d.len();
        if nr == 0 {
            self.q_new.copy_from(&self.qlin);
            self.iterations = 0;
            return Ok(());
        }
        Self::relative_into(&self.rel_dofs, &self.qlin, &mut self.dlin);
        // Relative velocity: ḋ = a1 d − P z2.
        Self::relative_into(&self.rel_dofs, &self.z2, &mut self.vrel);
        for v in &mut self.vrel {
            *v = -*v;
        }
        self.newton(t1)?;
        self.q_new.copy_from(&self.qlin);
        for b in &mut self.blocks {
            b.subtract_forces(self.phi.as_slice(), self.q_new.as_mut_slice());
        }
        Ok(())
    }

    /// Newton on the relative coordinates `d` from the linear prediction `dlin` and the rates'
    /// known part `vrel` (`ḋ = a1 d + vrel`): leaves the converged `d`, the forces `phi` and
    /// the elements' states.
    fn newton(&mut self, t1: f64) -> Result<(), SolverError> {
        let nr = self.d.len();
        let a1 = self.c[1];
        // Initial guess: cubic extrapolation of the last three converged coordinates, which
        // leaves an error of order (ωΔt)³ so that one Newton correction usually converges;
        // before there is a history, the linear predictor corrected by the last forces.
        if self.history_len >= 3 {
            let [h0, h1, h2] = &self.history;
            let (d, h0, h1, h2) = (&mut self.d[..nr], &h0[..nr], &h1[..nr], &h2[..nr]);
            for i in 0..nr {
                d[i] = 3.0 * h0[i] - 3.0 * h1[i] + h2[i];
            }
        } else {
            self.d.copy_from_slice(&self.dlin);
            gemv_colmajor(
                &self.t_mat,
                nr,
                self.phi.as_slice(),
                &mut self.d,
                -1.0,
                true,
            );
        }
        let tol = self.settings.newton_tol;
        let mut converged = false;
        let mut it = 0;
        loop {
            // The first evaluation gives the Jacobian; later ones are first the convergence
            // check's, forces only, and the tangent is evaluated only if Newton goes on.
            self.evaluate(a1, it == 0);
            // ρ(d) = d − d_lin + T φ(d)
            let (r, d, dl) = (&mut self.rho[..nr], &self.d[..nr], &self.dlin[..nr]);
            for i in 0..nr {
                r[i] = d[i] - dl[i];
            }
            gemv_colmajor(
                &self.t_mat,
                nr,
                self.phi.as_slice(),
                &mut self.rho,
                1.0,
                true,
            );
            // Converged after at least one Newton correction when the residual is below tol
            // relative to the coordinates (with a floor of 1 nm) and so is the increment the
            // next iteration would make, −J⁻¹ρ from the factors already at hand (no new
            // factorisation): both the residual and the increment are tested.
            let scale = amax(&self.d) + NEWTON_LENGTH_FLOOR;
            if it > 0 && amax(&self.rho) <= tol * scale {
                self.solve_with_factors();
                if amax(&self.delta) <= tol * scale {
                    converged = true;
                    break;
                }
            }
            if it == self.settings.max_iterations {
                break;
            }
            if it > 0 {
                self.evaluate(a1, true);
            }
            it += 1;
            self.jacobian();
            if !self.newton_correction() {
                break;
            }
        }
        self.iterations = it;
        if converged {
            // `rotate_right(1)` by two swaps of the buffers (the general rotation costs more).
            self.history.swap(1, 2);
            self.history.swap(0, 1);
            self.history[0].copy_from_slice(&self.d);
            self.history_len = (self.history_len + 1).min(3);
        } else {
            let (worst, _) = self.worst_element();
            return Err(SolverError::Newton {
                time: t1,
                step: self.step + 1,
                iterations: it,
                residual: amax(&self.rho),
                increment: amax(&self.delta),
                element: worst,
            });
        }
        Ok(())
    }

    /// Factors `J` and applies the Newton correction `d += δ`, `J δ = −ρ`. The columns of
    /// elements with zero tangent (a bearing out of contact, a joint below Φ0) are unit
    /// columns of `J`; the LU takes them as they are.
    fn newton_correction(&mut self) -> bool {
        if !lu_factor_colmajor(&mut self.jac, &mut self.pivots) {
            return false;
        }
        self.solve_with_factors();
        for (d, dl) in self.d.iter_mut().zip(&self.delta) {
            *d += dl;
        }
        true
    }

    /// `delta = −J⁻¹ ρ` with the LU factors of the last Jacobian.
    fn solve_with_factors(&mut self) {
        for (x, r) in self.delta.iter_mut().zip(&self.rho) {
            *x = -r;
        }
        lu_solve_colmajor(&self.jac, &self.pivots, &mut self.delta);
    }

    /// `J = I + T ∂φ/∂d` (column-major), from the elements' 2×2 tangents.
    fn jacobian(&mut self) {
        jacobian_colmajor(&self.t_mat, &self.evals, &mut self.jac);
    }

    /// Evaluates every element at the current `d`; fills `phi` and `evals` (a Hertz bearing's
    /// tangent only if `tangent`).
    fn evaluate(&mut self, a1: f64, tangent: bool) {
        for (((((e, out), sc), d), vr), phi) in self
            .elements
            .iter()
            .zip(self.evals.iter_mut())
            .zip(&self.balls)
            .zip(self.d.chunks_exact(2))
            .zip(self.vrel.chunks_exact(2))
            .zip(self.phi.as_mut_slice().chunks_exact_mut(2))
        {
            let d = [d[0], d[1]];
            let dd = [a1 * d[0] + vr[0], a1 * d[1] + vr[1]];
            match e.kind {
                // Forces alone: the tangent stays that of the last full evaluation.
                NlKind::Hertz { .. } if !tangent => out.f = e.eval_force(d, dd, sc),
                // A joint or linear element costs no more whole (and the joint's Φ is kept).
                _ => *out = e.eval(d, dd, sc, a1),
            }
            phi[0] = out.f[0];
            phi[1] = out.f[1];
        }
    }

    /// The element with the largest residual, or, if every residual is zero, the largest
    /// last increment.
    fn worst_element(&self) -> (String, f64) {
        let pick = |v: &[f64]| {
            let mut worst = (String::from("(none)"), 0.0);
            for (e, r) in self.elements.iter().zip(v.chunks_exact(2)) {
                let r = r[0].abs().max(r[1].abs());
                if r > worst.1 {
                    worst = (e.name.clone(), r);
                }
            }
            worst
        };
        let w = pick(&self.rho);
        if w.1 > 0.0 { w } else { pick(&self.delta) }
    }

    fn check_finite(&self) -> Result<(), SolverError> {
        let q = self.q.as_slice();
        // The common case in one pass: NaN fails `<=` too.
        if q.iter().all(|x| x.abs() <= DIVERGENCE_LIMIT) {
            return Ok(());
        }
        for (i, &x) in q.iter().enumerate() {
            let rotation = self.dof_labels.is_rotation(i);
            let (limit, unit) = if rotation {
                (ROTATION_LIMIT, "rad")
            } else {
                (DIVERGENCE_LIMIT, "m")
            };
            if !x.is_finite() || x.abs() > limit {
                let what = if x.is_finite() {
                    format!(
                        "{} {x:.3e} beyond {limit} {unit}",
                        if rotation { "rotation" } else { "displacement" }
                    )
                } else {
                    format!("displacement {x}")
                };
                return Err(SolverError::Diverged {
                    time: self.t,
                    step: self.step,
                    what,
                    location: self.dof_label(i),
                });
            }
        }
        Ok(())
    }

    /// Label of a global DOF, e.g. `HP:3 x`.
    fn dof_label(&self, dof: usize) -> String {
        self.dof_labels
            .labels
            .get(dof)
            .cloned()
            .unwrap_or_else(|| format!("DOF {dof}"))
    }

    /// Time, s.
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// The reference speed at which `K̂` was last factored, rad/s (a run-up refactors it each
    /// time the speed has moved by 2%).
    pub fn factored_speed(&self) -> f64 {
        self.omega_factored
    }

    /// Time step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The speed profile.
    pub fn profile(&self) -> &SpeedProfile {
        &self.profile
    }

    /// Displacements, m and rad.
    pub fn q(&self) -> &DVector<f64> {
        &self.q
    }

    /// Velocities, m/s and rad/s.
    pub fn v(&self) -> &DVector<f64> {
        &self.v
    }

    /// Accelerations, m/s² and rad/s².
    pub fn a(&self) -> &DVector<f64> {
        &self.a
    }

    /// The nonlinear elements.
    pub fn elements(&self) -> &[NlElement] {
        &self.elements
    }

    /// Their last evaluation (forces on the relative coordinate; the force on the inner race
    /// is minus this), in the order of [`Integrator::elements`]. A Hertz bearing's tangent `k`
    /// is that of Newton's last Jacobian (the accepted iterate's forces are evaluated alone).
    pub fn element_states(&self) -> &[NlEval] {
        &self.evals
    }

    /// Newton iterations of the last step.
    pub fn last_iterations(&self) -> usize {
        self.iterations
    }

    /// Number of DOF the nonlinear elements touch.
    pub fn n_condensed(&self) -> usize {
        let mut dofs: Vec<usize> = self
            .elements
            .iter()
            .flat_map(|e| e.a.into_iter().chain(e.b.into_iter().flatten()))
            .collect();
        dofs.sort_unstable();
        dofs.dedup();
        dofs.len()
    }

    /// Continues a run under a changed `model` (same mesh) and `profile`: the new integrator
    /// starts at time `t` (s) from displacements `q` (m, rad) and velocities `v`. A change of
    /// speed alone needs no new model: [`Integrator::set_profile`] refactors in place.
    pub fn resume(
        model: &Model,
        profile: SpeedProfile,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
    ) -> Result<Self, SolverError> {
        let mut me = Self::new(model, profile)?;
        if q.len() != me.n || v.len() != me.n {
            return Err(SolverError::StateSize {
                state: q.len().max(v.len()),
                model: me.n,
            });
        }
        me.t = t;
        me.step = (t / me.dt).round() as u64;
        me.q.copy_from(q);
        me.v.copy_from(v);
        me.set_profile(profile).map(|()| me)
    }

    /// Goes on from the current time and state under a new speed `profile` (a live speed
    /// change): `K̂` is refactored at the new speed from the matrices assembled once in
    /// [`Integrator::new`] (no reassembly), and the acceleration follows from the equations of
    /// motion. The profile should be continuous with the old one at the current time.
    pub fn set_profile(&mut self, profile: SpeedProfile) -> Result<(), SolverError> {
        self.profile = profile;
        let omega = profile.omega(self.t);
        if (omega - self.omega_factored).abs() > 1e-12 || self.omega_factored.is_nan() {
            self.factor(omega)?;
        }
        self.update_acceleration()
    }

    /// Starts a new run at t = 0 under `profile` on the same model, from `state` (q in m and
    /// rad, q̇ in m/s and rad/s) or from rest: what [`Integrator::new`] followed by
    /// [`Integrator::set_state`] would give, to the last bit, without reassembling the model.
    /// The sweep steps its speed this way.
    pub fn restart(
        &mut self,
        profile: SpeedProfile,
        state: Option<(&DVector<f64>, &DVector<f64>)>,
    ) -> Result<(), SolverError> {
        self.profile = profile;
        self.t = 0.0;
        self.step = 0;
        self.iterations = 0;
        self.history_len = 0;
        self.factor(profile.omega(0.0))?;
        match state {
            Some((q, v)) => self.set_state(q, v),
            None => {
                self.q.fill(0.0);
                self.v.fill(0.0);
                self.phi.fill(0.0);
                self.evals.fill(NlEval::default());
                self.initial_acceleration()
            }
        }
    }

    /// Sets the state (m, m/s) at the current time, e.g. to start from a previous run's end;
    /// the acceleration is recomputed from the equations of motion.
    pub fn set_state(&mut self, q: &DVector<f64>, v: &DVector<f64>) -> Result<(), SolverError> {
        if q.len() != self.n || v.len() != self.n {
            return Err(SolverError::StateSize {
                state: q.len().max(v.len()),
                model: self.n,
            });
        }
        self.q.copy_from(q);
        self.v.copy_from(v);
        self.update_acceleration()
    }

    /// Recomputes the acceleration from the equations of motion at the current time and
    /// state (and the elements' forces and cage angles with it); forgets the Newton history.
    fn update_acceleration(&mut self) -> Result<(), SolverError> {
        self.turning.reset(&self.profile, self.dt);
        if !self.tables.is_empty() {
            self.update_tables(self.profile.omega(self.t));
        }
        self.set_cages(self.profile.theta(self.t));
        Self::relative_into(&self.rel_dofs, &self.q, &mut self.d);
        Self::relative_into(&self.rel_dofs, &self.v, &mut self.vrel);
        // With a1 = 0 the element rate is the velocity itself.
        self.evaluate(0.0, true);
        self.acceleration_from_forces()?;
        self.history_len = 0;
        Ok(())
    }

    /// The acceleration from the equations of motion at the current time, state and element
    /// forces `phi`.
    fn acceleration_from_forces(&mut self) -> Result<(), SolverError> {
        let mut f = DVector::zeros(self.n);
        add_forcing(
            &self.profile,
            &self.unbalance,
            &self.gravity,
            self.t,
            &mut f,
        );
        spmv_add(&self.k, &self.q, &mut f, -1.0);
        let c_now = &self.c_struct + &(&self.g_ref * self.profile.omega(self.t));
        spmv_add(&c_now, &self.v, &mut f, -1.0);
        for (k, e) in self.elements.iter().enumerate() {
            for r in 0..2 {
                f[e.a[r]] -= self.phi[2 * k + r];
                if let Some(b) = e.b {
                    f[b[r]] += self.phi[2 * k + r];
                }
            }
        }
        self.a = self.mass_solve(&f)?;
        Ok(())
    }

    /// A run at the current constant speed that keeps the displacements `watch` current at
    /// each step (see [`Watching`]); the whole state is current again when it is dropped.
    pub fn watching(&mut self, watch: &[WatchDof]) -> Result<Watching<'_>, SolverError> {
        for &(p, m) in watch {
            for d in std::iter::once(p).chain(m) {
                if d >= self.n {
                    return Err(SolverError::Watch {
                        dof: d,
                        model: self.n,
                    });
                }
            }
        }
        let modal = self.start_modal(watch);
        let mut run = Watching {
            integ: self,
            watch: watch.to_vec(),
            modal,
            values: vec![0.0; watch.len()],
        };
        run.read_physical();
        Ok(run)
    }

    /// Builds (or reuses) the modal form at the current speed and starts it from the state;
    /// false where it does not apply (a varying speed, an anisotropic block, eigenvectors
    /// unfit), and the steps are then [`Integrator::step`]'s.
    fn start_modal(&mut self, watch: &[WatchDof]) -> bool {
        let Some(omega) = self.profile.constant_omega() else {
            return false;
        };
        let complex = self
            .blocks
            .iter()
            .all(|b| matches!(b.prop, Propagator::Complex { .. }));
        if !complex || omega != self.omega_factored || omega == self.modal_unfit_at {
            return false;
        }
        let reuse = self
            .modal
            .as_ref()
            .is_some_and(|m| m.omega == omega && m.watch == watch);
        if !reuse {
            let blocks: Vec<BlockMatrices<'_>> = self
                .blocks
                .iter()
                .map(|b| BlockMatrices {
                    off: b.offset,
                    len: b.len,
                    inv: &b.inv,
                })
                .collect();
            let src = Sources {
                m: &self.dense.m,
                k: &self.dense.k,
                c_eff: &self.dense.c_eff,
                gravity: &self.gravity,
                unbalance: &self.unbalance,
                elements: &self.elements,
                c: self.c,
            };
            let built = Modal::build(omega, &blocks, &src, watch, self.modal.as_deref());
            match built {
                Some(m) => self.modal = Some(Box::new(m)),
                None => {
                    self.modal = None;
                    self.modal_unfit_at = omega;
                    return false;
                }
            }
        }
        let theta = self.profile.theta(self.t);
        let Some(modal) = self.modal.as_mut() else {
            return false;
        };
        modal.set_angles(|r| (r * theta).sin_cos());
        modal.start(&self.q, &self.v, self.phi.as_slice());
        let [rd, rv, ra] = &mut self.rel;
        Self::relative_into(&self.rel_dofs, &self.q, rd);
        Self::relative_into(&self.rel_dofs, &self.v, rv);
        Self::relative_into(&self.rel_dofs, &self.a, ra);
        true
    }

    /// One step on the modal form (see [`Watching`]).
    fn step_modal(&mut self) -> Result<(), SolverError> {
        let Some(mut modal) = self.modal.take() else {
            return self.step();
        };
        let result = self.step_modal_with(&mut modal);
        self.modal = Some(modal);
        result
    }

    fn step_modal_with(&mut self, modal: &mut Modal) -> Result<(), SolverError> {
        let t1 = self.t + self.dt;
        if !self.tables.is_empty() {
            self.update_tables(self.profile.omega(t1));
        }
        let theta1 = self.profile.theta(t1);
        self.turning.advance(theta1);
        self.set_cages(theta1);
        let turning = &self.turning;
        modal.set_angles(|r| turning.sin_cos(r, theta1));
        modal.predict(&mut self.dlin);
        // The rates' known part `−P z2` from the elements' own Newmark state (P is linear).
        let [a0, a1, a2, a3, a4, a5, a6, a7] = self.c;
        let nr = self.d.len();
        let [rd, rv, ra] = &self.rel;
        let (x, rd, rv, ra) = (&mut self.vrel[..nr], &rd[..nr], &rv[..nr], &ra[..nr]);
        for i in 0..nr {
            x[i] = -(a1 * rd[i] + a4 * rv[i] + a5 * ra[i]);
        }
        if self.d.is_empty() {
            self.iterations = 0;
        } else {
            self.newton(t1)?;
        }
        // `P q_{n+1} = d_lin − T φ = d − ρ`, and Newmark's update of its rate and acceleration.
        let [rd, rv, ra] = &mut self.rel;
        let (d, r) = (&self.d[..nr], &self.rho[..nr]);
        let (pd, pv, pa) = (&mut rd[..nr], &mut rv[..nr], &mut ra[..nr]);
        for i in 0..nr {
            let dq = d[i] - r[i];
            let acc = a0 * (dq - pd[i]) - a2 * pv[i] - a3 * pa[i];
            pv[i] += a6 * pa[i] + a7 * acc;
            pa[i] = acc;
            pd[i] = dq;
        }
        modal.advance(self.phi.as_slice());
        self.t = t1;
        self.step += 1;
        let small = |x: &[f64]| x.iter().all(|x| x.abs() <= DIVERGENCE_LIMIT);
        if !small(&self.d)
            || !small(modal.values())
            || self.step.is_multiple_of(MODAL_CHECK_EVERY) && !modal.bounded(DIVERGENCE_LIMIT)
        {
            modal.read_out(&mut self.q, None, a1);
            self.check_finite()?;
        }
        Ok(())
    }

    /// Writes the whole state (displacements, velocities, accelerations) after a run on the
    /// modal form.
    fn materialize(&mut self) {
        let Some(mut modal) = self.modal.take() else {
            return;
        };
        if modal.stepped {
            let a1 = self.c[1];
            modal.read_out(&mut self.q, Some(&mut self.v), a1);
            if self.acceleration_from_forces().is_err() {
                // Only the mass matrix's factor can fail, and it was computed when the
                // integrator was built: keep Newmark's last acceleration.
            }
        }
        self.modal = Some(modal);
    }

    /// The undamped energy `½ q̇ᵀMq̇ + ½ qᵀKq` (J), without the nonlinear elements' energy.
    pub fn linear_energy(&self) -> f64 {
        let mut mv = DVector::zeros(self.n);
        spmv_add(&self.m, &self.v, &mut mv, 1.0);
        let mut kq = DVector::zeros(self.n);
        spmv_add(&self.k, &self.q, &mut kq, 1.0);
        0.5 * self.v.dot(&mv) + 0.5 * self.q.dot(&kq)
    }
}

/// The largest `|a_i|` (0 for none; NaNs are passed over, as `f64::max` does, but in one
/// `max` instruction per entry).
fn amax(a: &[f64]) -> f64 {
    a.iter()
        .fold(0.0, |m, x| if x.abs() > m { x.abs() } else { m })
}

#[cfg(test)]
mod tests {
    use super::{Integrator, Propagator, SpeedProfile};
    use crate::model::presets;

    /// A failure of the code under test is the test's error.
    type TestResult = Result<(), Box<dyn std::error::Error>>;

    fn kinds(integ: &Integrator) -> Vec<&'static str> {
        integ
            .blocks
            .iter()
            .map(|b| match b.prop {
                Propagator::Dense(_) => "dense",
                Propagator::Complex { .. } => "complex",
            })
            .collect()
    }

    #[test]
    fn the_elements_forces_by_block_are_the_dense_product_to_the_bit() -> TestResult {
        // paper-study: each rotor's own elements move only its block, the intershaft bearing
        // both; friswell-pedestals: three blocks (a rotor, two pedestals).
        for (preset, want) in [
            ("paper-study", [6, 6, 0]),
            ("friswell-pedestals", [4, 2, 2]),
        ] {
            let profile = SpeedProfile::Constant { rpm: 3000.0 };
            let mut integ = Integrator::new(&presets::load(preset, &[])?, profile)?;
            let (n, nr) = (integ.n, integ.phi.len());
            let cols: Vec<usize> = integ.blocks.iter().map(|b| b.forces.cols.len()).collect();
            assert_eq!(cols, want[..integ.blocks.len()], "{preset}");
            let phi: Vec<f64> = (0..nr)
                .map(|j| (j as f64 * 1.7 + 0.3).sin() * 1e3)
                .collect();
            let q0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.9).cos() * 1e-5).collect();
            let mut dense = q0.clone();
            super::gemv_colmajor(integ.dense.w.as_slice(), n, &phi, &mut dense, -1.0, true);
            let mut by_block = q0.clone();
            for b in &mut integ.blocks {
                b.subtract_forces(&phi, &mut by_block);
            }
            let same = dense
                .iter()
                .zip(&by_block)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same,
                "{preset}: W φ by block differs from the dense product"
            );
            // And every skipped column is zero on its block's rows.
            for b in &integ.blocks {
                for j in (0..nr).filter(|j| !b.forces.cols.contains(j)) {
                    let col = &integ.dense.w.as_slice()[j * n + b.offset..][..b.len];
                    assert!(col.iter().all(|&x| x == 0.0), "{preset}: column {j}");
                }
            }
        }
        Ok(())
    }

    #[test]
    fn isotropic_blocks_propagate_as_complex_matrices_and_others_stay_real() -> TestResult {
        let profile = SpeedProfile::Constant { rpm: 3000.0 };
        let paper = Integrator::new(&presets::load("paper-study", &[])?, profile);
        assert_eq!(kinds(&paper?), ["complex", "complex"]);
        // Pedestals stiffer in one direction than the other: their blocks are not isotropic.
        let ped = Integrator::new(&presets::load("friswell-pedestals", &[])?, profile);
        assert_eq!(kinds(&ped?), ["complex", "dense", "dense"]);
        Ok(())
    }

    /// Runs `model` at `rpm` for `steps` steps once with [`Integrator::step`] and once in a
    /// [`super::Watching`] run watching `watch`, and returns the largest differences of the
    /// watched values and then of the whole final state, each relative to the largest
    /// displacement, and whether the watched run was modal.
    fn modal_against_plain(
        model: &crate::model::Model,
        rpm: f64,
        steps: usize,
        watch: &[super::WatchDof],
    ) -> Result<(f64, f64, f64, bool), Box<dyn std::error::Error>> {
        let profile = SpeedProfile::Constant { rpm };
        let mut plain = Integrator::new(model, profile)?;
        let mut fast = Integrator::new(model, profile)?;
        let (mut peak, mut diff) = (0.0f64, 0.0f64);
        let modal;
        {
            let mut run = fast.watching(watch)?;
            modal = run.is_modal();
            for _ in 0..steps {
                plain.step()?;
                run.step()?;
                let q = plain.q();
                peak = peak.max(q.amax());
                for (x, &(p, m)) in run.values().iter().zip(watch) {
                    let want = q[p] - m.map(|m| q[m]).unwrap_or(0.0);
                    diff = diff.max((x - want).abs());
                }
            }
        }
        let dq = (fast.q() - plain.q()).amax() / peak;
        let dv = (fast.v() - plain.v()).amax() / plain.v().amax();
        assert_eq!(fast.time(), plain.time());
        Ok((diff / peak, dq, dv, modal))
    }

    #[test]
    fn a_watched_run_on_the_modal_form_follows_the_plain_steps_to_round_off() -> TestResult {
        // paper-study at 3000 and 1530 rpm: all bearings and the joint in the Newton set. The
        // watched values are an LP and an HP displacement and the joint's two relative
        // rotations; a wrong sign, a swapped pair or a missing input shows at the size of the
        // response itself.
        let model = presets::load("paper-study", &[])?;
        let (ja, jb) = model
            .first_joint()
            .map(|(ri, n, _)| (model.node(ri, n).dof(), model.node(ri, n + 1).dof()))
            .ok_or("paper-study has a joint")?;
        let lp = model.node(0, 3).dof();
        let watch = [
            (lp, None),
            (ja + 2, Some(jb + 2)),
            (ja + 3, Some(jb + 3)),
            (jb + 1, None),
        ];
        // The intershaft bearing damped (the elements' rates then enter their forces).
        let damped = presets::load(
            "paper-study",
            &[
                "bearing.bearing 4.cxx=2000".into(),
                "bearing.bearing 4.cyy=2000".into(),
            ],
        )?;
        for (model, rpm) in [(&model, 3000.0), (&model, 1530.0), (&damped, 3000.0)] {
            let (dw, dq, dv, modal) = modal_against_plain(model, rpm, 1600, &watch)?;
            assert!(modal, "paper-study runs on the modal form");
            assert!(
                dw <= 1e-9 && dq <= 1e-9 && dv <= 1e-9,
                "{dw:e} {dq:e} {dv:e}"
            );
        }
        Ok(())
    }

    #[test]
    fn a_speed_after_a_nearby_one_refines_its_eigenvectors_and_steps_as_if_decomposed_afresh()
    -> TestResult {
        // paper-study 0.05 s at 3000 rpm, then on at 3010 rpm (a sweep's next speed): once
        // after a watched run, whose modal form at 3000 rpm gives the new one its starting
        // eigenvectors, and once after plain steps, so that the new form is decomposed afresh.
        let model = presets::load("paper-study", &[])?;
        let watch = [
            (model.node(0, 3).dof(), None),
            (model.node(1, 2).dof(), None),
        ];
        let first = SpeedProfile::Constant { rpm: 3000.0 };
        let mut warm = Integrator::new(&model, first)?;
        let mut cold = Integrator::new(&model, first)?;
        {
            let mut run = warm.watching(&watch)?;
            for _ in 0..800 {
                run.step()?;
            }
        }
        for _ in 0..800 {
            cold.step()?;
        }
        let next = SpeedProfile::ConstantFrom {
            rpm: 3010.0,
            theta0: warm.profile().theta(warm.time()),
        };
        for integ in [&mut warm, &mut cold] {
            let (q, v) = (integ.q().clone(), integ.v().clone());
            integ.restart(next, Some((&q, &v)))?;
        }
        let mut a = warm.watching(&watch)?;
        let mut b = cold.watching(&watch)?;
        let refined =
            |run: &super::Watching<'_>| run.integ.modal.as_ref().map(|m| m.refined_blocks);
        assert_eq!(refined(&a), Some(2), "both blocks refined from 3000 rpm");
        assert_eq!(refined(&b), Some(0), "both blocks decomposed afresh");
        let (mut peak, mut diff) = (0.0f64, 0.0f64);
        for _ in 0..1600 {
            a.step()?;
            b.step()?;
            for (x, y) in a.values().iter().zip(b.values()) {
                peak = peak.max(y.abs());
                diff = diff.max((x - y).abs());
            }
        }
        assert!(peak > 1e-6, "the rotor moved: {peak:e} m");
        assert!(
            diff <= 1e-9 * peak,
            "{:e} of the largest value",
            diff / peak
        );
        eprintln!(
            "refined against afresh: {:.2e} of the largest value",
            diff / peak
        );
        Ok(())
    }

    #[test]
    fn the_modal_forms_bound_holds_every_displacement_and_spares_the_read_out() -> TestResult {
        // paper-study from rest at 3000 rpm (the start transient, then steady whirl), watched
        // as a sweep watches it: at every step the bound is at least every displacement, and
        // small enough that the periodic divergence check needs no read-out of them.
        let model = presets::load("paper-study", &[])?;
        let mut integ = Integrator::new(&model, SpeedProfile::Constant { rpm: 3000.0 })?;
        let mut run = integ.watching(&[(8, None)])?;
        assert!(run.is_modal());
        let (mut worst_ratio, mut peak) = (f64::INFINITY, 0.0f64);
        for _ in 0..3000 {
            run.step()?;
            let i = &mut *run.integ;
            let mut modal = i.modal.take().ok_or("the modal form")?;
            let bound = modal.bound();
            modal.read_out(&mut i.q, None, i.c[1]);
            i.modal = Some(modal);
            let q = i.q.amax();
            peak = peak.max(q);
            assert!(
                bound >= q,
                "the bound {bound:e} is below a displacement {q:e}"
            );
            assert!(
                bound <= super::DIVERGENCE_LIMIT,
                "{bound:e}: a read-out every check"
            );
            worst_ratio = worst_ratio.min(q / bound);
        }
        assert!(peak > 1e-6, "the rotor moved: {peak:e} m");
        // A state that is not finite is never taken as bounded.
        let i = &mut *run.integ;
        let modal = i.modal.as_mut().ok_or("the modal form")?;
        modal.poison();
        assert!(!modal.bounded(super::DIVERGENCE_LIMIT));
        eprintln!("the largest displacement over the bound: at least {worst_ratio:.3e}");
        Ok(())
    }

    #[test]
    fn the_complex_propagator_follows_the_dense_one_to_round_off() -> TestResult {
        // 0.1 s of paper-study at 3000 rpm (all bearings and the joint in contact and out),
        // once with the complex propagators and once with the real dense ones. A wrong sign or
        // a swapped pair in the complex form would show at the size of the response itself.
        let model = presets::load("paper-study", &[])?;
        let profile = SpeedProfile::Constant { rpm: 3000.0 };
        let mut cplx = Integrator::new(&model, profile)?;
        let mut dense = Integrator::new(&model, profile)?;
        dense.dense_only = true;
        dense.blocks.clear();
        let omega = dense.profile.omega(0.0);
        dense.factor(omega)?;
        assert_eq!(kinds(&cplx), ["complex", "complex"]);
        assert_eq!(kinds(&dense), ["dense", "dense"]);
        let (mut peak, mut diff) = (0.0f64, 0.0f64);
        for _ in 0..1600 {
            cplx.step()?;
            dense.step()?;
            peak = peak.max(dense.q().amax());
            diff = diff.max((cplx.q() - dense.q()).amax());
        }
        assert!(peak > 1e-6, "the rotor moved: {peak:e} m");
        assert!(diff <= 1e-9 * peak, "differ by {diff:e} m of {peak:e} m");
        Ok(())
    }
}
