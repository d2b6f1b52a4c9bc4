//! The renderer alone (no Python), on the scenes of benchmarks/bench_render.py: a 115k-triangle
//! sphere at 1920x1080 through a pinhole and a Brown-Conrady camera (steady state: a renderer
//! reused; and its set-up, the camera's rays and bins), and a textured plane filling the view.
//! Usage: cargo bench -p camgeom --bench render [-- CASE [RUNS]] (CASE: pinhole, brown, fisheye,
//! plane, setup; default all; plane also times warp_perspective of the same texture). For profiling, one case run many times.

use camgeom::camera::PinholeCamera;
use camgeom::distortion::{BrownConrady, Distortion};
use camgeom::image::ImageView;
use camgeom::intrinsics::Intrinsics;
use camgeom::pose::Rigid3;
use camgeom::render::{scenes, ColorFormat, Outputs, RenderOptions, Renderer, Scene, Shading, Texture, Wrap};
use std::time::Instant;

const W: usize = 1920;
const H: usize = 1080;

fn time(name: &str, runs: usize, mut f: impl FnMut()) {
    let mut t: Vec<f64> = (0..runs)
        .map(|_| {
            let s = Instant::now();
            f();
            s.elapsed().as_secs_f64()
        })
        .collect();
    t.sort_by(f64::total_cmp);
    println!("{name}: best {:.2} ms, median {:.2} ms", t[0] * 1e3, t[t.len() / 2] * 1e3);
}

fn main() {
    let case = std::env::args().nth(1).unwrap_or_else(|| "all".into());
    let runs: usize = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(11);
    let flat = RenderOptions { shading: Shading::Flat, ..Default::default() };
    let sphere = Scene::from_mesh(scenes::sphere([0.0; 3], 1.0, 240, 241).unwrap());
    let pose = Rigid3::look_at(&[0.4, -0.8, -3.2], &[0.0; 3], &[0.0, -1.0, 0.0]).unwrap();
    let k = Intrinsics::new(1400.0, 1400.0, (W as f64 - 1.0) / 2.0, (H as f64 - 1.0) / 2.0, 0.0).unwrap();
    let bc = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.28, 0.09, 0.001, -0.0015, 0.0]).unwrap());
    let cams = [("pinhole", PinholeCamera::new(k, Distortion::None, pose)), ("brown", PinholeCamera::new(k, bc, pose))];
    // A fisheye of about the pinhole's focal length (rays to ~55 degrees at the corners).
    let fisheye = camgeom::camera::Camera::new(
        camgeom::camera::CameraModel::OpenCvFisheye,
        &[1000.0, 1000.0, (W as f64 - 1.0) / 2.0, (H as f64 - 1.0) / 2.0, 0.05, -0.01, 0.004, -0.001],
    )
    .unwrap()
    .with_pose(pose);
    let mut cams: Vec<(&str, Box<dyn camgeom::render::RenderCamera + Send>)> =
        cams.into_iter().map(|(n, c)| (n, Box::new(c) as Box<dyn camgeom::render::RenderCamera + Send>)).collect();
    cams.push(("fisheye", Box::new(fisheye)));
    for (name, cam) in &cams {
        if case == "all" || case == *name {
            let r = Renderer::new(cam, W, H, flat).unwrap();
            time(&format!("{name} render"), runs, || {
                std::hint::black_box(r.render(&sphere, None).unwrap());
            });
        }
        if case == "all" || case == "setup" {
            time(&format!("{name} set-up"), runs.min(5), || {
                std::hint::black_box(Renderer::new(cam, W, H, flat).unwrap());
            });
        }
    }
    if case == "all" || case == "plane" {
        let mut state = 1u32;
        let data: Vec<u8> = (0..W * H * 3)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                state as u8
            })
            .collect();
        // Clamped, as Python's Mesh.textured_plane makes it (the quad the warp draws alone).
        let tex = Texture::new(&ImageView::new(&data, W, H, 3).unwrap(), Wrap::Clamp).unwrap();
        let plane = Scene::from_mesh(scenes::textured_plane(std::sync::Arc::new(tex), [W as f64, H as f64], &Rigid3::identity()).unwrap());
        let cam = PinholeCamera::new(
            Intrinsics::new(2000.0, 2000.0, 959.5, 539.5, 0.0).unwrap(),
            Distortion::None,
            Rigid3::look_at(&[1000.0, 500.0, -1900.0], &[960.0, 540.0, 0.0], &[0.0, -1.0, 0.0]).unwrap(),
        );
        let r = Renderer::new(&cam, W, H, flat).unwrap();
        time("plane render (8-bit colour)", runs, || {
            std::hint::black_box(r.render(&plane, None).unwrap());
        });
        let all = RenderOptions {
            outputs: Outputs { color: true, depth: true, triangle_id: true, normals: false },
            color_format: ColorFormat::Float32,
            ..flat
        };
        let r_all = Renderer::new(&cam, W, H, all).unwrap();
        time("plane render, float32 colour + depth + ids", runs, || {
            std::hint::black_box(r_all.render(&plane, None).unwrap());
        });
        // The peer of bench_render.py: the texture warped by the plane-induced homography.
        let src = ImageView::new(&data, W, H, 3).unwrap();
        // image_from_texel = K [r1 r2 t] (plane Z = 0), texel (i, j) centred on plane point (i + 0.5, j + 0.5).
        let (kk, p) = (cam.intrinsics.k(), cam.cam_from_world);
        let rt = nalgebra::Matrix3::from_columns(&[p.r.column(0).into_owned(), p.r.column(1).into_owned(), p.t]);
        let h = kk * rt * nalgebra::Matrix3::new(1.0, 0.0, 0.5, 0.0, 1.0, 0.5, 0.0, 0.0, 1.0);
        time("plane warp_perspective", runs, || {
            std::hint::black_box(camgeom::warp::warp_perspective(&src, &h, W, H, &Default::default()).unwrap());
        });
    }
}
