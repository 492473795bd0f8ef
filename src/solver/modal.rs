//! Newmark's one-step map of each isotropic rotor block in its own eigenvectors, for runs at a
//! constant speed that need only a few displacements at each step (a sweep's speeds).
//!
//! At constant speed the linear part of a block's step is one fixed map of its state
//! `x = (q, q̇)` (complex, `x + i y` pairs, see `solver::newmark`):
//! `x_{n+1} = A x_n + B₀ F_n + B₁ F_{n+1}`, with `B₁ F = (K̂⁻¹F, a1 K̂⁻¹F)` and the acceleration
//! `a_n = M⁻¹(F_n − C q̇_n − K q_n)` that Newmark's update satisfies. With `A = V Λ V⁻¹`, the
//! state `w_n = Λ V⁻¹x_n + V⁻¹B₀F_n` advances as `w_{n+1} = Λ w_n + (Λ V⁻¹B₁ + V⁻¹B₀) F_{n+1}`
//! (diagonal, one input matrix), and `x_{n+1} = V w_n + B₁ F_{n+1}`. The forcing is a few
//! fixed vectors times scalars (each rotor's unbalance times `e^{i r θ}`, gravity times 1, each
//! nonlinear element's force), so a step costs `Λ w`, one column per input and one row per
//! output (the elements' relative coordinates and rates, the watched displacements):
//! about 2·modes·(1 + inputs + outputs) complex multiply-adds instead of the dense
//! propagator's 2·DOF². The displacements everywhere else follow only when asked for.
//!
//! The eigenvectors are checked: a block whose `V` is ill-conditioned (a near-defective map)
//! or whose decomposition does not rebuild `A` is left to the dense path.

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{Mat, c64};
use nalgebra::{DMatrix, DVector};

use super::excitation::Unbalance;
use super::kernels::{modal_advance, modal_outputs};
use super::nonlinear::NlElement;

/// Largest `‖V‖_F ‖V⁻¹‖_F` of a block's eigenvectors (in the scaled state) for which the
/// modal form is used: a bound on how much more round-off a step makes than the dense path.
/// paper-study's blocks are at 1·10⁶ – 6·10⁶ (LP) and 8·10⁶ – 1.2·10⁷ (HP) between 900 and 6000
/// rpm (every 100 rpm).
const MAX_CONDITION: f64 = 1e8;

/// Largest error of `V Λ V⁻¹ x` against `A x` for a full vector `x`, relative to `A x`'s
/// largest entry.
const MAX_RECONSTRUCTION: f64 = 1e-10;

/// Largest `|Ã_ij / (Ã_jj − Ã_ii)|` of the previous speed's eigenvectors applied to this
/// speed's map (`Ã = V₀⁻¹ A V₀`) for which they are refined instead of decomposing `A` afresh.
/// In paper-study a 10 rpm step starts at 6·10⁻³ at most and converges in 2 – 3 refinements;
/// a 510 rpm step starts at up to 0.24 and converges in 3 – 4.
const MAX_WARM_COUPLING: f64 = 0.3;

/// Refinements of a warm start, at most (each about squares the coupling).
const MAX_REFINEMENTS: usize = 8;

/// Eigenvalues of the map closer than this (their moduli are near 1) are one cluster in
/// [`refine`]: the two modes of a rigid rotor's translation and tilt, equal but for round-off
/// (10⁻¹¹ apart in paper-study, where the next closest pair is 6·10⁻⁵ apart). A cluster's
/// modes are separated by a decomposition of its own small block, so a cluster of distinct
/// eigenvalues costs a little more but is as exact.
const CLUSTER_GAP: f64 = 1e-5;

/// Coupling below which a refinement has converged (round-off).
const REFINED: f64 = 1e-14;

/// The time (s) by which the velocities are scaled in the state the eigenvectors are computed
/// in, `(q, h q̇)`.
const VELOCITY_SCALE: f64 = 1e-3;

/// A displacement kept current at every step: `q[plus] − q[minus]` (m or rad), two global DOF
/// of the same kind (both `x`, both `β`, …); `minus` may be absent.
pub type WatchDof = (usize, Option<usize>);

/// What one input column of a block stands for.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// The unbalance of the rotor with the speed ratio of this group, times `e^{i r θ}`.
    Unbalance(usize),
    /// Gravity, times 1.
    Gravity,
    /// A nonlinear element's force, times `φx + i φy`.
    Element(usize),
}

/// What one output row of a block stands for.
#[derive(Debug, Clone, Copy)]
enum Row {
    /// This block's part of an element's relative coordinate.
    D(usize),
    /// This block's part of a watched (complex) displacement.
    Entry(usize),
}

/// One block in modal form: the data of a step (split real and imaginary parts, modes padded
/// to a multiple of 8 with zeros) and what a start and a read-out need (complex matrices).
#[derive(Debug, Clone)]
struct ModalBlock {
    off: usize,
    m: usize,
    nm: usize,
    lam: Vec<f64>,
    inputs: Vec<Input>,
    b: Vec<f64>,
    g: Vec<f64>,
    rows: Vec<Row>,
    c: Vec<f64>,
    out: Vec<f64>,
    w: [Vec<f64>; 2],
    cur: usize,
    /// Eigenvalues, and the eigenvectors `V` (columns of unit length, in the scaled state).
    lam_c: Vec<c64>,
    u: Mat<c64>,
    /// Rows of `V` for the displacements and for the velocities (`m` rows each, split as
    /// the outputs), and `K̂⁻¹` of each input vector (`m × inputs`, row-major).
    uq: Vec<f64>,
    uv: Vec<f64>,
    kif: Vec<c64>,
    /// The largest `|V_ij|` of each mode `j` over the displacements `i`, and the largest
    /// `|K̂⁻¹F_ik|` of each input `k` over them: the displacements' bound of
    /// [`Modal::bounded`].
    uq_colmax: Vec<f64>,
    kif_colmax: Vec<f64>,
    /// `V⁻¹`, `V⁻¹B₀`.
    vinv: Mat<c64>,
    vinv_b0: Mat<c64>,
    /// The input vectors, one column each (`m × inputs`).
    f: Mat<c64>,
    /// Work of a read-out (`m` complex, as pairs).
    buf: Vec<f64>,
}

/// Every block of a model in modal form at one speed, with the watched displacements.
#[derive(Debug, Clone)]
pub(super) struct Modal {
    /// Reference speed it was built at, rad/s.
    pub(super) omega: f64,
    /// The watched displacements it was built for.
    pub(super) watch: Vec<WatchDof>,
    /// Complex entries (`DOF / 2` pairs) of the watched displacements, and for each watched
    /// one its entry and whether it is the imaginary (`y`, `β`) part.
    entries: Vec<(usize, Option<usize>)>,
    value_of: Vec<(usize, bool)>,
    /// Speed ratios of the unbalance groups.
    ratios: Vec<f64>,
    blocks: Vec<ModalBlock>,
    n_el: usize,
    /// `P K̂⁻¹` of each unbalance group (element-major) and of gravity; the same on the
    /// entries, and `K̂⁻¹` of each element's force on the entries.
    du: Vec<c64>,
    dg: Vec<c64>,
    ku: Vec<c64>,
    kg: Vec<c64>,
    kw: Vec<c64>,
    /// `e^{i r θ}` of each unbalance group at the step.
    eg: Vec<c64>,
    /// The entries' part from the state before the step.
    entry_prev: Vec<c64>,
    values: Vec<f64>,
    /// Whether a step was taken since [`Modal::start`].
    pub(super) stepped: bool,
    /// How many blocks took their eigenvectors from the nearby form given to
    /// [`Modal::build`] (the rest were decomposed afresh).
    pub(super) refined_blocks: usize,
}

/// The matrices of one block that a modal form is built from, real and block-local or global.
pub(super) struct BlockMatrices<'a> {
    pub off: usize,
    pub len: usize,
    /// `K̂⁻¹` of the block (`len × len`).
    pub inv: &'a DMatrix<f64>,
}

/// The global data a modal form is built from.
pub(super) struct Sources<'a> {
    pub m: &'a DMatrix<f64>,
    pub k: &'a DMatrix<f64>,
    /// `C + ω G` at the speed.
    pub c_eff: &'a DMatrix<f64>,
    pub gravity: &'a DVector<f64>,
    pub unbalance: &'a [Unbalance],
    pub elements: &'a [NlElement],
    /// Newmark's constants `a0 … a7`.
    pub c: [f64; 8],
}

/// The complex `m × m` matrix of the isotropic block of `x` at `(r0, c0)`, each entry the mean
/// of its two real representations.
fn complex_block(x: &DMatrix<f64>, r0: usize, c0: usize, m: usize) -> Mat<c64> {
    Mat::from_fn(m, m, |i, j| {
        let (r, c) = (r0 + 2 * i, c0 + 2 * j);
        c64::new(
            0.5 * (x[(r, c)] + x[(r + 1, c + 1)]),
            0.5 * (x[(r + 1, c)] - x[(r, c + 1)]),
        )
    })
}

/// Newmark's step of one block applied to columns: from displacements `q`, velocities `v`,
/// accelerations `acc` and the load `f` of the new step, the new displacements and velocities.
#[allow(clippy::too_many_arguments)]
fn newmark_map(
    c: [f64; 8],
    mm: &Mat<c64>,
    cm: &Mat<c64>,
    ki: &Mat<c64>,
    q: &Mat<c64>,
    v: &Mat<c64>,
    acc: &Mat<c64>,
    f: &Mat<c64>,
) -> (Mat<c64>, Mat<c64>) {
    let [a0, a1, a2, a3, a4, a5, a6, a7] = c;
    let (r, k) = (q.nrows(), q.ncols());
    let z1 = Mat::from_fn(r, k, |i, j| {
        q[(i, j)] * a0 + v[(i, j)] * a2 + acc[(i, j)] * a3
    });
    let z2 = Mat::from_fn(r, k, |i, j| {
        q[(i, j)] * a1 + v[(i, j)] * a4 + acc[(i, j)] * a5
    });
    let rhs = f + mm * &z1 + cm * &z2;
    let q1 = ki * &rhs;
    let acc1 = Mat::from_fn(r, k, |i, j| {
        (q1[(i, j)] - q[(i, j)]) * a0 - v[(i, j)] * a2 - acc[(i, j)] * a3
    });
    let v1 = Mat::from_fn(r, k, |i, j| {
        v[(i, j)] + acc[(i, j)] * a6 + acc1[(i, j)] * a7
    });
    (q1, v1)
}

/// Where global DOF `dof` lies in the block at `off` of `len` DOF: its complex index.
fn local(dof: usize, off: usize, len: usize) -> Option<usize> {
    (off..off + len).contains(&dof).then(|| (dof - off) / 2)
}

/// The block's part of `P` for a relative coordinate `pair = (plus, minus)` of complex
/// (`DOF / 2`) indices: `(local index, +1)` for `plus` and `(local index, −1)` for `minus`,
/// where they lie in the block at `off` of `len` DOF.
fn taps(pair: (usize, Option<usize>), off: usize, len: usize) -> Vec<(usize, f64)> {
    let mut taps = Vec::new();
    if let Some(i) = local(2 * pair.0, off, len) {
        taps.push((i, 1.0));
    }
    if let Some(i) = pair.1.and_then(|b| local(2 * b, off, len)) {
        taps.push((i, -1.0));
    }
    taps
}

/// An element's relative coordinate as a pair of complex indices (see [`taps`]).
fn element_pair(e: &NlElement) -> (usize, Option<usize>) {
    (e.a[0] / 2, e.b.map(|b| b[0] / 2))
}

/// The largest modulus of each column of `x`.
fn column_max(x: &Mat<c64>) -> Vec<f64> {
    (0..x.ncols())
        .map(|j| (0..x.nrows()).fold(0.0, |a: f64, i| a.max(x[(i, j)].norm())))
        .collect()
}

/// `Σ sign · x[(i, ·)]` over the taps, as a row.
fn tap_row(x: &Mat<c64>, taps: &[(usize, f64)], col: usize) -> c64 {
    taps.iter()
        .fold(c64::new(0.0, 0.0), |s, &(i, sgn)| s + x[(i, col)] * sgn)
}

/// The eigenvectors (unit columns) and eigenvalues of `a` from those of a nearby matrix:
/// `v0` and its inverse `v0inv`. `Ã = V₀⁻¹ a V₀` is then nearly diagonal, and each refinement
/// `X = I + F`, `F_ij = Ã_ij / (Ã_jj − Ã_ii)` (i ≠ j), `Ã ← X⁻¹ Ã X`, `V ← V X` squares its
/// off-diagonal coupling (Jacobi's method for a nearly diagonal matrix, in the form of
/// Newton's method for the eigenvectors).
///
/// Eigenvalues equal to within [`CLUSTER_GAP`] (a free rotor's rigid-body modes: two at 1 and
/// two at `1 − αh` in each block) are a cluster: only the coupling between clusters is
/// refined away, and each cluster's small block of `Ã` is decomposed at the end, as a full
/// decomposition resolves them.
///
/// `None` where `v0` is not close enough (a coupling above [`MAX_WARM_COUPLING`] between
/// clusters) or the coupling does not reach round-off in [`MAX_REFINEMENTS`]: then `a` is
/// decomposed afresh. The caller's checks of the result (its condition, and that it rebuilds
/// `a`) hold either way.
fn refine(a: &Mat<c64>, v0: &Mat<c64>, v0inv: &Mat<c64>) -> Option<(Mat<c64>, Vec<c64>)> {
    let n = a.nrows();
    let mut t = v0inv * (a * v0);
    let mut v = v0.to_owned();
    // Each index's cluster: that of the first earlier index whose eigenvalue is within the
    // gap, else its own.
    let mut cluster: Vec<usize> = Vec::with_capacity(n);
    for i in 0..n {
        let near = (0..i).find(|&j| (t[(i, i)] - t[(j, j)]).norm() <= CLUSTER_GAP);
        cluster.push(near.map_or(i, |j| cluster[j]));
    }
    let mut converged = false;
    for _ in 0..MAX_REFINEMENTS {
        let mut coupling: f64 = 0.0;
        let x = Mat::from_fn(n, n, |i, j| {
            if i == j {
                return c64::new(1.0, 0.0);
            }
            if cluster[i] == cluster[j] {
                return c64::new(0.0, 0.0);
            }
            let f = t[(i, j)] / (t[(j, j)] - t[(i, i)]);
            let size = f.norm();
            // NaN is not close either.
            coupling = if size.is_nan() {
                f64::INFINITY
            } else {
                coupling.max(size)
            };
            f
        });
        if coupling > MAX_WARM_COUPLING {
            return None;
        }
        if coupling <= REFINED {
            converged = true;
            break;
        }
        t = x.partial_piv_lu().solve(&t * &x);
        v = &v * &x;
    }
    if !converged {
        return None;
    }
    let mut lam: Vec<c64> = (0..n).map(|i| t[(i, i)]).collect();
    for c in (0..n).filter(|&c| cluster[c] == c) {
        let idx: Vec<usize> = (c..n).filter(|&i| cluster[i] == c).collect();
        let k = idx.len();
        if k < 2 {
            continue;
        }
        let sub = Mat::from_fn(k, k, |p, q| t[(idx[p], idx[q])]);
        let eig = sub.eigen().ok()?;
        let s = eig.S().column_vector();
        let y = eig.U();
        let cols = Mat::from_fn(n, k, |i, p| v[(i, idx[p])]);
        let turned = &cols * y;
        for (p, &j) in idx.iter().enumerate() {
            lam[j] = s[p];
            for i in 0..n {
                v[(i, j)] = turned[(i, p)];
            }
        }
    }
    for j in 0..n {
        let norm = (0..n).map(|i| v[(i, j)].norm_sqr()).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        for i in 0..n {
            v[(i, j)] /= norm;
        }
    }
    Some((v, lam))
}

impl Modal {
    /// The modal form of every block at reference speed `omega` (rad/s) with `watch` kept
    /// current, or `None` where a block is not isotropic or its eigenvectors are not fit
    /// (ill-conditioned, or not rebuilding Newmark's map). `near`, the form of the same model
    /// at a nearby speed (a sweep's previous one), lets each block refine that speed's
    /// eigenvectors ([`refine`]) instead of decomposing its map afresh, where they are close.
    pub(super) fn build(
        omega: f64,
        blocks: &[BlockMatrices<'_>],
        src: &Sources<'_>,
        watch: &[WatchDof],
        near: Option<&Modal>,
    ) -> Option<Self> {
        let a1 = src.c[1];
        // Watched displacements as complex entries.
        let mut entries: Vec<(usize, Option<usize>)> = Vec::new();
        let mut value_of = Vec::new();
        for &(p, m) in watch {
            if m.is_some_and(|m| m % 2 != p % 2) {
                return None;
            }
            let e = (p / 2, m.map(|m| m / 2));
            let k = entries.iter().position(|x| *x == e).unwrap_or_else(|| {
                entries.push(e);
                entries.len() - 1
            });
            value_of.push((k, p % 2 == 1));
        }
        let mut ratios: Vec<f64> = Vec::new();
        for u in src.unbalance {
            if !ratios.contains(&u.ratio) {
                ratios.push(u.ratio);
            }
        }
        let (ng, ne, nent) = (ratios.len(), src.elements.len(), entries.len());
        let mut me = Self {
            omega,
            watch: watch.to_vec(),
            entries,
            value_of,
            ratios,
            blocks: Vec::new(),
            n_el: ne,
            du: vec![c64::new(0.0, 0.0); ne * ng],
            dg: vec![c64::new(0.0, 0.0); ne],
            ku: vec![c64::new(0.0, 0.0); nent * ng],
            kg: vec![c64::new(0.0, 0.0); nent],
            kw: vec![c64::new(0.0, 0.0); nent * ne],
            eg: vec![c64::new(1.0, 0.0); ng],
            entry_prev: vec![c64::new(0.0, 0.0); nent],
            values: vec![0.0; watch.len()],
            stepped: false,
            refined_blocks: 0,
        };
        for (i, bm) in blocks.iter().enumerate() {
            let prev = near.and_then(|n| n.blocks.get(i));
            let b = me.build_block(omega, bm, src, a1, prev)?;
            me.blocks.push(b);
        }
        Some(me)
    }

    fn build_block(
        &mut self,
        omega: f64,
        bm: &BlockMatrices<'_>,
        src: &Sources<'_>,
        a1: f64,
        prev: Option<&ModalBlock>,
    ) -> Option<ModalBlock> {
        let (off, len) = (bm.off, bm.len);
        if !len.is_multiple_of(2) || !off.is_multiple_of(2) {
            return None;
        }
        let m = len / 2;
        let zero = c64::new(0.0, 0.0);
        let mm = complex_block(src.m, off, off, m);
        let km = complex_block(src.k, off, off, m);
        let cm = complex_block(src.c_eff, off, off, m);
        let ki = complex_block(bm.inv, 0, 0, m);
        let mi = mm.partial_piv_lu().inverse();
        let eye = Mat::<c64>::identity(m, m);
        let zm = Mat::<c64>::zeros(m, m);
        // A: the columns of a unit displacement and of a unit velocity, at equilibrium.
        let (aq_q, aq_v) = newmark_map(src.c, &mm, &cm, &ki, &eye, &zm, &-(&mi * &km), &zm);
        let (av_q, av_v) = newmark_map(src.c, &mm, &cm, &ki, &zm, &eye, &-(&mi * &cm), &zm);
        let a = Mat::from_fn(2 * m, 2 * m, |i, j| match (i < m, j < m) {
            (true, true) => aq_q[(i, j)],
            (false, true) => aq_v[(i - m, j)],
            (true, false) => av_q[(i, j - m)],
            (false, false) => av_v[(i - m, j - m)],
        });
        let (b0_q, b0_v) = newmark_map(src.c, &mm, &cm, &ki, &zm, &zm, &mi, &zm);
        let b0 = Mat::from_fn(2 * m, m, |i, j| {
            if i < m {
                b0_q[(i, j)]
            } else {
                b0_v[(i - m, j)]
            }
        });
        let b1 = Mat::from_fn(2 * m, m, |i, j| {
            if i < m {
                ki[(i, j)]
            } else {
                ki[(i - m, j)] * a1
            }
        });
        // In the state (q, h q̇) the two eigenvectors of one shape, (φ, s₁φ) and (φ, s₂φ),
        // are far from parallel for |h s| near 1: h is the inverse of a middle frequency.
        let h = VELOCITY_SCALE;
        let scale = |i: usize| if i < m { 1.0 } else { h };
        let a = Mat::from_fn(2 * m, 2 * m, |i, j| a[(i, j)] * scale(i) / scale(j));
        let b0 = Mat::from_fn(2 * m, m, |i, j| b0[(i, j)] * scale(i));
        let b1 = Mat::from_fn(2 * m, m, |i, j| b1[(i, j)] * scale(i));
        let warm = prev.filter(|p| p.u.nrows() == 2 * m && p.off == off);
        let (u, lam_c) = match warm.and_then(|p| refine(&a, &p.u, &p.vinv)) {
            Some(x) => {
                self.refined_blocks += 1;
                x
            }
            None => {
                let eig = a.eigen().ok()?;
                let s = eig.S().column_vector();
                (eig.U().to_owned(), (0..2 * m).map(|i| s[i]).collect())
            }
        };
        let vinv = u.partial_piv_lu().inverse();
        let cond = u.as_ref().norm_l2() * vinv.as_ref().norm_l2();
        // `V Λ V⁻¹ x` against `A x` for one full vector (O(n²), not the O(n³) of rebuilding A).
        let x = Mat::from_fn(2 * m, 1, |i, _| c64::new(1.0, (i as f64 + 1.0).sqrt()));
        let y = &vinv * &x;
        let ly = Mat::from_fn(2 * m, 1, |i, _| lam_c[i] * y[(i, 0)]);
        let rebuilt = &u * &ly - &a * &x;
        let ax = &a * &x;
        if !cond.is_finite()
            || cond > MAX_CONDITION
            || rebuilt.as_ref().norm_max() > MAX_RECONSTRUCTION * ax.as_ref().norm_max()
        {
            return None;
        }
        let vinv_b0 = &vinv * &b0;
        let vinv_b1 = &vinv * &b1;
        let bt = Mat::from_fn(2 * m, m, |i, j| {
            lam_c[i] * vinv_b1[(i, j)] + vinv_b0[(i, j)]
        });

        // Inputs: the unbalance groups with a disk in this block, gravity, the elements.
        let mut inputs = Vec::new();
        let mut fcols: Vec<Vec<c64>> = Vec::new();
        for (gi, &r) in self.ratios.iter().enumerate() {
            let mut f = vec![zero; m];
            let w = r * omega;
            let mut any = false;
            for u in src.unbalance.iter().filter(|u| u.ratio == r) {
                if let Some(i) = local(u.dof, off, len) {
                    f[i] += c64::new(u.cos_phase, u.sin_phase) * (u.me * w * w);
                    any = true;
                }
            }
            if any {
                inputs.push(Input::Unbalance(gi));
                fcols.push(f);
            }
        }
        let grav: Vec<c64> = (0..m)
            .map(|i| c64::new(src.gravity[off + 2 * i], src.gravity[off + 2 * i + 1]))
            .collect();
        if grav.iter().any(|g| g.norm() > 0.0) {
            inputs.push(Input::Gravity);
            fcols.push(grav);
        }
        for (ei, e) in src.elements.iter().enumerate() {
            let taps = taps(element_pair(e), off, len);
            if !taps.is_empty() {
                // The element's force φ acts as −Pᵀφ.
                let mut f = vec![zero; m];
                for &(i, sgn) in &taps {
                    f[i] -= c64::new(sgn, 0.0);
                }
                inputs.push(Input::Element(ei));
                fcols.push(f);
            }
        }
        let nin = inputs.len();
        let fmat = Mat::from_fn(m, nin, |i, k| fcols[k][i]);
        let bin = &bt * &fmat;
        let kif = &ki * &fmat;
        // The forcing's direct part `K̂⁻¹F` on the elements and the entries.
        for (k, inp) in inputs.iter().enumerate() {
            for (ei, e) in src.elements.iter().enumerate() {
                let x = tap_row(&kif, &taps(element_pair(e), off, len), k);
                match *inp {
                    Input::Unbalance(gi) => self.du[ei * self.ratios.len() + gi] += x,
                    Input::Gravity => self.dg[ei] += x,
                    Input::Element(_) => {}
                }
            }
            for (en, &entry) in self.entries.iter().enumerate() {
                let x = tap_row(&kif, &taps(entry, off, len), k);
                match *inp {
                    Input::Unbalance(gi) => self.ku[en * self.ratios.len() + gi] += x,
                    Input::Gravity => self.kg[en] += x,
                    Input::Element(ej) => self.kw[en * self.n_el + ej] += x,
                }
            }
        }
        // Outputs: the elements' coordinates and rates, the entries, from this block.
        let uq = Mat::from_fn(m, 2 * m, |i, j| u[(i, j)]);
        let uv = Mat::from_fn(m, 2 * m, |i, j| u[(m + i, j)] / h);
        let mut rows = Vec::new();
        let mut crow: Vec<Vec<c64>> = Vec::new();
        for (ei, e) in src.elements.iter().enumerate() {
            let taps = taps(element_pair(e), off, len);
            if taps.is_empty() {
                continue;
            }
            rows.push(Row::D(ei));
            crow.push((0..2 * m).map(|j| tap_row(&uq, &taps, j)).collect());
        }
        for (en, &entry) in self.entries.iter().enumerate() {
            let taps = taps(entry, off, len);
            if taps.is_empty() {
                continue;
            }
            rows.push(Row::Entry(en));
            crow.push((0..2 * m).map(|j| tap_row(&uq, &taps, j)).collect());
        }
        // Split storage, modes padded to a multiple of 4.
        let nm = (2 * m).div_ceil(8) * 8;
        let split = |v: &[c64]| {
            let mut out = vec![0.0; 2 * nm];
            for (j, x) in v.iter().enumerate() {
                out[j] = x.re;
                out[nm + j] = x.im;
            }
            out
        };
        let split_rows = |x: &Mat<c64>| {
            let mut out = Vec::with_capacity(2 * nm * x.nrows());
            for i in 0..x.nrows() {
                let row: Vec<c64> = (0..x.ncols()).map(|j| x[(i, j)]).collect();
                out.extend(split(&row));
            }
            out
        };
        let lam = split(&lam_c);
        let mut b = Vec::with_capacity(2 * nm * nin);
        for k in 0..nin {
            let col: Vec<c64> = (0..2 * m).map(|j| bin[(j, k)]).collect();
            b.extend(split(&col));
        }
        let mut c = Vec::with_capacity(2 * nm * rows.len());
        for r in &crow {
            c.extend(split(r));
        }
        Some(ModalBlock {
            off,
            m,
            nm,
            lam,
            g: vec![0.0; 2 * nin],
            inputs,
            b,
            out: vec![0.0; 2 * rows.len()],
            rows,
            c,
            w: [vec![0.0; 2 * nm], vec![0.0; 2 * nm]],
            cur: 0,
            lam_c,
            u,
            uq_colmax: column_max(&uq),
            kif_colmax: column_max(&kif),
            uq: split_rows(&uq),
            uv: split_rows(&uv),
            kif: (0..m)
                .flat_map(|i| (0..nin).map(move |k| (i, k)))
                .map(|(i, k)| kif[(i, k)])
                .collect(),
            vinv,
            vinv_b0,
            f: fmat,
            buf: vec![0.0; 2 * m],
        })
    }

    /// Sets `eg` to each unbalance group's `e^{i r θ}` from `sin_cos(ratio) = (sin, cos)`.
    pub(super) fn set_angles(&mut self, sin_cos: impl Fn(f64) -> (f64, f64)) {
        for (e, &r) in self.eg.iter_mut().zip(&self.ratios) {
            let (s, c) = sin_cos(r);
            *e = c64::new(c, s);
        }
    }

    /// The inputs' coefficients of each block from `eg` and the element forces `phi`.
    fn set_inputs(&mut self, phi: &[f64]) {
        for b in &mut self.blocks {
            for (g, inp) in b.g.chunks_exact_mut(2).zip(&b.inputs) {
                let x = match *inp {
                    Input::Unbalance(gi) => self.eg[gi],
                    Input::Gravity => c64::new(1.0, 0.0),
                    Input::Element(e) => c64::new(phi[2 * e], phi[2 * e + 1]),
                };
                g[0] = x.re;
                g[1] = x.im;
            }
        }
    }

    /// Starts from the physical state: displacements `q`, velocities `v` (global, real) and
    /// element forces `phi` at the current time, whose unbalance angles `eg` holds
    /// ([`Modal::set_angles`]).
    pub(super) fn start(&mut self, q: &DVector<f64>, v: &DVector<f64>, phi: &[f64]) {
        self.set_inputs(phi);
        for b in &mut self.blocks {
            let m = b.m;
            let x = Mat::from_fn(2 * m, 1, |i, _| {
                let (src, i, s) = if i < m {
                    (q, i, 1.0)
                } else {
                    (v, i - m, VELOCITY_SCALE)
                };
                c64::new(src[b.off + 2 * i], src[b.off + 2 * i + 1]) * s
            });
            let gk = Mat::from_fn(b.inputs.len(), 1, |k, _| {
                c64::new(b.g[2 * k], b.g[2 * k + 1])
            });
            let fvec = &b.f * &gk;
            let y = &b.vinv * &x;
            let p = &b.vinv_b0 * &fvec;
            let w = &mut b.w[0];
            w.fill(0.0);
            for j in 0..2 * m {
                let wj = b.lam_c[j] * y[(j, 0)] + p[(j, 0)];
                w[j] = wj.re;
                w[b.nm + j] = wj.im;
            }
            b.cur = 0;
            modal_outputs(&b.c, &b.w[0], &mut b.out);
        }
        self.stepped = false;
    }

    /// The linear prediction of the next step (whose unbalance angles `eg` holds): the
    /// elements' relative coordinates `dlin`, `(x, y)` per element.
    pub(super) fn predict(&mut self, dlin: &mut [f64]) {
        let ng = self.ratios.len();
        for (e, d) in dlin.chunks_exact_mut(2).enumerate() {
            let mut x = self.dg[e];
            for g in 0..ng {
                x += self.du[e * ng + g] * self.eg[g];
            }
            d[0] = x.re;
            d[1] = x.im;
        }
        self.entry_prev.fill(c64::new(0.0, 0.0));
        for b in &self.blocks {
            for (o, row) in b.out.chunks_exact(2).zip(&b.rows) {
                match *row {
                    Row::D(e) => {
                        dlin[2 * e] += o[0];
                        dlin[2 * e + 1] += o[1];
                    }
                    Row::Entry(k) => self.entry_prev[k] += c64::new(o[0], o[1]),
                }
            }
        }
    }

    /// Completes the step with the converged element forces `phi`: advances every block's
    /// state, its outputs for the next step, and the watched displacements of this one.
    pub(super) fn advance(&mut self, phi: &[f64]) {
        self.set_inputs(phi);
        for b in &mut self.blocks {
            let (old, new) = if b.cur == 0 {
                let (x, y) = b.w.split_at_mut(1);
                (&x[0], &mut y[0])
            } else {
                let (x, y) = b.w.split_at_mut(1);
                (&y[0], &mut x[0])
            };
            modal_advance(&b.lam, &b.b, &b.g, old, new);
            modal_outputs(&b.c, new, &mut b.out);
            b.cur = 1 - b.cur;
        }
        let (ng, ne) = (self.ratios.len(), self.n_el);
        for k in 0..self.entry_prev.len() {
            let mut x = self.entry_prev[k] + self.kg[k];
            for g in 0..ng {
                x += self.ku[k * ng + g] * self.eg[g];
            }
            for e in 0..ne {
                x += self.kw[k * ne + e] * c64::new(phi[2 * e], phi[2 * e + 1]);
            }
            self.entry_prev[k] = x;
        }
        for (v, &(k, imag)) in self.values.iter_mut().zip(&self.value_of) {
            let x = self.entry_prev[k];
            *v = if imag { x.im } else { x.re };
        }
        self.stepped = true;
    }

    /// The watched displacements after the last step, in the order they were given.
    pub(super) fn values(&self) -> &[f64] {
        &self.values
    }

    /// Whether every displacement after the last step is finite and at most `limit` in size,
    /// by a bound that needs no read-out: `|q_i| ≤ Σ_j max_i|V_ij| |w_j| + Σ_k max_i|K̂⁻¹F_ik|
    /// |g_k|` (complex moduli, each at least the size of its `x` and `y`). False where the bound
    /// is above `limit` (or not finite): then only [`Modal::read_out`] tells. Only after a step.
    pub(super) fn bounded(&self, limit: f64) -> bool {
        self.bound() <= limit
    }

    /// The bound of [`Modal::bounded`] on every displacement (m or rad; NaN if the state is).
    pub(super) fn bound(&self) -> f64 {
        self.blocks.iter().fold(0.0, |worst, b| {
            let prev = &b.w[1 - b.cur];
            let (wr, wi) = prev.split_at(b.nm);
            let modes = b
                .uq_colmax
                .iter()
                .zip(wr)
                .zip(wi)
                .fold(0.0, |s, ((c, r), i)| s + c * (r * r + i * i).sqrt());
            let inputs = b
                .kif_colmax
                .iter()
                .zip(b.g.chunks_exact(2))
                .fold(0.0, |s, (c, g)| s + c * (g[0] * g[0] + g[1] * g[1]).sqrt());
            let here: f64 = modes + inputs;
            if here.is_nan() || here > worst {
                here
            } else {
                worst
            }
        })
    }

    /// Makes one mode's state NaN (to test the checks).
    #[cfg(test)]
    pub(super) fn poison(&mut self) {
        for b in &mut self.blocks {
            b.w[0][1] = f64::NAN;
            b.w[1][1] = f64::NAN;
        }
    }

    /// Writes the displacements (and, if `v` is given, the velocities) after the last step
    /// into `q` (global, real), from the state before it and the step's inputs. Only after a
    /// step.
    pub(super) fn read_out(
        &mut self,
        q: &mut DVector<f64>,
        mut v: Option<&mut DVector<f64>>,
        a1: f64,
    ) {
        for b in &mut self.blocks {
            let prev = &b.w[1 - b.cur];
            let nin = b.inputs.len();
            let direct = |i: usize| {
                b.kif[i * nin..][..nin]
                    .iter()
                    .zip(b.g.chunks_exact(2))
                    .fold(c64::new(0.0, 0.0), |s, (k, g)| s + k * c64::new(g[0], g[1]))
            };
            modal_outputs(&b.uq, prev, &mut b.buf);
            for (i, o) in b.buf.chunks_exact(2).enumerate() {
                let x = c64::new(o[0], o[1]) + direct(i);
                q[b.off + 2 * i] = x.re;
                q[b.off + 2 * i + 1] = x.im;
            }
            if let Some(v) = v.as_deref_mut() {
                modal_outputs(&b.uv, prev, &mut b.buf);
                for (i, o) in b.buf.chunks_exact(2).enumerate() {
                    let x = c64::new(o[0], o[1]) + direct(i) * a1;
                    v[b.off + 2 * i] = x.re;
                    v[b.off + 2 * i + 1] = x.im;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fixed, well-conditioned `n × n` mixing matrix with entries of size up to `scale`.
    fn mixing(n: usize, scale: f64, seed: f64) -> Mat<c64> {
        Mat::from_fn(n, n, |i, j| {
            let x = ((i * 7 + j * 13) as f64 + seed).sin();
            let y = ((i * 11 + j * 5) as f64 * 1.3 + seed).cos();
            c64::new(x, y) * scale
        })
    }

    fn eye(n: usize) -> Mat<c64> {
        Mat::identity(n, n)
    }

    /// `A = V D V⁻¹` for the eigenvalues `d` and `V = I + 0.3·mixing`.
    fn matrix(d: &[c64]) -> (Mat<c64>, Mat<c64>) {
        let n = d.len();
        let v = eye(n) + mixing(n, 0.3, 0.0);
        let dv = Mat::from_fn(n, n, |i, j| v[(i, j)] * d[j]);
        let a = &dv * v.partial_piv_lu().inverse();
        (a, v)
    }

    fn eigenvalues() -> Vec<c64> {
        // A pair equal but for round-off (as a rigid rotor's two modes at 1), the rest apart.
        vec![
            c64::new(0.9, 0.1),
            c64::new(0.5, -0.3),
            c64::new(-0.7, 0.2),
            c64::new(1.0, 0.0),
            c64::new(1.0 + 1e-13, 0.0),
            c64::new(0.0, 0.2),
        ]
    }

    #[test]
    fn nearby_eigenvectors_are_refined_to_the_matrixs_own_clusters_included()
    -> Result<(), Box<dyn std::error::Error>> {
        let d = eigenvalues();
        let n = d.len();
        let (a, v) = matrix(&d);
        // Eigenvectors a small step away (as a sweep's previous speed gives them).
        let v0 = &v * (eye(n) + mixing(n, 1e-3, 2.0));
        let v0inv = v0.partial_piv_lu().inverse();
        let (u, lam) = refine(&a, &v0, &v0inv).ok_or("refined")?;
        // Every eigenvalue found once, to round-off.
        let mut left = d.clone();
        for l in &lam {
            let k = (0..left.len())
                .min_by(|&p, &q| (left[p] - l).norm().total_cmp(&(left[q] - l).norm()))
                .ok_or("an eigenvalue left")?;
            assert!((left[k] - l).norm() < 1e-12, "{l:?} against {:?}", left[k]);
            left.remove(k);
        }
        // Unit columns that are eigenvectors: A u = λ u.
        for j in 0..n {
            let norm = (0..n).map(|i| u[(i, j)].norm_sqr()).sum::<f64>().sqrt();
            assert!((norm - 1.0).abs() < 1e-14, "column {j}: {norm}");
            let au = &a * u.col(j);
            let worst = (0..n).fold(0.0f64, |w, i| w.max((au[i] - u[(i, j)] * lam[j]).norm()));
            assert!(worst < 1e-12, "column {j}: residual {worst:e}");
        }
        Ok(())
    }

    #[test]
    fn eigenvectors_far_from_the_matrixs_are_left_to_a_full_decomposition() {
        let d = eigenvalues();
        let n = d.len();
        let (a, v) = matrix(&d);
        let v0 = &v * (eye(n) + mixing(n, 0.5, 2.0));
        let v0inv = v0.partial_piv_lu().inverse();
        assert!(refine(&a, &v0, &v0inv).is_none());
        // The matrix's own eigenvectors need no refinement at all.
        let vinv = v.partial_piv_lu().inverse();
        assert!(refine(&a, &v, &vinv).is_some());
    }
}
