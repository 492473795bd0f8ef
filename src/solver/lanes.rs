//! AVX2 bodies of the kernels whose sums over a bearing's balls the compiler packs badly
//! (`solver::kernels`): written with `core::arch` vector operations, one ball per lane, four
//! balls at a time. Each lane does what the portable loop does for its ball, in the same
//! order (the same multiplications, fused multiply-adds, square root and final pairwise
//! sums), so the results are the same to the bit; a unit test in `kernels` compares them.
//!
//! These are safe functions enabled for AVX2 and FMA: `kernels` calls them only from its
//! AVX2 versions, picked at run time by `multiversion` (no `unsafe` here).

use super::kernels::{BALL_LANES, BallTable};
use core::arch::x86_64::{
    __m256d, _CMP_GT_OQ, _mm_add_sd, _mm_cvtsd_f64, _mm_hadd_pd, _mm_unpackhi_pd, _mm256_add_pd,
    _mm256_and_pd, _mm256_castpd256_pd128, _mm256_cmp_pd, _mm256_extractf128_pd, _mm256_fmadd_pd,
    _mm256_mul_pd, _mm256_set_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_sqrt_pd, _mm256_sub_pd,
};

// One ball per lane of a 256-bit vector.
const _: () = assert!(BALL_LANES == 4);

/// Four balls' entries of a table.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn load(a: &[f64]) -> __m256d {
    _mm256_set_pd(a[3], a[2], a[1], a[0])
}

/// `(l₀ + l₁) + (l₂ + l₃)` of a vector's lanes, as the portable kernels add them.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn pair_sum(a: __m256d) -> f64 {
    let h = _mm_hadd_pd(_mm256_castpd256_pd128(a), _mm256_extractf128_pd::<1>(a));
    _mm_cvtsd_f64(_mm_add_sd(h, _mm_unpackhi_pd(h, h)))
}

/// Each ball's contact `max(x c + y s − γ, 0)` (m) and its square root.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn contact(x: __m256d, y: __m256d, c: __m256d, s: __m256d, g: __m256d) -> (__m256d, __m256d) {
    let delta = _mm256_sub_pd(_mm256_fmadd_pd(x, c, _mm256_mul_pd(y, s)), g);
    // NaN and −0 compare false, as `delta > 0.0` does: their lanes become +0.
    let dp = _mm256_and_pd(
        delta,
        _mm256_cmp_pd::<_CMP_GT_OQ>(delta, _mm256_setzero_pd()),
    );
    (dp, _mm256_sqrt_pd(dp))
}

/// Four balls' directions `(c, s)`: their pitch directions `(cp, sp)` turned by the cage
/// `(sin θ, cos θ)` (as `cos θ·cp − sin θ·sp`, `sin θ·cp + cos θ·sp`, unfused).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn turned(cage: (__m256d, __m256d), cp: __m256d, sp: __m256d) -> (__m256d, __m256d) {
    let (sc, cc) = cage;
    (
        _mm256_sub_pd(_mm256_mul_pd(cc, cp), _mm256_mul_pd(sc, sp)),
        _mm256_add_pd(_mm256_mul_pd(sc, cp), _mm256_mul_pd(cc, sp)),
    )
}

/// [`super::kernels::hertz_sum`] four balls at a time.
#[target_feature(enable = "avx2,fma")]
pub fn hertz_sum(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 5] {
    let (xv, yv) = (_mm256_set1_pd(x), _mm256_set1_pd(y));
    let (kv, ktv) = (_mm256_set1_pd(kc), _mm256_set1_pd(1.5 * kc));
    let cage = (_mm256_set1_pd(balls.cage.0), _mm256_set1_pd(balls.cage.1));
    let mut acc = [_mm256_setzero_pd(); 5];
    for (cp4, sp4, g4) in balls.groups() {
        let (cv, sv) = turned(cage, load(cp4), load(sp4));
        let (dp, root) = contact(xv, yv, cv, sv, load(g4));
        let fi = _mm256_mul_pd(_mm256_mul_pd(kv, dp), root);
        let ki = _mm256_mul_pd(ktv, root);
        let (kc_, ks_) = (_mm256_mul_pd(ki, cv), _mm256_mul_pd(ki, sv));
        acc[0] = _mm256_fmadd_pd(fi, cv, acc[0]);
        acc[1] = _mm256_fmadd_pd(fi, sv, acc[1]);
        acc[2] = _mm256_fmadd_pd(kc_, cv, acc[2]);
        acc[3] = _mm256_fmadd_pd(kc_, sv, acc[3]);
        acc[4] = _mm256_fmadd_pd(ks_, sv, acc[4]);
    }
    acc.map(|a| pair_sum(a))
}

/// [`super::kernels::hertz_force`] four balls at a time.
#[target_feature(enable = "avx2,fma")]
pub fn hertz_force(x: f64, y: f64, kc: f64, balls: BallTable<'_>) -> [f64; 2] {
    let (xv, yv, kv) = (_mm256_set1_pd(x), _mm256_set1_pd(y), _mm256_set1_pd(kc));
    let cage = (_mm256_set1_pd(balls.cage.0), _mm256_set1_pd(balls.cage.1));
    let mut acc = [_mm256_setzero_pd(); 2];
    for (cp4, sp4, g4) in balls.groups() {
        let (cv, sv) = turned(cage, load(cp4), load(sp4));
        let (dp, root) = contact(xv, yv, cv, sv, load(g4));
        let fi = _mm256_mul_pd(_mm256_mul_pd(kv, dp), root);
        acc[0] = _mm256_fmadd_pd(fi, cv, acc[0]);
        acc[1] = _mm256_fmadd_pd(fi, sv, acc[1]);
    }
    acc.map(|a| pair_sum(a))
}
