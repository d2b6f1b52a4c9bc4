//! By-hand tools for speeding up the detector: stage timings on graf img1 (`T` threads, `N`
//! runs: `cargo test --release -p camgeom --lib stage_times -- --ignored --nocapture`) and a
//! bit-for-bit comparison with a dump taken before a change (`same_as_dump`).
use super::*;
use std::time::Instant;

#[test]
#[ignore]
fn stage_times() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/graf/img1.png");
    let img = crate::imageio::read_image(&path, &Default::default()).unwrap();
    let crate::imageio::AnyImage::U8(img) = img else { panic!() };
    let threads: usize = std::env::var("T").ok().and_then(|v| v.parse().ok()).unwrap_or(1);
    let o = SiftOptions { threads, ..Default::default() };
    let isa = Isa::best();
    in_pool(threads, || {
        for _ in 0..std::env::var("N").ok().and_then(|v| v.parse().ok()).unwrap_or(5) {
            let t0 = Instant::now();
            let gray = plane::luma(&img.view());
            let t1 = Instant::now();
            let octaves = pyramid::build(&gray, o.layers, o.sigma, o.upsample, MIN_OCTAVE_SIDE, isa);
            let t2 = Instant::now();
            let params = extrema::DetectParams {
                layers: o.layers,
                sigma0: o.sigma,
                contrast_threshold: o.contrast_threshold,
                edge_threshold: o.edge_threshold,
            };
            let found: Vec<extrema::Extremum> =
                octaves.iter().enumerate().flat_map(|(i, oct)| extrema::find(oct, i, &params, isa)).collect();
            let t3 = Instant::now();
            let mut oriented = Vec::new();
            for e in &found {
                let mut a = Vec::new();
                orientation::orientations(&octaves[e.octave].gauss[e.layer], e.x, e.y, e.sigma, isa, &mut a);
                for x in a {
                    oriented.push((*e, x));
                }
            }
            let t3b = Instant::now();
            let grid = descriptor::Grid::new();
            let mut d = [0u8; 128];
            for (e, a) in &oriented {
                descriptor::describe(&octaves[e.octave].gauss[e.layer], &grid, e.x, e.y, e.sigma, *a, false, isa, &mut d);
                std::hint::black_box(&d);
            }
            let t3c = Instant::now();
            eprintln!("orient {:.1} desc {:.1}", (t3b - t3).as_secs_f64() * 1e3, (t3c - t3b).as_secs_f64() * 1e3);
            let t4a = Instant::now();
            let f = detect_plane(&gray, None, &o, isa);
            let t4 = Instant::now();
            let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
            eprintln!(
                "luma {:.1} pyramid {:.1} extrema {:.1} ({} cand) | full detect_plane {:.1} ({} kp)",
                ms(t0, t1),
                ms(t1, t2),
                ms(t2, t3),
                found.len(),
                ms(t4a, t4),
                f.keypoints.len()
            );
        }
    });
}

/// Compares detection on graf img1 and img3 with a dump written before a change (`DUMP=1` writes
/// it; `DUMP_DIR` is where, the system's temporary folder by default): an optimisation must not
/// change a bit.
#[test]
#[ignore]
fn same_as_dump() {
    for name in ["img1", "img3"] {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../../shared/data/graf/{name}.png"));
        let crate::imageio::AnyImage::U8(img) = crate::imageio::read_image(&path, &Default::default()).unwrap() else { panic!() };
        let f = detect_features(&img.view(), None, &SiftOptions::default()).unwrap();
        let mut bytes = Vec::new();
        for (k, d) in f.keypoints.iter().zip(&f.descriptors) {
            for v in [k.x, k.y, k.scale, k.angle, k.response] {
                bytes.extend_from_slice(&v.to_le_bytes());
            }
            bytes.extend_from_slice(d);
        }
        let dir = std::env::var_os("DUMP_DIR")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| std::env::temp_dir().join("camgeom-features-dump"));
        let out = dir.join(format!("dump_{name}.bin"));
        if std::env::var("DUMP").is_ok() {
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(&out, &bytes).unwrap();
        } else {
            let r = std::fs::read(&out).unwrap();
            let rec = 40 + 128;
            let (na, nb) = (r.len() / rec, bytes.len() / rec);
            let mut kp_diff = 0;
            let mut desc_diff = 0;
            let mut max_desc = 0i32;
            for i in 0..na.min(nb) {
                let (a, b) = (&r[i * rec..(i + 1) * rec], &bytes[i * rec..(i + 1) * rec]);
                if a[..40] != b[..40] {
                    kp_diff += 1;
                }
                if a[40..] != b[40..] {
                    desc_diff += 1;
                }
                for j in 40..rec {
                    max_desc = max_desc.max((a[j] as i32 - b[j] as i32).abs());
                }
            }
            eprintln!(
                "{name}: {na} vs {nb} keypoints; {kp_diff} keypoints differ, {desc_diff} descriptors differ (max byte diff {max_desc})"
            );
            assert!(na == nb && kp_diff == 0 && desc_diff == 0, "detection changed");
        }
    }
}
