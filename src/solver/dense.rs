//! The inverse of a dense block of `K̂` into a buffer sized once, so that a refactorisation in a
//! run-up (every 2% of speed) or a sweep's restart at a new speed does not allocate.
//!
//! The arithmetic is that of nalgebra's `try_inverse` (LU with partial pivoting, then the two
//! triangular solves on the identity, each update `y += (−p)·x` without fused
//! multiply-adds), step for step, so its results are the same to the last bit; a test checks
//! that on matrices that need pivoting.

use nalgebra::DMatrix;

/// Overwrites `out` with the inverse of the square `a`, using `a` as work (its LU factors are
/// left in it). Returns false if `a` is singular (a zero pivot), and `out` is then not an
/// inverse. Sizes up to 3 use nalgebra's closed forms in place; size 4 calls nalgebra's
/// `try_inverse_mut`, which allocates (no block of a rotor model is that small: a rotor has at
/// least two nodes of four DOF, a support two DOF).
pub fn invert_into(a: &mut DMatrix<f64>, out: &mut DMatrix<f64>) -> bool {
    let dim = a.nrows();
    debug_assert_eq!(a.ncols(), dim);
    debug_assert_eq!(out.shape(), (dim, dim));
    if dim <= 4 {
        out.copy_from(a);
        return out.try_inverse_mut();
    }
    out.fill_with_identity();
    for i in 0..dim {
        // First index of the largest |a[r, i]|, r ≥ i (nalgebra's icamax).
        let mut piv = i;
        let mut best = a[(i, i)].abs();
        for r in i + 1..dim {
            let v = a[(r, i)].abs();
            if v > best {
                best = v;
                piv = r;
            }
        }
        let diag = a[(piv, i)];
        if diag == 0.0 {
            return false;
        }
        if piv != i {
            out.swap_rows(i, piv);
            for c in 0..i {
                a.swap((i, c), (piv, c));
            }
            a.swap((i, i), (piv, i));
        }
        let inv_diag = 1.0 / diag;
        for r in i + 1..dim {
            a[(r, i)] *= inv_diag;
        }
        for c in i + 1..dim {
            if piv != i {
                a.swap((i, c), (piv, c));
            }
            let p = a[(i, c)];
            for r in i + 1..dim {
                a[(r, c)] += -p * a[(r, i)];
            }
        }
    }
    // L (unit diagonal), then U, on every column of the identity.
    for k in 0..dim {
        for i in 0..dim - 1 {
            let coeff = out[(i, k)];
            for r in i + 1..dim {
                out[(r, k)] += -coeff * a[(r, i)];
            }
        }
    }
    for k in 0..dim {
        for i in (0..dim).rev() {
            let d = a[(i, i)];
            if d == 0.0 {
                return false;
            }
            let coeff = out[(i, k)] / d;
            out[(i, k)] = coeff;
            for r in 0..i {
                out[(r, k)] += -coeff * a[(r, i)];
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::invert_into;
    use nalgebra::DMatrix;

    #[test]
    fn the_inverse_is_nalgebras_to_the_bit() {
        // Zero diagonals force row swaps at every size; sizes 2 and 3 take the closed forms.
        for n in [2, 3, 5, 8, 13, 32, 48] {
            let a = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    0.0
                } else {
                    ((i * 31 + j * 17) as f64 * 0.618).sin()
                        + if (i + 1) % n == j { 4.0 } else { 0.0 }
                }
            });
            let Some(want) = a.clone().try_inverse() else {
                panic!("n = {n}: the test matrix is singular");
            };
            let (mut work, mut got) = (a.clone(), DMatrix::from_element(n, n, f64::NAN));
            assert!(invert_into(&mut work, &mut got), "n = {n}");
            for (g, w) in got.iter().zip(want.iter()) {
                assert_eq!(g.to_bits(), w.to_bits(), "n = {n}: {g:e} vs {w:e}");
            }
            // And it is an inverse.
            let err = (&a * &got - DMatrix::<f64>::identity(n, n)).amax();
            assert!(err < 1e-12, "n = {n}: |A A⁻¹ − I| = {err:e}");
        }
        // A zero column stays zero through the elimination: an exact zero pivot.
        let mut singular =
            DMatrix::from_fn(6, 6, |i, j| if j == 3 { 0.0 } else { (i * j + 1) as f64 });
        let mut out = DMatrix::zeros(6, 6);
        assert!(!invert_into(&mut singular, &mut out));
    }
}
