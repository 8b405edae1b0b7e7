//! Sine and cosine together, branch-free, for FK's hot loop.
//!
//! `f64::sin_cos` calls libm's `sin` and `cos` one after the other; FK needs both for every
//! joint, and their calls dominate a 6-joint chain. This evaluates both from one range
//! reduction with fdlibm's kernel polynomials on [−π/4, π/4] (error under 1 ulp there), and
//! without branches, so a loop over joints vectorises. The reduction is Cody–Waite with a
//! 33-bit head of π/2: exact for |x| < 2²⁰·π/2, far beyond any joint angle. Tests compare it
//! with libm to 2 × 10⁻¹⁶.

// The fdlibm constants keep their published digits so they can be checked against the source.
#![allow(clippy::excessive_precision)]

/// π/2 split: `PIO2_HI` has 33 significant bits, so `k·PIO2_HI` is exact for |k| < 2²⁰.
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;

// fdlibm __kernel_sin coefficients
const S1: f64 = -1.666_666_666_666_663_243_48e-01;
const S2: f64 = 8.333_333_333_322_489_461_24e-03;
const S3: f64 = -1.984_126_982_985_794_931_34e-04;
const S4: f64 = 2.755_731_370_707_006_767_89e-06;
const S5: f64 = -2.505_076_025_340_686_341_95e-08;
const S6: f64 = 1.589_690_995_211_550_102_21e-10;
// fdlibm __kernel_cos coefficients
const C1: f64 = 4.166_666_666_666_660_190_37e-02;
const C2: f64 = -1.388_888_888_887_410_957_49e-03;
const C3: f64 = 2.480_158_728_947_672_941_78e-05;
const C4: f64 = -2.755_731_435_139_066_330_35e-07;
const C5: f64 = 2.087_572_321_298_174_827_90e-09;
const C6: f64 = -1.135_964_755_778_819_482_65e-11;

/// `(sin x, cos x)` for |x| < 10⁶ rad (beyond that, use `f64::sin_cos`).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // Round to nearest by the 1.5·2⁵² trick: `f64::round` is a libm call on baseline x86-64
    // (no SSE4.1 `roundsd`), which would cost as much as the polynomials.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let k = (x * TWO_OVER_PI + SHIFTER) - SHIFTER;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let z = r * r;
    let s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    // fdlibm's split keeps the 1 − z/2 part exact: w + ((1 − w) − hz) recovers its rounding.
    let c =
        w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    // Quadrant: x = k·π/2 + r.
    let q = (k as i64) & 3;
    let (s1, c1) = if q & 1 == 0 { (s, c) } else { (c, -s) };
    if q & 2 == 0 { (s1, c1) } else { (-s1, -c1) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_libm_over_joint_ranges() {
        let mut worst = 0.0f64;
        let n = 400_000;
        for i in 0..=n {
            let x = -20.0 + 40.0 * i as f64 / n as f64;
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
        }
        assert!(worst <= 2.3e-16, "worst {worst:e}");
    }

    #[test]
    fn exact_at_quadrant_boundaries_and_tiny_angles() {
        use std::f64::consts::{FRAC_PI_2, PI};
        for &x in &[
            0.0,
            -0.0,
            1e-300,
            1e-9,
            FRAC_PI_2,
            PI,
            -PI,
            3.0 * FRAC_PI_2,
            2.0 * PI,
        ] {
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() <= 2.3e-16 && (c - x.cos()).abs() <= 2.3e-16,
                "{x}"
            );
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
    }
}
