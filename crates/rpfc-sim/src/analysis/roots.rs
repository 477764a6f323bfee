//! Bracketed root finding: the Illinois variant of regula falsi, for the crossings of a
//! frequency response and for the exact delay margin.
//!
//! From a bracket `[a, b]` whose values have opposite signs (a value is "negative" or
//! "not negative"), the next point is the secant's root (bisection if that is not strictly
//! inside); the end point of the same sign is replaced, and when one end is kept twice its
//! value is halved (the Illinois step, which keeps the bracket shrinking from both sides:
//! superlinear, order about 1.44, against bisection's one bit per step). It stops when the
//! bracket's width is at most `tol` of its larger end, or at an exact zero.

/// The final bracket: `a` keeps the sign of the first `a`, `b` the other; `at_b` is what
/// the function returned with the value at `b` (`None` while `b` is the first one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bracket<T> {
    /// One end.
    pub a: f64,
    /// The other end.
    pub b: f64,
    /// The function's payload at `b`.
    pub at_b: Option<T>,
    /// `b` is an exact zero of the function.
    pub exact: bool,
}

/// The Illinois search on `[a, b]` (`fa`, `fb` of opposite signs) for a root of `f`, which
/// returns a value and a payload; `None` when `f` cannot be evaluated.
pub fn illinois<T>(
    (mut a, mut fa): (f64, f64),
    (mut b, mut fb): (f64, f64),
    tol: f64,
    mut f: impl FnMut(f64) -> Option<(f64, T)>,
) -> Option<Bracket<T>> {
    let negative_a = fa < 0.0;
    let mut at_b = None;
    let mut side = 0i8;
    for _ in 0..200 {
        if (b - a).abs() <= tol * a.abs().max(b.abs()).max(1e-300) {
            break;
        }
        let mut t = (a * fb - b * fa) / (fb - fa);
        if !(t > a.min(b) && t < a.max(b)) {
            t = 0.5 * (a + b);
        }
        let (v, payload) = f(t)?;
        if v == 0.0 {
            return Some(Bracket { a, b: t, at_b: Some(payload), exact: true });
        }
        if (v < 0.0) == negative_a {
            (a, fa) = (t, v);
            if side == -1 {
                fb *= 0.5;
            }
            side = -1;
        } else {
            (b, fb, at_b) = (t, v, Some(payload));
            if side == 1 {
                fa *= 0.5;
            }
            side = 1;
        }
    }
    Some(Bracket { a, b, at_b, exact: false })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_roots_to_the_tolerance_from_either_sign() {
        // cos x - x = 0 at the Dottie number, bracketed either way round
        let dottie = 0.739_085_133_215_160_6;
        let f = |x: f64| Some((x.cos() - x, ()));
        for (a, b) in [(0.0, 1.0), (1.0, 0.0)] {
            let mut n = 0;
            let r = illinois((a, f(a).unwrap().0), (b, f(b).unwrap().0), 1e-13, |x| {
                n += 1;
                f(x)
            })
            .unwrap();
            // to the tolerance, or ended on a point where the value is exactly zero
            assert!(r.exact || (r.a - r.b).abs() <= 1e-13 * r.a.abs().max(r.b.abs()), "{r:?}");
            assert!((r.b - dottie).abs() < 1e-13, "{r:?}");
            assert!(r.exact || (r.a - dottie).abs() < 1e-13, "{r:?}");
            // superlinear: far fewer steps than bisection's 44
            assert!(n <= 12, "{n} steps");
        }
        // an exact zero ends the search there
        let r = illinois((-1.0, -1.0), (3.0, 3.0), 1e-13, |x| Some((x, x))).unwrap();
        assert!(r.exact && r.b == 0.0 && r.at_b == Some(0.0), "{r:?}");
        // a function that cannot be evaluated
        assert!(illinois((0.0, -1.0), (1.0, 1.0), 1e-13, |_| None::<(f64, ())>).is_none());
    }
}
