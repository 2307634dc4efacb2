//! A sine–cosine pair for arrays of angles, written so the compiler can
//! vectorise it, accurate to a few units in the last place for |x| < 1e5.
//!
//! The reduction is Cody–Waite in three parts of π/2; the kernels are the
//! Taylor series to x¹⁵ / x¹⁶ on [−π/4, π/4], whose truncation error there
//! (< 2e-19) is far below double precision. Only plain f64 arithmetic is
//! used, so results are the same on every run and thread count.

use std::f64::consts::FRAC_2_PI;

const PIO2_1: f64 = 1.570_796_326_734_125_6; // first 33 bits of π/2
const PIO2_2: f64 = 6.077_100_506_506_192e-11; // next 33 bits
const PIO2_3: f64 = 2.022_266_248_795_950_7e-21; // the rest

/// 1.5 · 2⁵²: adding it to |y| < 2⁵¹ rounds y to the nearest integer (ties to
/// even) and leaves that integer in the low bits of the sum.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// The integer nearest `y` (ties to even), as a float and as the low bits of
/// an integer, for |y| < 2⁵¹. Plain adds, where `f64::round` is a libm call on
/// baseline x86-64 that keeps loops around it from vectorising.
#[inline(always)]
pub fn round_with_bits(y: f64) -> (f64, u64) {
    let shifted = y + ROUNDER;
    (shifted - ROUNDER, shifted.to_bits())
}

/// sin and cos of `x`.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let (k, q) = round_with_bits(x * FRAC_2_PI);
    let r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3;
    let r2 = r * r;
    // sin r = r (1 − r²/3! + r⁴/5! − …), cos r = 1 − r²/2! + r⁴/4! − …
    let s = r
        * (1.0
            + r2 * (-1.0 / 6.0
                + r2 * (1.0 / 120.0
                    + r2 * (-1.0 / 5040.0
                        + r2 * (1.0 / 362_880.0
                            + r2 * (-1.0 / 39_916_800.0
                                + r2 * (1.0 / 6_227_020_800.0
                                    + r2 * (-1.0 / 1_307_674_368_000.0))))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0
                + r2 * (-1.0 / 720.0
                    + r2 * (1.0 / 40_320.0
                        + r2 * (-1.0 / 3_628_800.0
                            + r2 * (1.0 / 479_001_600.0
                                + r2 * (-1.0 / 87_178_291_200.0
                                    + r2 * (1.0 / 20_922_789_888_000.0))))))));
    // Quadrant k mod 4 rotates (s, c) by k·π/2: odd quadrants swap them,
    // and the sign bits flip for sin in quadrants 2, 3 and for cos in 1, 2.
    // Bit selection rather than branches, so the loop vectorises.
    let swap = (q & 1).wrapping_neg();
    let (sb, cb) = (s.to_bits(), c.to_bits());
    let sin_bits = (sb & !swap) | (cb & swap);
    let cos_bits = (cb & !swap) | (sb & swap);
    let sin_sign = (q & 2) << 62;
    let cos_sign = ((q + 1) & 2) << 62;
    (
        f64::from_bits(sin_bits ^ sin_sign),
        f64::from_bits(cos_bits ^ cos_sign),
    )
}

/// `sin[i], cos[i]` of `angles[i]` for every i.
pub fn sin_cos_slice(angles: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    for ((a, s), c) in angles.iter().zip(sin.iter_mut()).zip(cos.iter_mut()) {
        (*s, *c) = sin_cos(*a);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_the_standard_library() {
        let mut worst: f64 = 0.0;
        for i in 0..200_001 {
            let x = -1000.0 + 0.01 * i as f64 + 1e-7 * (i % 7) as f64;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst < 1e-15, "worst absolute error {worst:e}");
        let (s, c) = sin_cos(0.0);
        assert_eq!((s, c), (0.0, 1.0));
    }
}
