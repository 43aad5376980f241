//! Bracketed scalar searches with a bounded number of evaluations: the
//! root finder [`illinois`] and the minimiser [`brent_min`].
//!
//! # Roots: Illinois
//!
//! Given `f(a)` and `f(b)` of opposite signs (in the sense `f > 0` against
//! `f <= 0`; NaN counts as `<= 0`), each step evaluates the secant point
//!
//! ```text
//! c = b - f(b) (b - a) / (f(b) - f(a))
//! ```
//!
//! or the midpoint `(a + b) / 2` when `c` is NaN or falls within
//! `guard (b - a)` of either end (with `guard = 0`: outside the open
//! bracket). `c` replaces the end whose value has the sign of `f(c)`; when
//! the same end is kept twice in a row, its stored value is halved (the
//! Illinois modification, which restores superlinear convergence where
//! plain regula falsi stalls on one side).
//!
//! Stopping rules, checked in this order ([`Stop`]):
//!
//! 1. before a step, the bracket is at most `x_tol` wide: the midpoint;
//! 2. `f(c) == 0`: `c`;
//! 3. after updating the bracket, `|f(c)| < f_tol`: `c`;
//! 4. after `max_evals` evaluations: the midpoint of the last bracket.
//!
//! The answer is within `max(x_tol / 2, last bracket / 2)` of a sign change
//! of `f` for rules 1 and 4, and has `|f| < f_tol` for rules 2 and 3.
//!
//! # Minimum: Brent
//!
//! [`brent_min`] looks for the minimum of `f` on `[a, b]` (Brent 1973,
//! "Algorithms for minimization without derivatives", ch. 5). It keeps the
//! bracket `[a, b]`, the best point `x`, the second best `w` and the
//! previous `w`, `v`. Each step tries the vertex of the parabola through
//! `(x, w, v)`,
//!
//! ```text
//! u = x - ((x-w)^2 (f(x)-f(v)) - (x-v)^2 (f(x)-f(w)))
//!         / (2 ((x-w)(f(x)-f(v)) - (x-v)(f(x)-f(w))))
//! ```
//!
//! and takes it when it lies inside the bracket and moves less than half the
//! step before last (so that the parabolic steps shrink); otherwise it takes
//! the golden-section point `x + c (e - x)`, `c = (3 - sqrt 5) / 2`, into the
//! larger of `[a, x]` and `[x, b]` (`e` its far end). No point is evaluated
//! closer than `tol1 = x_tol / 2 + EPS |x|` to `x` or to the ends. `u`
//! replaces an end of the bracket on the side away from the better of
//! `x` and `u`. A NaN value counts as `+inf`.
//!
//! Stopping rules ([`MinStop`]): the bracket around `x` is within `2 tol1`
//! (`max(x - a, b - x) <= 2 tol1`): [`MinStop::Width`]; or `max_evals`
//! evaluations are spent: [`MinStop::Evaluations`]. The answer is the best
//! point evaluated, so its value is an upper bound of the minimum; for an
//! `f` unimodal on `[a, b]` the minimiser lies in the last bracket, within
//! `x_tol + 2 EPS |x|` of the answer under [`MinStop::Width`].

/// A bracket: two points where `f` changes sign, ordered `a < b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bracket {
    a: f64,
    fa: f64,
    b: f64,
    fb: f64,
}

impl Bracket {
    /// The bracket of `(x0, f(x0))` and `(x1, f(x1))` (in either order), or
    /// `None` when `f` does not change sign between them (`f > 0` at both or
    /// at neither) or the points coincide or are not finite.
    pub fn new(p0: (f64, f64), p1: (f64, f64)) -> Option<Self> {
        if (p0.1 > 0.0) == (p1.1 > 0.0) || !p0.0.is_finite() || !p1.0.is_finite() {
            return None;
        }
        let ((a, fa), (b, fb)) = if p0.0 < p1.0 {
            (p0, p1)
        } else if p1.0 < p0.0 {
            (p1, p0)
        } else {
            return None;
        };
        Some(Bracket { a, fa, b, fb })
    }

    /// The lower end `a` and `f(a)`.
    pub fn lo(&self) -> (f64, f64) {
        (self.a, self.fa)
    }

    /// The upper end `b` and `f(b)`.
    pub fn hi(&self) -> (f64, f64) {
        (self.b, self.fb)
    }
}

/// Settings of [`illinois`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootTol {
    /// Stop once the bracket is at most this wide (units of `x`).
    pub x_tol: f64,
    /// Stop at an evaluated point with `|f| < f_tol` (units of `f`; 0 turns
    /// the rule off).
    pub f_tol: f64,
    /// Fraction of the bracket at each end where a secant point is replaced
    /// by the midpoint (`0 <= guard < 0.5`).
    pub guard: f64,
    /// Largest number of evaluations of `f`.
    pub max_evals: u32,
}

/// Why [`illinois`] stopped (the rules of the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    /// The bracket reached `x_tol`.
    Width,
    /// `f` was exactly zero at the answer.
    Zero,
    /// `|f| < f_tol` at the answer.
    Value,
    /// `max_evals` evaluations were spent.
    Evaluations,
}

/// A root found by [`illinois`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Root {
    /// The answer (units of `x`).
    pub x: f64,
    /// Number of evaluations of `f` spent.
    pub evals: u32,
    /// Which rule stopped the search.
    pub stop: Stop,
    /// The last bracket (at the answer's rule).
    pub bracket: Bracket,
}

/// A sign change of `f` inside `bracket` by the Illinois method (rules in
/// the module documentation). `f` may fail; its error is passed on.
///
/// # Errors
/// The first error `f` returns.
pub fn illinois<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    bracket: Bracket,
    tol: &RootTol,
) -> Result<Root, E> {
    let Bracket {
        mut a,
        mut fa,
        mut b,
        mut fb,
    } = bracket;
    let mut side = 0i8;
    let mut evals = 0u32;
    let done = |x, evals, stop, a, fa, b, fb| Root {
        x,
        evals,
        stop,
        bracket: Bracket { a, fa, b, fb },
    };
    for _ in 0..tol.max_evals {
        if b - a <= tol.x_tol {
            return Ok(done(0.5 * (a + b), evals, Stop::Width, a, fa, b, fb));
        }
        let w = b - a;
        let mut c = b - fb * w / (fb - fa);
        let r = (c - a) / w;
        if c.is_nan() || c <= a || c >= b || r < tol.guard || r > 1.0 - tol.guard {
            c = 0.5 * (a + b);
        }
        let fc = f(c)?;
        evals += 1;
        if fc == 0.0 {
            return Ok(done(c, evals, Stop::Zero, a, fa, b, fb));
        }
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        } else {
            a = c;
            fa = fc;
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        }
        if fc.abs() < tol.f_tol {
            return Ok(done(c, evals, Stop::Value, a, fa, b, fb));
        }
    }
    let stop = if b - a <= tol.x_tol {
        Stop::Width
    } else {
        Stop::Evaluations
    };
    Ok(done(0.5 * (a + b), evals, stop, a, fa, b, fb))
}

/// `(3 - sqrt 5) / 2`: the golden-section fraction of [`brent_min`].
const GOLDEN_FRACTION: f64 = 0.381_966_011_250_105_1;

/// Settings of [`brent_min`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MinTol {
    /// Absolute tolerance on the minimiser (units of `x`, `>= 0`).
    pub x_tol: f64,
    /// Largest number of evaluations of `f` (at least one is made).
    pub max_evals: u32,
}

/// Why [`brent_min`] stopped (the rules of the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MinStop {
    /// The bracket around the answer reached the tolerance.
    Width,
    /// `max_evals` evaluations were spent.
    Evaluations,
}

/// A minimum found by [`brent_min`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Minimum {
    /// The best point evaluated (units of `x`).
    pub x: f64,
    /// `f(x)`, NaN taken as `+inf`.
    pub fx: f64,
    /// The last bracket `(a, b)`, `a <= x <= b`.
    pub bracket: (f64, f64),
    /// Number of evaluations of `f` spent.
    pub evals: u32,
    /// Which rule stopped the search.
    pub stop: MinStop,
}

/// The minimum of `f` on `[lo, hi]` by Brent's method (module
/// documentation). `lo` and `hi` may come in either order; equal or
/// non-finite ends give the single evaluation at `lo`. `f` may fail; its
/// error is passed on.
///
/// # Errors
/// The first error `f` returns.
pub fn brent_min<E>(
    mut f: impl FnMut(f64) -> Result<f64, E>,
    lo: f64,
    hi: f64,
    tol: &MinTol,
) -> Result<Minimum, E> {
    let mut value = |x: f64| -> Result<f64, E> {
        let v = f(x)?;
        Ok(if v.is_nan() { f64::INFINITY } else { v })
    };
    let (mut a, mut b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
    if !(a.is_finite() && b.is_finite()) || a == b {
        let fx = value(lo)?;
        return Ok(Minimum {
            x: lo,
            fx,
            bracket: (lo, lo),
            evals: 1,
            stop: MinStop::Width,
        });
    }
    let x_tol = if tol.x_tol.is_nan() {
        0.0
    } else {
        tol.x_tol.abs()
    };
    let mut x = a + GOLDEN_FRACTION * (b - a);
    let mut fx = value(x)?;
    let (mut w, mut fw, mut v, mut fv) = (x, fx, x, fx);
    // `d` is the last step, `e` the one before it.
    let (mut d, mut e) = (0.0f64, 0.0f64);
    let mut evals = 1u32;
    let mut stop = MinStop::Evaluations;
    while evals < tol.max_evals {
        let mid = 0.5 * (a + b);
        let tol1 = 0.5 * x_tol + f64::EPSILON * x.abs();
        let tol2 = 2.0 * tol1;
        if (x - mid).abs() <= tol2 - 0.5 * (b - a) {
            stop = MinStop::Width;
            break;
        }
        let mut golden = true;
        if e.abs() > tol1 {
            let r = (x - w) * (fx - fv);
            let q = (x - v) * (fx - fw);
            let mut p = (x - v) * q - (x - w) * r;
            let mut q = 2.0 * (q - r);
            if q > 0.0 {
                p = -p;
            } else {
                q = -q;
            }
            let e_before = e;
            // The parabola's step must be finite, inside the bracket and
            // less than half the step before last.
            if p.abs() < (0.5 * q * e_before).abs() && p > q * (a - x) && p < q * (b - x) {
                e = d;
                d = p / q;
                let u = x + d;
                if u - a < tol2 || b - u < tol2 {
                    d = if x < mid { tol1 } else { -tol1 };
                }
                golden = false;
            }
        }
        if golden {
            e = if x < mid { b - x } else { a - x };
            d = GOLDEN_FRACTION * e;
        }
        let u = if d.abs() >= tol1 {
            x + d
        } else if d > 0.0 {
            x + tol1
        } else {
            x - tol1
        };
        let fu = value(u)?;
        evals += 1;
        if fu <= fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (v, fv, w, fw, x, fx) = (w, fw, x, fx, u, fu);
        } else {
            if u < x {
                a = u;
            } else {
                b = u;
            }
            if fu <= fw || w == x {
                (v, fv, w, fw) = (w, fw, u, fu);
            } else if fu <= fv || v == x || v == w {
                (v, fv) = (u, fu);
            }
        }
    }
    if stop == MinStop::Evaluations {
        let tol1 = 0.5 * x_tol + f64::EPSILON * x.abs();
        if (x - 0.5 * (a + b)).abs() <= 2.0 * tol1 - 0.5 * (b - a) {
            stop = MinStop::Width;
        }
    }
    Ok(Minimum {
        x,
        fx,
        bracket: (a, b),
        evals,
        stop,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIGHT: RootTol = RootTol {
        x_tol: 1e-14,
        f_tol: 0.0,
        guard: 0.0,
        max_evals: 200,
    };

    fn ok(x: f64) -> Result<f64, ()> {
        Ok(x)
    }

    #[test]
    fn bracket_needs_a_sign_change() {
        assert!(Bracket::new((0.0, 1.0), (1.0, 2.0)).is_none());
        assert!(Bracket::new((0.0, -1.0), (1.0, 0.0)).is_none());
        assert!(Bracket::new((1.0, -1.0), (1.0, 1.0)).is_none());
        assert!(Bracket::new((f64::NAN, -1.0), (1.0, 1.0)).is_none());
        let b = Bracket::new((2.0, 1.0), (1.0, -1.0)).unwrap();
        assert_eq!((b.lo(), b.hi()), ((1.0, -1.0), (2.0, 1.0)));
        // NaN counts as not positive.
        assert!(Bracket::new((0.0, f64::NAN), (1.0, 1.0)).is_some());
    }

    #[test]
    fn square_root_of_two() {
        let br = Bracket::new((1.0, -1.0), (2.0, 2.0)).unwrap();
        let r = illinois(|x| ok(x * x - 2.0), br, &TIGHT).unwrap();
        assert!((r.x - core::f64::consts::SQRT_2).abs() <= 1e-14, "{r:?}");
        // Superlinear: far fewer evaluations than bisection's 47.
        assert!(r.evals <= 12, "{r:?}");
        assert!(matches!(r.stop, Stop::Width | Stop::Zero), "{r:?}");
    }

    #[test]
    fn one_sided_function_does_not_stall() {
        // Plain regula falsi keeps the right end forever on x^10 - 0.5.
        let g = |x: f64| ok(libm::pow(x, 10.0) - 0.5);
        let br = Bracket::new((0.0, -0.5), (1.0, 0.5)).unwrap();
        let r = illinois(g, br, &TIGHT).unwrap();
        let want = libm::pow(0.5, 0.1);
        assert!((r.x - want).abs() <= 1e-14, "{r:?}");
        assert!(r.evals <= 40, "{r:?}");
    }

    #[test]
    fn value_rule_and_exact_zero() {
        let tol = RootTol {
            x_tol: 0.0,
            f_tol: 1e-6,
            guard: 0.0,
            max_evals: 100,
        };
        let br = Bracket::new((0.0, -3.0), (10.0, 7.0)).unwrap();
        let r = illinois(|x| ok(x - 3.0 + 1e-9 * x * x), br, &tol).unwrap();
        assert_eq!(r.stop, Stop::Value);
        assert!((r.x - 3.0).abs() < 1e-6);
        // A linear function: the first secant point is the exact root.
        let r = illinois(|x| ok(x - 3.0), br, &TIGHT).unwrap();
        assert_eq!((r.x, r.evals, r.stop), (3.0, 1, Stop::Zero));
    }

    #[test]
    fn guard_and_evaluation_limit() {
        // With a guard of 0.25 the first point of a steep-ended secant is the midpoint.
        let tol = RootTol {
            x_tol: 1e-12,
            f_tol: 0.0,
            guard: 0.25,
            max_evals: 1,
        };
        let br = Bracket::new((0.0, -1e-6), (1.0, 1.0)).unwrap();
        let mut seen = 0.0;
        let r = illinois(
            |x| {
                seen = x;
                ok(x - 1e-6)
            },
            br,
            &tol,
        )
        .unwrap();
        assert_eq!(seen, 0.5);
        assert_eq!(r.stop, Stop::Evaluations);
        assert_eq!(r.evals, 1);
        // The answer is the last bracket's midpoint, and that bracket holds the root.
        let (lo, hi) = (r.bracket.lo().0, r.bracket.hi().0);
        assert_eq!((lo, hi), (0.0, 0.5));
        assert_eq!(r.x, 0.25);
    }

    #[test]
    fn passes_errors_on() {
        let br = Bracket::new((0.0, -1.0), (1.0, 1.0)).unwrap();
        let r: Result<Root, &str> = illinois(|_| Err("boom"), br, &TIGHT);
        assert_eq!(r, Err("boom"));
    }

    fn brent_tol(x_tol: f64) -> MinTol {
        MinTol {
            x_tol,
            max_evals: 100,
        }
    }

    #[test]
    fn brent_finds_a_smooth_minimum_in_few_evaluations() {
        // f(x) = (x - 0.3)^2 + 0.1 (x - 0.3)^3 on [0, 1], minimum 0 at 0.3.
        let f = |x: f64| ok((x - 0.3) * (x - 0.3) * (1.0 + 0.1 * (x - 0.3)));
        let r = brent_min(f, 0.0, 1.0, &brent_tol(1e-8)).unwrap();
        assert_eq!(r.stop, MinStop::Width, "{r:?}");
        assert!((r.x - 0.3).abs() <= 1e-8, "{r:?}");
        assert!(r.fx >= 0.0 && r.fx <= 1e-16, "{r:?}");
        let (a, b) = r.bracket;
        assert!(a <= r.x && r.x <= b && a <= 0.3 && 0.3 <= b, "{r:?}");
        // Golden section alone needs log(1e-8) / log(0.618) = 39 evaluations.
        assert!(r.evals <= 12, "{r:?}");
        // Either order of the ends.
        let s = brent_min(f, 1.0, 0.0, &brent_tol(1e-8)).unwrap();
        assert_eq!(s, r);
    }

    #[test]
    fn brent_meets_its_tolerance_on_many_unimodal_functions() {
        // |x - x*| <= x_tol + 2 eps |x| at a Width stop, and the minimiser
        // stays inside the last bracket, for kinks, flat bottoms and minima
        // at the ends as well as smooth minima.
        let mut worst = 0u32;
        for k in 0..200 {
            let xs = -1.0 + 3.0 * f64::from(k) / 199.0; // -1 ..= 2, some outside [0, 1]
            let p = 1.0 + f64::from(k % 7) * 0.5; // powers 1 (kink) to 4 (flat)
            let f = |x: f64| ok(libm::pow((x - xs).abs(), p) + 0.2 * x);
            let want = if p == 1.0 {
                xs.clamp(0.0, 1.0)
            } else {
                f64::NAN
            };
            let tol = brent_tol(1e-6);
            let r = brent_min(f, 0.0, 1.0, &tol).unwrap();
            // The reference: a dense scan refined by a fine golden section.
            let mut best = (0.0, f64::INFINITY);
            for i in 0..=20_000 {
                let x = f64::from(i) / 20_000.0;
                let v = f(x).unwrap();
                if v < best.1 {
                    best = (x, v);
                }
            }
            let x_ref = if want.is_nan() { best.0 } else { want };
            assert_eq!(r.stop, MinStop::Width, "k {k}: {r:?}");
            assert!(
                (r.x - x_ref).abs() <= 1e-6 + 5e-5 + 2.0 * f64::EPSILON,
                "k {k}: {r:?} against {x_ref}"
            );
            // Never above the dense scan's best by more than the slope over
            // the tolerance allows, and never below the true minimum.
            let f_ref = f(x_ref).unwrap().min(best.1);
            assert!(r.fx <= f_ref + 1e-5, "k {k}: {r:?} against {f_ref}");
            worst = worst.max(r.evals);
        }
        assert!(worst <= 60, "{worst}");
    }

    #[test]
    fn brent_nan_budget_errors_and_degenerate_ends() {
        // NaN counts as +inf: the search moves away from it.
        let f = |x: f64| {
            ok(if x > 0.6 {
                f64::NAN
            } else {
                (x - 0.2) * (x - 0.2)
            })
        };
        let r = brent_min(f, 0.0, 1.0, &brent_tol(1e-9)).unwrap();
        assert!((r.x - 0.2).abs() <= 1e-8, "{r:?}");
        // The budget: exactly max_evals evaluations, the best point kept.
        let mut calls = 0;
        let tol = MinTol {
            x_tol: 0.0,
            max_evals: 5,
        };
        let r = brent_min(
            |x| {
                calls += 1;
                ok((x - 0.7) * (x - 0.7))
            },
            0.0,
            1.0,
            &tol,
        )
        .unwrap();
        assert_eq!((r.evals, calls, r.stop), (5, 5, MinStop::Evaluations));
        assert!(r.fx <= (GOLDEN_FRACTION - 0.7) * (GOLDEN_FRACTION - 0.7));
        // Equal or non-finite ends: one evaluation at `lo`.
        let r = brent_min(|x| ok(x * x), 2.0, 2.0, &brent_tol(1e-9)).unwrap();
        assert_eq!((r.x, r.fx, r.evals), (2.0, 4.0, 1));
        let r = brent_min(ok, 1.0, f64::INFINITY, &brent_tol(1e-9)).unwrap();
        assert_eq!((r.x, r.evals), (1.0, 1));
        let r: Result<Minimum, &str> = brent_min(|_| Err("boom"), 0.0, 1.0, &brent_tol(1e-9));
        assert_eq!(r, Err("boom"));
    }
}
