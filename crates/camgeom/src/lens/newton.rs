//! The inversion machinery every lens shares: a safeguarded 2D Newton iteration (for maps with
//! tangential or prism terms), a bracketed 1D Newton iteration (for maps along a radius), and the
//! search for the first fold of a radial map (where it stops increasing), which bounds a lens's
//! valid domain in both directions.

const MAX_ITERATIONS: usize = 40;
const MAX_HALVINGS: usize = 30;

/// Solve g(x) = target by Newton's method from `start`, halving a step that does not reduce the
/// residual while the residual is above rounding level. Converged means the residual reached
/// rounding level (`tight`, or `loose` once no step improves it any more), the Jacobian
/// determinant at the root is positive and the root is `principal`: a root beyond a fold of g, or
/// one mirrored through the centre, is not the point the lens imaged and is refused.
#[inline]
pub fn newton2(
    target: [f64; 2],
    start: [f64; 2],
    g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2]),
    principal: impl Fn([f64; 2]) -> bool,
) -> Option<[f64; 2]> {
    newton2_root(target, start, g).filter(|x| principal(*x))
}

/// The iteration of [`newton2`], before the principal-region test.
#[inline]
fn newton2_root(target: [f64; 2], start: [f64; 2], g: impl Fn([f64; 2]) -> ([f64; 2], [[f64; 2]; 2])) -> Option<[f64; 2]> {
    let scale = 1.0 + target[0].abs().max(target[1].abs());
    let tight = 4.0 * f64::EPSILON * scale;
    let loose = 256.0 * f64::EPSILON * scale;
    let res = |v: [f64; 2]| [v[0] - target[0], v[1] - target[1]];
    let norm = |r: [f64; 2]| r[0].abs().max(r[1].abs());
    let det_of = |j: &[[f64; 2]; 2]| j[0][0] * j[1][1] - j[0][1] * j[1][0];
    let mut x = start;
    let (v, mut j) = g(x);
    let mut r = res(v);
    let mut rn = norm(r);
    for _ in 0..MAX_ITERATIONS {
        let det = det_of(&j);
        if rn <= tight {
            return (det > 0.0).then_some(x);
        }
        if !(det.is_finite() && det != 0.0) {
            return None;
        }
        let step = [(j[1][1] * r[0] - j[0][1] * r[1]) / det, (j[0][0] * r[1] - j[1][0] * r[0]) / det];
        let mut t = 1.0;
        let mut halvings = 0;
        loop {
            let xn = [x[0] - t * step[0], x[1] - t * step[1]];
            let (vn, jn) = g(xn);
            let rnew = res(vn);
            let rnn = norm(rnew);
            if rnn < rn {
                (x, j, r, rn) = (xn, jn, rnew, rnn);
                break;
            }
            if rn <= loose {
                // at rounding level no step can improve the residual: this is the root
                return (det > 0.0).then_some(x);
            }
            halvings += 1;
            if halvings > MAX_HALVINGS {
                // no descent along the Newton direction: a stationary point, no preimage here
                return None;
            }
            t *= 0.5;
        }
    }
    None
}

/// Solve f(t) = target for t in [0, hi] where f is increasing on [0, hi] with f(0) = 0
/// (`f_df` gives f and its derivative): Newton steps kept inside a bracket, which a step that
/// leaves it, or two steps that do not halve it, replace by bisection (geometric while the
/// bracket spans more than a factor 4, so far starts converge too); an unbounded `hi` is first
/// bracketed by doubling. To full float64 precision; `None` for a target outside [0, f(hi)] (no
/// preimage in the valid domain), a non-finite one, or no convergence.
#[inline]
pub fn invert_increasing(target: f64, start: f64, hi: f64, f_df: impl Fn(f64) -> (f64, f64)) -> Option<f64> {
    if !(target >= 0.0 && target.is_finite()) {
        return None;
    }
    if target == 0.0 {
        return Some(0.0);
    }
    let mut lo = 0.0;
    let mut up;
    if hi.is_finite() {
        let (fh, _) = f_df(hi);
        if target > fh {
            return None;
        }
        up = hi;
    } else {
        up = start.max(target).max(f64::MIN_POSITIVE);
        let mut doublings = 0;
        while f_df(up).0 < target {
            lo = up;
            up *= 2.0;
            doublings += 1;
            if doublings > 2100 {
                return None;
            }
        }
    }
    let mut t = if start > lo && start < up { start } else { 0.5 * (lo + up) };
    let mut width = up - lo;
    for i in 0..200 {
        let (f, df) = f_df(t);
        let r = f - target;
        if r.abs() <= 2.0 * f64::EPSILON * target {
            return Some(t);
        }
        if r > 0.0 {
            up = t;
        } else {
            lo = t;
        }
        if up - lo <= 4.0 * f64::EPSILON * up {
            return Some(0.5 * (lo + up));
        }
        let mut next = t - r / df;
        let slow = i % 2 == 1 && up - lo > 0.5 * width;
        if i % 2 == 1 {
            width = up - lo;
        }
        if !(next > lo && next < up) || slow {
            next = if lo > 0.0 && up > 4.0 * lo {
                (lo * up).sqrt()
            } else if lo == 0.0 && up > 1.0 {
                up / 4.0
            } else {
                0.5 * (lo + up)
            };
        }
        t = next;
    }
    None
}

/// The first t in (0, t_end] where `ok(t)` turns false, for a condition that holds near t = 0
/// (a radial map's slope and factor positive): sampled on a geometric grid from 1e-6 (steps of
/// 0.5%), then located by bisection to 1e-14 relative. `f64::INFINITY` (or `t_end` itself when it
/// is finite and the condition holds there) when it never turns false. A fold narrower than a
/// grid step can be missed; the inverse iterations still refuse points beyond it.
pub fn first_failure(t_end: f64, ok: impl Fn(f64) -> bool) -> f64 {
    const STEP: f64 = 1.005;
    let mut prev = 0.0;
    let mut t: f64 = 1e-6;
    let top = if t_end.is_finite() { t_end } else { 1e8 };
    loop {
        let tt = t.min(top);
        if !ok(tt) {
            let (mut lo, mut hi) = (prev, tt);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
                if hi - lo <= 1e-14 * hi {
                    break;
                }
            }
            return lo;
        }
        if tt >= top {
            return if t_end.is_finite() { t_end } else { f64::INFINITY };
        }
        prev = tt;
        t *= STEP;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn increasing_inverse_is_exact_and_bounded() {
        // f(t) = t (1 - 0.3 t^2) increases up to t = 1 / sqrt(0.9)
        let hi = 1.0 / 0.9f64.sqrt();
        let f = |t: f64| (t * (1.0 - 0.3 * t * t), 1.0 - 0.9 * t * t);
        for target in [1e-9, 0.1, 0.5, 0.7] {
            let t = invert_increasing(target, target, hi, f).unwrap();
            // rounding level on values ~1
            assert!((f(t).0 - target).abs() < 1e-15, "{target}");
        }
        assert!(invert_increasing(0.71, 0.71, hi, f).is_none());
        assert!(invert_increasing(-0.1, 0.1, hi, f).is_none());
        assert!(invert_increasing(f64::NAN, 0.1, hi, f).is_none());
    }

    #[test]
    fn first_failure_finds_the_fold() {
        let fold = first_failure(f64::INFINITY, |t| 1.0 - 0.9 * t * t > 0.0);
        assert!((fold - 1.0 / 0.9f64.sqrt()).abs() < 1e-12);
        assert_eq!(first_failure(f64::INFINITY, |_| true), f64::INFINITY);
        assert_eq!(first_failure(3.0, |_| true), 3.0);
    }
}
