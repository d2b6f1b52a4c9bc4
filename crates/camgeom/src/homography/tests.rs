use super::*;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn truth() -> Matrix3<f64> {
    Matrix3::new(0.9, 0.05, 30.0, -0.08, 1.1, 12.0, 2e-4, -1e-4, 1.0)
}

fn map(h: &Matrix3<f64>, pts: &[[f64; 2]]) -> Vec<[f64; 2]> {
    apply_homography(h, pts).unwrap().0
}

fn max_dist(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    a.iter().zip(b).map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1])).fold(0.0, f64::max)
}

#[test]
fn four_points_exact_to_1e_9_px() {
    let src = [[0.0, 0.0], [799.0, 0.0], [799.0, 639.0], [0.0, 639.0]];
    let dst = map(&truth(), &src);
    let h = homography_from_4_points(&src, &dst).unwrap();
    // The exactness claim.
    assert!(max_dist(&map(&h, &src), &dst) < 1e-9);
    assert_eq!(h[(2, 2)], 1.0);
    // The ground truth itself (H[2,2] = 1) is recovered to float64 precision.
    assert!((h - truth()).norm() < 1e-9 * truth().norm());
}

#[test]
fn normalisation_prefers_h22_and_falls_back_to_frobenius() {
    let h = truth() * -3.0;
    assert_eq!(normalized(&h)[(2, 2)], 1.0);
    // Pixel (0, 0) mapped to infinity: H[2,2] = 0, so unit Frobenius norm, largest entry positive.
    let z = Matrix3::new(0.0, -2.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0);
    let n = normalized(&z);
    assert!((n.norm() - 1.0).abs() < 1e-15 && n[(0, 1)] > 0.0 && n[(2, 2)] == 0.0);
}

#[test]
fn degenerate_inputs_are_typed_errors() {
    let dst = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    let collinear = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [0.0, 5.0]];
    assert!(matches!(homography_from_4_points(&collinear, &dst), Err(Error::Degenerate(_))));
    assert!(matches!(fit_homography(&collinear, &dst), Err(Error::Degenerate(_))));
    let repeated = [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert!(matches!(homography_from_4_points(&repeated, &dst), Err(Error::Degenerate(_))));
    assert!(matches!(fit_homography(&dst[..3], &dst[..3]), Err(Error::NotEnoughPoints { .. })));
    let nan = [[0.0, 0.0], [f64::NAN, 0.0], [1.0, 1.0], [0.0, 1.0]];
    assert!(matches!(fit_homography(&nan, &dst), Err(Error::InvalidArgument { .. })));
    assert!(matches!(fit_homography(&dst, &dst[..3]), Err(Error::InvalidArgument { .. })));
    // Many points, all on one line: no homography.
    let line: Vec<[f64; 2]> = (0..20).map(|i| [i as f64, 2.0 * i as f64 + 1.0]).collect();
    let other: Vec<[f64; 2]> = (0..20).map(|i| [(i * i) as f64, i as f64]).collect();
    assert!(matches!(fit_homography(&line, &other), Err(Error::Degenerate(_))));
    assert!(matches!(fit_homography(&other, &line), Err(Error::Degenerate(_))));
    // Only 3 distinct points among 10.
    let three: Vec<[f64; 2]> = (0..10).map(|i| dst[i % 3]).collect();
    assert!(matches!(fit_homography(&three, &three), Err(Error::Degenerate(_))));
}

#[test]
fn least_squares_is_exact_on_exact_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let src: Vec<[f64; 2]> = (0..50).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..640.0)]).collect();
    let dst = map(&truth(), &src);
    let fit = fit_homography(&src, &dst).unwrap();
    // Refinement drives the transfer error to rounding level.
    assert!(fit.rms_error < 1e-9, "{}", fit.rms_error);
    assert!(max_dist(&map(&fit.dst_from_src, &src), &dst) < 1e-9);
}

fn noisy_with_outliers(seed: u64, n: usize, outlier_fraction: f64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Vec<bool>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let h = truth();
    let mut src = Vec::new();
    let mut dst = Vec::new();
    let mut truth_mask = Vec::new();
    for _ in 0..n {
        let p = [rng.random_range(0.0..800.0), rng.random_range(0.0..640.0)];
        let q = map(&h, &[p])[0];
        src.push(p);
        if rng.random_bool(outlier_fraction) {
            dst.push([rng.random_range(0.0..800.0), rng.random_range(0.0..640.0)]);
            truth_mask.push(false);
        } else {
            // Uniform noise in [-1, 1]^2: zero mean, easy to generate without extra crates.
            dst.push([q[0] + rng.random_range(-1.0..1.0), q[1] + rng.random_range(-1.0..1.0)]);
            truth_mask.push(true);
        }
    }
    (src, dst, truth_mask)
}

#[test]
fn ransac_finds_the_inliers_and_is_reproducible() {
    let (src, dst, mask) = noisy_with_outliers(5, 1000, 0.5);
    let opts = RansacOptions { threshold: 3.0, seed: 42, ..Default::default() };
    let fit = find_homography_ransac(&src, &dst, &opts).unwrap();
    let true_src: Vec<[f64; 2]> = src.iter().zip(&mask).filter(|(_, &m)| m).map(|(p, _)| *p).collect();
    let err = max_dist(&map(&fit.dst_from_src, &true_src), &map(&truth(), &true_src));
    // ~500 inliers with noise of std 0.58 px: the fitted map is within ~0.1 px; 0.5 is a failure.
    assert!(err < 0.5, "max error {err}");
    for (i, (&got, &want)) in fit.inliers.iter().zip(&mask).enumerate() {
        if want {
            assert!(got, "true inlier {i} rejected (noise <= sqrt 2 px < threshold)");
        }
    }
    assert!(fit.rms_error < 1.0 && fit.iterations < 1000, "{fit:?}");
    assert_eq!(find_homography_ransac(&src, &dst, &opts).unwrap(), fit);
}

#[test]
fn ransac_without_consensus_says_so() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let src: Vec<[f64; 2]> = (0..100).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..640.0)]).collect();
    let dst: Vec<[f64; 2]> = (0..100).map(|_| [rng.random_range(0.0..800.0), rng.random_range(0.0..640.0)]).collect();
    let opts = RansacOptions { threshold: 0.01, max_iterations: 200, ..Default::default() };
    assert!(matches!(find_homography_ransac(&src, &dst, &opts), Err(Error::NoConsensus(_))));
}

#[test]
fn apply_flags_points_at_infinity() {
    let h = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -2.0);
    let (out, ok) = apply_homography(&h, &[[2.0, 5.0], [1.0, 1.0]]).unwrap();
    assert!(!ok[0] && out[0][0].is_nan());
    assert!(ok[1] && out[1] == [-1.0, -1.0]);
    assert!(apply_homography(&Matrix3::zeros(), &[[0.0, 0.0]]).is_err());
}

proptest! {
    #[test]
    fn random_quadrilaterals_are_exact(c in proptest::collection::vec(-1000.0f64..1000.0, 16)) {
        let src = [[c[0], c[1]], [c[2], c[3]], [c[4], c[5]], [c[6], c[7]]];
        let dst = [[c[8], c[9]], [c[10], c[11]], [c[12], c[13]], [c[14], c[15]]];
        // Only well-spread configurations: near-collinear ones are refused by design.
        if let Ok(h) = homography_from_4_points(&src, &dst) {
            let (m, ok) = apply_homography(&h, &src).unwrap();
            for ((p, q), ok) in m.iter().zip(&dst).zip(ok) {
                prop_assert!(ok);
                // Conditioning grows as triples approach collinearity; 1e-6 px still bounds it here.
                prop_assert!((p[0] - q[0]).hypot(p[1] - q[1]) < 1e-6, "{:?} vs {:?}", p, q);
            }
        }
    }
}
