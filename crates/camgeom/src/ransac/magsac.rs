//! The MAGSAC++ loss and weights for 2-dimensional residuals (a point's transfer error).
//!
//! Residuals of an inlier at noise scale sigma follow sigma times a chi distribution with 2
//! degrees of freedom, and an inlier at that scale lies within `kappa sigma` (kappa = the 0.99
//! quantile, 3.035). Marginalising over sigma uniform in `[0, sigma_max]` gives an inlier weight
//! (Barath et al. 2020, Eq. 6, here in closed form for 2 degrees of freedom)
//!
//! `w(s) = erfc(s / sqrt 2) - erfc(kappa / sqrt 2)` for `s = e / sigma_max < kappa`, 0 beyond,
//!
//! and the loss whose iteratively reweighted minimisation uses those weights, `rho'(s) = s w(s)`:
//!
//! `rho(s) = (s^2 - 1) / 2 erfc(s / sqrt 2) - s / sqrt(2 pi) exp(-s^2 / 2) + 1 / 2 - c s^2 / 2`
//! with `c = erfc(kappa / sqrt 2)`, constant from `kappa` on. Scores are `t^2 rho(s) / rho(kappa)`
//! (the units of the MSAC cost, so both compare to `t^2` per outlier).

use std::sync::OnceLock;

/// sqrt of the 0.99 quantile of chi-square with 2 degrees of freedom: sqrt(-2 ln 0.01).
pub(crate) const KAPPA: f64 = 3.034_854_258_770_293;

/// While sampling, MAGSAC marginalises the noise scale up to `1.5 threshold / kappa`: a
/// threshold at the noise level itself (photographs' matches are often noisier than the user
/// guesses) would cut the true model's support to its core and let a tight cluster of a few
/// matches win; the final refit re-estimates the scale, so a wider search costs no accuracy.
/// Measured on graf 1 to 4 (SIFT matches, median error 1.2 px): at a 1 px threshold, 1.0 finds
/// a wrong cluster, 1.5 the wall at 0.72 px; on graf 1 to 3, 1.5 still keeps a 5 px threshold
/// off the ledge below the wall (2 does not).
pub(crate) const SAMPLING_WIDENING: f64 = 1.5;

/// erfc to ~1e-7 relative (Numerical Recipes' Chebyshev fit `erfcc`).
pub(crate) fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let r = t
        * (-z * z - 1.265_512_23
            + t * (1.000_023_68
                + t * (0.374_091_96
                    + t * (0.096_784_18
                        + t * (-0.186_288_06
                            + t * (0.278_868_07 + t * (-1.135_203_98 + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77)))))))))
            .exp();
    if x >= 0.0 {
        r
    } else {
        2.0 - r
    }
}

fn tail() -> f64 {
    erfc(KAPPA / std::f64::consts::SQRT_2)
}

/// The weight `w(s)` normalised to 1 at s = 0.
pub(crate) fn weight(s: f64) -> f64 {
    if s.is_nan() || s >= KAPPA {
        return 0.0;
    }
    let c = tail();
    (erfc(s / std::f64::consts::SQRT_2) - c) / (1.0 - c)
}

fn rho(s: f64) -> f64 {
    let s = s.min(KAPPA);
    let c = tail();
    (s * s - 1.0) / 2.0 * erfc(s / std::f64::consts::SQRT_2) - s / (2.0 * std::f64::consts::PI).sqrt() * (-s * s / 2.0).exp() + 0.5
        - c * s * s / 2.0
}

/// Table entries over s^2 in [0, kappa^2].
const ENTRIES: usize = 1024;

/// `rho(s) / rho(kappa)` tabulated on s^2 for linear interpolation (the loss is smooth in s^2
/// away from 0, where it is ~ s^2 / 2: the table is exact to ~1e-6 of the outlier cost).
pub(crate) struct Table {
    v: Vec<f64>,
    /// `weight(s)` on the same grid (local optimisation reads it for every inlier).
    w: Vec<f64>,
    scale: f64,
}

pub(crate) fn table() -> &'static Table {
    static T: OnceLock<Table> = OnceLock::new();
    T.get_or_init(|| {
        // rho(0) is 0 up to the erfc approximation's 1e-7: subtracted so that a perfect fit costs 0.
        let (zero, top) = (rho(0.0), rho(KAPPA));
        let k2 = KAPPA * KAPPA;
        let v =
            (0..=ENTRIES + 1).map(|i| ((rho((i as f64 * k2 / ENTRIES as f64).min(k2).sqrt()) - zero) / (top - zero)).min(1.0)).collect();
        let w = (0..=ENTRIES + 1).map(|i| weight((i as f64 * k2 / ENTRIES as f64).sqrt())).collect();
        Table { v, w, scale: ENTRIES as f64 / k2 }
    })
}

impl Table {
    /// `weight(s)` for `s2 = s^2`, linearly interpolated (0 from kappa^2 on).
    #[inline(always)]
    pub fn weight(&self, s2: f64) -> f64 {
        let x = s2 * self.scale;
        if x.is_nan() || x >= ENTRIES as f64 {
            return 0.0;
        }
        let i = x as usize;
        let f = x - i as f64;
        self.w[i] + f * (self.w[i + 1] - self.w[i])
    }

    /// `rho(s) / rho(kappa)` for `s2 = s^2` (1 from kappa^2 on).
    #[inline(always)]
    pub fn loss(&self, s2: f64) -> f64 {
        let x = s2 * self.scale;
        if x.is_nan() || x >= ENTRIES as f64 {
            return 1.0;
        }
        let i = x as usize;
        let f = x - i as f64;
        self.v[i] + f * (self.v[i + 1] - self.v[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_is_the_integral_of_the_weights() {
        // erfc against known values.
        assert!((erfc(0.0) - 1.0).abs() < 1e-7 && (erfc(1.0) - 0.157_299_207).abs() < 1e-7 && (erfc(-1.0) - 1.842_700_793).abs() < 1e-7);
        // rho'(s) = s w(s) (unnormalised weight): central differences.
        let c = tail();
        for s in [0.1, 0.7, 1.5, 2.5] {
            let d = (rho(s + 1e-5) - rho(s - 1e-5)) / 2e-5;
            assert!((d - s * (erfc(s / std::f64::consts::SQRT_2) - c)).abs() < 1e-6, "{s}");
        }
        let t = table();
        assert_eq!(t.loss(0.0), 0.0);
        assert_eq!(t.loss(KAPPA * KAPPA * 1.01), 1.0);
        for s in [0.3, 1.0, 2.0, 3.0] {
            let err = (t.loss(s * s) - (rho(s) - rho(0.0)) / (rho(KAPPA) - rho(0.0))).abs();
            assert!(err < 1e-5, "{s}: {err}");
        }
        assert!((weight(0.0) - 1.0).abs() < 1e-6 && weight(KAPPA) == 0.0 && weight(1.0) > weight(2.0));
    }
}
