//! Small dense kernels of the time step, compiled for AVX2+FMA as well as the baseline and
//! picked at run time by `multiversion` (no `unsafe` here, no target flags needed).

use multiversion::multiversion;

/// `y = alpha·y_in + A x` for a column-major `rows × cols` matrix `a` (`y_in` is `y` when
/// `accumulate`), written as four columns at a time so that `y` is loaded and stored once per
/// four columns.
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
    if !accumulate {
        y.fill(0.0);
    }
    let cols = x.len();
    let mut j = 0;
    while j + 4 <= cols {
        let (x0, x1, x2, x3) = (
            scale * x[j],
            scale * x[j + 1],
            scale * x[j + 2],
            scale * x[j + 3],
        );
        let block = &a[j * rows..(j + 4) * rows];
        let (c0, rest) = block.split_at(rows);
        let (c1, rest) = rest.split_at(rows);
        let (c2, c3) = rest.split_at(rows);
        let y = &mut y[..rows];
        let (c1, c2, c3) = (&c1[..rows], &c2[..rows], &c3[..rows]);
        for i in 0..rows {
            y[i] += c0[i] * x0 + c1[i] * x1 + c2[i] * x2 + c3[i] * x3;
        }
        j += 4;
    }
    while j < cols {
        let xj = scale * x[j];
        let c = &a[j * rows..(j + 1) * rows];
        let y = &mut y[..rows];
        for i in 0..rows {
            y[i] += c[i] * xj;
        }
        j += 1;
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
#[multiversion(targets("x86_64+avx2+fma"))]
pub fn newmark_correct(c: [f64; 5], q_new: &[f64], q: &mut [f64], v: &mut [f64], a: &mut [f64]) {
    let [a0, a2, a3, a6, a7] = c;
    let n = q_new.len();
    let (q, v, a) = (&mut q[..n], &mut v[..n], &mut a[..n]);
    for i in 0..n {
        let acc = a0 * (q_new[i] - q[i]) - a2 * v[i] - a3 * a[i];
        v[i] += a6 * a[i] + a7 * acc;
        a[i] = acc;
        q[i] = q_new[i];
    }
}

/// `out[i] = base[i] + sign·(T x)[i]` for a row-major `n × n` matrix `t`.
pub fn affine_rowmajor(t: &[f64], x: &[f64], base: &[f64], sign: f64, out: &mut [f64]) {
    let n = x.len();
    let (t, base, out) = (&t[..n * n], &base[..n], &mut out[..n]);
    for i in 0..n {
        let row = &t[i * n..(i + 1) * n];
        let mut s = 0.0;
        for j in 0..n {
            s += row[j] * x[j];
        }
        out[i] = base[i] + sign * s;
    }
}

/// Factors the row-major `n × n` matrix `a` in place by LU with partial pivoting (`pivots[k]` is
/// the row swapped with row k). For the small Newton system (ten unknowns for the paper), where
/// a general library LU costs more than the rest of the time step. Returns false if `a` is
/// singular. Plain scalar code: at this size vector loops only add overhead.
pub fn small_lu_factor(a: &mut [f64], pivots: &mut [usize]) -> bool {
    let n = pivots.len();
    let a = &mut a[..n * n];
    for k in 0..n {
        let mut piv = k;
        let mut best = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > best {
                best = v;
                piv = i;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        pivots[k] = piv;
        if piv != k {
            let (lo, hi) = a.split_at_mut(piv * n);
            lo[k * n..(k + 1) * n].swap_with_slice(&mut hi[..n]);
        }
        let (top, rest) = a.split_at_mut((k + 1) * n);
        let pivot = &top[k * n + k..(k + 1) * n];
        let d = pivot[0];
        for row in rest.chunks_exact_mut(n) {
            let row = &mut row[k..];
            let l = row[0] / d;
            row[0] = l;
            if l != 0.0 {
                for (x, &p) in row[1..].iter_mut().zip(&pivot[1..]) {
                    *x -= l * p;
                }
            }
        }
    }
    true
}

/// Solves `a x = b` in place with the factors and pivots of [`small_lu_factor`].
pub fn small_lu_resolve(a: &[f64], pivots: &[usize], b: &mut [f64]) {
    let n = pivots.len();
    let a = &a[..n * n];
    for (k, &p) in pivots.iter().enumerate() {
        b.swap(k, p);
    }
    for i in 1..n {
        let row = &a[i * n..i * n + i];
        let mut s = b[i];
        for (&l, &x) in row.iter().zip(&b[..i]) {
            s -= l * x;
        }
        b[i] = s;
    }
    for k in (0..n).rev() {
        let row = &a[k * n + k..(k + 1) * n];
        let (head, tail) = b.split_at_mut(k + 1);
        let mut s = head[k];
        for (&r, &x) in row[1..].iter().zip(tail.iter()) {
            s -= r * x;
        }
        head[k] = s / row[0];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_lu_solves_a_system_that_needs_pivoting() {
        let mut a = vec![0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let x = [1.0, -2.0, 0.5];
        let a0 = a.clone();
        let mut b: Vec<f64> = (0..3)
            .map(|i| (0..3).map(|j| a0[i * 3 + j] * x[j]).sum())
            .collect();
        let mut piv = [0; 3];
        assert!(small_lu_factor(&mut a, &mut piv));
        small_lu_resolve(&a, &piv, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12);
        }
        let mut singular = vec![1.0, 2.0, 2.0, 4.0];
        assert!(!small_lu_factor(&mut singular, &mut [0; 2]));
    }

    #[test]
    fn gemv_matches_a_plain_product() {
        let (rows, cols) = (7, 11);
        let a: Vec<f64> = (0..rows * cols).map(|i| (i as f64 * 0.37).sin()).collect();
        let x: Vec<f64> = (0..cols).map(|i| (i as f64 * 1.3).cos()).collect();
        let mut y = vec![1.0; rows];
        gemv_colmajor(&a, rows, &x, &mut y, -2.0, true);
        for (i, yi) in y.iter().enumerate() {
            let want = 1.0 - 2.0 * (0..cols).map(|j| a[j * rows + i] * x[j]).sum::<f64>();
            assert!((yi - want).abs() < 1e-12);
        }
    }
}
