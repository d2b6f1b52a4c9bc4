//! The renderer's tests. Every camera-generic test runs over [`cameras`]: adding a camera kind
//! is one line there.

use super::*;
use crate::camera::PinholeCamera;
use crate::camera::{AffineCamera, OrthographicCamera, WeakPerspectiveCamera};
use crate::distortion::{BrownConrady, Distortion};
use crate::intrinsics::Intrinsics;
use nalgebra::{Matrix3, Vector3};

const W: usize = 160;
const H: usize = 120;

/// A test-only camera that sees every direction: an equirectangular panorama (pixel x is the
/// longitude around -Y, pixel y the latitude). Not a lens model of the crate: it exists to drive
/// the renderer's rays past 90 and 180 degrees from the optical axis.
struct Panorama {
    pose: Rigid3,
}

impl Panorama {
    fn dir(&self, p: &[f64; 2]) -> Option<[f64; 3]> {
        let lon = (p[0] + 0.5) / W as f64 * 2.0 * std::f64::consts::PI - std::f64::consts::PI;
        let lat = (p[1] + 0.5) / H as f64 * std::f64::consts::PI - std::f64::consts::FRAC_PI_2;
        (lat.abs() <= std::f64::consts::FRAC_PI_2).then(|| [lat.cos() * lon.sin(), lat.sin(), lat.cos() * lon.cos()])
    }
}

impl RenderCamera for Panorama {
    fn cam_from_world(&self) -> Rigid3 {
        self.pose
    }
    fn ray_model(&self) -> RayModel {
        RayModel::Central
    }
    fn pixel_from_cam(&self, pts: &[[f64; 3]], px: &mut [[f64; 2]], valid: &mut [bool]) {
        for ((p, o), v) in pts.iter().zip(px.iter_mut()).zip(valid.iter_mut()) {
            let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let (lon, lat) = (p[0].atan2(p[2]), (p[1] / r).asin());
            *o = [
                (lon + std::f64::consts::PI) / (2.0 * std::f64::consts::PI) * W as f64 - 0.5,
                (lat + std::f64::consts::FRAC_PI_2) / std::f64::consts::PI * H as f64 - 0.5,
            ];
            *v = r > 0.0;
        }
    }
    fn ray_from_pixel(&self, px: &[[f64; 2]], rays: &mut [[f64; 3]], valid: &mut [bool]) {
        for ((p, r), v) in px.iter().zip(rays.iter_mut()).zip(valid.iter_mut()) {
            match self.dir(p) {
                Some(d) => {
                    *r = d;
                    *v = true;
                }
                None => *v = false,
            }
        }
    }
}

fn pose() -> Rigid3 {
    Rigid3::look_at(&[0.3, -0.4, -3.0], &[0.0, 0.0, 0.0], &[0.0, -1.0, 0.0]).unwrap()
}

fn k() -> Intrinsics {
    Intrinsics::new(150.0, 145.0, 79.5, 59.5, 0.3).unwrap()
}

/// Every camera the renderer is tested through, with a name.
fn cameras() -> Vec<(&'static str, Box<dyn RenderCamera + Send>)> {
    let bc = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.1, 0.001, -0.002, 0.0]).unwrap());
    let wide = Intrinsics::new(30.0, 30.0, 79.5, 59.5, 0.0).unwrap();
    let wp = WeakPerspectiveCamera::new(k(), pose(), 3.0).unwrap();
    vec![
        ("pinhole", Box::new(PinholeCamera::new(k(), Distortion::None, pose()))),
        ("brown_conrady", Box::new(PinholeCamera::new(k(), bc, pose()))),
        ("wide_pinhole", Box::new(PinholeCamera::new(wide, Distortion::None, pose()))),
        ("panorama", Box::new(Panorama { pose: pose() })),
        ("weak_perspective", Box::new(wp)),
        ("orthographic", Box::new(OrthographicCamera::new(50.0, 48.0, 79.5, 59.5, pose()).unwrap())),
        (
            "affine",
            Box::new(
                AffineRenderCamera::new(AffineCamera::from_matrix(&crate::camera::CameraKind::matrix3x4(&wp).unwrap()).unwrap()).unwrap(),
            ),
        ),
    ]
}

/// The default options with float32 colour, depth and triangle ids (the tests read them all).
fn full() -> RenderOptions {
    RenderOptions {
        outputs: Outputs { color: true, depth: true, triangle_id: true, normals: false },
        color_format: ColorFormat::Float32,
        ..Default::default()
    }
}

fn flat() -> RenderOptions {
    RenderOptions { shading: Shading::Flat, ..full() }
}

/// A grid mesh of (n + 1)^2 vertices over [-s, s]^2 on the plane z = 0, facing -Z.
fn grid_mesh(n: usize, s: f64) -> Mesh {
    let mut v = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            v.push([-s + 2.0 * s * i as f64 / n as f64, -s + 2.0 * s * j as f64 / n as f64, 0.0]);
        }
    }
    let mut t = Vec::new();
    let r = n as u32 + 1;
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * r + i;
            t.push([a, a + r + 1, a + 1]);
            t.push([a, a + r, a + r + 1]);
        }
    }
    Mesh::new(v, t).unwrap()
}

/// The camera-frame ray (origin, unit direction) of every pixel centre.
fn pixel_rays(cam: &dyn RenderCamera) -> Vec<Option<([f64; 3], [f64; 3])>> {
    let px: Vec<[f64; 2]> = (0..W * H).map(|i| [(i % W) as f64, (i / W) as f64]).collect();
    let mut r = vec![[0.0; 3]; px.len()];
    let mut ok = vec![false; px.len()];
    cam.ray_from_pixel(&px, &mut r, &mut ok);
    r.into_iter()
        .zip(ok)
        .map(|(r, ok)| {
            ok.then(|| match cam.ray_model() {
                RayModel::Central => ([0.0; 3], r),
                RayModel::Parallel => (r, [0.0, 0.0, 1.0]),
            })
        })
        .collect()
}

#[test]
fn plane_depth_is_the_ray_plane_intersection_for_every_camera() {
    let mesh = grid_mesh(7, 1.5);
    for (name, cam) in cameras() {
        let out = render(&Scene::from_mesh(mesh.clone()), &cam, W, H, &flat()).unwrap();
        let p = cam.cam_from_world();
        // The plane z_world = 0 in the camera frame: n . X = n . T with n the third column of R.
        let n = p.r.column(2).into_owned();
        let d = n.dot(&p.t);
        let (mut hits, mut checked) = (0, 0);
        for (i, ray) in pixel_rays(&cam).into_iter().enumerate() {
            let Some((o, dir)) = ray else { continue };
            let (o, dir) = (Vector3::from(o), Vector3::from(dir));
            let t = (d - n.dot(&o)) / n.dot(&dir);
            let x = o + t * dir;
            let w = p.inverse().apply(&[x.x, x.y, x.z]);
            // Parallel cameras draw what lies behind their reference plane too.
            let ahead = t > 0.0 || cam.ray_model() == RayModel::Parallel;
            let inside = ahead && w[0].abs() < 1.5 && w[1].abs() < 1.5;
            let far_from_edge = w[0].abs() < 1.45 && w[1].abs() < 1.45;
            if inside && far_from_edge {
                checked += 1;
                let z = out.depth[i] as f64;
                // 1e-5 relative: float32 depth output (6e-8) and the ray's own rounding, with room.
                assert!((z - x.z).abs() <= 1e-5 * x.z.abs().max(1e-3), "{name}: pixel {i}: depth {z} vs {}", x.z);
                assert!(out.triangle_id[i] >= 0);
                hits += 1;
            } else if !inside && t.is_finite() && (w[0].abs() > 1.55 || w[1].abs() > 1.55 || !ahead) {
                assert!(out.depth[i].is_nan(), "{name}: pixel {i} off the plane has depth {}", out.depth[i]);
            }
        }
        assert!(checked > 500, "{name}: only {checked} pixels on the plane");
        assert_eq!(hits, checked);
    }
}

#[test]
fn meshes_have_no_cracks() {
    // 2 x 40 x 40 triangles over the whole view: every pixel sees one of them.
    let mesh = grid_mesh(40, 50.0);
    for (name, cam) in cameras() {
        if name == "panorama" {
            continue; // sees the plane's horizon, where samples graze it
        }
        let out = render(&Scene::from_mesh(mesh.clone()), &cam, W, H, &flat()).unwrap();
        let rays = pixel_rays(&cam);
        let holes = (0..W * H).filter(|&i| rays[i].is_some() && out.triangle_id[i] < 0).count();
        assert_eq!(holes, 0, "{name}: {holes} pixels without a triangle");
    }
}

#[test]
fn points_land_where_the_camera_projects_them() {
    for (name, cam) in cameras() {
        // Points on the rays of a grid of pixels (so splats never overlap), at varied depths.
        let targets: Vec<[f64; 2]> = (0..20)
            .map(|k| {
                let (i, j) = ((k % 5) as f64, (k / 5) as f64);
                [20.0 + 28.0 * i + 0.37 * j, 15.0 + 25.0 * j + 0.21 * i]
            })
            .collect();
        let mut rays = vec![[0.0; 3]; targets.len()];
        let mut ok = vec![false; targets.len()];
        cam.ray_from_pixel(&targets, &mut rays, &mut ok);
        let world_from_cam = cam.cam_from_world().inverse();
        let pts: Vec<[f64; 3]> = rays
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let t = 2.5 + 0.1 * (k % 7) as f64;
                let p = match cam.ray_model() {
                    RayModel::Central => [t * r[0], t * r[1], t * r[2]],
                    RayModel::Parallel => [r[0], r[1], t],
                };
                world_from_cam.apply(&p)
            })
            .collect();
        let set = PointSet { points: pts.clone(), colors: None, color: [1.0; 3], size: 2.0 };
        let scene = Scene { points: vec![set], ..Default::default() };
        let out = render(&scene, &cam, W, H, &flat()).unwrap();
        let p = cam.cam_from_world();
        let cam_pts: Vec<[f64; 3]> = pts.iter().map(|q| p.apply(q)).collect();
        let mut px = vec![[0.0; 2]; pts.len()];
        cam.pixel_from_cam(&cam_pts, &mut px, &mut ok);
        for (q, valid) in px.iter().zip(&ok) {
            assert!(*valid, "{name}");
            // Coverage-weighted centroid over a 5 x 5 window.
            let (cx, cy) = (q[0].round() as i64, q[1].round() as i64);
            let (mut s, mut sx, mut sy) = (0.0, 0.0, 0.0);
            for y in cy - 2..=cy + 2 {
                for x in cx - 2..=cx + 2 {
                    let a = out.color[(y as usize) * W + x as usize][3] as f64;
                    s += a;
                    sx += a * x as f64;
                    sy += a * y as f64;
                }
            }
            // 1e-5 px: float32 coverage (relative 6e-8) summed over ~9 pixels at coordinates ~1e2.
            assert!((sx / s - q[0]).abs() < 1e-5 && (sy / s - q[1]).abs() < 1e-5, "{name}: {:?} vs {q:?}", (sx / s, sy / s));
        }
    }
}

#[test]
fn straight_lines_bend_as_the_lens_bends_them() {
    for (name, cam) in cameras() {
        let a = [-1.2, 0.8, 0.0];
        let b = [1.2, 0.7, 0.3];
        let set = LineSet { points: vec![a, b], segments: vec![[0, 1]], colors: None, color: [1.0; 3], width: 1.0 };
        let out = render(&Scene { lines: vec![set], ..Default::default() }, &cam, W, H, &flat()).unwrap();
        // The curve, densely sampled.
        let p = cam.cam_from_world();
        let pts: Vec<[f64; 3]> = (0..=4000)
            .map(|i| {
                let t = i as f64 / 4000.0;
                p.apply(&[a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])])
            })
            .collect();
        let mut px = vec![[0.0; 2]; pts.len()];
        let mut ok = vec![false; pts.len()];
        cam.pixel_from_cam(&pts, &mut px, &mut ok);
        let curve: Vec<[f64; 2]> = px.into_iter().zip(ok).filter(|(_, o)| *o).map(|(q, _)| q).collect();
        let mut drawn = 0;
        for i in 0..W * H {
            if out.color[i][3] < 0.5 {
                continue;
            }
            drawn += 1;
            let (x, y) = ((i % W) as f64, (i / W) as f64);
            let d = curve.iter().map(|q| (q[0] - x).hypot(q[1] - y)).fold(f64::INFINITY, f64::min);
            // Pixels at least half covered lie within half the width of the curve, plus the
            // drawing tolerance and the curve's sampling step.
            assert!(d <= 0.5 + overlay::LINE_TOLERANCE + 0.05, "{name}: pixel ({x}, {y}) is {d} px off the curve");
        }
        assert!(drawn > 15, "{name}: only {drawn} line pixels");
    }
}

#[test]
fn a_lens_bends_an_edge_the_pinhole_keeps_straight() {
    // The same long horizontal edge: its image is a straight row for the pinhole, curved through
    // Brown-Conrady (barrel distortion pulls the ends towards the centre).
    let cams = cameras();
    let pose = Rigid3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 2.0));
    let mut rows = Vec::new();
    for name in ["pinhole", "brown_conrady"] {
        let cam = &cams.iter().find(|c| c.0 == name).unwrap().1;
        // A band whose lower edge is the 3D line y = 0.6, z = 0: a quad from x = -3 to 3.
        let mut m =
            Mesh::new(vec![[-3.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 0.6, 0.0], [-3.0, 0.6, 0.0]], vec![[0, 1, 2], [0, 2, 3]]).unwrap();
        m.color = [1.0; 3];
        let r = Renderer::new(cam, W, H, flat()).unwrap().render(&Scene::from_mesh(m), Some(&pose)).unwrap();
        // Lowest covered row in the centre column and at the left and right edges.
        let lowest = |x: usize| (0..H).rev().find(|&y| r.triangle_id[y * W + x] >= 0).unwrap();
        rows.push([lowest(5), lowest(W / 2), lowest(W - 6)]);
    }
    assert!(rows[0][0].abs_diff(rows[0][1]) <= 1 && rows[0][2].abs_diff(rows[0][1]) <= 1, "{rows:?}");
    assert!(rows[1][0] + 2 <= rows[1][1] && rows[1][2] + 2 <= rows[1][1], "{rows:?}");
}

#[test]
fn panorama_sees_behind_the_camera() {
    let cam = Panorama { pose: Rigid3::identity() };
    // A box behind the camera (z < 0) and one in front.
    let mut scene = Scene::default();
    scene.meshes.push(std::sync::Arc::new(scenes::box_mesh([0.0, 0.0, -3.0], [1.0, 1.0, 1.0]).unwrap()));
    scene.meshes.push(std::sync::Arc::new(scenes::box_mesh([0.0, 0.0, 3.0], [1.0, 1.0, 1.0]).unwrap()));
    let out = render(&scene, &cam, W, H, &flat()).unwrap();
    // Centre column: the front box; the seam columns (longitude +-180): the back box.
    let c = (H / 2) * W + W / 2;
    assert!(out.triangle_id[c] >= 12, "{}", out.triangle_id[c]);
    assert!((out.depth[c] as f64 - 2.5).abs() < 1e-3);
    let back = (H / 2) * W;
    assert!((0..12).contains(&out.triangle_id[back]));
    assert!(out.depth[back] < -2.0);
}

#[test]
fn back_faces_are_culled_on_request() {
    let bx = scenes::box_mesh([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]).unwrap();
    let cam = PinholeCamera::new(k(), Distortion::None, pose());
    let all = render(&Scene::from_mesh(bx.clone()), &cam, W, H, &flat()).unwrap();
    let culled = render(&Scene::from_mesh(bx), &cam, W, H, &RenderOptions { cull_back_faces: true, ..flat() }).unwrap();
    // A closed box looks the same either way...
    assert_eq!(all.triangle_id, culled.triangle_id);
    // ... but a plane seen from its back disappears.
    let mut plane = grid_mesh(2, 1.0);
    for t in &mut plane.triangles {
        t.swap(1, 2);
    }
    let out = render(&Scene::from_mesh(plane), &cam, W, H, &RenderOptions { cull_back_faces: true, ..flat() }).unwrap();
    assert!(out.triangle_id.iter().all(|&i| i < 0));
}

#[test]
fn supersampling_antialiases_edges_and_keeps_centres() {
    let cam = PinholeCamera::new(k(), Distortion::None, pose());
    let scene = Scene::from_mesh(scenes::box_mesh([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]).unwrap());
    let one = render(&scene, &cam, W, H, &flat()).unwrap();
    let three = render(&scene, &cam, W, H, &RenderOptions { supersample: 3, ..flat() }).unwrap();
    assert_eq!(one.triangle_id, three.triangle_id);
    let partial = three.color.iter().filter(|c| c[3] > 0.0 && c[3] < 1.0).count();
    assert!(partial > 50);
    assert!(one.color.iter().all(|c| c[3] == 0.0 || c[3] == 1.0));
    assert!(Renderer::new(&cam, W, H, RenderOptions { supersample: 2, ..flat() }).is_err());
}

#[test]
fn lambert_shading_follows_the_normal() {
    let cam = PinholeCamera::new(k(), Distortion::None, Rigid3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 3.0)));
    let plane = grid_mesh(1, 2.0);
    let opts = RenderOptions { shading: Shading::Lambert { ambient: 0.0 }, light: Some([0.0, 0.0, -1.0]), ..full() };
    let out = render(&Scene::from_mesh(plane.clone()), &cam, W, H, &opts).unwrap();
    let c = out.color[(H / 2) * W + W / 2];
    assert!((c[0] - 0.8).abs() < 1e-6, "{c:?}");
    let opts = RenderOptions { light: Some([1.0, 0.0, -1.0]), outputs: Outputs { normals: true, ..opts.outputs }, ..opts };
    let out = render(&Scene::from_mesh(plane), &cam, W, H, &opts).unwrap();
    let c = out.color[(H / 2) * W + W / 2];
    assert!((c[0] - 0.8 * std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6, "{c:?}");
    let n = out.normals.unwrap()[(H / 2) * W + W / 2];
    assert!((n[2] + 1.0).abs() < 1e-6);
}

#[test]
fn bad_input_is_refused() {
    let cam = PinholeCamera::new(k(), Distortion::None, pose());
    let mut m = grid_mesh(1, 1.0);
    m.triangles[0][1] = 99;
    assert!(matches!(render(&Scene::from_mesh(m), &cam, W, H, &flat()), Err(Error::InvalidArgument { .. })));
    let mut m = grid_mesh(1, 1.0);
    m.vertices[0][0] = f64::NAN;
    assert!(render(&Scene::from_mesh(m), &cam, W, H, &flat()).is_err());
    assert!(render(&Scene::default(), &cam, 0, H, &flat()).is_err());
    assert!(render(&Scene::default(), &cam, W, H, &RenderOptions { near: -1.0, ..flat() }).is_err());
}

#[test]
fn textured_plane_shows_its_texels() {
    // A 4 x 4 texture on plane coordinates [0, 4]^2 seen head-on at 10 pixels per texel: texel
    // (i, j) has its centre at pixel (10 i + 5, 10 j + 5).
    let data: Vec<u8> = (0..16).map(|i| (i * 16) as u8).collect();
    let tex = Texture::new(&crate::image::ImageView::new(&data, 4, 4, 1).unwrap(), Wrap::Clamp).unwrap();
    let plane = scenes::textured_plane(std::sync::Arc::new(tex), [4.0, 4.0], &Rigid3::identity()).unwrap();
    let k = Intrinsics::new(100.0, 100.0, 0.0, 0.0, 0.0).unwrap();
    let cam = PinholeCamera::new(k, Distortion::None, Rigid3::new(Matrix3::identity(), Vector3::new(0.0, 0.0, 10.0)));
    let out = render(&Scene::from_mesh(plane), &cam, 50, 50, &flat()).unwrap();
    let at = |x: usize, y: usize| (out.color[y * 50 + x][0] * 255.0).round() as u8;
    assert_eq!(at(5, 5), 0);
    assert_eq!(at(15, 15), 5 * 16);
    assert_eq!(at(35, 25), 11 * 16);
    assert!(out.triangle_id[45 * 50 + 45] < 0);
    assert!((out.depth[25 * 50 + 25] - 10.0).abs() < 1e-6);
}

#[test]
fn orbit_cameras_look_at_the_target_from_the_radius() {
    let poses = paths::orbit(&[1.0, 2.0, 3.0], &[5.0, 2.0, 3.0], &[0.0, 0.0, 1.0], 2.0, 0.3, 8).unwrap();
    assert_eq!(poses.len(), 8);
    for p in &poses {
        let c = p.origin_of_b_in_a();
        assert!(((c - Vector3::new(1.0, 2.0, 3.0)).norm() - 2.0).abs() < 1e-12);
        let t = p.apply(&[1.0, 2.0, 3.0]);
        assert!(t[0].abs() < 1e-12 && t[1].abs() < 1e-12 && (t[2] - 2.0).abs() < 1e-12);
    }
    let dz = paths::dolly_zoom(&k(), &pose(), &[0.0, 0.0, 0.0], &[1.0, 2.0]).unwrap();
    let z0 = dz[0].1.apply(&[0.0, 0.0, 0.0])[2];
    let z1 = dz[1].1.apply(&[0.0, 0.0, 0.0])[2];
    assert!((z1 - 2.0 * z0).abs() < 1e-12 && (dz[1].0.fx - 2.0 * k().fx).abs() < 1e-12);
}

#[test]
fn obj_and_ply_files_give_the_same_mesh() {
    let dir = std::env::temp_dir().join(format!("camgeom_render_io_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let obj = dir.join("quad.obj");
    std::fs::write(dir.join("quad.mtl"), "newmtl red\nKd 1 0 0\nmap_Kd tex.png\n").unwrap();
    std::fs::write(
        &obj,
        "mtllib quad.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nusemtl red\nf 1/1 2/2 3/3 4/4\n",
    )
    .unwrap();
    let ascii = dir.join("quad.ply");
    std::fs::write(&ascii, "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 255 0 0\n1 0 0 255 0 0\n1 1 0 255 0 0\n0 1 0 255 0 0\n4 0 1 2 3\n").unwrap();
    let binary = dir.join("quad_bin.ply");
    let mut b = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty double z\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for v in [[0.0f64, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]] {
        for c in v {
            b.extend(c.to_le_bytes());
        }
    }
    for t in [[0u32, 1, 2], [0, 2, 3]] {
        b.push(3);
        for i in t {
            b.extend(i.to_le_bytes());
        }
    }
    std::fs::write(&binary, b).unwrap();
    let o = io::load(&obj).unwrap();
    assert_eq!(o.len(), 1);
    assert_eq!(o[0].mesh.triangles.len(), 2);
    assert_eq!(o[0].mesh.color, [1.0, 0.0, 0.0]);
    assert_eq!(o[0].texture_path.as_deref(), Some(dir.join("tex.png").as_path()));
    assert!(o[0].mesh.uvs.is_some());
    let a = io::load(&ascii).unwrap();
    assert_eq!(a[0].mesh.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(a[0].mesh.colors.as_ref().unwrap()[0], [1.0, 0.0, 0.0]);
    let bm = io::load(&binary).unwrap();
    assert_eq!(bm[0].mesh.vertices, a[0].mesh.vertices);
    assert_eq!(bm[0].mesh.triangles, a[0].mesh.triangles);
    assert!(matches!(io::load(&dir.join("none.ply")), Err(Error::InvalidArgument { .. })));
    std::fs::write(dir.join("bad.ply"), "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\n0\n").unwrap();
    assert!(io::load(&dir.join("bad.ply")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn fly_through_follows_the_path_and_looks_ahead() {
    let way = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.0, 10.0]];
    let poses = paths::fly_through(&way, &[0.0, -1.0, 0.0], 1.0, 4).unwrap();
    // Equal arc-length steps of 5 along the 20-unit path.
    let centres: Vec<_> = poses.iter().map(|p| p.origin_of_b_in_a()).collect();
    for (c, e) in centres.iter().zip([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 0.0, 5.0]]) {
        assert!((c - Vector3::from(e)).norm() < 1e-12, "{c:?}");
    }
    // Frame 1 looks along +X (the point 1 ahead is straight in front), frame 3 along +Z.
    let ahead = poses[1].apply(&[6.0, 0.0, 0.0]);
    assert!(ahead[0].abs() < 1e-12 && ahead[1].abs() < 1e-12 && (ahead[2] - 1.0).abs() < 1e-12);
    let ahead = poses[3].apply(&[10.0, 0.0, 6.0]);
    assert!(ahead[0].abs() < 1e-12 && (ahead[2] - 1.0).abs() < 1e-12);
    assert!(paths::fly_through(&way[..1], &[0.0, -1.0, 0.0], 1.0, 4).is_err());
    let lp = paths::look_at_path(&[[0.0, 0.0, -5.0]], &[[0.0; 3]], &[0.0, -1.0, 0.0]).unwrap();
    assert!((lp[0].apply(&[0.0; 3])[2] - 5.0).abs() < 1e-12);
}

/// A scene with many shared edges, occlusion and triangles at every scale: a sphere in front of
/// a box on a finely cut ground plane.
fn busy_scene() -> Scene {
    let mut scene = Scene::default();
    scene.meshes.push(std::sync::Arc::new(scenes::sphere([0.0, 0.0, 0.0], 1.0, 40, 60).unwrap()));
    scene.meshes.push(std::sync::Arc::new(scenes::box_mesh([1.2, 0.4, 1.0], [1.0, 1.6, 0.8]).unwrap()));
    let mut ground = grid_mesh(60, 4.0);
    for v in &mut ground.vertices {
        v[2] = 1.5 + 0.05 * (3.0 * v[0]).sin();
    }
    scene.meshes.push(std::sync::Arc::new(ground));
    scene
}

#[test]
fn simd_and_scalar_loops_give_the_same_rendering() {
    let scene = busy_scene();
    for near in [0.0, 2.9] {
        for (name, cam) in cameras() {
            let opts = RenderOptions { near, ..flat() };
            let out: Vec<Rendered> = crate::simd::Isa::available()
                .into_iter()
                .map(|isa| Renderer::new(&cam, W, H, opts).unwrap().with_isa(isa).render(&scene, None).unwrap())
                .collect();
            for o in &out[1..] {
                assert_eq!(o.triangle_id, out[0].triangle_id, "{name}, near {near}");
                let bad = o.depth.iter().zip(&out[0].depth).position(|(a, b)| a.to_bits() != b.to_bits());
                assert!(
                    bad.is_none(),
                    "{name}: pixel {bad:?}: {:?} vs {:?}, id {:?}",
                    bad.map(|i| o.depth[i]),
                    bad.map(|i| out[0].depth[i]),
                    bad.map(|i| o.triangle_id[i])
                );
            }
            // Not a vacuous comparison: the scene covers a good part of every view (the widest
            // sees it small, the near distance cuts it).
            let seen = out[0].triangle_id.iter().filter(|&&i| i >= 0).count();
            assert!(seen > W * H / 40, "{name}, near {near}: {seen}");
        }
    }
}

#[test]
fn a_pinhole_is_rasterised_on_its_lattice_like_binned_samples() {
    // Ideal pinhole and parallel cameras are lattices; a lens is not.
    for (name, cam) in cameras() {
        let g = SampleGrid::new(&cam, W, H, 1).unwrap();
        let expect = !matches!(name, "brown_conrady" | "panorama");
        assert_eq!(g.is_lattice(), expect, "{name}");
    }
    let scene = busy_scene();
    for (name, cam) in cameras() {
        if matches!(name, "brown_conrady" | "panorama") {
            continue;
        }
        let lat = Renderer::new(&cam, W, H, flat()).unwrap();
        let binned = Renderer::with_grid(&cam, SampleGrid::build(&cam, W, H, 1, false).unwrap(), flat());
        assert!(!binned.grid().is_lattice());
        let (a, b) = (lat.render(&scene, None).unwrap(), binned.render(&scene, None).unwrap());
        let same = a.triangle_id.iter().zip(&b.triangle_id).filter(|(x, y)| x == y).count();
        // Both decide in f64, one on the fitted lattice (within 1e-8 of a sample spacing of
        // the camera's rays), one on the rays themselves: only a sample that close to an edge
        // may go either way.
        assert!(same as f64 >= 0.9999 * (W * H) as f64, "{name}: {same} of {}", W * H);
        for i in 0..W * H {
            if a.triangle_id[i] >= 0 && a.triangle_id[i] == b.triangle_id[i] {
                // The same triangle, depth in f64 from either ray: float32 output rounding.
                let (x, y) = (a.depth[i] as f64, b.depth[i] as f64);
                assert!((x - y).abs() <= 2e-7 * x.abs().max(1e-3), "{name}: {x} vs {y}");
            }
        }
    }
}

#[test]
fn triangles_crossing_behind_the_camera_are_drawn_in_front_only() {
    // A ground plane y = 1 (camera frame) from far behind to far in front of the camera: every
    // pixel below the horizon sees it at the ray-plane intersection, none above.
    let mesh = Mesh::new(vec![[-50.0, 1.0, -50.0], [50.0, 1.0, -50.0], [50.0, 1.0, 50.0], [-50.0, 1.0, 50.0]], vec![[0, 1, 2], [0, 2, 3]])
        .unwrap();
    for (name, cam) in cameras() {
        if cam.ray_model() == RayModel::Parallel {
            continue;
        }
        let r = Renderer::new(&cam, W, H, flat()).unwrap();
        let out = r.render(&Scene::from_mesh(mesh.clone()), Some(&Rigid3::identity())).unwrap();
        let mut seen = 0;
        for (i, ray) in pixel_rays(&cam).into_iter().enumerate() {
            let Some((_, d)) = ray else { continue };
            let t = 1.0 / d[1];
            let p = [t * d[0], 1.0, t * d[2]];
            if d[1] > 1e-3 && p[0].abs() < 49.0 && p[2].abs() < 49.0 {
                seen += 1;
                let z = out.depth[i] as f64;
                assert!((z - p[2]).abs() <= 1e-5 * p[2].abs().max(1e-3), "{name}: pixel {i}: {z} vs {}", p[2]);
            } else if d[1] < -1e-3 {
                assert!(out.triangle_id[i] < 0, "{name}: pixel {i} above the horizon");
            }
        }
        assert!(seen > 100, "{name}: {seen}");
    }
}

#[test]
fn the_near_distance_clips_surfaces() {
    let mesh = grid_mesh(8, 2.0);
    for (name, cam) in cameras() {
        if cam.ray_model() == RayModel::Parallel {
            continue;
        }
        let all = render(&Scene::from_mesh(mesh.clone()), &cam, W, H, &flat()).unwrap();
        let near = 3.2;
        let clipped = render(&Scene::from_mesh(mesh.clone()), &cam, W, H, &RenderOptions { near, ..flat() }).unwrap();
        let (mut kept, mut cut) = (0, 0);
        for (i, ray) in pixel_rays(&cam).into_iter().enumerate() {
            let Some((_, d)) = ray else { continue };
            if all.triangle_id[i] < 0 {
                continue;
            }
            let dist = all.depth[i] as f64 / d[2];
            // Away from the near sphere by more than f32 resolution: clipped exactly there.
            if dist < near * (1.0 - 1e-5) {
                assert!(clipped.triangle_id[i] < 0, "{name}: pixel {i} at {dist}");
                cut += 1;
            } else if dist > near * (1.0 + 1e-5) {
                assert_eq!(clipped.triangle_id[i], all.triangle_id[i], "{name}: pixel {i}");
                kept += 1;
            }
        }
        assert!(kept > 100 && cut > 100, "{name}: kept {kept}, cut {cut}");
    }
}

#[test]
fn fine_meshes_stay_watertight_at_any_offset() {
    // Thousands of sub-pixel triangles with vertices at awkward positions (and some exactly on
    // sample rays): every sample that sees the mesh's interior sees one of them.
    let mut mesh = grid_mesh(180, 1.2);
    for (k, v) in mesh.vertices.iter_mut().enumerate() {
        let f = (k as f64 * 0.618_033_988_75).fract() - 0.5;
        if v[0].abs() < 1.19 && v[1].abs() < 1.19 {
            v[0] += 0.004 * f;
            v[1] -= 0.003 * f;
        }
        // Bumps that vanish on the border, so the mesh's outline is the coarse square's.
        let fade = (1.0 - (v[0] / 1.2).powi(2)) * (1.0 - (v[1] / 1.2).powi(2));
        v[2] = 0.1 * fade * (v[0] * 2.0).sin() * (v[1] * 3.0).cos();
    }
    for (name, cam) in cameras() {
        if name == "panorama" {
            continue;
        }
        for shift in [0.0, 1.0 / 3.0, 0.5] {
            let pose = Rigid3::new(Matrix3::identity(), Vector3::new(shift * 0.01, -shift * 0.007, 2.5));
            let r = Renderer::new(&cam, W, H, flat()).unwrap();
            let out = r.render(&Scene::from_mesh(mesh.clone()), Some(&pose)).unwrap();
            let coarse = r.render(&Scene::from_mesh(grid_mesh(1, 1.2)), Some(&pose)).unwrap();
            let holes = (0..W * H)
                .filter(|&i| {
                    // Inside the coarse square away from its border: the fine mesh covers it.
                    let inner = (-1..=1).all(|dy: i64| {
                        (-1..=1).all(|dx: i64| {
                            let (x, y) = ((i % W) as i64 + dx, (i / W) as i64 + dy);
                            x >= 0 && y >= 0 && x < W as i64 && y < H as i64 && coarse.triangle_id[(y as usize) * W + x as usize] >= 0
                        })
                    });
                    inner && out.triangle_id[i] < 0
                })
                .count();
            assert_eq!(holes, 0, "{name}, shift {shift}");
        }
    }
}

#[test]
fn a_textured_plane_through_its_homography_equals_the_per_sample_shading() {
    // A random texture on a plane seen obliquely: magnified near the camera, minified far off,
    // its borders and the background in view; drawn once through the plane's warped texture
    // and once sample by sample (a second, unseen mesh turns the plane path off).
    let (tw, th) = (64, 48);
    let mut state = 7u32;
    let data: Vec<u8> = (0..tw * th * 3)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as u8
        })
        .collect();
    for wrap in [Wrap::Repeat, Wrap::Clamp] {
        let tex = Texture::new(&crate::image::ImageView::new(&data, tw, th, 3).unwrap(), wrap).unwrap();
        let plane = scenes::textured_plane(std::sync::Arc::new(tex), [4.0, 3.0], &Rigid3::identity()).unwrap();
        let cam = PinholeCamera::new(
            Intrinsics::new(150.0, 150.0, 79.5, 59.5, 0.0).unwrap(),
            Distortion::None,
            Rigid3::look_at(&[-0.5, 4.0, -2.0], &[2.0, 1.2, 0.0], &[0.0, 0.0, -1.0]).unwrap(),
        );
        let r = Renderer::new(&cam, W, H, flat()).unwrap();
        let one = Scene::from_mesh(plane.clone());
        let mut two = one.clone();
        two.meshes.push(std::sync::Arc::new(
            Mesh::new(vec![[0.0, 0.0, -500.0], [0.1, 0.0, -500.0], [0.0, 0.1, -500.0]], vec![[0, 1, 2]]).unwrap(),
        ));
        // The plane path is taken for the plane alone.
        let pose = cam.cam_from_world();
        let setups: Vec<_> = plane
            .triangles
            .iter()
            .map(|t| {
                let v = t.map(|i| pose.apply(&plane.vertices[i as usize]));
                let grid::Layout::Lattice(l) = &r.grid().layout else { unreachable!() };
                raster::TriSetup::new(&v, RayModel::Central, false).map(|s| s.in_samples(l))
            })
            .collect();
        assert!(plane::plane_colors(r.grid(), &one, &setups, r.options()).is_some());
        assert!(plane::plane_colors(r.grid(), &two, &setups, r.options()).is_none());
        let (a, b) = (r.render(&one, None).unwrap(), r.render(&two, None).unwrap());
        assert_eq!(a.triangle_id, b.triangle_id);
        assert!(a.depth.iter().zip(&b.depth).all(|(x, y)| x.to_bits() == y.to_bits()));
        let hit = a.triangle_id.iter().filter(|&&i| i >= 0).count();
        assert!(hit > W * H / 4 && hit < W * H, "{hit}");
        let mut worst = 0.0f32;
        for (p, q) in a.color.iter().zip(&b.color) {
            for k in 0..4 {
                worst = worst.max((p[k] - q[k]).abs());
            }
        }
        // The warp engine rounds its bilinear blend to 8 bits (half a level), the per-sample
        // lookup keeps it in f32; both blend the same four texels with the same weights.
        assert!(worst <= 0.5 / 255.0 + 1e-6, "{wrap:?}: {worst}");
    }
}

/// The textured plane of [`a_textured_plane_through_its_homography_equals_the_per_sample_shading`]
/// (magnified near the camera, minified far off, its borders in view) and its camera; a random
/// texture of `channels` (3: opaque, 4: random alpha).
fn oblique_textured_plane(channels: usize) -> (Scene, PinholeCamera) {
    let (tw, th) = (64, 48);
    let mut state = 11u32;
    let data: Vec<u8> = (0..tw * th * channels)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            state as u8
        })
        .collect();
    let tex = Texture::new(&crate::image::ImageView::new(&data, tw, th, channels).unwrap(), Wrap::Clamp).unwrap();
    let plane = scenes::textured_plane(std::sync::Arc::new(tex), [4.0, 3.0], &Rigid3::identity()).unwrap();
    let cam = PinholeCamera::new(
        Intrinsics::new(150.0, 150.0, 79.5, 59.5, 0.0).unwrap(),
        Distortion::None,
        Rigid3::look_at(&[-0.5, 4.0, -2.0], &[2.0, 1.2, 0.0], &[0.0, 0.0, -1.0]).unwrap(),
    );
    (Scene::from_mesh(plane), cam)
}

#[test]
fn outputs_left_out_are_empty_and_the_rest_is_the_full_rendering() {
    // Every subset of the outputs, in both colour formats, against the full float32 rendering:
    // the buffers computed are bit for bit those of the full one and 8-bit colour is its
    // quantise(), through every path of the shading (the plane's warped texture and its
    // per-sample corrections, vertex colours with Lambert shading, supersampling, points and
    // lines drawn over the surfaces, binned lens samples).
    let (plane, plane_cam) = oblique_textured_plane(4);
    let mut colored = scenes::sphere([0.0, 0.0, 0.0], 1.0, 30, 40).unwrap();
    colored.colors = Some(colored.vertices.iter().map(|v| v.map(|c| (0.5 + 0.5 * c) as f32)).collect());
    let mut overlaid = busy_scene();
    overlaid.points.push(PointSet { points: vec![[0.0, 0.0, -1.2], [0.5, 0.5, -0.5]], colors: None, color: [1.0, 0.2, 0.1], size: 3.0 });
    let bc = Distortion::BrownConrady(BrownConrady::from_opencv(&[-0.3, 0.1, 0.001, -0.002, 0.0]).unwrap());
    let lens: Box<dyn RenderCamera + Send> = Box::new(PinholeCamera::new(k(), bc, pose()));
    let pin: Box<dyn RenderCamera + Send> = Box::new(PinholeCamera::new(k(), Distortion::None, pose()));
    let plane_cam: Box<dyn RenderCamera + Send> = Box::new(plane_cam);
    let lambert = full();
    let cases: Vec<(&str, &Box<dyn RenderCamera + Send>, Scene, RenderOptions)> = vec![
        ("plane", &plane_cam, plane, flat()),
        ("vertex colours", &pin, Scene::from_mesh(colored.clone()), lambert),
        ("lens", &lens, Scene::from_mesh(colored), lambert),
        ("supersampled", &pin, busy_scene(), RenderOptions { supersample: 3, ..lambert }),
        ("points over meshes", &pin, overlaid, flat()),
    ];
    for (name, cam, scene, opts) in cases {
        let all = Outputs { color: true, depth: true, triangle_id: true, normals: true };
        let full = Renderer::new(cam, W, H, RenderOptions { outputs: all, ..opts }).unwrap().render(&scene, None).unwrap();
        let quantised: Vec<[u8; 4]> = full.color.iter().map(|c| c.map(quantise)).collect();
        let full_normals = full.normals.clone().unwrap();
        for mask in 0..16u32 {
            let outputs = Outputs { color: mask & 1 != 0, depth: mask & 2 != 0, triangle_id: mask & 4 != 0, normals: mask & 8 != 0 };
            for format in [ColorFormat::Float32, ColorFormat::U8] {
                let o = RenderOptions { outputs, color_format: format, ..opts };
                let r = Renderer::new(cam, W, H, o).unwrap().render(&scene, None).unwrap();
                let what = format!("{name}, {outputs:?}, {format:?}");
                let f32_color = outputs.color && format == ColorFormat::Float32;
                assert_eq!(r.color.len(), if f32_color { W * H } else { 0 }, "{what}");
                if f32_color {
                    assert!(r.color.iter().flatten().zip(full.color.iter().flatten()).all(|(a, b)| a.to_bits() == b.to_bits()), "{what}");
                }
                if outputs.color && format == ColorFormat::U8 {
                    assert!(r.rgba8 == quantised, "{what}");
                } else {
                    assert!(r.rgba8.is_empty(), "{what}");
                }
                if outputs.depth {
                    assert!(r.depth.iter().zip(&full.depth).all(|(a, b)| a.to_bits() == b.to_bits()), "{what}");
                } else {
                    assert!(r.depth.is_empty(), "{what}");
                }
                assert_eq!(r.triangle_id, if outputs.triangle_id { full.triangle_id.clone() } else { vec![] }, "{what}");
                match &r.normals {
                    Some(n) => {
                        assert!(outputs.normals, "{what}");
                        assert!(n.iter().flatten().zip(full_normals.iter().flatten()).all(|(a, b)| a.to_bits() == b.to_bits()), "{what}");
                    }
                    None => assert!(!outputs.normals, "{what}"),
                }
            }
        }
        assert_eq!(full.color_u8(true), quantised.as_flattened(), "{name}");
    }
}

#[test]
fn the_8_bit_plane_path_corrects_the_warp_where_the_lookup_differs() {
    // The oblique plane has pixels of every kind: background, warped texels at full resolution,
    // and minified texels or texture borders shaded sample by sample; the 8-bit colour takes the
    // warp's buffer and must still equal the float32 rendering quantised at each of them.
    for channels in [3, 4] {
        let (scene, cam) = oblique_textured_plane(channels);
        let f = Renderer::new(&cam, W, H, flat()).unwrap().render(&scene, None).unwrap();
        let o = RenderOptions { color_format: ColorFormat::U8, outputs: Outputs { color: true, ..Outputs::none() }, ..flat() };
        let u = Renderer::new(&cam, W, H, o).unwrap().render(&scene, None).unwrap();
        let covered = f.color.iter().filter(|c| c[3] == 1.0).count();
        assert!(covered > W * H / 4 && covered < W * H, "{covered}");
        // Both kinds of covered pixel are present: float32 colours that are exact multiples of
        // 1/255 come from the warp; the others from the per-sample trilinear lookup.
        let warped = f.color.iter().filter(|c| c[3] == 1.0 && c[..3].iter().all(|v| (v * 255.0).fract() == 0.0)).count();
        assert!(warped > covered / 4 && warped < covered, "{channels} channels: {warped} of {covered}");
        for (i, (a, b)) in f.color.iter().zip(&u.rgba8).enumerate() {
            assert_eq!(a.map(quantise), *b, "{channels} channels, pixel {i}");
        }
    }
}

#[test]
fn a_textured_quad_drawn_by_the_warp_equals_the_rasterised_one() {
    // A random texture on a plane seen obliquely, magnified everywhere, its borders and the
    // background in view: drawn by the warp alone (the quad path) and by the rasteriser with
    // the per-sample lookup (a second, unseen mesh turns the quad path off); opaque and not.
    for channels in [3, 4] {
        let (tw, th) = (64, 48);
        let mut state = 5u32;
        let data: Vec<u8> = (0..tw * th * channels)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                state as u8
            })
            .collect();
        let tex = Texture::new(&crate::image::ImageView::new(&data, tw, th, channels).unwrap(), Wrap::Clamp).unwrap();
        let plane = scenes::textured_plane(std::sync::Arc::new(tex), [4.0, 3.0], &Rigid3::identity()).unwrap();
        let cam = PinholeCamera::new(
            Intrinsics::new(150.0, 150.0, 79.5, 59.5, 0.0).unwrap(),
            Distortion::None,
            Rigid3::look_at(&[0.6, 0.2, -3.6], &[2.0, 1.5, 0.0], &[0.0, -1.0, 0.0]).unwrap(),
        );
        let all = Outputs { color: true, depth: true, triangle_id: true, normals: false };
        let opts = RenderOptions { outputs: all, ..flat() };
        let r = Renderer::new(&cam, W, H, opts).unwrap();
        let one = Scene::from_mesh(plane.clone());
        let mut two = one.clone();
        two.meshes.push(std::sync::Arc::new(
            Mesh::new(vec![[0.0, 0.0, -500.0], [0.1, 0.0, -500.0], [0.0, 0.1, -500.0]], vec![[0, 1, 2]]).unwrap(),
        ));
        let pose = cam.cam_from_world();
        let grid::Layout::Lattice(l) = &r.grid().layout else { unreachable!("a pinhole's samples are a lattice") };
        let verts: Vec<[[f64; 3]; 3]> = plane.triangles.iter().map(|t| t.map(|i| pose.apply(&plane.vertices[i as usize]))).collect();
        let setups: Vec<_> = verts.iter().map(|v| raster::TriSetup::new(v, RayModel::Central, false).map(|s| s.in_samples(l))).collect();
        assert!(quad::Quad::new(r.grid(), &one, &verts, &setups, r.options(), 0.0).is_some());
        // The oblique plane, minified far off, is not drawn by the warp alone.
        let (oblique, oblique_cam) = oblique_textured_plane(channels);
        let ro = Renderer::new(&oblique_cam, W, H, opts).unwrap();
        let m = &oblique.meshes[0];
        let ov: Vec<[[f64; 3]; 3]> =
            m.triangles.iter().map(|t| t.map(|i| oblique_cam.cam_from_world().apply(&m.vertices[i as usize]))).collect();
        let grid::Layout::Lattice(lo) = &ro.grid().layout else { unreachable!("a pinhole's samples are a lattice") };
        let os: Vec<_> = ov.iter().map(|v| raster::TriSetup::new(v, RayModel::Central, false).map(|s| s.in_samples(lo))).collect();
        assert!(quad::Quad::new(ro.grid(), &oblique, &ov, &os, ro.options(), 0.0).is_none());

        let (a, b) = (r.render(&one, None).unwrap(), r.render(&two, None).unwrap());
        let covered = b.triangle_id.iter().filter(|&&i| i >= 0).count();
        assert!(covered > W * H / 3 && covered < W * H, "{covered}");
        // Coverage and the side of the diagonal are decided by different sums (the homography's
        // footprint, the triangles' edges): they may part only on a sample within rounding of
        // an edge, and none lies that close here.
        assert_eq!(a.triangle_id, b.triangle_id, "{channels} channels");
        let mut worst = [0.0f32; 2];
        for i in 0..W * H {
            if b.triangle_id[i] < 0 {
                assert!(a.depth[i].is_nan() && a.color[i] == b.color[i], "{channels} channels, pixel {i}");
                continue;
            }
            worst[0] = worst[0].max((a.depth[i] - b.depth[i]).abs() / b.depth[i]);
            for k in 0..4 {
                worst[1] = worst[1].max((a.color[i][k] - b.color[i][k]).abs());
            }
        }
        // Depth: the plane's equation against the triangle's barycentric sum, both in f64, each
        // rounded once to f32 (half an ulp, 3e-8 relative, each).
        assert!(worst[0] <= 1.2e-7, "{channels} channels: depth {}", worst[0]);
        // The warp engine rounds its bilinear blend to 8 bits (half a level), the per-sample
        // lookup keeps it in f32; both blend the same four texels with the same weights.
        assert!(worst[1] <= 0.5 / 255.0 + 1e-6, "{channels} channels: colour {}", worst[1]);
        // 8-bit colour alone is the float colour quantised, as on every other path.
        let o8 = RenderOptions { color_format: ColorFormat::U8, outputs: Outputs { color: true, ..Outputs::none() }, ..flat() };
        let u = Renderer::new(&cam, W, H, o8).unwrap().render(&one, None).unwrap();
        assert!(u.rgba8.iter().zip(&a.color).all(|(p, c)| *p == c.map(quantise)), "{channels} channels");
    }
}

/// Every buffer of a rendering as bits (NaN included), for exact comparisons.
fn bits(r: &Rendered) -> (Vec<u32>, Vec<[u8; 4]>, Vec<u32>, Vec<i32>, Vec<u32>) {
    (
        r.color.iter().flatten().map(|v| v.to_bits()).collect(),
        r.rgba8.clone(),
        r.depth.iter().map(|v| v.to_bits()).collect(),
        r.triangle_id.clone(),
        r.normals.iter().flatten().flatten().map(|v| v.to_bits()).collect(),
    )
}

#[test]
fn pixels_shaded_eight_at_a_time_equal_the_per_sample_shading() {
    // Vertex colours and normals (interpolated), and face normals with one plain colour.
    let mut sphere = scenes::sphere([0.0, 0.0, 0.0], 1.0, 30, 45).unwrap();
    sphere.colors = Some(sphere.vertices.iter().map(|v| [0.5 + 0.4 * v[0] as f32, 0.5 - 0.3 * v[1] as f32, 0.7]).collect());
    let mut ground = grid_mesh(24, 2.0);
    ground.color = [0.9, 0.6, 0.3];
    let meshes = [Scene::from_mesh(sphere), Scene::from_mesh(ground)];
    let lambert = Shading::Lambert { ambient: 0.2 };
    let every = Outputs { color: true, depth: true, triangle_id: true, normals: true };
    let options = [
        RenderOptions { shading: lambert, outputs: every, ..full() },
        RenderOptions { shading: lambert, light: Some([0.3, -1.0, -0.5]), ..Default::default() },
        RenderOptions { outputs: Outputs { color: true, depth: true, triangle_id: true, normals: false }, ..flat() },
        RenderOptions { outputs: Outputs { depth: true, triangle_id: true, ..Outputs::none() }, ..Default::default() },
        // The default output (8-bit colour alone) of an unlit mesh: one colour per mesh.
        RenderOptions { shading: Shading::Flat, ..Default::default() },
    ];
    for (name, cam) in cameras() {
        for scene in &meshes {
            for opts in options {
                let reference = Renderer::new(&cam, W, H, opts).unwrap().with_lanes(false).render(scene, None).unwrap();
                for isa in crate::simd::Isa::available() {
                    let r = Renderer::new(&cam, W, H, opts).unwrap().with_isa(isa).render(scene, None).unwrap();
                    assert!(bits(&r) == bits(&reference), "{name}, {isa:?}, {opts:?}");
                }
                // Not a vacuous comparison: every view sees the mesh (the widest sees it small).
                if !opts.outputs.triangle_id {
                    // A sample with a triangle is opaque, an empty one transparent.
                    assert!(reference.rgba8.iter().filter(|p| p[3] == 255).count() > W * H / 200, "{name}");
                } else {
                    let seen = reference.triangle_id.iter().filter(|&&i| i >= 0).count();
                    assert!(seen > W * H / 200, "{name}: {seen}");
                }
            }
        }
    }
}
