//! Small dense kernels of the time step, compiled for AVX2+FMA (the complex propagator also
//! for AVX-512) as well as the baseline and picked at run time by `multiversion` (no `unsafe`
//! here, no target flags needed).
//!
//! The products and the LU use fused multiply-adds (`f64::mul_add`), so a result is the same
//! to the last bit on every machine; a CPU without FMA (before 2013) computes them in
//! software, correctly but several times slower.

use multiversion::multiversion;
use multiversion::target::match_target;

use super::nonlinear::NlEval;

/// `y = y_in + scale·A x` for a column-major `rows × cols` matrix `a` (`y_in` is `y` when
/// `accumulate`, else 0). Register-blocked: a strip of 32 or 16 rows of `y` stays in registers while
/// every column streams past (fused multiply-adds; a strip of 32 rows is eight independent
/// chains, enough to hide the FMA latency), so each element of `a` is loaded once and `y` once per strip.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn gemv_colmajor(
    a: &[f64],
    rows: usize,
    x: &[f64],
    y: &mut [f64],
    scale: f64,
    accumulate: bool,
) {
    debug_assert_eq!(a.len(), rows * x.len());
    debug_assert_eq!(y.len(), rows);
    // Newton's `T φ` (10 × 10 for the paper) at its size: loops of known length, no strips.
    if rows == x.len() {
        match rows {
            2 => return gemv_square::<2>(a, x, y, scale, accumulate),
            4 => return gemv_square::<4>(a, x, y, scale, accumulate),
            6 => return gemv_square::<6>(a, x, y, scale, accumulate),
            8 => return gemv_square::<8>(a, x, y, scale, accumulate),
            10 => return gemv_square::<10>(a, x, y, scale, accumulate),
            12 => return gemv_square::<12>(a, x, y, scale, accumulate),
            _ => {}
        }
    }
    let mut r0 = 0;
    while r0 + 32 <= rows {
        gemv_strip::<32>(a, rows, r0, x, y, scale, accumulate);
        r0 += 32;
    }
    while r0 + 16 <= rows {
        gemv_strip::<16>(a, rows, r0, x, y, scale, accumulate);
        r0 += 16;
    }
    while r0 + 4 <= rows {
        gemv_strip::<4>(a, rows, r0, x, y, scale, accumulate);
        r0 += 4;
    }
    while r0 < rows {
        gemv_strip::<1>(a, rows, r0, x, y, scale, accumulate);
        r0 += 1;
    }
}

/// [`gemv_colmajor`] for a square `N × N` matrix: every row's sum in the same order as a strip's
/// (the same bits), with loops of known length.
#[inline(always)]
fn gemv_square<const N: usize>(a: &[f64], x: &[f64], y: &mut [f64], scale: f64, accumulate: bool) {
    let (a, x, y) = (&a[..N * N], &x[..N], &mut y[..N]);
    let mut acc = [0.0; N];
    for (j, &xj) in x.iter().enumerate() {
        let col = &a[j * N..][..N];
        for k in 0..N {
            acc[k] = col[k].mul_add(xj, acc[k]);
        }
    }
    for k in 0..N {
        let base = if accumulate { y[k] } else { 0.0 };
        y[k] = scale.mul_add(acc[k], base);
    }
}

/// Rows `r0..r0 + S` of [`gemv_colmajor`]; inlined into each of its target versions.
#[inline(always)]
fn gemv_strip<const S: usize>(
    a: &[f64],
    rows: usize,
    r0: usize,
    x: &[f64],
    y: &mut [f64],
    scale: f64,
    accumulate: bool,
) {
    let mut acc = [0.0; S];
    for (col, &xj) in a.chunks_exact(rows).zip(x) {
        let c = &col[r0..r0 + S];
        for k in 0..S {
            acc[k] = c[k].mul_add(xj, acc[k]);
        }
    }
    let y = &mut y[r0..r0 + S];
    for k in 0..S {
        let base = if accumulate { y[k] } else { 0.0 };
        y[k] = scale.mul_add(acc[k], base);
    }
}

/// `y = P [z1; z2]` for one block whose propagator `P = [K̂⁻¹M | K̂⁻¹C]` commutes with a
/// quarter turn about the shaft axis (an isotropic rotor: every `(x, y)` and `(α, β)` pair
/// turns together). Such a `P` is a complex matrix acting on the pairs as complex numbers,
/// `x + i y`, so half of it is stored: `cols` holds its `len` complex columns (`len` =
/// `z1.len()`, `m = len / 2` complex rows), each as `[re(0..m) | im(0..m)]`, half the memory of
/// the real `len × 2·len` matrix for the same multiply-adds: the first `m` columns act on
/// `z1`'s pairs, the others on `z2`'s, each pair read where it lies. `yr`, `yi` (`m`) are work
/// buffers; `y` (`len`) is overwritten, its pairs interleaved as in `z1`.
///
/// Where the CPU has AVX-512, strips of 16 rows first: two 8-lane vectors a part, eight
/// independent chains of multiply-adds where four keep its one 512-bit FMA a cycle busy (the
/// strip of 8 has four, no slack). Each row's sum keeps its order, so the bits are the same.
#[multiversion(targets("x86_64+avx512f+avx512vl+avx2+fma", "x86_64+avx2+fma"))]
pub fn complex_propagate(
    cols: &[f64],
    z1: &[f64],
    z2: &[f64],
    yr: &mut [f64],
    yi: &mut [f64],
    y: &mut [f64],
) {
    let len = z1.len();
    let m = len / 2;
    debug_assert_eq!(cols.len(), len * len);
    let (z2, yr, yi, y) = (&z2[..len], &mut yr[..m], &mut yi[..m], &mut y[..len]);
    let mut r0 = 0;
    // With 16 vector registers (AVX2) a strip of 16 would spill its 16 accumulators.
    if multiversion::target::target_cfg_f!(target_feature = "avx512f") {
        while r0 + 16 <= m {
            complex_strip::<16>(cols, m, r0, z1, z2, yr, yi);
            r0 += 16;
        }
    }
    while r0 + 8 <= m {
        complex_strip::<8>(cols, m, r0, z1, z2, yr, yi);
        r0 += 8;
    }
    while r0 + 4 <= m {
        complex_strip::<4>(cols, m, r0, z1, z2, yr, yi);
        r0 += 4;
    }
    while r0 < m {
        complex_strip::<1>(cols, m, r0, z1, z2, yr, yi);
        r0 += 1;
    }
    for ((p, &r), &i) in y.chunks_exact_mut(2).zip(yr.iter()).zip(yi.iter()) {
        p[0] = r;
        p[1] = i;
    }
}

/// Complex rows `r0..r0 + S` of [`complex_propagate`]: the real and imaginary parts of each
/// product go to separate accumulators (four independent chains per lane, enough to hide the
/// multiply-add latency), each column element is loaded once, and each input pair is read
/// where it lies in `z1` or `z2`.
#[inline(always)]
fn complex_strip<const S: usize>(
    cols: &[f64],
    m: usize,
    r0: usize,
    z1: &[f64],
    z2: &[f64],
    yr: &mut [f64],
    yi: &mut [f64],
) {
    let (mut rr, mut ri, mut ir, mut ii) = ([0.0; S], [0.0; S], [0.0; S], [0.0; S]);
    // The first `m` columns take `z1`'s pairs, the others `z2`'s: the same loop twice (a
    // helper function over the four accumulators, or a loop over the two halves, left them in
    // memory: twice the instructions).
    let (first, second) = cols.split_at(2 * m * m);
    macro_rules! columns {
        ($z:expr, $cols:expr) => {
            for (col, &[xr, xi]) in $cols.chunks_exact(2 * m).zip($z.as_chunks::<2>().0) {
                let (re, im) = (&col[r0..r0 + S], &col[m + r0..m + r0 + S]);
                for k in 0..S {
                    rr[k] = re[k].mul_add(xr, rr[k]);
                    ri[k] = (-im[k]).mul_add(xi, ri[k]);
                    ir[k] = im[k].mul_add(xr, ir[k]);
                    ii[k] = re[k].mul_add(xi, ii[k]);
                }
            }
        };
    }
    columns!(z1, first);
    columns!(z2, second);
    let (yr, yi) = (&mut yr[r0..r0 + S], &mut yi[r0..r0 + S]);
    for k in 0..S {
        yr[k] = rr[k] + ri[k];
        yi[k] = ir[k] + ii[k];
    }
}

/// `z1 = a0 q + a2 v + a3 a`, `z2 = a1 q + a4 v + a5 a`.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn newmark_predict(
    c: [f64; 6],
    q: &[f64],
    v: &[f64],
    a: &[f64],
    z1: &mut [f64],
    z2: &mut [f64],
) {
    let [a0, a1, a2, a3, a4, a5] = c;
    let n = q.len();
    let (v, a, z1, z2) = (&v[..n], &a[..n], &mut z1[..n], &mut z2[..n]);
    for i in 0..n {
        z1[i] = a0 * q[i] + a2 * v[i] + a3 * a[i];
        z2[i] = a1 * q[i] + a4 * v[i] + a5 * a[i];
    }
}

/// Newmark's update of acceleration, velocity and displacement from the new displacement.
/// Returns whether every new displacement is within `limit` in size (false for a NaN): the
/// step's divergence check in the same pass, as a count of the entries within, which
/// vectorises where a short-circuiting `all` runs one entry at a time.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn newmark_correct(
    c: [f64; 5],
    q_new: &[f64],
    q: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
    limit: f64,
) -> bool {
    let [a0, a2, a3, a6, a7] = c;
    let n = q_new.len();
    let (q, v, a) = (&mut q[..n], &mut v[..n], &mut a[..n]);
    let mut inside = 0usize;
    for i in 0..n {
        let acc = a0 * (q_new[i] - q[i]) - a2 * v[i] - a3 * a[i];
        v[i] += a6 * a[i] + a7 * acc;
        a[i] = acc;
        q[i] = q_new[i];
        // A NaN compares false: it is not counted.
        inside += usize::from(q_new[i].abs() <= limit);
    }
    inside == n
}

/// Factors the column-major `n × n` matrix `a` in place by LU with partial pivoting (whole rows
/// are swapped; `pivots[k]` is the row swapped with row k at step k). The diagonal keeps the
/// reciprocals of U's pivots, so that a solve multiplies instead of dividing (a chain of ten
/// divisions was most of a solve's latency). For the small Newton system (ten unknowns for the
/// paper), where a general library LU costs more than the rest of the time step; the common
/// sizes are compiled for their size (loops of known length). Returns false if `a` is singular.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn lu_factor_colmajor(a: &mut [f64], pivots: &mut [usize]) -> bool {
    // One pivot step per `K` at the size `N`, each with its loops' bounds known at compile
    // time, so that only the rows below the pivot are touched and every loop unrolls; the
    // steps stop at the first singular pivot.
    macro_rules! unrolled {
        ($n:literal; $($k:literal)*) => {
            true $(&& lu_pivot::<$n, $k>(a, pivots))*
        };
    }
    match pivots.len() {
        2 => unrolled!(2; 0 1),
        4 => unrolled!(4; 0 1 2 3),
        6 => unrolled!(6; 0 1 2 3 4 5),
        8 => unrolled!(8; 0 1 2 3 4 5 6 7),
        10 => unrolled!(10; 0 1 2 3 4 5 6 7 8 9),
        12 => unrolled!(12; 0 1 2 3 4 5 6 7 8 9 10 11),
        _ => lu_factor_any(a, pivots),
    }
}

/// Solves `a x = b` in place with the factors and pivots of [`lu_factor_colmajor`].
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn lu_solve_colmajor(a: &[f64], pivots: &[usize], b: &mut [f64]) {
    match pivots.len() {
        2 => lu_solve_n::<2>(a, pivots, b),
        4 => lu_solve_n::<4>(a, pivots, b),
        6 => lu_solve_n::<6>(a, pivots, b),
        8 => lu_solve_n::<8>(a, pivots, b),
        10 => lu_solve_n::<10>(a, pivots, b),
        12 => lu_solve_n::<12>(a, pivots, b),
        _ => lu_solve_any(a, pivots, b),
    }
}

/// Pivot step `K` of [`lu_factor_colmajor`] for `N` unknowns: partial pivoting (the first row
/// of largest magnitude at or below `K`), the multipliers below the pivot, the update of the
/// columns to its right.
#[inline(always)]
fn lu_pivot<const N: usize, const K: usize>(a: &mut [f64], pivots: &mut [usize]) -> bool {
    let (a, pivots) = (&mut a[..N * N], &mut pivots[..N]);
    let mut piv = K;
    let mut best = a[K * N + K].abs();
    for i in K + 1..N {
        let v = a[K * N + i].abs();
        let better = v > best;
        best = if better { v } else { best };
        piv = if better { i } else { piv };
    }
    if best == 0.0 || !best.is_finite() {
        return false;
    }
    pivots[K] = piv;
    if piv != K {
        for j in 0..N {
            a.swap(j * N + K, j * N + piv);
        }
    }
    let rd = 1.0 / a[K * N + K];
    let mut l = [0.0; N];
    for i in K + 1..N {
        l[i] = a[K * N + i] * rd;
        a[K * N + i] = l[i];
    }
    a[K * N + K] = rd;
    for j in K + 1..N {
        let ukj = a[j * N + K];
        for i in K + 1..N {
            a[j * N + i] = (-l[i]).mul_add(ukj, a[j * N + i]);
        }
    }
    true
}

#[inline(always)]
fn lu_solve_n<const N: usize>(a: &[f64], pivots: &[usize], b: &mut [f64]) {
    let (a, pivots, b) = (&a[..N * N], &pivots[..N], &mut b[..N]);
    for (k, &p) in pivots.iter().enumerate() {
        // Only where a row was swapped: a swap of an entry with itself would still pass `b`
        // through memory, in a chain of stores and loads (Newton's `J` seldom swaps).
        if p != k {
            // `p < N` always; the `min` only lets the compiler drop the bounds check.
            b.swap(k, p.min(N - 1));
        }
    }
    for k in 0..N {
        let bk = b[k];
        for i in k + 1..N {
            b[i] = (-a[k * N + i]).mul_add(bk, b[i]);
        }
    }
    for k in (0..N).rev() {
        b[k] *= a[k * N + k];
        let bk = b[k];
        for i in 0..k {
            b[i] = (-a[k * N + i]).mul_add(bk, b[i]);
        }
    }
}

/// [`lu_factor_colmajor`] for any size.
#[inline(always)]
fn lu_factor_any(a: &mut [f64], pivots: &mut [usize]) -> bool {
    let n = pivots.len();
    let a = &mut a[..n * n];
    for k in 0..n {
        let col = &a[k * n..(k + 1) * n];
        let mut piv = k;
        let mut best = col[k].abs();
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                best = v.abs();
                piv = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        pivots[k] = piv;
        if piv != k {
            for colj in a.chunks_exact_mut(n) {
                colj.swap(k, piv);
            }
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let colk = &mut left[k * n..];
        let rd = 1.0 / colk[k];
        colk[k] = rd;
        for l in &mut colk[k + 1..] {
            *l *= rd;
        }
        let lower = &colk[k + 1..];
        for colj in right.chunks_exact_mut(n) {
            let ukj = colj[k];
            for (x, &l) in colj[k + 1..].iter_mut().zip(lower) {
                *x = (-l).mul_add(ukj, *x);
            }
        }
    }
    true
}

/// [`lu_solve_colmajor`] for any size.
#[inline(always)]
fn lu_solve_any(a: &[f64], pivots: &[usize], b: &mut [f64]) {
    let n = pivots.len();
    let (a, b) = (&a[..n * n], &mut b[..n]);
    for (k, &p) in pivots.iter().enumerate() {
        b.swap(k, p);
    }
    for (k, col) in a.chunks_exact(n).enumerate() {
        let bk = b[k];
        for (x, &l) in b[k + 1..].iter_mut().zip(&col[k + 1..]) {
            *x = (-l).mul_add(bk, *x);
        }
    }
    for (k, col) in a.chunks_exact(n).enumerate().rev() {
        let (head, last) = b[..k + 1].split_at_mut(k);
        last[0] *= col[k];
        let bk = last[0];
        for (x, &u) in head.iter_mut().zip(&col[..k]) {
            *x = (-u).mul_add(bk, *x);
        }
    }
}

/// Newton's Jacobian `J = I + T K` (column-major, `nr × nr`, `nr = 2 · tangents.len()`) from
/// the column-major `T` and each element's 2×2 tangent `K_e` (`NlEval::k`, N/m or N·m/rad):
/// columns `2e` and `2e + 1` are `T₂ₑ k₀₀ + T₂ₑ₊₁ k₁₀` and `T₂ₑ k₀₁ + T₂ₑ₊₁ k₁₁`, plus the unit
/// diagonal. Plain products and sums (the same bits on every target); the common sizes are
/// compiled for their size.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn jacobian_colmajor(t: &[f64], evals: &[NlEval], jac: &mut [f64]) {
    match evals.len() {
        1 => jacobian_n::<2>(t, evals, jac),
        2 => jacobian_n::<4>(t, evals, jac),
        3 => jacobian_n::<6>(t, evals, jac),
        4 => jacobian_n::<8>(t, evals, jac),
        5 => jacobian_n::<10>(t, evals, jac),
        6 => jacobian_n::<12>(t, evals, jac),
        _ => jacobian_sized(t, evals, jac, 2 * evals.len()),
    }
}

/// [`jacobian_colmajor`] at a size known when compiled.
#[inline(always)]
fn jacobian_n<const N: usize>(t: &[f64], evals: &[NlEval], jac: &mut [f64]) {
    jacobian_sized(t, &evals[..N / 2], jac, N);
}

/// [`jacobian_colmajor`] for `nr = 2 · evals.len()` unknowns (a constant where inlined into
/// [`jacobian_n`], so that the loops unroll).
#[inline(always)]
fn jacobian_sized(t: &[f64], evals: &[NlEval], jac: &mut [f64], nr: usize) {
    let (t, jac) = (&t[..nr * nr], &mut jac[..nr * nr]);
    for (e, k) in evals.iter().map(|ev| &ev.k).enumerate() {
        let (t0, t1) = t[2 * e * nr..][..2 * nr].split_at(nr);
        let (j0, j1) = jac[2 * e * nr..][..2 * nr].split_at_mut(nr);
        for i in 0..nr {
            j0[i] = t0[i] * k[0][0] + t1[i] * k[1][0];
            j1[i] = t0[i] * k[0][1] + t1[i] * k[1][1];
        }
        j0[2 * e] += 1.0;
        j1[2 * e + 1] += 1.0;
    }
}

/// Lanes of [`hertz_sum`]: ball tables are padded to a multiple of this.
pub const BALL_LANES: usize = 4;

/// A Hertz bearing's balls, for [`hertz_sum`] and [`hertz_force`]: ball `i`'s direction is its
/// pitch direction `(cos_pitch[i], sin_pitch[i])` turned by the cage angle θ,
/// `cᵢ = cos θ·cpᵢ − sin θ·spᵢ`, `sᵢ = sin θ·cpᵢ + cos θ·spᵢ`. The tables are padded to a
/// multiple of [`BALL_LANES`] with balls that never touch (zero direction, clearance `+∞`).
#[derive(Debug, Clone, Copy)]
pub struct BallTable<'a> {
    /// `(sin θ, cos θ)` of the cage angle.
    pub cage: (f64, f64),
    /// Cosines of the balls' pitch angles.
    pub cos_pitch: &'a [f64],
    /// Sines of the balls' pitch angles.
    pub sin_pitch: &'a [f64],
    /// The balls' radial clearances, m.
    pub clear: &'a [f64],
}

impl<'a> BallTable<'a> {
    /// The balls [`BALL_LANES`] at a time: `(cos_pitch, sin_pitch, clear)` of each group.
    #[inline(always)]
    pub fn groups(self) -> impl Iterator<Item = (&'a [f64], &'a [f64], &'a [f64])> {
        self.cos_pitch
            .chunks_exact(BALL_LANES)
            .zip(self.sin_pitch.chunks_exact(BALL_LANES))
            .zip(self.clear.chunks_exact(BALL_LANES))
            .map(|((cp, sp), g)| (cp, sp, g))
    }
}

/// Sum over the balls of a Hertz bearing at relative displacement `(x, y)` (m): with
/// `δi = x cᵢ + y sᵢ − γᵢ` and `fi = kc δi^1.5` for `δi > 0`, returns
/// `[Σ fi cᵢ, Σ fi sᵢ, Σ ki cᵢ², Σ ki cᵢ sᵢ, Σ ki sᵢ²]` (N, N/m) with `ki = 1.5 kc δi^0.5`.
/// The balls' directions `(cᵢ, sᵢ)` are their pitch directions turned by the cage
/// ([`BallTable`]). Branch-free, four balls at a time.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn hertz_sum(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 5] {
    // The compiler packs the loop below across the five sums, with a scalar square root per
    // ball; the AVX2 version takes the balls in lanes (`solver::lanes`).
    match_target! {
        "x86_64+avx2+fma" => super::lanes::hertz_sum(x, y, kc, balls),
        _ => hertz_sum_portable(x, y, kc, balls),
    }
}

/// Ball `l`'s direction `(c, s)`: its pitch direction turned by the cage `(sin θ, cos θ)`.
#[inline(always)]
fn turned(cage: (f64, f64), cp: f64, sp: f64) -> (f64, f64) {
    let (sc, cc) = cage;
    (cc * cp - sc * sp, sc * cp + cc * sp)
}

/// [`hertz_sum`] in portable code: the reference of the lanes' version.
#[inline(always)]
fn hertz_sum_portable(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 5] {
    let mut acc = [[0.0; BALL_LANES]; 5];
    let kt = 1.5 * kc;
    for (cp4, sp4, g4) in balls.groups() {
        for l in 0..BALL_LANES {
            let (c, s) = turned(balls.cage, cp4[l], sp4[l]);
            let delta = x.mul_add(c, y * s) - g4[l];
            let dp = if delta > 0.0 { delta } else { 0.0 };
            let root = dp.sqrt();
            let fi = kc * dp * root;
            let ki = kt * root;
            let (kc_, ks_) = (ki * c, ki * s);
            acc[0][l] = fi.mul_add(c, acc[0][l]);
            acc[1][l] = fi.mul_add(s, acc[1][l]);
            acc[2][l] = kc_.mul_add(c, acc[2][l]);
            acc[3][l] = kc_.mul_add(s, acc[3][l]);
            acc[4][l] = ks_.mul_add(s, acc[4][l]);
        }
    }
    acc.map(|a| (a[0] + a[1]) + (a[2] + a[3]))
}

/// The force sums of [`hertz_sum`] alone, `[Σ fi cᵢ, Σ fi sᵢ]` (N), computed with the same
/// operations (so the same bits; a unit test checks them): for Newton's convergence check,
/// where the tangent is needed only if it goes on. A copy of `hertz_sum`'s loop rather than
/// one generic body: sharing the body through an inlined helper made `hertz_sum` 35% longer
/// (callgrind), for the same bits.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn hertz_force(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 2] {
    match_target! {
        "x86_64+avx2+fma" => super::lanes::hertz_force(x, y, kc, balls),
        _ => hertz_force_portable(x, y, kc, balls),
    }
}

/// [`hertz_force`] in portable code: the reference of the lanes' version.
#[inline(always)]
fn hertz_force_portable(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 2] {
    let mut acc = [[0.0; BALL_LANES]; 2];
    for (cp4, sp4, g4) in balls.groups() {
        for l in 0..BALL_LANES {
            let (c, s) = turned(balls.cage, cp4[l], sp4[l]);
            let delta = x.mul_add(c, y * s) - g4[l];
            let dp = if delta > 0.0 { delta } else { 0.0 };
            let fi = kc * dp * dp.sqrt();
            acc[0][l] = fi.mul_add(c, acc[0][l]);
            acc[1][l] = fi.mul_add(s, acc[1][l]);
        }
    }
    acc.map(|a| (a[0] + a[1]) + (a[2] + a[3]))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lu_solves_a_system_that_needs_pivoting() {
        let a0 = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let x = [1.0, -2.0, 0.5];
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a0[i * 3 + j] * x[j]).sum())
            .collect();
        // Column-major copy of the row-major `a0`.
        let mut a: Vec<f64> = (0..9).map(|k| a0[(k % 3) * 3 + k / 3]).collect();
        let mut piv = [0; 3];
        assert!(lu_factor_colmajor(&mut a, &mut piv));
        lu_solve_colmajor(&a, &piv, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor_colmajor(&mut singular, &mut [0; 2]));
    }

    #[test]
    fn lu_solves_every_size_it_is_compiled_for_and_others() {
        // Sizes with their own code (2..12 even) and the general path (3, 7, 14).
        for n in [2, 3, 4, 6, 7, 8, 10, 12, 14] {
            // Diagonal dominance would hide a pivoting error: a zero diagonal forces swaps.
            let a0: Vec<f64> = (0..n * n)
                .map(|k| {
                    let (i, j) = (k % n, k / n);
                    if i == j {
                        0.0
                    } else {
                        ((k as f64) * 0.731).sin() + if (i + 1) % n == j { 3.0 } else { 0.0 }
                    }
                })
                .collect();
            let x: Vec<f64> = (0..n).map(|i| (i as f64 * 1.7).cos()).collect();
            let mut b: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| a0[j * n + i] * x[j]).sum())
                .collect();
            let (mut a, mut piv) = (a0.clone(), vec![0; n]);
            assert!(lu_factor_colmajor(&mut a, &mut piv), "n = {n}");
            lu_solve_colmajor(&a, &piv, &mut b);
            for i in 0..n {
                assert!(
                    (b[i] - x[i]).abs() < 1e-12,
                    "n = {n}, x[{i}] = {} not {}",
                    b[i],
                    x[i]
                );
            }
        }
    }

    #[test]
    fn the_lu_of_each_compiled_size_is_the_general_ones_to_the_bit() {
        // The unrolled pivot steps touch only the rows below each pivot; the general loop is
        // the reference. A zero diagonal forces swaps, a dominant one keeps every pivot.
        for n in [2, 4, 6, 8, 10, 12] {
            for dominant in [false, true] {
                let a0: Vec<f64> = (0..n * n)
                    .map(|k| {
                        let (i, j) = (k % n, k / n);
                        let off = ((k as f64) * 0.917).sin();
                        match (i == j, dominant) {
                            (true, true) => 2.0 * n as f64 + off,
                            (true, false) => 0.0,
                            (false, _) => off,
                        }
                    })
                    .collect();
                let (mut fast, mut fast_piv) = (a0.clone(), vec![0; n]);
                let (mut slow, mut slow_piv) = (a0.clone(), vec![0; n]);
                assert!(lu_factor_colmajor(&mut fast, &mut fast_piv), "n = {n}");
                assert!(lu_factor_any(&mut slow, &mut slow_piv), "n = {n}");
                assert_eq!(fast_piv, slow_piv, "n = {n}, dominant {dominant}");
                if dominant {
                    assert!(fast_piv.iter().enumerate().all(|(k, &p)| p == k));
                } else {
                    assert!(fast_piv.iter().enumerate().any(|(k, &p)| p != k));
                }
                for (k, (f, s)) in fast.iter().zip(&slow).enumerate() {
                    assert_eq!(f.to_bits(), s.to_bits(), "n = {n}, entry {k}: {f} vs {s}");
                }
            }
        }
    }

    #[test]
    fn the_complex_propagator_is_the_real_product_of_an_isotropic_block() {
        // A real `len × 2·len` matrix that commutes with the quarter turn, built from random
        // complex entries; every strip width (8, 4, 1) is exercised by m = 13 and m = 1.
        for m in [13, 1, 24] {
            let len = 2 * m;
            let entry = |i: usize, j: usize| -> (f64, f64) {
                let k = (i * 7919 + j * 104_729) as f64;
                ((k * 0.37).sin(), (k * 0.53).cos())
            };
            // Real matrix, column-major, len rows, 2·len columns.
            let mut real = vec![0.0; len * 2 * len];
            let mut cols = vec![0.0; len * len];
            for j in 0..len {
                for i in 0..m {
                    let (re, im) = entry(i, j);
                    real[(2 * j) * len + 2 * i] = re;
                    real[(2 * j) * len + 2 * i + 1] = im;
                    real[(2 * j + 1) * len + 2 * i] = -im;
                    real[(2 * j + 1) * len + 2 * i + 1] = re;
                    cols[j * len + i] = re;
                    cols[j * len + m + i] = im;
                }
            }
            let z1: Vec<f64> = (0..len).map(|i| (i as f64 * 1.3).cos()).collect();
            let z2: Vec<f64> = (0..len).map(|i| (i as f64 * 0.7).sin() - 0.2).collect();
            let x: Vec<f64> = z1.iter().chain(&z2).copied().collect();
            let mut want = vec![0.0; len];
            gemv_colmajor(&real, len, &x, &mut want, 1.0, false);
            let (mut yr, mut yi, mut y) = (vec![0.0; m], vec![0.0; m], vec![f64::NAN; len]);
            complex_propagate(&cols, &z1, &z2, &mut yr, &mut yi, &mut y);
            for i in 0..len {
                assert!(
                    (y[i] - want[i]).abs() < 1e-12,
                    "m = {m}, row {i}: {} not {}",
                    y[i],
                    want[i]
                );
            }
        }
    }

    #[test]
    fn every_strip_width_of_the_complex_propagator_gives_the_same_bits() {
        // The strips of 16 (AVX-512 only), 8, 4 and 1 rows against rows one at a time: each
        // row's sums run over the columns in the same order whatever the strip, so the bits
        // agree (m = 40: 16 + 16 + 8; 24: 16 + 8; 16; 13: 8 + 4 + 1).
        for m in [40, 24, 16, 13] {
            let len = 2 * m;
            let cols: Vec<f64> = (0..len * len)
                .map(|k| (k as f64 * 0.731).sin() * 1e-3)
                .collect();
            let z1: Vec<f64> = (0..len).map(|i| (i as f64 * 1.3).cos()).collect();
            let z2: Vec<f64> = (0..len).map(|i| (i as f64 * 0.7).sin() - 0.2).collect();
            let (mut yr, mut yi, mut y) = (vec![0.0; m], vec![0.0; m], vec![f64::NAN; len]);
            complex_propagate(&cols, &z1, &z2, &mut yr, &mut yi, &mut y);
            let (mut wr, mut wi) = (vec![0.0; m], vec![0.0; m]);
            for r0 in 0..m {
                super::complex_strip::<1>(&cols, m, r0, &z1, &z2, &mut wr, &mut wi);
            }
            for i in 0..m {
                assert_eq!(y[2 * i].to_bits(), wr[i].to_bits(), "m = {m}, row {i} (re)");
                assert_eq!(
                    y[2 * i + 1].to_bits(),
                    wi[i].to_bits(),
                    "m = {m}, row {i} (im)"
                );
            }
        }
    }

    #[test]
    fn the_force_sums_alone_are_those_of_the_full_sum_to_the_bit() {
        let n = 12;
        let c: Vec<f64> = (0..n).map(|i| (i as f64 * 0.52).cos()).collect();
        let s: Vec<f64> = (0..n).map(|i| (i as f64 * 0.52).sin()).collect();
        let mut clear = vec![1e-6; n];
        clear[9..].fill(f64::INFINITY);
        for (x, y) in [(3e-6, -1e-6), (0.0, 0.0), (-2.5e-6, 4e-6), (1e-7, 1e-7)] {
            let balls = BallTable {
                cage: (0.3, 0.7),
                cos_pitch: &c,
                sin_pitch: &s,
                clear: &clear,
            };
            let full = hertz_sum(x, y, 5e8, balls);
            let f = hertz_force(x, y, 5e8, balls);
            assert_eq!(f[0].to_bits(), full[0].to_bits(), "({x:e}, {y:e})");
            assert_eq!(f[1].to_bits(), full[1].to_bits(), "({x:e}, {y:e})");
        }
    }

    #[test]
    fn the_ball_sums_in_lanes_are_the_portable_ones_to_the_bit() {
        // Tables of one, two and three lanes of balls, the last padded; deflections that
        // leave every ball free, some in contact, all in contact, and a NaN (no contact).
        for n in [4, 8, 12] {
            let nb = n - 1;
            let (mut c, mut s) = (vec![0.0; n], vec![0.0; n]);
            for i in 0..nb {
                (s[i], c[i]) = (i as f64 * 0.83 + 0.1).sin_cos();
            }
            let mut clear = vec![2e-6; n];
            clear[nb..].fill(f64::INFINITY);
            let balls = BallTable {
                cage: (0.8f64.sin(), 0.8f64.cos()),
                cos_pitch: &c,
                sin_pitch: &s,
                clear: &clear,
            };
            for (x, y) in [
                (1e-6, -1e-6),
                (3e-6, -1e-6),
                (-2.5e-6, 4e-6),
                (-4e-5, 3e-5),
                (0.0, 0.0),
                (f64::NAN, 1e-6),
            ] {
                let (full, force) = (hertz_sum(x, y, 5e8, balls), hertz_force(x, y, 5e8, balls));
                let (full0, force0) = (
                    hertz_sum_portable(x, y, 5e8, balls),
                    hertz_force_portable(x, y, 5e8, balls),
                );
                assert_eq!(
                    full.map(f64::to_bits),
                    full0.map(f64::to_bits),
                    "({x:e}, {y:e})"
                );
                assert_eq!(
                    force.map(f64::to_bits),
                    force0.map(f64::to_bits),
                    "({x:e}, {y:e})"
                );
            }
        }
    }

    #[test]
    fn gemv_matches_a_plain_product() {
        // Every strip width (32, 16, 4, 1) and both modes.
        for (rows, cols) in [
            (7, 11),
            (53, 9),
            (80, 10),
            (1, 3),
            (10, 10),
            (6, 6),
            (14, 14),
        ] {
            let a: Vec<f64> = (0..rows * cols).map(|i| (i as f64 * 0.37).sin()).collect();
            let x: Vec<f64> = (0..cols).map(|i| (i as f64 * 1.3).cos()).collect();
            for accumulate in [true, false] {
                let mut y = vec![1.0; rows];
                gemv_colmajor(&a, rows, &x, &mut y, -2.0, accumulate);
                let base = if accumulate { 1.0 } else { 0.0 };
                for (i, yi) in y.iter().enumerate() {
                    let want = base - 2.0 * (0..cols).map(|j| a[j * rows + i] * x[j]).sum::<f64>();
                    assert!((yi - want).abs() < 1e-12, "{rows}x{cols} row {i}");
                    // Every path (strips, square sizes) sums a row in column order with
                    // fused multiply-adds: the same bits whichever path a size takes.
                    let acc = (0..cols).fold(0.0, |s: f64, j| a[j * rows + i].mul_add(x[j], s));
                    let exact = (-2.0f64).mul_add(acc, base);
                    assert_eq!(yi.to_bits(), exact.to_bits(), "{rows}x{cols} row {i}");
                }
            }
        }
    }

    #[test]
    fn the_jacobian_is_the_identity_plus_t_times_the_block_diagonal_tangent() {
        // The compiled sizes (1 to 6 elements) and others (7 elements); each entry against
        // I + T·diag(K_e) summed entry by entry, which must agree to the bit.
        for elements in 1..=7 {
            let nr = 2 * elements;
            let t: Vec<f64> = (0..nr * nr)
                .map(|i| (i as f64 * 0.71).sin() * 1e-3)
                .collect();
            let evals: Vec<NlEval> = (0..elements)
                .map(|e| NlEval {
                    k: [
                        [1e7 * (1.0 + e as f64), -3e5 * e as f64],
                        [2e5, 5e6 + 1e6 * e as f64],
                    ],
                    ..NlEval::default()
                })
                .collect();
            let mut jac = vec![f64::NAN; nr * nr];
            jacobian_colmajor(&t, &evals, &mut jac);
            for col in 0..nr {
                let (e, c) = (col / 2, col % 2);
                let k = &evals[e].k;
                for row in 0..nr {
                    let mut want =
                        t[2 * e * nr + row] * k[0][c] + t[(2 * e + 1) * nr + row] * k[1][c];
                    if row == col {
                        want += 1.0;
                    }
                    assert_eq!(
                        jac[col * nr + row].to_bits(),
                        want.to_bits(),
                        "{elements} elements, J[{row}, {col}]"
                    );
                }
            }
        }
    }
}

/// One step of a block's modal state (see `solver::modal`): `w_new = λ ∘ w_old + Σ_k g_k b_k`,
/// for `nm` modes (a multiple of 8), every complex vector stored as `[re(0..nm) | im(0..nm)]`:
/// `lam` and `w_old`, `w_new` (`2·nm`), `b` (its `g.len() / 2` columns one after the other);
/// `g` holds the inputs' complex coefficients as `(re, im)` pairs.
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn modal_advance(lam: &[f64], b: &[f64], g: &[f64], w_old: &[f64], w_new: &mut [f64]) {
    const L: usize = 8;
    let nm = lam.len() / 2;
    debug_assert!(nm.is_multiple_of(L));
    debug_assert_eq!(b.len(), nm * g.len());
    let (lr, li) = lam.split_at(nm);
    let (wr, wi) = w_old[..2 * nm].split_at(nm);
    let (nr, ni) = w_new[..2 * nm].split_at_mut(nm);
    let (lr, li, wr, wi) = (
        lr.as_chunks::<L>().0,
        li.as_chunks::<L>().0,
        wr.as_chunks::<L>().0,
        wi.as_chunks::<L>().0,
    );
    let (nr, ni) = (nr.as_chunks_mut::<L>().0, ni.as_chunks_mut::<L>().0);
    for (c, (((((lr, li), wr), wi), nr), ni)) in lr
        .iter()
        .zip(li)
        .zip(wr)
        .zip(wi)
        .zip(nr.iter_mut())
        .zip(ni.iter_mut())
        .enumerate()
    {
        let (mut xr, mut xi) = ([0.0; L], [0.0; L]);
        for l in 0..L {
            xr[l] = lr[l].mul_add(wr[l], -(li[l] * wi[l]));
            xi[l] = lr[l].mul_add(wi[l], li[l] * wr[l]);
        }
        for (col, gk) in b.chunks_exact(2 * nm).zip(g.chunks_exact(2)) {
            let (gr, gi) = (gk[0], gk[1]);
            let (br, bi) = col.split_at(nm);
            let (br, bi) = (&br.as_chunks::<L>().0[c], &bi.as_chunks::<L>().0[c]);
            for l in 0..L {
                xr[l] = br[l].mul_add(gr, xr[l]);
                xi[l] = br[l].mul_add(gi, xi[l]);
            }
            for l in 0..L {
                xr[l] = (-bi[l]).mul_add(gi, xr[l]);
                xi[l] = bi[l].mul_add(gr, xi[l]);
            }
        }
        *nr = xr;
        *ni = xi;
    }
}

/// The outputs of a block's modal state: `out[r] = c_r · w` (complex, as `(re, im)` pairs), for
/// the rows `c_r` of `c` one after the other, each and `w` stored as `[re(0..nm) | im(0..nm)]`
/// with `nm` a multiple of 8 (8 independent chains per part, each element loaded once).
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn modal_outputs(c: &[f64], w: &[f64], out: &mut [f64]) {
    const L: usize = 8;
    let nm = w.len() / 2;
    debug_assert!(nm.is_multiple_of(L));
    debug_assert_eq!(c.len() * 2, out.len() * 2 * nm);
    let (wr, wi) = w.split_at(nm);
    let (wr, wi) = (wr.as_chunks::<L>().0, wi.as_chunks::<L>().0);
    for (row, o) in c.chunks_exact(2 * nm).zip(out.chunks_exact_mut(2)) {
        let (cr, ci) = row.split_at(nm);
        let (cr, ci) = (cr.as_chunks::<L>().0, ci.as_chunks::<L>().0);
        let (mut re, mut im) = ([0.0; L], [0.0; L]);
        for (((cr, ci), wr), wi) in cr.iter().zip(ci).zip(wr).zip(wi) {
            for l in 0..L {
                re[l] = cr[l].mul_add(wr[l], re[l]);
                im[l] = cr[l].mul_add(wi[l], im[l]);
            }
            for l in 0..L {
                re[l] = (-ci[l]).mul_add(wi[l], re[l]);
                im[l] = ci[l].mul_add(wr[l], im[l]);
            }
        }
        let sum = |x: [f64; L]| ((x[0] + x[4]) + (x[1] + x[5])) + ((x[2] + x[6]) + (x[3] + x[7]));
        o[0] = sum(re);
        o[1] = sum(im);
    }
}
