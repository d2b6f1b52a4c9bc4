//! A generic robust-estimation loop (RANSAC family) over any model described by [`Estimator`].
//!
//! The loop is MSAC with local optimisation (LO-RANSAC) and adaptive stopping:
//! - **Sampling**: `SAMPLE_SIZE` distinct data indices drawn uniformly by a ChaCha8 generator
//!   seeded from [`RansacOptions::seed`], so the same seed and data give the same answer on every
//!   machine.
//! - **Minimal fits**: [`Estimator::fit_minimal`] may refuse a degenerate sample (collinear
//!   points, a violated orientation constraint) by returning no model, or return several models
//!   (as a 7-point fundamental-matrix solver would); each is scored.
//! - **Scoring** (MSAC, Torr and Zisserman 2000): the cost of a model is
//!   `sum_i min(e_i^2, t^2)` with `e_i^2` = [`Estimator::residual_sq`] and `t` the threshold; lower
//!   is better. Unlike plain RANSAC's inlier count it prefers, among models with the same support,
//!   the one that fits the inliers best. Scoring stops early once the running cost exceeds the best.
//! - **Local optimisation** (Chum, Matas, Kittler 2003): each time a minimal sample gives a model
//!   better than every earlier minimal model, it is refitted by least squares
//!   ([`Estimator::fit_inliers`]) on its inliers, repeatedly while the cost falls; the result
//!   replaces the best model if its cost is lower. This is what brings the estimate to the least-squares optimum of the true inliers
//!   instead of the best of a few hundred 4-point guesses.
//! - **Adaptive stopping**: after each improvement the iteration budget becomes
//!   `log(1 - confidence) / log(1 - w^s)` (w = inlier fraction of the best model, s = sample size),
//!   bounded by `max_iterations`.
//! - **Final refit**: [`Estimator::refine`] (for example a geometric-error refinement) on the
//!   data within `refit_factor * threshold` of the best model, re-selecting them with the refined
//!   model until they no longer change (at most 3 rounds). The wider radius is deliberate: with the
//!   threshold at ~3 sigma about 1% of the true inliers lie beyond it, and dropping them *relative
//!   to the current model* biases the refit towards that model (the selection keeps the points that
//!   agree with it). Measured on 2000 homography pairs with 50% outliers and 1 px noise: refitting
//!   on the threshold's inliers ends 6% above the least-squares error of the true inliers, on
//!   1.5 x threshold within 0.5% of it. Uniform outliers rarely fall in the extra ring. The
//!   returned mask and RMS use the threshold itself.
//!
//! The hot loop (sampling, fitting, scoring) does not allocate.

use crate::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A model that RANSAC can estimate from data indexed `0..num_data()`.
pub trait Estimator {
    /// The estimated model (for a homography, the 3x3 matrix).
    type Model: Clone;
    /// Size of a minimal sample (4 for a homography).
    const SAMPLE_SIZE: usize;
    /// Number of data points.
    fn num_data(&self) -> usize;
    /// Fit the models determined by the minimal sample `sample` (`SAMPLE_SIZE` distinct indices)
    /// and push them onto `models` (given empty). Push nothing for a degenerate sample.
    fn fit_minimal(&self, sample: &[usize], models: &mut Vec<Self::Model>);
    /// Squared residual of datum `i` under `model`, in the units of the threshold squared.
    /// Return `f64::INFINITY` for a datum the model cannot explain at all (e.g. mapped behind the
    /// camera).
    fn residual_sq(&self, model: &Self::Model, i: usize) -> f64;
    /// `out[k] = residual_sq(model, start + k)` for a block of data. Override it with a loop the
    /// compiler can vectorise: scoring calls it on blocks of [`BLOCK`] data.
    fn residuals_sq(&self, model: &Self::Model, start: usize, out: &mut [f64]) {
        for (k, o) in out.iter_mut().enumerate() {
            *o = self.residual_sq(model, start + k);
        }
    }
    /// Least-squares fit to the data `inliers` (more than `SAMPLE_SIZE` of them), used for local
    /// optimisation. `None` if the fit fails.
    fn fit_inliers(&self, inliers: &[usize]) -> Option<Self::Model>;
    /// Final refinement of `model` on `inliers`; by default the least-squares fit.
    fn refine(&self, model: &Self::Model, inliers: &[usize]) -> Option<Self::Model> {
        let _ = model;
        self.fit_inliers(inliers)
    }
    /// Weighted least-squares fit (weights in [0, 1], one per index), for MAGSAC's local
    /// optimisation; by default the unweighted fit.
    fn fit_weighted(&self, idx: &[usize], weights: &[f64]) -> Option<Self::Model> {
        let _ = weights;
        self.fit_inliers(idx)
    }
    /// The probability that a datum unrelated to `model` has a residual below `threshold` by
    /// chance; `None` (the default) when unknown, which skips the significance test.
    fn chance_rate(&self, model: &Self::Model, threshold: f64) -> Option<f64> {
        let _ = (model, threshold);
        None
    }
}

/// Options of [`ransac`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacOptions {
    /// Inlier threshold `t` on the residual (not squared), in the residual's units (pixels for a
    /// homography). Also the truncation of the MSAC cost.
    pub threshold: f64,
    /// Probability of having drawn at least one all-inlier sample when the loop stops, in (0, 1).
    pub confidence: f64,
    /// Upper bound on the number of samples drawn (>= 1).
    pub max_iterations: usize,
    /// Refit each new best model on its inliers (LO-RANSAC).
    pub local_optimization: bool,
    /// Seed of the sampler.
    pub seed: u64,
    /// The final refit uses the data within `refit_factor * threshold` (>= 1; see the module
    /// documentation).
    pub refit_factor: f64,
    /// How models are scored and locally optimised.
    pub scoring: Scoring,
    /// Refuse a consensus unless the chance of one at least as large among the models tried,
    /// were the data unrelated to any model, is below this (in (0, 1]; 1 = no test). Only for
    /// estimators that can tell the chance rate ([`Estimator::chance_rate`]).
    pub significance: f64,
}

/// How [`ransac`] scores a model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scoring {
    /// Truncated quadratic `min(e^2, t^2)` (Torr and Zisserman 2000); least-squares local
    /// optimisation on the inliers; the final refit within `refit_factor * threshold`.
    Msac,
    /// Marginalised over the noise scale (MAGSAC++, Barath et al. 2020): the threshold is the
    /// largest residual an inlier may have, `sigma_max = threshold / kappa`; local optimisation by
    /// iteratively reweighted fits (sigma-consensus++); then the noise scale is estimated from the
    /// residuals and the final refit uses `min(threshold, kappa sigma)`, so that a generous
    /// threshold does not pull in a nearby second structure (see the module documentation).
    Magsac,
}

impl Default for RansacOptions {
    fn default() -> Self {
        RansacOptions {
            threshold: 3.0,
            confidence: 0.999,
            max_iterations: 10_000,
            local_optimization: true,
            seed: 0,
            refit_factor: 1.5,
            scoring: Scoring::Magsac,
            significance: 0.01,
        }
    }
}

impl RansacOptions {
    /// Refuse options outside their ranges, naming the option as the caller sees it.
    pub fn check(&self) -> Result<()> {
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return Err(Error::invalid("threshold", format!("expected a finite positive number, got {}", self.threshold)));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::invalid("confidence", format!("expected a number in (0, 1), got {}", self.confidence)));
        }
        if !(self.refit_factor >= 1.0 && self.refit_factor.is_finite()) {
            return Err(Error::invalid("refit_factor", format!("expected a finite number >= 1, got {}", self.refit_factor)));
        }
        if !(self.significance > 0.0 && self.significance <= 1.0) {
            return Err(Error::invalid("significance", format!("expected a number in (0, 1], got {}", self.significance)));
        }
        if self.max_iterations == 0 || self.max_iterations > MAX_ITERATIONS {
            return Err(Error::invalid("max_iterations", format!("expected 1 to {MAX_ITERATIONS} samples, got {}", self.max_iterations)));
        }
        Ok(())
    }
}

/// The most samples a robust fit may be asked to draw: about a minute of sampling for the
/// cheapest model on this class of machine. Beyond it a fit on data without a consensus (which
/// never shrinks its budget) would run for hours with no way to stop it from Python.
pub const MAX_ITERATIONS: usize = 10_000_000;

/// The outcome of [`ransac`].
#[derive(Debug, Clone, PartialEq)]
pub struct RansacResult<M> {
    /// The refined best model.
    pub model: M,
    /// `inliers[i]`: datum i has a residual below the threshold under `model`.
    pub inliers: Vec<bool>,
    /// Number of `true` entries of `inliers`.
    pub num_inliers: usize,
    /// Samples drawn.
    pub iterations: usize,
    /// Local optimisations run (new best minimal models found).
    pub local_optimizations: usize,
    /// Root mean square residual over the inliers, in the threshold's units.
    pub rms_error: f64,
    /// Cost of `model`: `sum_i min(e_i^2, t^2)` (MSAC) or `t^2 sum_i rho(e_i) / rho(t)` (MAGSAC).
    pub cost: f64,
}

/// Local optimisation stops once a refit lowers the cost by less than this fraction: the
/// remaining gain would not change the inlier set, and the final refit polishes the model anyway.
const LO_MIN_GAIN: f64 = 1e-3;

/// Data scored per call of [`Estimator::residuals_sq`]; the early exit is checked once per block.
pub const BLOCK: usize = 64;

mod magsac;
mod scale;
mod significance;

/// The per-datum cost of a squared residual, in the units of `t^2` (an outlier costs `t^2`).
#[derive(Clone, Copy)]
enum Loss {
    Msac { t2: f64 },
    Magsac { t2: f64, inv_sigma2: f64, table: &'static magsac::Table },
}

impl Loss {
    fn new(scoring: Scoring, threshold: f64) -> Loss {
        let t2 = threshold * threshold;
        match scoring {
            Scoring::Msac => Loss::Msac { t2 },
            Scoring::Magsac => {
                let sigma = threshold / magsac::KAPPA;
                Loss::Magsac { t2, inv_sigma2: 1.0 / (sigma * sigma), table: magsac::table() }
            }
        }
    }
    #[inline(always)]
    fn cost(&self, r2: f64) -> f64 {
        match *self {
            Loss::Msac { t2 } => r2.min(t2),
            Loss::Magsac { t2, inv_sigma2, table } => t2 * table.loss(r2 * inv_sigma2),
        }
    }
    fn t2(&self) -> f64 {
        match *self {
            Loss::Msac { t2 } | Loss::Magsac { t2, .. } => t2,
        }
    }
}

/// Cost of `model` and its inlier count (residual below the threshold); gives up (returning a
/// cost above `bound`) as soon as the running cost exceeds `bound`.
fn score<E: Estimator>(est: &E, model: &E::Model, loss: Loss, bound: f64) -> (f64, usize) {
    let mut buf = [0.0; BLOCK];
    let mut cost = 0.0;
    let mut count = 0;
    let t2 = loss.t2();
    let n = est.num_data();
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        let block = &mut buf[..len];
        est.residuals_sq(model, start, block);
        // Four partial sums: a single running sum is a chain of dependent additions.
        let mut part = [0.0; 4];
        let mut hits = [0usize; 4];
        let chunks = block.chunks_exact(4);
        for &r2 in chunks.remainder() {
            part[0] += loss.cost(r2);
            hits[0] += (r2 < t2) as usize;
        }
        for c in chunks {
            for k in 0..4 {
                part[k] += loss.cost(c[k]);
                hits[k] += (c[k] < t2) as usize;
            }
        }
        cost += (part[0] + part[1]) + (part[2] + part[3]);
        count += hits.iter().sum::<usize>();
        if cost > bound {
            return (f64::INFINITY, count);
        }
        start += len;
    }
    (cost, count)
}

fn collect_inliers<E: Estimator>(est: &E, model: &E::Model, t2: f64, out: &mut Vec<usize>) {
    collect_inliers_r2(est, model, t2, out, None);
}

/// The data with a squared residual below `t2`, and (with `r2`) those squared residuals.
fn collect_inliers_r2<E: Estimator>(est: &E, model: &E::Model, t2: f64, out: &mut Vec<usize>, mut r2: Option<&mut Vec<f64>>) {
    out.clear();
    if let Some(r2) = r2.as_deref_mut() {
        r2.clear();
    }
    let mut buf = [0.0; BLOCK];
    let n = est.num_data();
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        est.residuals_sq(model, start, &mut buf[..len]);
        for (k, &e2) in buf[..len].iter().enumerate() {
            if e2 < t2 {
                out.push(start + k);
                if let Some(r2) = r2.as_deref_mut() {
                    r2.push(e2);
                }
            }
        }
        start += len;
    }
}

fn residuals_sq<E: Estimator>(est: &E, model: &E::Model) -> Vec<f64> {
    let n = est.num_data();
    let mut out = vec![0.0; n];
    let mut start = 0;
    while start < n {
        let len = BLOCK.min(n - start);
        est.residuals_sq(model, start, &mut out[start..start + len]);
        start += len;
    }
    out
}

/// Samples needed so that an all-inlier sample has been drawn with probability `confidence`.
fn iterations_needed(confidence: f64, inlier_fraction: f64, sample_size: usize) -> f64 {
    let all_inliers = inlier_fraction.powi(sample_size as i32);
    if all_inliers >= 1.0 {
        return 1.0;
    }
    if all_inliers <= 0.0 {
        return f64::INFINITY;
    }
    ((1.0 - confidence).ln() / (-all_inliers).ln_1p()).ceil()
}

/// Local optimisation of a new best minimal model: MSAC refits on the inliers, MAGSAC refits
/// weighted by the marginalised inlier weights; while the cost falls (a few rounds in practice).
fn local_optimization<E: Estimator>(
    est: &E,
    loss: Loss,
    start: (E::Model, f64, usize),
    inliers: &mut Vec<usize>,
) -> (E::Model, f64, usize) {
    let (mut model, mut cost, mut count) = start;
    let t2 = loss.t2();
    let mut weights = Vec::new();
    for _ in 0..10 {
        let refit = match loss {
            Loss::Msac { .. } => {
                collect_inliers(est, &model, t2, inliers);
                est.fit_inliers(inliers)
            }
            Loss::Magsac { inv_sigma2, table, .. } => {
                // The squared residuals come with the inliers and become their weights in place.
                collect_inliers_r2(est, &model, t2, inliers, Some(&mut weights));
                weights.iter_mut().for_each(|w| *w = table.weight(*w * inv_sigma2));
                est.fit_weighted(inliers, &weights)
            }
        };
        let Some(refit) = refit else { break };
        let (c, k) = score(est, &refit, loss, cost);
        if c >= cost {
            break;
        }
        let converged = c > (1.0 - LO_MIN_GAIN) * cost;
        (model, cost, count) = (refit, c, k);
        if converged {
            break;
        }
    }
    (model, cost, count)
}

/// Robustly estimate a model: see the module documentation for the algorithm.
///
/// Errors: `NotEnoughPoints` with fewer than `SAMPLE_SIZE` data; `InvalidArgument` for options out
/// of range; `NoConsensus` if no sample gave a model, the best model is supported only by its
/// own minimal sample while more data exist, or its support is no larger than chance (see
/// [`RansacOptions::significance`]).
pub fn ransac<E: Estimator>(est: &E, options: &RansacOptions) -> Result<RansacResult<E::Model>> {
    options.check()?;
    let n = est.num_data();
    let s = E::SAMPLE_SIZE;
    if n < s {
        return Err(Error::not_enough("robust estimation", s, n));
    }
    let widen = if options.scoring == Scoring::Magsac { magsac::SAMPLING_WIDENING } else { 1.0 };
    let loss = Loss::new(options.scoring, options.threshold * widen);
    let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
    let mut sample = vec![0usize; s];
    let mut models: Vec<E::Model> = Vec::with_capacity(4);
    let mut inliers: Vec<usize> = Vec::with_capacity(n);
    let mut best: Option<(E::Model, f64, usize)> = None;
    let mut budget = options.max_iterations;
    let mut iterations = 0;
    let mut local_optimizations = 0;
    let mut best_sample_cost = f64::INFINITY;

    while iterations < budget {
        iterations += 1;
        for k in 0..s {
            sample[k] = loop {
                let i = rng.random_range(0..n);
                if !sample[..k].contains(&i) {
                    break i;
                }
            };
        }
        models.clear();
        est.fit_minimal(&sample, &mut models);
        for model in models.drain(..) {
            // Minimal models compete with the best *minimal* model so far, not with the locally
            // optimised best: a raw 4-point fit rarely beats a refitted model, and comparing
            // against that would stop local optimisation from ever exploring a second basin.
            let (cost, count) = score(est, &model, loss, best_sample_cost);
            if cost >= best_sample_cost {
                continue;
            }
            best_sample_cost = cost;
            let (mut model, mut cost, mut count) = (model, cost, count);
            if options.local_optimization && count > s {
                local_optimizations += 1;
                (model, cost, count) = local_optimization(est, loss, (model, cost, count), &mut inliers);
            }
            if best.as_ref().is_some_and(|b| b.1 <= cost) {
                continue;
            }
            let needed = iterations_needed(options.confidence, count as f64 / n as f64, s);
            budget = budget.min(needed.max(iterations as f64).min(usize::MAX as f64) as usize);
            best = Some((model, cost, count));
        }
    }

    let Some((mut model, mut cost, mut count)) = best else {
        return Err(Error::NoConsensus(format!("no non-degenerate sample in {iterations} iterations")));
    };
    if count <= s && n > s {
        return Err(Error::NoConsensus(format!(
            "the best model has only its {count} sample points within the threshold {}",
            options.threshold
        )));
    }
    // MAGSAC: move the model to the noise scale its residuals show (refits on the data within
    // kappa sigma, sigma re-estimated each time), which pulls it off a compromise with a nearby
    // second structure that the threshold admitted; then the final refit as MSAC's, on that
    // radius instead of the threshold.
    let mut radius = options.threshold;
    if options.scoring == Scoring::Magsac {
        for _ in 0..8 {
            // EM starts from the previous round's scale: the model moved little.
            let r = adapted_radius(est, &model, options.threshold, radius / magsac::KAPPA);
            // 3% of the radius changes the cut by a few hundredths of a pixel; the final refit
            // below polishes the model anyway, so the cheap least-squares fit moves it here.
            let settled = (r - radius).abs() <= 0.03 * radius;
            radius = r;
            collect_inliers(est, &model, radius * radius, &mut inliers);
            if inliers.len() <= s || settled {
                break;
            }
            let Some(refit) = est.fit_inliers(&inliers) else { break };
            model = refit;
        }
    }
    let user_t2 = options.threshold * options.threshold;
    let refit_t2 = (radius * options.refit_factor).powi(2);
    collect_inliers(est, &model, refit_t2, &mut inliers);
    for _ in 0..3 {
        let Some(refined) = est.refine(&model, &inliers) else { break };
        let before = inliers.clone();
        let (c, k) = score(est, &refined, loss, f64::INFINITY);
        if k < s {
            break;
        }
        (model, cost) = (refined, c);
        collect_inliers(est, &model, refit_t2, &mut inliers);
        if inliers == before {
            break;
        }
    }
    collect_inliers(est, &model, user_t2, &mut inliers);
    count = inliers.len();
    if let Some(p) = est.chance_rate(&model, options.threshold) {
        // Bonferroni over the models tried: a sample's own points fit it exactly.
        let tests = (iterations + local_optimizations).max(1) as f64;
        let ln_tail = significance::ln_binomial_tail(n - s, count.saturating_sub(s), p.clamp(0.0, 1.0));
        if tests.ln() + ln_tail > options.significance.ln() && n > s {
            return Err(Error::NoConsensus(format!(
                "{count} of {n} data within the threshold {} is no more than chance among {} models \
                 (each datum falls within it by chance with probability {p:.2e})",
                options.threshold, tests as usize
            )));
        }
    }
    let mut mask = vec![false; n];
    let mut sum_sq = 0.0;
    for &i in &inliers {
        mask[i] = true;
        sum_sq += est.residual_sq(&model, i);
    }
    let rms_error = if count > 0 { (sum_sq / count as f64).sqrt() } else { 0.0 };
    Ok(RansacResult { model, inliers: mask, num_inliers: count, iterations, local_optimizations, rms_error, cost })
}

/// `kappa sigma` with sigma the noise scale of `model`'s inliers, estimated on the residuals
/// within the threshold, then within twice the radius that scale implies when that is wider
/// (a threshold below the noise cuts off the inliers' tail, and the scale with it): at most
/// the threshold when the data show less noise than it allows, at most 4 thresholds otherwise.
/// `start`: the first guess of sigma.
fn adapted_radius<E: Estimator>(est: &E, model: &E::Model, threshold: f64, start: f64) -> f64 {
    let e = residuals_sq(est, model);
    let mut window = threshold;
    let mut radius = threshold;
    let mut guess = start;
    for _ in 0..4 {
        let Some(sigma) = scale::noise_scale(&e, window, guess) else { break };
        guess = sigma;
        radius = magsac::KAPPA * sigma;
        let wider = (2.0 * radius).min(4.0 * threshold);
        if wider <= window * 1.01 {
            break;
        }
        window = wider;
    }
    radius.min(4.0 * threshold)
}
