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
    let mut xs = vec![0.0; sq.len()];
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
        // The exponentials in a loop of their own, which the compiler vectorises (libm's exp
        // one call at a time was a tenth of a robust homography fit).
        exponentials(k, &sq, &mut xs);
        let (mut sw, mut swr2) = (0.0, 0.0);
        for (&x, &e2) in xs.iter().zip(&sq) {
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

/// `xs[i] = exp_nonpositive(k e2[i])`, in AVX2's 4 lanes where the CPU has them (the same
/// bits: no fused operations), else in the baseline's 2.
fn exponentials(k: f64, e2: &[f64], xs: &mut [f64]) {
    #[inline(always)]
    fn lanes(k: f64, e2: &[f64], xs: &mut [f64]) {
        for (x, &e) in xs.iter_mut().zip(e2) {
            *x = exp_nonpositive(k * e);
        }
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn lanes_avx2(k: f64, e2: &[f64], xs: &mut [f64]) {
        lanes(k, e2, xs)
    }
    #[cfg(target_arch = "x86_64")]
    if crate::simd::Isa::best() == crate::simd::Isa::Avx2 {
        // SAFETY: AVX2 is available on this CPU.
        return unsafe { lanes_avx2(k, e2, xs) };
    }
    lanes(k, e2, xs)
}

/// e^x for x <= 0 (and NaN for NaN) within 4 ulp of `f64::exp`, in operations that vectorise on
/// any x86-64 (no libm call, no rounding instruction): x = n ln 2 + r with |r| <= ln 2 / 2, e^r
/// by its Taylor series to r^13 (the remainder is below 1e-17 relative), times 2^n from the
/// exponent bits. Below -708, where 2^n would leave the normal range, the result is e^-708
/// (1e-308): as good as 0 to every use here.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64) -> f64 {
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 * 2^52: adding it rounds to an integer held in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let x = if x < -708.0 { -708.0 } else { x };
    let t = x * std::f64::consts::LOG2_E + SHIFT;
    let n = t - SHIFT;
    let r = (x - n * LN2_HI) - n * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    for d in [479_001_600.0, 39_916_800.0, 3_628_800.0, 362_880.0, 40_320.0, 5_040.0, 720.0, 120.0, 24.0, 6.0, 2.0, 1.0, 1.0] {
        p = p * r + 1.0 / d;
    }
    let bits = (t.to_bits().wrapping_sub(SHIFT.to_bits()) as i64 + 1023) << 52;
    p * f64::from_bits(bits as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_exponential_is_within_four_ulp_of_std() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let xs = (0..20_000).map(|_| -rng.random_range(0.0f64..1.0).powi(3) * 700.0).chain([
            0.0,
            -0.0,
            -1e-300,
            -0.5 * std::f64::consts::LN_2,
            -700.0,
        ]);
        for x in xs {
            let (a, b) = (exp_nonpositive(x), x.exp());
            // The reduction and the series round a few times; std's exp is within 1 ulp itself.
            assert!((a - b).abs() <= 4.0 * f64::EPSILON * b, "{x}: {a} vs {b}");
        }
        assert!(exp_nonpositive(-1e6) > 0.0 && exp_nonpositive(-1e6) < 1e-307);
        // The vector loop gives the scalar function's bits.
        let e2: Vec<f64> = (0..103).map(|i| i as f64 * 0.37).collect();
        let mut xs = vec![0.0; e2.len()];
        exponentials(-0.8, &e2, &mut xs);
        assert!(xs.iter().zip(&e2).all(|(x, e)| x.to_bits() == exp_nonpositive(-0.8 * e).to_bits()));
        assert!(exp_nonpositive(f64::NAN).is_nan());
    }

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
