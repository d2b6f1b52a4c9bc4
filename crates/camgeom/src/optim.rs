//! A small dense Levenberg-Marquardt solver for nonlinear least squares.
//!
//! Minimises `cost(x) = 0.5 * sum_i r_i(x)^2` over `x` in R^n, for problems with a few dozen
//! parameters and any number of residuals (homography refinement, camera calibration, DLT
//! refinement). The caller supplies the residuals and their Jacobian (analytic, preferably) through
//! the [`LeastSquares`] trait; the solver forms the normal equations `J^T J h = -J^T r` densely
//! (n x n, so keep n small) and damps them as
//! `(J^T J + mu I) h = -J^T r`, with Nielsen's update of `mu` (H. B. Nielsen, "Damping parameter
//! in Marquardt's method", IMM-REP-1999-05; K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for
//! non-linear least squares problems", 2004, Algorithm 3.16):
//! - start: `mu = tau * max_j (J^T J)_jj`;
//! - accepted step (gain ratio `rho > 0`): `mu *= max(1/3, 1 - (2 rho - 1)^3)`, `nu = 2`;
//! - rejected step: `mu *= nu`, `nu *= 2`.
//!
//! It stops (see [`StopReason`]) when the gradient is small (`||J^T r||_inf <= gradient_tolerance`),
//! the step is small (`||h|| <= step_tolerance * (||x|| + step_tolerance)`), the cost no longer
//! decreases (relative decrease of an accepted step `<= cost_tolerance`), the cost is zero, or
//! after `max_iterations` iterations. Reaching the iteration limit is reported, not an error: the
//! caller decides whether the answer is good enough.

use crate::{Error, Result};
use nalgebra::{DMatrix, DVector};

/// A nonlinear least-squares problem: residuals `r(x)` (length [`num_residuals`]) of parameters
/// `x` (length [`num_params`]).
///
/// [`num_residuals`]: LeastSquares::num_residuals
/// [`num_params`]: LeastSquares::num_params
pub trait LeastSquares {
    /// Number of parameters n.
    fn num_params(&self) -> usize;
    /// Number of residuals m.
    fn num_residuals(&self) -> usize;
    /// Write `r(x)` into `residuals` (length m) and, when `jacobian` is given, the Jacobian
    /// `d r_i / d x_j` into it, column-major like nalgebra's `DMatrix` (length m * n, entry (i, j)
    /// at `j * m + i`): each parameter's column is contiguous, which makes `J^T J` a set of
    /// contiguous dot products.
    ///
    /// Return `false` when `x` lies outside the problem's domain (for example a point mapped to
    /// infinity); the solver then treats the step as a failed one and damps harder.
    fn evaluate(&self, x: &[f64], residuals: &mut [f64], jacobian: Option<&mut [f64]>) -> bool;
}

/// Options of [`levenberg_marquardt`]. The defaults suit well-scaled problems solved to float64
/// precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// At most this many iterations (each solves one damped system; rejected steps count).
    pub max_iterations: usize,
    /// Stop when the largest gradient component `|J^T r|_j` is at most this.
    pub gradient_tolerance: f64,
    /// Stop when the step length is at most `step_tolerance * (||x|| + step_tolerance)`.
    pub step_tolerance: f64,
    /// Stop when an accepted step lowers the cost by at most this fraction of it.
    pub cost_tolerance: f64,
    /// Initial damping relative to the largest diagonal entry of `J^T J` (Nielsen's tau).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions { max_iterations: 100, gradient_tolerance: 1e-12, step_tolerance: 1e-12, cost_tolerance: 1e-14, initial_damping: 1e-6 }
    }
}

/// Why [`levenberg_marquardt`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// The gradient `J^T r` fell below `gradient_tolerance` (a stationary point).
    Gradient,
    /// The step became shorter than `step_tolerance` relative to `x`.
    Step,
    /// An accepted step no longer lowered the cost by more than `cost_tolerance` (relative).
    Cost,
    /// The cost is exactly zero (an exact fit).
    ZeroCost,
    /// `max_iterations` was reached before any other criterion.
    MaxIterations,
}

/// What [`levenberg_marquardt`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmReport {
    /// Iterations made (damped systems solved, accepted or not).
    pub iterations: usize,
    /// Calls of [`LeastSquares::evaluate`].
    pub evaluations: usize,
    /// `0.5 * ||r||^2` at the starting point.
    pub initial_cost: f64,
    /// `0.5 * ||r||^2` at the returned point.
    pub cost: f64,
    /// Why the solver stopped.
    pub reason: StopReason,
}

impl StopReason {
    /// True unless the iteration limit was hit.
    pub fn converged(self) -> bool {
        self != StopReason::MaxIterations
    }
}

fn half_sq_norm(v: &[f64]) -> f64 {
    0.5 * v.iter().map(|a| a * a).sum::<f64>()
}

/// Dot product with four independent accumulators, so that the compiler can vectorise it.
#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let tail: f64 = ca.remainder().iter().zip(cb.remainder()).map(|(x, y)| x * y).sum();
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    acc[0] + acc[1] + acc[2] + acc[3] + tail
}

/// `J^T J` and `J^T r` from a column-major m x n Jacobian.
fn normal_equations(jac: &[f64], r: &[f64], n: usize, jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) {
    let m = r.len();
    for a in 0..n {
        let ca = &jac[a * m..(a + 1) * m];
        jtr[a] = dot(ca, r);
        for b in a..n {
            let v = dot(ca, &jac[b * m..(b + 1) * m]);
            jtj[(a, b)] = v;
            jtj[(b, a)] = v;
        }
    }
}

/// Minimise `0.5 * ||r(x)||^2` from the starting point `x` (overwritten with the solution).
///
/// Errors: `InvalidArgument` if `x` has the wrong length or a non-finite entry, or if the problem
/// cannot be evaluated at the starting point (or gives non-finite residuals there). Reaching
/// `max_iterations` is not an error: it is reported as [`StopReason::MaxIterations`], with `x` the
/// best point found.
pub fn levenberg_marquardt<P: LeastSquares + ?Sized>(problem: &P, x: &mut [f64], options: &LmOptions) -> Result<LmReport> {
    let n = problem.num_params();
    let m = problem.num_residuals();
    if x.len() != n {
        return Err(Error::invalid("x", format!("expected {n} parameters, got {}", x.len())));
    }
    if let Some(v) = x.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid("x", format!("expected finite parameters, found {v}")));
    }
    let mut r = vec![0.0; m];
    let mut jac = vec![0.0; m * n];
    let mut r_new = vec![0.0; m];
    let mut x_new = vec![0.0; n];
    let mut jtj = DMatrix::<f64>::zeros(n, n);
    let mut jtr = DVector::<f64>::zeros(n);

    let mut evaluations = 1;
    let finite = |jtj: &DMatrix<f64>, jtr: &DVector<f64>| jtj.iter().chain(jtr.iter()).all(|v| v.is_finite());
    if !problem.evaluate(x, &mut r, Some(&mut jac)) || r.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("x", "expected a starting point where the residuals are finite"));
    }
    let initial_cost = half_sq_norm(&r);
    let mut cost = initial_cost;
    let report = |iterations, evaluations, cost, reason| LmReport { iterations, evaluations, initial_cost, cost, reason };
    if cost == 0.0 {
        return Ok(report(0, evaluations, cost, StopReason::ZeroCost));
    }
    normal_equations(&jac, &r, n, &mut jtj, &mut jtr);
    // A non-finite Jacobian shows in J^T J (n^2 values, cheaper to scan than the m x n Jacobian).
    if !finite(&jtj, &jtr) {
        return Err(Error::invalid("x", "expected a starting point where the Jacobian is finite"));
    }
    let max_diag = (0..n).map(|j| jtj[(j, j)]).fold(0.0, f64::max);
    let mut mu = options.initial_damping * max_diag.max(f64::MIN_POSITIVE);
    let mut nu = 2.0;

    for iteration in 1..=options.max_iterations {
        if jtr.amax() <= options.gradient_tolerance {
            return Ok(report(iteration - 1, evaluations, cost, StopReason::Gradient));
        }
        let mut damped = jtj.clone();
        for j in 0..n {
            damped[(j, j)] += mu;
        }
        let Some(h) = damped.cholesky().map(|chol| -chol.solve(&jtr)) else {
            mu *= nu;
            nu *= 2.0;
            continue;
        };
        let x_norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if h.norm() <= options.step_tolerance * (x_norm + options.step_tolerance) {
            return Ok(report(iteration, evaluations, cost, StopReason::Step));
        }
        for j in 0..n {
            x_new[j] = x[j] + h[j];
        }
        evaluations += 1;
        let valid = problem.evaluate(&x_new, &mut r_new, None) && r_new.iter().all(|v| v.is_finite());
        let new_cost = if valid { half_sq_norm(&r_new) } else { f64::INFINITY };
        // Decrease predicted by the damped linear model: 0.5 h^T (mu h - J^T r).
        let predicted = 0.5 * h.dot(&(mu * &h - &jtr));
        let rho = (cost - new_cost) / predicted;
        if valid && rho > 0.0 && predicted > 0.0 {
            let decrease = cost - new_cost;
            x.copy_from_slice(&x_new);
            evaluations += 1;
            if !problem.evaluate(x, &mut r, Some(&mut jac)) {
                return Err(Error::NotConverged("the problem could not be evaluated at an accepted point".into()));
            }
            cost = half_sq_norm(&r);
            if cost == 0.0 {
                return Ok(report(iteration, evaluations, cost, StopReason::ZeroCost));
            }
            if decrease <= options.cost_tolerance * (cost + decrease) {
                return Ok(report(iteration, evaluations, cost, StopReason::Cost));
            }
            normal_equations(&jac, &r, n, &mut jtj, &mut jtr);
            if !finite(&jtj, &jtr) {
                return Err(Error::NotConverged("the Jacobian became non-finite".into()));
            }
            mu *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
            nu = 2.0;
        } else {
            mu *= nu;
            nu *= 2.0;
        }
    }
    Ok(report(options.max_iterations, evaluations, cost, StopReason::MaxIterations))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares: r = (10 (y - x^2), 1 - x); minimum 0 at (1, 1).
    struct Rosenbrock;
    impl LeastSquares for Rosenbrock {
        fn num_params(&self) -> usize {
            2
        }
        fn num_residuals(&self) -> usize {
            2
        }
        fn evaluate(&self, x: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) -> bool {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
            if let Some(j) = jac {
                j.copy_from_slice(&[-20.0 * x[0], -1.0, 10.0, 0.0]);
            }
            true
        }
    }

    /// y = a exp(-b t) + c sampled with a deterministic perturbation.
    struct ExpFit {
        t: Vec<f64>,
        y: Vec<f64>,
    }
    impl LeastSquares for ExpFit {
        fn num_params(&self) -> usize {
            3
        }
        fn num_residuals(&self) -> usize {
            self.t.len()
        }
        fn evaluate(&self, p: &[f64], r: &mut [f64], jac: Option<&mut [f64]>) -> bool {
            for (i, (&t, &y)) in self.t.iter().zip(&self.y).enumerate() {
                r[i] = p[0] * (-p[1] * t).exp() + p[2] - y;
            }
            if let Some(j) = jac {
                let m = self.t.len();
                for (i, &t) in self.t.iter().enumerate() {
                    let e = (-p[1] * t).exp();
                    j[i] = e;
                    j[m + i] = -p[0] * t * e;
                    j[2 * m + i] = 1.0;
                }
            }
            true
        }
    }

    #[test]
    fn rosenbrock_from_the_classic_start() {
        let mut x = [-1.2, 1.0];
        let rep = levenberg_marquardt(&Rosenbrock, &mut x, &LmOptions::default()).unwrap();
        // The minimum is exact and isolated: float64 reaches it to rounding.
        assert!((x[0] - 1.0).abs() < 1e-10 && (x[1] - 1.0).abs() < 1e-10, "{x:?} {rep:?}");
        assert!(rep.reason.converged(), "{rep:?}");
        assert!(rep.cost < 1e-20 && rep.cost < rep.initial_cost);
    }

    #[test]
    fn exponential_curve_fit_matches_the_noise_free_parameters() {
        let t: Vec<f64> = (0..50).map(|i| i as f64 * 0.1).collect();
        let y: Vec<f64> = t.iter().map(|&t| 2.5 * (-1.3 * t).exp() + 0.5).collect();
        let problem = ExpFit { t, y };
        let mut p = [1.0, 0.5, 0.0];
        let rep = levenberg_marquardt(&problem, &mut p, &LmOptions::default()).unwrap();
        // Noise-free data: the residual vanishes to rounding, so the parameters are exact to ~1e-9.
        for (got, want) in p.iter().zip([2.5, 1.3, 0.5]) {
            assert!((got - want).abs() < 1e-9, "{p:?} {rep:?}");
        }
    }

    #[test]
    fn noisy_curve_fit_reaches_a_stationary_point() {
        let t: Vec<f64> = (0..80).map(|i| i as f64 * 0.05).collect();
        // A fixed, zero-mean-ish perturbation of amplitude 0.01.
        let y: Vec<f64> =
            t.iter().enumerate().map(|(i, &t)| 2.0 * (-0.7 * t).exp() + 0.3 + 0.01 * ((i * 7919 % 13) as f64 - 6.0) / 6.0).collect();
        let problem = ExpFit { t, y };
        let mut p = [1.0, 1.0, 1.0];
        let rep = levenberg_marquardt(&problem, &mut p, &LmOptions::default()).unwrap();
        assert!(rep.reason.converged(), "{rep:?}");
        // At a minimum the gradient J^T r vanishes: check it independently of the solver.
        let mut r = vec![0.0; 80];
        let mut j = vec![0.0; 240];
        problem.evaluate(&p, &mut r, Some(&mut j));
        for c in 0..3 {
            let g: f64 = (0..80).map(|i| j[80 * c + i] * r[i]).sum();
            // Residuals are ~1e-2 and Jacobian entries <= 2, so 1e-9 is far below any real slope.
            assert!(g.abs() < 1e-9, "gradient {c} = {g}");
        }
        // The perturbation is small: parameters stay close to the generating ones.
        assert!((p[0] - 2.0).abs() < 0.05 && (p[1] - 0.7).abs() < 0.05 && (p[2] - 0.3).abs() < 0.05);
    }

    #[test]
    fn iteration_limit_is_reported_not_hidden() {
        let mut x = [-1.2, 1.0];
        let opts = LmOptions { max_iterations: 2, ..LmOptions::default() };
        let rep = levenberg_marquardt(&Rosenbrock, &mut x, &opts).unwrap();
        assert_eq!(rep.reason, StopReason::MaxIterations);
        assert_eq!(rep.iterations, 2);
        assert!(!rep.reason.converged());
    }

    #[test]
    fn bad_starting_points_are_refused() {
        let mut x = [f64::NAN, 1.0];
        assert!(matches!(levenberg_marquardt(&Rosenbrock, &mut x, &LmOptions::default()), Err(Error::InvalidArgument { .. })));
        let mut short = [1.0];
        assert!(levenberg_marquardt(&Rosenbrock, &mut short, &LmOptions::default()).is_err());
    }
}
