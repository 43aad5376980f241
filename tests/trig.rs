//! `dsguard::trig::sincos` against `libm::sincos`, over a dense set of
//! angles: at most one unit in the last place apart, for sine and cosine
//! separately (zeros of either sign count as equal).
//!
//! * 2 000 000 angles uniform in `[-π, π]` (the joint angles of a run) and
//!   2 000 000 uniform in `[-1e5, 1e5]` (the reduced range);
//! * 200 000 angles with random exponents from 2^-1074 to 2^16;
//! * for every `n` with `|n π/2| <= 1e5`, the double nearest `n π/2` and
//!   its 4 neighbours each side (the worst cancellations of the
//!   reduction), and the same around `(n + 1/2) π/2`, the kernel's edge;
//! * `±π/4`, `±1e5` and the doubles next to them, and beyond the limit,
//!   NaN and infinities (identical to libm there).
//!
//! The largest distances and how many angles differ at all are printed
//! with `--nocapture`.

use dsguard::trig::{sincos, REDUCE_LIMIT};

mod planar_common;
use planar_common::Rng;

/// Position of `x` on the line of doubles (`-0.0` and `+0.0` both 0).
fn ordered(x: f64) -> i64 {
    let b = x.to_bits() as i64;
    if b < 0 {
        i64::MIN - b
    } else {
        b
    }
}

/// Units in the last place between `a` and `b`.
fn ulps(a: f64, b: f64) -> u64 {
    ordered(a).abs_diff(ordered(b))
}

#[derive(Default, Debug)]
struct Stats {
    angles: usize,
    max_sin: u64,
    max_cos: u64,
    differ: usize,
}

impl Stats {
    fn check(&mut self, x: f64) {
        let (s, c) = sincos(x);
        let (ls, lc) = libm::sincos(x);
        let (ds, dc) = (ulps(s, ls), ulps(c, lc));
        assert!(
            ds <= 1 && dc <= 1,
            "x = {x:e} ({:#x}): sin {s:e} vs {ls:e} ({ds} ulp), cos {c:e} vs {lc:e} ({dc} ulp)",
            x.to_bits()
        );
        self.max_sin = self.max_sin.max(ds);
        self.max_cos = self.max_cos.max(dc);
        self.differ += usize::from(ds + dc > 0);
        self.angles += 1;
    }
}

/// The double `k` steps along the line from `x`.
fn step(x: f64, k: i64) -> f64 {
    let o = ordered(x) + k;
    let b = if o < 0 { i64::MIN - o } else { o };
    f64::from_bits(b as u64)
}

#[test]
fn uniform_angles_within_one_ulp_of_libm() {
    let mut r = Rng(0x7419_0001);
    let mut st = Stats::default();
    for _ in 0..2_000_000 {
        st.check(r.u() * core::f64::consts::PI);
    }
    for _ in 0..2_000_000 {
        st.check(r.u() * REDUCE_LIMIT);
    }
    for _ in 0..200_000 {
        let e = r.range(-1074.0, 16.0).floor();
        st.check(r.u() * 2f64.powf(e));
    }
    println!("{st:#?}");
    assert_eq!(st.angles, 4_200_000);
}

#[test]
fn multiples_of_a_quarter_turn_within_one_ulp_of_libm() {
    let mut st = Stats::default();
    let half_pi = core::f64::consts::FRAC_PI_2;
    let n_max = (REDUCE_LIMIT / half_pi) as i64;
    for n in -n_max..=n_max {
        for offset in [0.0, 0.5] {
            let x0 = (n as f64 + offset) * half_pi;
            for k in -4..=4 {
                let x = step(x0, k);
                if x.abs() <= REDUCE_LIMIT {
                    st.check(x);
                }
            }
        }
    }
    println!("{st:#?}");
    assert!(st.angles > 1_100_000, "{} angles", st.angles);
}

#[test]
fn edges_and_beyond() {
    let mut st = Stats::default();
    for x0 in [core::f64::consts::FRAC_PI_4, REDUCE_LIMIT, 0.0] {
        for sign in [1.0, -1.0] {
            for k in -3..=3 {
                st.check(step(sign * x0, k));
            }
        }
    }
    // Beyond the limit the result is libm's own.
    for x in [REDUCE_LIMIT * 1.5, -3e7, 1e300, f64::MAX] {
        let (s, c) = sincos(x);
        let (ls, lc) = libm::sincos(x);
        assert_eq!(
            (s.to_bits(), c.to_bits()),
            (ls.to_bits(), lc.to_bits()),
            "{x:e}"
        );
    }
    for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let (s, c) = sincos(x);
        assert!(s.is_nan() && c.is_nan(), "{x}: {s} {c}");
    }
    println!("{st:#?}");
    assert_eq!(st.angles, 42);
}
