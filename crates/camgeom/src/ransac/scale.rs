//! The noise scale of a model's inliers from its residuals: expectation-maximisation of a
//! mixture of inliers (2-d Gaussian noise of scale sigma: residuals Rayleigh(sigma)) and
//! outliers spread uniformly over the disc of radius `radius` around each prediction (residual
//! density `2 e / radius^2`), on the residuals below `radius`.

/// EM iterations at most; it stops once sigma moves by less than 1e-3 of itself (the final
/// refit's radius needs no more: 1e-3 of sigma moves the cut by ~1e-3 px).
const ITERATIONS: usize = 20;

/// sigma of the inliers among squared residuals `e2` (those below `radius^2` are used),
/// starting from `start`; `None` with fewer than 3 residuals below `radius`.
pub(crate) fn noise_scale(e2: &[f64], radius: f64, start: f64) -> Option<f64> {
    let r2 = radius * radius;
    let sq: Vec<f64> = e2.iter().copied().filter(|&r| r < r2).collect();
    if sq.len() < 3 {
        return None;
    }
    let mut sigma = start.min(radius / 2.0);
    let mut frac = 0.5;
    for _ in 0..ITERATIONS {
        let s2 = sigma * sigma;
        // Truncated Rayleigh density on [0, radius): p_in = frac e / s2 exp(-e^2 / 2 s2) / norm
        // against p_out = (1 - frac) 2 e / radius^2; the factor e cancels in the posterior
        // p_in / (p_in + p_out) = x / (x + c), x = exp(-e^2 / 2 s2).
        let norm = 1.0 - (-r2 / (2.0 * s2)).exp();
        let c = (1.0 - frac) * 2.0 * s2 * norm / (r2 * frac);
        let k = -0.5 / s2;
        let (mut sw, mut swr2) = (0.0, 0.0);
        for &e2 in &sq {
            let x = (k * e2).exp();
            let g = if x + c > 0.0 { x / (x + c) } else { 0.0 };
            sw += g;
            swr2 += g * e2;
        }
        if sw.is_nan() || sw <= 1.0 {
            return None;
        }
        frac = (sw / sq.len() as f64).clamp(1e-3, 1.0 - 1e-9);
        let next = (swr2 / (2.0 * sw)).sqrt().max(1e-6 * radius);
        let done = (next - sigma).abs() < 1e-3 * sigma;
        sigma = next;
        if done {
            break;
        }
    }
    Some(sigma)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn finds_the_inlier_scale_among_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut e = Vec::new();
        for _ in 0..600 {
            // Rayleigh(0.5) by inversion.
            let u: f64 = rng.random_range(1e-12..1.0);
            e.push(0.5 * (-2.0 * u.ln()).sqrt());
        }
        for _ in 0..400 {
            // Uniform over a disc of radius 5: e = 5 sqrt(u).
            e.push(5.0 * rng.random_range(0.0f64..1.0).sqrt());
        }
        let e2: Vec<f64> = e.iter().map(|r| r * r).collect();
        let s = noise_scale(&e2, 5.0, 1.6).unwrap();
        // 600 samples: the scale is known to ~3%.
        assert!((s - 0.5).abs() < 0.05, "{s}");
    }
}
