//! Sine and cosine of one angle together, inlined, for the joint angles
//! of every chain (the planar pass, the spatial kinematics and the
//! inboard route) and the planar base angle: one home for the reduction
//! and the kernels, [`sincos`]. Inlined, it makes the chain loops free of
//! calls; against `libm::sincos` it saved 103 of 3 853 instructions per
//! 6-joint evaluation on the host and grew the software-float Cortex-M7
//! image by about 10 KB (docs/target.md has the budgets).
//!
//! # Range split
//!
//! ```text
//! |x| <= π/4                 kernels of x directly
//! π/4 < |x| <= REDUCE_LIMIT  x = n π/2 + (r + t),  |r + t| <= π/4 (about), then a
//!                            quarter-turn rotation by n mod 4:
//!                              0: ( s,  c)  1: ( c, -s)  2: (-s, -c)  3: (-c,  s)
//! otherwise (and NaN, ±inf)  libm::sincos
//! ```
//!
//! `REDUCE_LIMIT = 1e5` rad covers every joint angle the core sees (joint
//! angles are not wrapped, but a flight of 1e5 rad of one joint is not a
//! mission). The reduction (Cody–Waite) splits `π/2` into parts of 33
//! significant bits, `π/2 = P1 + P2 + P3 + P3t` (and `P1t = π/2 - P1`,
//! `P2t = π/2 - P1 - P2`), so that `n P1`, `n P2`, `n P3` are exact for
//! `|n| < 2^20` and `x - n P1` is exact: `n` is `x 2/π` rounded to the
//! nearest integer (adding and subtracting `1.5 2^52`, whose last
//! mantissa bits then hold `n` in two's complement: the quadrant), `r`
//! is formed from `P1, P1t` (π/2 to 86 bits), and again from `P2, P2t`
//! (119 bits) when the cancellation took more than 16 bits of `x`, and from
//! `P3, P3t` (152 bits) past 49 bits; `t` is the part of `x - n π/2`
//! below `r`'s last place.
//!
//! # Kernels, `|r| <= π/4`, `z = r²`
//!
//! ```text
//! sin(r + t) = r + r z S(z) + t (1 - z/2)
//! cos(r + t) = w + ((1 - w) - z/2) + (z² C(z) - r t),   w = 1 - z/2 rounded
//! ```
//!
//! `S` and `C` are degree-5 polynomials in `z` fitted by Chebyshev least
//! squares (50 digits) to `(sin r - r) / r³` and `(cos r - 1 + z/2) / z²`
//! on `z ∈ [0, 1.0001 (π/4)²]`, largest errors 2.0e-17 and 1.3e-18 (a
//! relative error below 2^-56 of `sin` and 2^-60 of `cos`). The cosine
//! recovers the rounding of `w` (`(1 - w) - z/2` is exact). By that error
//! budget (the fit, the rounding of `z`, the final addition) each result
//! is below one unit in the last place from the true value, as libm's
//! are, so the two are at most one unit apart: `tests/trig.rs` checks
//! that over a dense set (every angle it draws, the nearest doubles to
//! multiples of π/2 included). Signed zeros are not kept: `sincos(-0.0)`
//! gives `+0.0`.

/// `|x|` above which [`sincos`] hands over to `libm::sincos` (rad).
pub const REDUCE_LIMIT: f64 = 1e5;

/// `2/π`, rounded.
const FRAC_2_PI: f64 = f64::from_bits(0x3fe4_5f30_6dc9_c883);
/// The first 33 bits of `π/2`.
const PIO2_1: f64 = f64::from_bits(0x3ff9_21fb_5440_0000);
/// `π/2 - P1`, rounded.
const PIO2_1T: f64 = f64::from_bits(0x3dd0_b461_1a62_6331);
/// The next 33 bits of `π/2`.
const PIO2_2: f64 = f64::from_bits(0x3dd0_b461_1a60_0000);
/// `π/2 - P1 - P2`, rounded.
const PIO2_2T: f64 = f64::from_bits(0x3ba3_198a_2e03_7073);
/// The next 33 bits of `π/2`.
const PIO2_3: f64 = f64::from_bits(0x3ba3_198a_2e00_0000);
/// `π/2 - P1 - P2 - P3`, rounded.
const PIO2_3T: f64 = f64::from_bits(0x397b_839a_2520_49c1);
/// `1.5 2^52`: adding it rounds to an integer (round to nearest).
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// `S(z)`, lowest degree first.
const SIN_COEFFS: [f64; 6] = [
    f64::from_bits(0xbfc5_5555_5555_5555),
    f64::from_bits(0x3f81_1111_1111_0bb2),
    f64::from_bits(0xbf2a_01a0_19e8_3816),
    f64::from_bits(0x3ec7_1de3_7965_4304),
    f64::from_bits(0xbe5a_e600_aca9_2c64),
    f64::from_bits(0x3de5_e0b0_5bff_20f2),
];
/// `C(z)`, lowest degree first.
const COS_COEFFS: [f64; 6] = [
    f64::from_bits(0x3fa5_5555_5555_5555),
    f64::from_bits(0xbf56_c16c_16c1_6967),
    f64::from_bits(0x3efa_01a0_19f4_e9b4),
    f64::from_bits(0xbe92_7e4f_a17b_f139),
    f64::from_bits(0x3e21_eeb6_8cd2_2f56),
    f64::from_bits(0xbda9_07d8_f29f_e831),
];

/// `c[0] + z (c[1] + z (... + z c[5]))`.
#[inline(always)]
fn horner(c: &[f64; 6], z: f64) -> f64 {
    let [c0, c1, c2, c3, c4, c5] = *c;
    c0 + z * (c1 + z * (c2 + z * (c3 + z * (c4 + z * c5))))
}

/// `(sin, cos)` of `r + t` for `|r| <= π/4` (about) and `|t|` at most
/// half a unit in the last place of `r` (module doc); `t = None` is zero.
#[inline(always)]
fn kernels(r: f64, t: Option<f64>) -> (f64, f64) {
    let z = r * r;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    let sin_small = (z * r) * horner(&SIN_COEFFS, z);
    let cos_small = (z * z) * horner(&COS_COEFFS, z);
    let (sin_small, cos_small) = match t {
        Some(t) => (sin_small + t * w, cos_small - r * t),
        None => (sin_small, cos_small),
    };
    (r + sin_small, w + (((1.0 - w) - hz) + cos_small))
}

/// The biased exponent of `x`.
#[inline(always)]
fn exponent(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64
}

/// `x = n π/2 + r + t` for `π/4 < |x| <= REDUCE_LIMIT`: `(n mod 4, r,
/// t)` (module doc).
#[inline(always)]
fn reduce(x: f64) -> (u64, f64, f64) {
    let shifted = x * FRAC_2_PI + ROUNDER;
    let quadrant = shifted.to_bits() & 3;
    let n = shifted - ROUNDER;
    let ex = exponent(x);
    let mut r = x - n * PIO2_1;
    let mut w = n * PIO2_1T;
    let mut hi = r - w;
    if ex - exponent(hi) > 16 {
        let t = r;
        w = n * PIO2_2;
        r = t - w;
        w = n * PIO2_2T - ((t - r) - w);
        hi = r - w;
        if ex - exponent(hi) > 49 {
            let t = r;
            w = n * PIO2_3;
            r = t - w;
            w = n * PIO2_3T - ((t - r) - w);
            hi = r - w;
        }
    }
    (quadrant, hi, (r - hi) - w)
}

/// `(sin x, cos x)` (module doc): within one unit in the last place of
/// `libm::sincos(x)`, which it calls for `|x| > REDUCE_LIMIT`, NaN and
/// infinities (NaN results for those).
#[inline(always)]
pub fn sincos(x: f64) -> (f64, f64) {
    let ax = x.abs();
    if ax <= core::f64::consts::FRAC_PI_4 {
        return kernels(x, None);
    }
    if ax <= REDUCE_LIMIT {
        let (quadrant, r, t) = reduce(x);
        let (s, c) = kernels(r, Some(t));
        return match quadrant {
            0 => (s, c),
            1 => (c, -s),
            2 => (-s, -c),
            _ => (-c, s),
        };
    }
    // Beyond the limit, NaN and infinities.
    libm::sincos(x)
}
