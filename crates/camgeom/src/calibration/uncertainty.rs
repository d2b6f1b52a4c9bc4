//! How good a fit is: RMS errors overall and per view, the per-axis pixel error (Bouguet's
//! `err_std`), sigma^2 = SSE / (2N - #params) that scales (J^T J)^-1 into a covariance, and the
//! corners and views that stand out.

/// Quality of a reprojection fit.
#[derive(Debug, Clone, PartialEq)]
pub struct FitQuality {
    /// sqrt(SSE / N) over all N points: the RMS length of the residual vectors (pixels), as
    /// cv2.calibrateCamera's return value.
    pub rms: f64,
    /// The same per view.
    pub per_view_rms: Vec<f64>,
    /// Standard deviation of the x and of the y residuals (pixels, normalised by N - 1): the
    /// "pixel error" Bouguet's toolbox prints.
    pub pixel_error_std: [f64; 2],
    /// sqrt(SSE / (2N - #free parameters)): the residual standard deviation per coordinate that
    /// scales (J^T J)^-1 into the parameters' covariance.
    pub sigma: f64,
    /// Per view and corner: the residual is longer than `corner_threshold` pixels.
    pub corner_outliers: Vec<Vec<bool>>,
    /// The corner threshold used: `corner_outlier_sigmas` robust standard deviations (1.4826
    /// times the median absolute residual coordinate).
    pub corner_threshold: f64,
    /// Per view: its RMS is more than `view_outlier_ratio` times the median per-view RMS.
    pub view_outliers: Vec<bool>,
}

/// Quality of residuals `res` (per view, per point) of a fit with `n_params` free parameters.
pub fn fit_quality(res: &[Vec<[f64; 2]>], n_params: usize, corner_outlier_sigmas: f64, view_outlier_ratio: f64) -> FitQuality {
    let n: usize = res.iter().map(Vec::len).sum();
    let sse: f64 = res.iter().flatten().map(|r| r[0] * r[0] + r[1] * r[1]).sum();
    let per_view_rms: Vec<f64> =
        res.iter().map(|v| (v.iter().map(|r| r[0] * r[0] + r[1] * r[1]).sum::<f64>() / v.len().max(1) as f64).sqrt()).collect();
    let mut pixel_error_std = [0.0; 2];
    for (axis, s) in pixel_error_std.iter_mut().enumerate() {
        let mean = res.iter().flatten().map(|r| r[axis]).sum::<f64>() / n as f64;
        let ss: f64 = res.iter().flatten().map(|r| (r[axis] - mean).powi(2)).sum();
        *s = (ss / (n as f64 - 1.0).max(1.0)).sqrt();
    }
    let dof = (2 * n).saturating_sub(n_params).max(1);
    let mut abs: Vec<f64> = res.iter().flatten().flat_map(|r| [r[0].abs(), r[1].abs()]).collect();
    let robust_sigma = 1.4826 * median(&mut abs);
    let corner_threshold = corner_outlier_sigmas * robust_sigma;
    let corner_outliers = res.iter().map(|v| v.iter().map(|r| r[0].hypot(r[1]) > corner_threshold).collect()).collect();
    let mut sorted = per_view_rms.clone();
    let med = median(&mut sorted);
    let view_outliers = per_view_rms.iter().map(|&r| r > view_outlier_ratio * med).collect();
    FitQuality {
        rms: (sse / n.max(1) as f64).sqrt(),
        per_view_rms,
        pixel_error_std,
        sigma: (sse / dof as f64).sqrt(),
        corner_outliers,
        corner_threshold,
        view_outliers,
    }
}

fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        0.5 * (v[m - 1] + v[m])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flags_the_odd_corner_and_view() {
        let mut res: Vec<Vec<[f64; 2]>> = (0..5)
            .map(|v| (0..40).map(|i| [0.1 * ((i * 7 + v) % 5) as f64 - 0.2, 0.1 * ((i * 3 + v) % 5) as f64 - 0.2]).collect())
            .collect();
        res[2][7] = [1.2, -0.8];
        for r in res[4].iter_mut() {
            r[0] *= 4.0;
            r[1] *= 4.0;
        }
        let q = fit_quality(&res, 10, 5.0, 2.0);
        assert!(q.corner_outliers[2][7]);
        assert_eq!(q.corner_outliers[..4].iter().flatten().filter(|&&b| b).count(), 1);
        assert_eq!(q.view_outliers, vec![false, false, false, false, true]);
        assert!(q.sigma > q.rms / 2f64.sqrt());
    }
}
