use super::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// `ref_from_image` of six overlapping views of a plane: a 3 x 2 grid of 640 x 480 views with
/// perspective, rotation and scale, overlapping by about a third.
pub(crate) fn six_views() -> Vec<Matrix3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..6)
        .map(|k| {
            let (r, c) = ((k / 3) as f64, (k % 3) as f64);
            let a: f64 = rng.random_range(-0.08..0.08);
            let s: f64 = rng.random_range(0.9..1.1);
            let (p, q): (f64, f64) = (rng.random_range(-2e-4..2e-4), rng.random_range(-2e-4..2e-4));
            Matrix3::new(s * a.cos(), -s * a.sin(), c * 420.0, s * a.sin(), s * a.cos(), r * 320.0, p, q, 1.0)
        })
        .collect()
}

/// Correspondences between every pair of views that overlap: plane points seen by both, with
/// Gaussian noise of `sigma` pixels and a fraction `outliers` of random pairs.
pub(crate) fn correspondences(
    hs: &[Matrix3<f64>],
    size: (usize, usize),
    sigma: f64,
    outliers: f64,
    seed: u64,
) -> Vec<(usize, usize, Vec<[f64; 2]>, Vec<[f64; 2]>)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (size.0 as f64, size.1 as f64);
    let gauss = |rng: &mut ChaCha8Rng| {
        let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random());
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    };
    let map = |m: &Matrix3<f64>, p: [f64; 2]| {
        let q = m * nalgebra::Vector3::new(p[0], p[1], 1.0);
        [q.x / q.z, q.y / q.z]
    };
    let mut out = Vec::new();
    for i in 0..hs.len() {
        for j in i + 1..hs.len() {
            let j_from_i = hs[j].try_inverse().unwrap() * hs[i];
            let (mut a, mut b) = (Vec::new(), Vec::new());
            for _ in 0..4000 {
                let p = [rng.random_range(0.0..w), rng.random_range(0.0..h)];
                let q = map(&j_from_i, p);
                if !(q[0] >= 0.0 && q[1] >= 0.0 && q[0] < w && q[1] < h) {
                    continue;
                }
                a.push([p[0] + sigma * gauss(&mut rng), p[1] + sigma * gauss(&mut rng)]);
                b.push([q[0] + sigma * gauss(&mut rng), q[1] + sigma * gauss(&mut rng)]);
                if a.len() == 300 {
                    break;
                }
            }
            if a.len() < 30 {
                continue;
            }
            let bad = (a.len() as f64 * outliers) as usize;
            for k in 0..bad {
                b[k] = [rng.random_range(0.0..w), rng.random_range(0.0..h)];
            }
            out.push((i, j, a, b));
        }
    }
    out
}

fn as_matches(c: &[(usize, usize, Vec<[f64; 2]>, Vec<[f64; 2]>)]) -> Vec<Matches<'_>> {
    c.iter().map(|(i, j, a, b)| Matches { i: *i, j: *j, points_i: a, points_j: b }).collect()
}

/// The largest distance, over a grid of pixels of image i that land in image j, between where
/// `est` and `truth` send them into j (pixels of j).
fn relative_error(est: &[Option<Matrix3<f64>>], truth: &[Matrix3<f64>], i: usize, j: usize, size: (usize, usize)) -> Option<f64> {
    let (ei, ej) = (est[i]?, est[j]?);
    let e = ej.try_inverse().unwrap() * ei;
    let t = truth[j].try_inverse().unwrap() * truth[i];
    let mut worst: Option<f64> = None;
    for y in (0..size.1).step_by(20) {
        for x in (0..size.0).step_by(20) {
            let p = nalgebra::Vector3::new(x as f64, y as f64, 1.0);
            let (a, b) = (t * p, e * p);
            let (ta, tb) = ([a.x / a.z, a.y / a.z], [b.x / b.z, b.y / b.z]);
            if ta[0] < 0.0 || ta[1] < 0.0 || ta[0] >= size.0 as f64 || ta[1] >= size.1 as f64 {
                continue;
            }
            let d = (ta[0] - tb[0]).hypot(ta[1] - tb[1]);
            worst = Some(worst.map_or(d, |w: f64| w.max(d)));
        }
    }
    worst
}

#[test]
fn six_views_of_a_plane_are_recovered_within_a_pixel_where_they_overlap() {
    let truth = six_views();
    let size = (640, 480);
    let sizes = vec![size; 6];
    let c = correspondences(&truth, size, 0.7, 0.3, 5);
    let m = as_matches(&c);
    let a = align(&sizes, &m, &AlignOptions::default()).unwrap();
    assert!(a.left_out.is_empty(), "{:?}", a.left_out);
    // The centre of the 3 x 2 grid's tree: one of the middle column.
    assert!(a.reference == 1 || a.reference == 4, "reference {}", a.reference);
    assert!(a.rms < 1.0, "rms {}", a.rms);
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            if i != j {
                if let Some(e) = relative_error(&a.ref_from_image, &truth, i, j, size) {
                    worst = worst.max(e);
                }
            }
        }
    }
    // 0.7 px noise on ~1000 inliers per image: the homographies are known to ~0.1 px; 1 px is
    // the requirement.
    eprintln!(
        "six views: worst relative error {worst:.4} px, rms {:.3} (initial {:.3}), {} iterations",
        a.rms, a.initial_rms, a.iterations
    );
    assert!(worst < 1.0, "worst relative error {worst} px");
}

#[test]
fn the_adjustment_closes_loops_the_tree_leaves_open() {
    // Pairs' own homographies have errors that chain along the tree; the adjustment spreads them
    // over all pairs: the residual after is no larger than before and the pairs agree.
    let truth = six_views();
    let size = (640, 480);
    let c = correspondences(&truth, size, 1.5, 0.0, 9);
    let m = as_matches(&c);
    let a = align(&[size; 6], &m, &AlignOptions::default()).unwrap();
    assert!(a.rms <= a.initial_rms);
    assert!(a.iterations >= 1);
    for p in &a.pairs {
        if p.verified {
            // 1.5 px noise in both images: RMS per coordinate ~ 1.5, about 1.1 when the fit
            // absorbs its share; a pair left unaligned by a broken loop would sit far above.
            assert!(p.rms.unwrap() < 1.8, "pair ({}, {}) rms {:?}", p.i, p.j, p.rms);
        }
    }
}

#[test]
fn an_unrelated_image_and_an_island_are_left_out_by_name() {
    let truth = six_views();
    let size = (640, 480);
    let mut c = correspondences(&truth, size, 0.5, 0.2, 3);
    // Image 6 matches 0 and 4 only by chance (random points); images 7 and 8 match each other.
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut random = |n: usize| -> Vec<[f64; 2]> { (0..n).map(|_| [rng.random_range(0.0..640.0), rng.random_range(0.0..480.0)]).collect() };
    for other in [0, 4] {
        c.push((other, 6, random(200), random(200)));
    }
    let h78 = Matrix3::new(1.0, 0.02, 50.0, -0.02, 1.0, 10.0, 0.0, 0.0, 1.0);
    let p7 = random(200);
    let p8: Vec<[f64; 2]> = p7
        .iter()
        .map(|p| {
            let q = h78 * nalgebra::Vector3::new(p[0], p[1], 1.0);
            [q.x / q.z, q.y / q.z]
        })
        .collect();
    c.push((7, 8, p7, p8));
    let m = as_matches(&c);
    let a = align(&[size; 9], &m, &AlignOptions::default()).unwrap();
    assert_eq!(
        a.left_out,
        vec![(6, Exclusion::NoVerifiedPair), (7, Exclusion::SeparateComponent(vec![7, 8])), (8, Exclusion::SeparateComponent(vec![7, 8]))]
    );
    assert!(a.ref_from_image[6].is_none() && a.ref_from_image[7].is_none());
    assert!(a.ref_from_image[..6].iter().all(|h| h.is_some()));
    // With the island's image as the reference, it is the one aligned.
    let b = align(&[size; 9], &m, &AlignOptions { reference: Some(8), ..Default::default() }).unwrap();
    assert_eq!(b.reference, 8);
    assert!(b.ref_from_image[7].is_some() && b.ref_from_image[0].is_none());
    assert_eq!(b.left_out.len(), 7);
}

#[test]
fn bad_inputs_are_refused() {
    let pts = [[0.0, 0.0]; 5];
    let ok = Matches { i: 0, j: 1, points_i: &pts, points_j: &pts };
    let o = AlignOptions::default();
    assert!(matches!(align(&[], &[], &o), Err(Error::NotEnoughPoints { .. })));
    assert!(matches!(align(&[(10, 0), (5, 5)], &[ok], &o), Err(Error::InvalidArgument { .. })));
    assert!(matches!(align(&[(5, 5), (5, 5)], &[Matches { j: 2, ..ok }], &o), Err(Error::InvalidArgument { .. })));
    assert!(matches!(align(&[(5, 5), (5, 5)], &[Matches { j: 0, ..ok }], &o), Err(Error::InvalidArgument { .. })));
    assert!(matches!(align(&[(5, 5), (5, 5)], &[Matches { points_j: &pts[..4], ..ok }], &o), Err(Error::InvalidArgument { .. })));
    let nan = [[f64::NAN, 0.0]; 5];
    assert!(matches!(align(&[(5, 5), (5, 5)], &[Matches { points_j: &nan, ..ok }], &o), Err(Error::InvalidArgument { .. })));
    assert!(matches!(align(&[(5, 5), (5, 5)], &[ok], &AlignOptions { reference: Some(2), ..o }), Err(Error::InvalidArgument { .. })));
    // Nothing verified: no consensus.
    assert!(matches!(align(&[(5, 5), (5, 5)], &[ok], &o), Err(Error::NoConsensus(_))));
}

/// `cam_from_world` of `n` views turning a full circle about the vertical axis (with some tilt
/// and roll), each with a ~60 degree horizontal field of view at f = 560 (640 x 480).
pub(crate) fn circle(n: usize) -> Vec<Matrix3<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    (0..n)
        .map(|k| {
            let yaw = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let tilt: f64 = rng.random_range(-0.08..0.08);
            let roll: f64 = rng.random_range(-0.05..0.05);
            // world_from_cam = Ry(yaw) Rx(tilt) Rz(roll); cam_from_world its transpose.
            let w = crate::rotation::matrix_from_rvec(&[0.0, yaw, 0.0])
                * crate::rotation::matrix_from_rvec(&[tilt, 0.0, 0.0])
                * crate::rotation::matrix_from_rvec(&[0.0, 0.0, roll]);
            w.transpose()
        })
        .collect()
}

#[test]
fn a_full_turn_gives_the_rotations_within_a_tenth_of_a_degree_and_the_focal_within_a_percent() {
    let (f, size) = (560.0, (640usize, 480usize));
    let c = [(size.0 as f64 - 1.0) / 2.0, (size.1 as f64 - 1.0) / 2.0];
    let k = Matrix3::new(f, 0.0, c[0], 0.0, f, c[1], 0.0, 0.0, 1.0);
    let rs = circle(10);
    // ref_from_image of each view as seen from view 0, so that correspondences() applies.
    let hs: Vec<Matrix3<f64>> = rs.iter().map(|r| k * rs[0] * r.transpose() * k.try_inverse().unwrap()).collect();
    // Pairs more than ~90 degrees apart map through the horizon: correspondences() keeps only
    // points landing in front (they land inside the other image only for neighbours).
    let corr: Vec<_> = correspondences(&hs, size, 0.5, 0.25, 13)
        .into_iter()
        .filter(|(i, j, _, _)| {
            let d = (*j as i64 - *i as i64).rem_euclid(10);
            d == 1 || d == 9
        })
        .collect();
    assert_eq!(corr.len(), 10, "every neighbouring pair overlaps, the last closing the circle");
    let m = as_matches(&corr);
    let a = align(&[size; 10], &m, &AlignOptions { motion: Motion::Rotation, ..Default::default() }).unwrap();
    assert!(a.left_out.is_empty());
    let focal = a.focal.unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..10 {
        for j in 0..10 {
            let (ri, rj) = (a.rotations[i].unwrap(), a.rotations[j].unwrap());
            let est = rj * ri.transpose();
            let tru = rs[j] * rs[i].transpose();
            let e = crate::rotation::rvec_from_matrix(&(est * tru.transpose()));
            worst = worst.max((e[0] * e[0] + e[1] * e[1] + e[2] * e[2]).sqrt().to_degrees());
        }
    }
    eprintln!("full turn: focal {focal:.3} (true {f}), worst relative rotation {worst:.4} deg, rms {:.3} px", a.rms);
    // 0.5 px noise over ~300 inliers per pair: the angles are known to ~1e-3 degrees, the focal
    // length to ~0.1%; the requirements are 0.1 degree and 1%.
    assert!((focal - f).abs() < 0.01 * f, "focal {focal}");
    assert!(worst < 0.1, "worst relative rotation {worst} degrees");
}
