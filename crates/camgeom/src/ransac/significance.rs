//! Is a consensus larger than chance? The number of false alarms of Moisan and Stival (2004): a
//! model supported by `k` of `n` data, each unrelated datum falling within the threshold with
//! probability `p`, is meaningful when `tests * P(Binomial(n - s, p) >= k - s)` is small, `tests`
//! being the models tried and `s` the sample size (a sample fits its own model exactly).

/// ln Gamma(x) for x > 0 (Lanczos, g = 7, 9 terms: ~1e-15 relative).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// ln P(Binomial(n, p) >= k).
pub(crate) fn ln_binomial_tail(n: usize, k: usize, p: f64) -> f64 {
    if k == 0 {
        return 0.0;
    }
    if k > n || p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return 0.0;
    }
    let (nf, lp, lq) = (n as f64, p.ln(), (-p).ln_1p());
    let ln_term = |j: usize| {
        let j = j as f64;
        ln_gamma(nf + 1.0) - ln_gamma(j + 1.0) - ln_gamma(nf - j + 1.0) + j * lp + (nf - j) * lq
    };
    // Sum from the largest term: terms decrease geometrically beyond the mode.
    let first = ln_term(k);
    let mut sum = 0.0;
    for j in k..=n {
        let t = ln_term(j) - first;
        sum += t.exp();
        if t < -40.0 {
            break;
        }
    }
    (first + sum.ln()).min(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn binomial_tail_matches_direct_sums() {
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-12);
        // P(Bin(10, 0.3) >= 4) = 0.3503892816.
        assert!((ln_binomial_tail(10, 4, 0.3).exp() - 0.350_389_281_6).abs() < 1e-9);
        // P(Bin(196, 4.4e-5) >= 1) = 1 - (1 - p)^196.
        let p = 4.4e-5;
        assert!((ln_binomial_tail(196, 1, p).exp() - (1.0 - (1.0 - p).powi(196))).abs() < 1e-12);
        assert_eq!(ln_binomial_tail(10, 0, 0.3), 0.0);
        assert_eq!(ln_binomial_tail(10, 11, 0.3), f64::NEG_INFINITY);
    }
}
