use super::*;
use crate::image::ImageView;

/// A textured test image: blobs of several sizes on a smooth background.
fn scene(w: usize, h: usize) -> Vec<u8> {
    let blobs = [(40.3, 30.7, 3.0, 1.0), (90.0, 60.2, 5.0, -0.8), (25.5, 80.0, 2.0, 0.9), (70.7, 20.1, 4.0, 0.7), (110.0, 85.0, 6.0, -0.6)];
    let mut img = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut v = 0.45 + 0.05 * ((x as f64) * 0.05).sin() * ((y as f64) * 0.07).cos();
            for &(bx, by, s, a) in &blobs {
                let d2 = (x as f64 - bx).powi(2) + (y as f64 - by).powi(2);
                v += 0.4 * a * (-d2 / (2.0 * s * s)).exp();
                // A smaller companion of the opposite sign gives each blob a dominant direction.
                let e2 = (x as f64 - bx - 1.2 * s).powi(2) + (y as f64 - by - 0.6 * s).powi(2);
                v -= 0.25 * a * (-e2 / (0.5 * s * s)).exp();
            }
            img[y * w + x] = (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        }
    }
    img
}

#[test]
fn every_isa_gives_the_same_keypoints_and_descriptors() {
    let (w, h) = (131, 101);
    let img = scene(w, h);
    let view = ImageView::new(&img, w, h, 1).unwrap();
    let o = SiftOptions { threads: 1, ..Default::default() };
    let reference = detect_with_isa(&view, None, &o, Isa::Baseline).unwrap();
    assert!(reference.keypoints.len() >= 5, "{}", reference.keypoints.len());
    for isa in Isa::available() {
        let f = detect_with_isa(&view, None, &o, isa).unwrap();
        assert_eq!(f, reference, "{isa:?}");
        // And the same with several threads.
        let f2 = detect_with_isa(&view, None, &SiftOptions { threads: 3, ..o.clone() }, isa).unwrap();
        assert_eq!(f2, reference, "{isa:?}, 3 threads");
    }
}

#[test]
fn a_blob_is_found_at_its_centre_and_scale() {
    // One Gaussian blob of sigma s: the DoG extremum lies at its centre, at scale ~ s.
    let (w, h, cx, cy, s) = (96usize, 80usize, 47.3, 38.6, 4.0);
    let img: Vec<f32> = (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            (0.2 + 0.6 * (-((x - cx).powi(2) + (y - cy).powi(2)) / (2.0 * s * s)).exp()) as f32
        })
        .collect();
    let f = detect_features(&ImageView::new(&img, w, h, 1).unwrap(), None, &SiftOptions::default()).unwrap();
    let best = f.keypoints.iter().max_by(|a, b| a.response.total_cmp(&b.response)).unwrap();
    // Sub-pixel refinement of a sampled quadratic: a few hundredths of a pixel.
    assert!((best.x - cx).abs() < 0.05 && (best.y - cy).abs() < 0.05, "{best:?}");
    // The DoG of a blob of sigma s peaks near scale s (between levels: within 15%).
    assert!((best.scale / s - 1.0).abs() < 0.15, "{best:?}");
}

#[test]
fn mask_limit_and_colour() {
    let (w, h) = (131, 101);
    let img = scene(w, h);
    let view = ImageView::new(&img, w, h, 1).unwrap();
    let all = detect_features(&view, None, &SiftOptions::default()).unwrap();
    let n = all.keypoints.len();
    let top = detect_features(&view, None, &SiftOptions { max_features: 3, ..Default::default() }).unwrap();
    assert_eq!(top.keypoints.len(), 3);
    let mut resp: Vec<f64> = all.keypoints.iter().map(|k| k.response).collect();
    resp.sort_by(|a, b| b.total_cmp(a));
    assert!(top.keypoints.iter().all(|k| k.response >= resp[2]));
    // Left half only.
    let mask: Vec<u8> = (0..w * h).map(|i| (i % w < w / 2) as u8).collect();
    let left = detect_features(&view, Some(&mask), &SiftOptions::default()).unwrap();
    assert!(left.keypoints.iter().all(|k| k.x.round() < (w / 2) as f64));
    assert_eq!(left.keypoints.len(), all.keypoints.iter().filter(|k| k.x.round() < (w / 2) as f64).count());
    assert!(left.keypoints.len() < n);
    assert!(matches!(detect_features(&view, Some(&mask[1..]), &SiftOptions::default()), Err(Error::InvalidArgument { .. })));
    // An RGB image with equal channels is the same gray image (0.299 + 0.587 + 0.114 = 1).
    let rgb: Vec<u8> = img.iter().flat_map(|&v| [v, v, v]).collect();
    let c = detect_features(&ImageView::new(&rgb, w, h, 3).unwrap(), None, &SiftOptions::default()).unwrap();
    assert_eq!(c.keypoints.len(), n);
    for (a, b) in c.keypoints.iter().zip(&all.keypoints) {
        // The weights sum to 1 only up to f32 rounding: positions agree to ~1e-4 px.
        assert!((a.x - b.x).abs() < 1e-3 && (a.y - b.y).abs() < 1e-3);
    }
}

#[test]
fn rotating_the_image_rotates_the_keypoints_and_keeps_descriptors() {
    // A 90-degree rotation is exact on the pixel grid: (x, y) -> (h - 1 - y, x).
    let (w, h) = (131, 101);
    let img = scene(w, h);
    let rot: Vec<u8> = (0..w * h)
        .map(|i| {
            let (xr, yr) = (i % h, i / h); // rotated image is h wide, w tall
            img[(h - 1 - xr) * w + yr]
        })
        .collect();
    let o = SiftOptions::default();
    let a = detect_features(&ImageView::new(&img, w, h, 1).unwrap(), None, &o).unwrap();
    let b = detect_features(&ImageView::new(&rot, h, w, 1).unwrap(), None, &o).unwrap();
    let mut found = 0;
    for (k, d) in a.keypoints.iter().zip(&a.descriptors) {
        let (xr, yr) = (h as f64 - 1.0 - k.y, k.x);
        let Some((j, kb)) = b
            .keypoints
            .iter()
            .enumerate()
            .find(|(_, q)| (q.x - xr).abs() < 0.3 && (q.y - yr).abs() < 0.3 && (q.scale / k.scale - 1.0).abs() < 0.1)
        else {
            continue;
        };
        let dist: f64 = d.iter().zip(&b.descriptors[j]).map(|(&p, &q)| (p as f64 - q as f64).powi(2)).sum::<f64>().sqrt();
        let dang = (kb.angle - k.angle - std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::TAU);
        if dang.min(std::f64::consts::TAU - dang) < 0.1 && dist < 100.0 {
            found += 1;
        }
    }
    // Most keypoints reappear rotated by 90 degrees with nearly the same descriptor (distances
    // between unrelated descriptors are ~400-500).
    assert!(found * 2 >= a.keypoints.len(), "{found} of {}", a.keypoints.len());
}
