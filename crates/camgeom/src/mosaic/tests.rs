use super::*;
use crate::image::Image;
use std::sync::Mutex;

fn translation(tx: f64, ty: f64) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, tx, 0.0, 1.0, ty, 0.0, 0.0, 1.0)
}

fn textured(w: usize, h: usize, c: usize) -> Image<u8> {
    let data = (0..w * h * c).map(|i| ((i * 37 + (i / w) * 11) % 251) as u8).collect();
    Image::from_vec(data, w, h, c).unwrap()
}

fn constant(w: usize, h: usize, c: usize, v: u8) -> Image<u8> {
    Image::from_vec(vec![v; w * h * c], w, h, c).unwrap()
}

/// A homography with perspective that keeps a 40x30 image in front of the horizon.
fn perspective() -> Matrix3<f64> {
    Matrix3::new(1.1, 0.1, 12.3, -0.05, 0.95, 7.7, 0.0008, -0.0005, 1.0)
}

const ALL: [Blend; 5] = [Blend::First, Blend::Last, Blend::Average, Blend::Feather, Blend::MultiBand { levels: 3 }];

#[test]
fn identity_single_image_is_copied_with_opaque_alpha() {
    let img = textured(23, 17, 3);
    for blend in ALL {
        let opts = MosaicOptions { blend, ..Default::default() };
        let m = mosaic(&[img.view()], &[Matrix3::identity()], &opts, None).unwrap();
        assert_eq!(m.offset, [0, 0]);
        assert_eq!((m.image.width(), m.image.height(), m.image.channels()), (23, 17, 4));
        for y in 0..17 {
            for x in 0..23 {
                assert_eq!(&m.image.pixel(x, y)[..3], img.pixel(x, y), "{blend:?} at ({x}, {y})");
                assert_eq!(m.image.pixel(x, y)[3], 255);
            }
        }
    }
}

#[test]
fn constant_images_give_the_constant_in_every_mode() {
    let (a, b) = (constant(40, 30, 1, 77), constant(40, 30, 1, 77));
    let hs = [Matrix3::identity(), perspective()];
    for blend in ALL {
        let opts = MosaicOptions { blend, ..Default::default() };
        let m = mosaic(&[a.view(), b.view()], &hs, &opts, None).unwrap();
        let px: Vec<&[u8]> = m.image.data().chunks(2).collect();
        assert!(px.iter().all(|p| p[1] == 0 || p[0] == 77), "{blend:?}");
        assert!(px.iter().any(|p| p[1] == 0) && px.iter().filter(|p| p[1] == 255).count() > 1200);
    }
}

#[test]
fn first_and_last_differ_in_the_overlap_only() {
    let (a, b) = (constant(20, 10, 1, 10), constant(20, 10, 1, 200));
    let hs = [Matrix3::identity(), translation(12.0, 0.0)];
    let run = |blend| mosaic(&[a.view(), b.view()], &hs, &MosaicOptions { blend, ..Default::default() }, None).unwrap();
    let (first, last) = (run(Blend::First), run(Blend::Last));
    assert_eq!(first.image.width(), 32);
    for x in 0..32 {
        let (f, l) = (first.image.pixel(x, 5)[0], last.image.pixel(x, 5)[0]);
        match x {
            0..=11 => assert_eq!((f, l), (10, 10)),
            12..=19 => assert_eq!((f, l), (10, 200)),
            _ => assert_eq!((f, l), (200, 200)),
        }
    }
}

#[test]
fn offsets_follow_negative_coordinates() {
    let img = textured(10, 10, 1);
    let hs = [Matrix3::identity(), translation(-7.0, -3.0)];
    let m = mosaic(&[img.view(), img.view()], &hs, &MosaicOptions::default(), None).unwrap();
    assert_eq!(m.offset, [-7, -3]);
    assert_eq!((m.image.width(), m.image.height()), (17, 13));
    assert_eq!(m.canvas_from_image[0], translation(7.0, 3.0));
    // The corner only image 1 covers is image 1's pixel (0, 0).
    assert_eq!(m.image.pixel(0, 0), &[img.pixel(0, 0)[0], 255]);
}

#[test]
fn the_reference_option_re_expresses_the_homographies() {
    let img = textured(10, 10, 1);
    let hs = [translation(100.0, 50.0), translation(105.0, 50.0)];
    let opts = MosaicOptions { reference: Some(0), ..Default::default() };
    let m = mosaic(&[img.view(), img.view()], &hs, &opts, None).unwrap();
    assert_eq!(m.offset, [0, 0]);
    assert_eq!(m.image.width(), 15);
}

#[test]
fn alpha_restricts_the_footprint_when_asked() {
    let mut img = constant(10, 10, 4, 90);
    for y in 0..10 {
        for x in 0..10 {
            img.data_mut()[(y * 10 + x) * 4 + 3] = if x < 5 { 255 } else { 0 };
        }
    }
    let with = mosaic(&[img.view()], &[Matrix3::identity()], &MosaicOptions::default(), None).unwrap();
    assert_eq!(with.image.pixel(4, 0)[3], 255);
    assert_eq!(with.image.pixel(5, 0), &[0, 0, 0, 0]);
    let opts = MosaicOptions { use_alpha: false, ..Default::default() };
    let without = mosaic(&[img.view()], &[Matrix3::identity()], &opts, None).unwrap();
    assert_eq!(without.image.pixel(5, 0), &[90, 90, 90, 255]);
    assert_eq!(with.image.pixel(4, 0), &[90, 90, 90, 255]);
}

#[test]
fn gain_compensation_equalises_a_brightened_copy() {
    let a = textured(30, 20, 1);
    let b = Image::from_vec(a.data().iter().map(|&v| (v as f32 * 0.5).round() as u8).collect(), 30, 20, 1).unwrap();
    let hs = [Matrix3::identity(), Matrix3::identity()];
    let opts = MosaicOptions { gain: GainCompensation::PerImage, gain_sigma_g: 100.0, ..Default::default() };
    let m = mosaic(&[a.view(), b.view()], &hs, &opts, None).unwrap();
    // b was rounded to integers: its mean ratio to a is 0.5 to within 0.5 / mean(a) ~ 0.4%.
    let ratio = m.gains[1][0] / m.gains[0][0];
    assert!((ratio - 2.0).abs() < 0.01, "{:?}", m.gains);
}

#[test]
fn progress_counts_up_to_the_total_in_each_stage() {
    let img = textured(16, 16, 3);
    let hs = [Matrix3::identity(), translation(5.0, 5.0), translation(-3.0, 9.0)];
    let seen = Mutex::new(Vec::new());
    let cb = |s: Stage, d: usize, t: usize| seen.lock().unwrap().push((s, d, t));
    let opts = MosaicOptions {
        blend: Blend::MultiBand { levels: 2 },
        gain: GainCompensation::PerChannel,
        tile_size: Some(16),
        ..Default::default()
    };
    mosaic(&[img.view(), img.view(), img.view()], &hs, &opts, Some(&cb)).unwrap();
    let seen = seen.into_inner().unwrap();
    // The 24 x 30 canvas in 16-pixel tiles: 2 x 2 tiles.
    assert_eq!(seen.first(), Some(&(Stage::Gains, 0, 1)));
    assert!(seen.contains(&(Stage::Gains, 1, 1)));
    assert_eq!(seen.iter().find(|s| s.0 == Stage::Blend), Some(&(Stage::Blend, 0, 4)));
    assert_eq!(seen.last(), Some(&(Stage::Blend, 4, 4)));
    for stage in [Stage::Gains, Stage::Blend] {
        let done: Vec<usize> = seen.iter().filter(|s| s.0 == stage).map(|s| s.1).collect();
        assert!(done.windows(2).all(|w| w[1] > w[0]), "{stage:?}: {done:?}");
    }
}

#[test]
fn bad_inputs_are_refused() {
    let img = textured(8, 8, 1);
    let rgb = textured(8, 8, 3);
    let id = Matrix3::identity();
    let o = MosaicOptions::default();
    assert!(matches!(mosaic::<u8>(&[], &[], &o, None), Err(Error::NotEnoughPoints { .. })));
    assert!(matches!(mosaic(&[img.view()], &[id, id], &o, None), Err(Error::InvalidArgument { .. })));
    assert!(matches!(mosaic(&[img.view(), rgb.view()], &[id, id], &o, None), Err(Error::InvalidArgument { .. })));
    let mut nan = id;
    nan[(0, 1)] = f64::NAN;
    assert!(matches!(mosaic(&[img.view()], &[nan], &o, None), Err(Error::InvalidArgument { .. })));
    let horizon = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.5, 0.0, -1.0);
    assert!(matches!(mosaic(&[img.view()], &[horizon], &o, None), Err(Error::Degenerate(_))));
    let bad_levels = MosaicOptions { blend: Blend::MultiBand { levels: 0 }, ..o };
    assert!(matches!(mosaic(&[img.view()], &[id], &bad_levels, None), Err(Error::InvalidArgument { .. })));
    let bad_ref = MosaicOptions { reference: Some(1), ..o };
    assert!(matches!(mosaic(&[img.view()], &[id], &bad_ref, None), Err(Error::InvalidArgument { .. })));
    let f = Image::from_vec(vec![f32::NAN; 4], 2, 2, 1).unwrap();
    assert!(matches!(mosaic(&[f.view()], &[id], &o, None), Err(Error::InvalidArgument { .. })));
}

/// Three overlapping images with perspective (so that tiles cut every overlap at an angle).
fn three_views() -> (Vec<Image<u8>>, Vec<Matrix3<f64>>) {
    let imgs = vec![textured(60, 45, 3), textured(50, 40, 3), textured(55, 50, 3)];
    let hs = vec![Matrix3::identity(), perspective(), Matrix3::new(0.95, -0.08, 25.0, 0.06, 1.02, 18.0, -0.0006, 0.0004, 1.0)];
    (imgs, hs)
}

const EVERY: [Blend; 5] = [Blend::First, Blend::Last, Blend::Average, Blend::Feather, Blend::MultiBand { levels: 2 }];

/// A region made alone has the bits of the same pixels of the whole canvas, whatever the region
/// (the tiles it needs are made the same way), for every blend and seam choice.
#[test]
fn a_region_made_alone_has_the_bits_of_the_whole_canvas() {
    let (imgs, hs) = three_views();
    let views: Vec<_> = imgs.iter().map(|i| i.view()).collect();
    for blend in EVERY {
        for seams in [Seams::None, Seams::Distance] {
            let opts =
                MosaicOptions { blend, seams: Some(seams), gain: GainCompensation::PerImage, tile_size: Some(16), ..Default::default() };
            let (plan, _, _) = plan_mosaic(&views, &hs, &opts, None).unwrap();
            let whole = plan.render(&views, plan.canvas(), None).unwrap();
            for area in [Area::new(7, 5, 41, 29), Area::new(16, 16, 32, 48), Area::new(0, 30, plan.width as i64, 31)] {
                let part = plan.render(&views, area, None).unwrap();
                let c = whole.channels();
                for y in 0..area.height() {
                    for x in 0..area.width() {
                        let (gx, gy) = (x + area.x0 as usize, y + area.y0 as usize);
                        assert_eq!(part.pixel(x, y), &whole.data()[(gy * whole.width() + gx) * c..][..c], "{blend:?} {seams:?} {area:?}");
                    }
                }
            }
            assert!(plan.render(&views, Area::new(-1, 0, 4, 4), None).is_err());
        }
    }
}

/// Multi-band tiles compute the pixels a pass over the whole canvas would: with warps that are
/// exact (integer translations, so no tile-dependent rounding of the source points), any tile
/// size gives the same bits, down to tiles smaller than the pyramid's reach.
#[test]
fn multiband_tiles_meet_without_a_trace() {
    let imgs = [textured(70, 50, 3), textured(60, 55, 3), textured(40, 40, 3)];
    let views: Vec<_> = imgs.iter().map(|i| i.view()).collect();
    let hs = [Matrix3::identity(), translation(37.0, 11.0), translation(20.0, 30.0)];
    for seams in [Seams::None, Seams::Distance] {
        let run = |tile| {
            let opts =
                MosaicOptions { blend: Blend::MultiBand { levels: 4 }, seams: Some(seams), tile_size: Some(tile), ..Default::default() };
            mosaic(&views, &hs, &opts, None).unwrap().image
        };
        let big = run(4096);
        for tile in [16, 23, 64] {
            assert!(run(tile) == big, "{seams:?}, tile {tile}");
        }
    }
}

#[test]
fn flattened_output_has_no_alpha() {
    let (imgs, hs) = three_views();
    let views: Vec<_> = imgs.iter().map(|i| i.view()).collect();
    let with = mosaic(&views, &hs, &MosaicOptions::default(), None).unwrap().image;
    let flat = mosaic(&views, &hs, &MosaicOptions { output_alpha: false, ..Default::default() }, None).unwrap().image;
    assert_eq!(flat.channels(), 3);
    for (a, b) in with.data().chunks(4).zip(flat.data().chunks(3)) {
        assert_eq!(&a[..3], b);
    }
}

/// A smooth texture on the sphere of directions (RGB, 0..255), periodic in longitude.
fn sky(d: &nalgebra::Vector3<f64>) -> [f64; 3] {
    let d = d.normalize();
    let (th, ph) = (d.x.atan2(d.z), d.y.asin());
    [
        128.0 + 60.0 * (5.0 * th + 2.0 * (3.0 * ph).sin()).sin() + 30.0 * (7.0 * ph).cos(),
        128.0 + 50.0 * (3.0 * th - 4.0 * ph).cos() + 20.0 * (11.0 * th).sin() * ph.cos(),
        100.0 + 70.0 * (2.0 * th + 6.0 * ph).sin(),
    ]
}

/// A view of the sky by a camera with `cam_from_world` r and camera matrix k.
fn render(r: &Matrix3<f64>, k: &Matrix3<f64>, w: usize, h: usize) -> Image<u8> {
    let ray = r.transpose() * k.try_inverse().unwrap();
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let c = sky(&(ray * nalgebra::Vector3::new(x as f64, y as f64, 1.0)));
            data.extend(c.iter().map(|v| v.round().clamp(0.0, 255.0) as u8));
        }
    }
    Image::from_vec(data, w, h, 3).unwrap()
}

/// Eight views of a full turn with tilts, on a sphere and on a cylinder: the canvas wraps, and
/// every covered canvas pixel shows the sky in its direction.
#[test]
fn a_full_turn_on_a_sphere_and_a_cylinder_shows_the_sky() {
    let (w, h, f) = (200usize, 150usize, 160.0);
    let k = Matrix3::new(f, 0.0, (w as f64 - 1.0) / 2.0, 0.0, f, (h as f64 - 1.0) / 2.0, 0.0, 0.0, 1.0);
    let rs: Vec<Matrix3<f64>> = (0..8)
        .map(|i| {
            let a = std::f64::consts::PI / 4.0 * i as f64;
            let tilt = 0.1 * ((i % 3) as f64 - 1.0);
            (crate::rotation::matrix_from_rvec(&[0.0, a, 0.0]) * crate::rotation::matrix_from_rvec(&[tilt, 0.0, 0.0])).transpose()
        })
        .collect();
    let imgs: Vec<Image<u8>> = rs.iter().map(|r| render(r, &k, w, h)).collect();
    let views: Vec<_> = imgs.iter().map(|i| i.view()).collect();
    let ks = vec![k; 8];
    for surface in [Surface::Sphere, Surface::Cylinder] {
        for blend in [Blend::Feather, Blend::MultiBand { levels: 3 }] {
            let opts = MosaicOptions { blend, ..Default::default() };
            let m = mosaic_rotations(&views, &rs, &ks, surface, None, &opts, None).unwrap();
            let c = m.canvas;
            assert!(c.wraps && c.width == (2.0 * std::f64::consts::PI * f).round() as usize, "{c:?}");
            let map = SurfaceMap {
                surface,
                pixels_per_radian: c.pixels_per_radian,
                u0: c.u0,
                v0: c.v0,
                image_from_world: Matrix3::identity(),
                scale: 1.0,
            };
            let (mut worst, mut sum, mut count) = (0.0f64, 0.0, 0usize);
            for v in 0..c.height {
                for u in 0..c.width {
                    let px = m.image.pixel(u, v);
                    if px[3] == 0 {
                        continue;
                    }
                    let truth = sky(&map.direction(u as f64, v as f64));
                    for ch in 0..3 {
                        let e = (px[ch] as f64 - truth[ch].clamp(0.0, 255.0)).abs();
                        worst = worst.max(e);
                        sum += e;
                    }
                    count += 1;
                }
            }
            // The covered part is most of the band of latitudes the views see.
            assert!(count as f64 > 0.6 * (c.width * c.height) as f64, "{surface:?}: {count} covered");
            // Bilinear sampling of views rounded to integers, of a texture whose slope is up
            // to ~15 levels per pixel: measured a mean of 0.3 level, 5.5 at worst (multi-band).
            let mean = sum / (3 * count) as f64;
            eprintln!("{surface:?} {blend:?}: {}x{} canvas, mean {mean:.2}, worst {worst:.1}", c.width, c.height);
            assert!(mean < 0.6 && worst < 8.0, "{surface:?} {blend:?}: mean {mean:.2}, worst {worst:.1}");
            // The seam of the turn: the first and last columns are neighbours on the sky.
            let (a, b) = (m.image.pixel(0, c.height / 2), m.image.pixel(c.width - 1, c.height / 2));
            assert!(a[3] == 255 && b[3] == 255 && (a[0] as i32 - b[0] as i32).abs() < 20);
        }
    }
}

#[test]
fn rotation_mosaics_refuse_bad_input() {
    let img = textured(20, 10, 3);
    let k = Matrix3::new(30.0, 0.0, 9.5, 0.0, 30.0, 4.5, 0.0, 0.0, 1.0);
    let r = Matrix3::identity();
    let o = MosaicOptions::default();
    let v = [img.view()];
    assert!(matches!(mosaic_rotations(&v, &[r, r], &[k], Surface::Sphere, None, &o, None), Err(Error::InvalidArgument { .. })));
    assert!(matches!(mosaic_rotations(&v, &[r * 2.0], &[k], Surface::Sphere, None, &o, None), Err(Error::InvalidArgument { .. })));
    let mut bad_k = k;
    bad_k[(2, 0)] = 0.1;
    assert!(matches!(mosaic_rotations(&v, &[r], &[bad_k], Surface::Sphere, None, &o, None), Err(Error::InvalidArgument { .. })));
    assert!(matches!(mosaic_rotations(&v, &[r], &[k], Surface::Plane, None, &o, None), Err(Error::InvalidArgument { .. })));
    assert!(matches!(mosaic_rotations(&v, &[r], &[k], Surface::Cylinder, Some(-1.0), &o, None), Err(Error::InvalidArgument { .. })));
    let up = crate::rotation::matrix_from_rvec(&[-(std::f64::consts::FRAC_PI_2 - 3e-8), 0.0, 0.0]);
    assert!(matches!(mosaic_rotations(&v, &[up], &[k], Surface::Cylinder, None, &o, None), Err(Error::Degenerate(_))));
    assert!(mosaic_rotations(&v, &[up], &[k], Surface::Sphere, None, &o, None).is_ok());
}

/// A region made elsewhere, from a plan rebuilt from the images' sizes and what the whole plan
/// solved, with only the images it needs, has the bits of the whole canvas: every blend, every
/// seam choice (graph-cut labels renumbered for the images given), with gains.
#[test]
fn a_region_from_its_sources_alone_has_the_bits_of_the_whole_canvas() {
    let (mut imgs, mut hs) = three_views();
    // A fourth view far to the right: regions on the left do not need it.
    imgs.push(textured(40, 40, 3));
    hs.push(translation(90.0, 10.0));
    let views: Vec<_> = imgs.iter().map(|i| i.view()).collect();
    let sizes: Vec<_> = imgs.iter().map(|i| (i.width(), i.height())).collect();
    for blend in EVERY {
        for seams in [Seams::None, Seams::Distance, Seams::GraphCut] {
            let opts =
                MosaicOptions { blend, seams: Some(seams), gain: GainCompensation::PerChannel, tile_size: Some(16), ..Default::default() };
            let (whole_plan, offset, cfi) = plan_mosaic(&views, &hs, &opts, None).unwrap();
            let whole = whole_plan.render(&views, whole_plan.canvas(), None).unwrap();
            let solved = whole_plan.solved();
            assert_eq!(solved.seams.is_some(), seams == Seams::GraphCut);
            let (plan, off2, cfi2) = plan_from_sizes::<u8>(&sizes, 3, &hs, &opts, Some(&solved)).unwrap();
            assert_eq!((offset, cfi), (off2, cfi2));
            let mut skipped_one = false;
            for area in [Area::new(7, 5, 41, 29), Area::new(0, 0, 30, 20), Area::new(100, 10, plan.width as i64, 40)] {
                let need = plan.sources(&area);
                skipped_one |= need.len() < imgs.len();
                let given: Vec<_> = need.iter().map(|&i| (i, views[i])).collect();
                let part = plan.render_from(&given, area, None).unwrap();
                let c = whole.channels();
                for y in 0..area.height() {
                    for x in 0..area.width() {
                        let (gx, gy) = (x + area.x0 as usize, y + area.y0 as usize);
                        assert_eq!(part.pixel(x, y), &whole.data()[(gy * whole.width() + gx) * c..][..c], "{blend:?} {seams:?} {area:?}");
                    }
                }
                if let Some(&first) = need.first() {
                    let short: Vec<_> = given.iter().filter(|(i, _)| *i != first).copied().collect();
                    assert!(plan.render_from(&short, area, None).is_err());
                }
            }
            assert!(skipped_one, "some region needs fewer than all the images");
        }
    }
    let opts = MosaicOptions { gain: GainCompensation::PerImage, ..Default::default() };
    assert!(plan_from_sizes::<u8>(&sizes, 3, &hs, &opts, None).is_err());
}
