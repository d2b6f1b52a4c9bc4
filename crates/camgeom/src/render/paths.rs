//! Camera paths, as sequences of `cam_from_world` poses (and of intrinsics for zooms): the
//! chapter's "changing viewpoints and directions" and "changing focal length".

use crate::intrinsics::Intrinsics;
use crate::pose::Rigid3;
use crate::{Error, Result};

fn check_count(n: usize) -> Result<()> {
    if (1..=100_000).contains(&n) {
        Ok(())
    } else {
        Err(Error::invalid("frames", format!("expected 1 to 100000 frames, got {n}")))
    }
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn norm(a: &[f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// `frames` cameras on a circle around `target`, all looking at it: the circle has radius
/// `radius`, lies `elevation` radians above the plane through `target` orthogonal to `up`, and
/// starts at `start` (a world point giving the first camera's direction from `target`, projected
/// onto that plane), going counter-clockwise seen from `up`. `up` appears upwards in every image.
pub fn orbit(target: &[f64; 3], start: &[f64; 3], up: &[f64; 3], radius: f64, elevation: f64, frames: usize) -> Result<Vec<Rigid3>> {
    check_count(frames)?;
    if !(radius > 0.0 && radius.is_finite()) {
        return Err(Error::invalid("radius", format!("expected a positive finite radius, got {radius}")));
    }
    if !(elevation.abs() < std::f64::consts::FRAC_PI_2) {
        return Err(Error::invalid("elevation", format!("expected an angle in (-pi/2, pi/2), got {elevation}")));
    }
    let nu = norm(up);
    if !(nu > 0.0 && nu.is_finite()) {
        return Err(Error::invalid("up", format!("expected a finite non-zero direction, got {up:?}")));
    }
    let u = up.map(|x| x / nu);
    let s = sub(start, target);
    let along = s[0] * u[0] + s[1] * u[1] + s[2] * u[2];
    let e1 = [s[0] - along * u[0], s[1] - along * u[1], s[2] - along * u[2]];
    let n1 = norm(&e1);
    if !(n1 > 1e-12 * (1.0 + norm(&s))) {
        return Err(Error::invalid("start", "expected a start point off the axis through target along up"));
    }
    let e1 = e1.map(|x| x / n1);
    // e2 = up x e1: counter-clockwise seen from up.
    let e2 = [u[1] * e1[2] - u[2] * e1[1], u[2] * e1[0] - u[0] * e1[2], u[0] * e1[1] - u[1] * e1[0]];
    (0..frames)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / frames as f64;
            let (h, v) = (radius * elevation.cos(), radius * elevation.sin());
            let eye: [f64; 3] = [0, 1, 2].map(|i| target[i] + h * (a.cos() * e1[i] + a.sin() * e2[i]) + v * u[i]);
            Rigid3::look_at(&eye, target, up)
        })
        .collect()
}

/// One pose per (eye, target) pair, `up` upwards in every image.
pub fn look_at_path(eyes: &[[f64; 3]], targets: &[[f64; 3]], up: &[f64; 3]) -> Result<Vec<Rigid3>> {
    if eyes.len() != targets.len() {
        return Err(Error::invalid("targets", format!("expected one target per eye ({}), got {}", eyes.len(), targets.len())));
    }
    check_count(eyes.len())?;
    eyes.iter().zip(targets).map(|(e, t)| Rigid3::look_at(e, t, up)).collect()
}

/// A fly-through: `frames` cameras at equal arc-length steps along the polyline `waypoints`
/// (>= 2 points), each looking `look_ahead` (world units of arc length) further along it, `up`
/// upwards. The last cameras look at the path's end point.
pub fn fly_through(waypoints: &[[f64; 3]], up: &[f64; 3], look_ahead: f64, frames: usize) -> Result<Vec<Rigid3>> {
    check_count(frames)?;
    if waypoints.len() < 2 {
        return Err(Error::not_enough("fly_through", 2, waypoints.len()));
    }
    crate::error::check_finite_points("waypoints", waypoints)?;
    if !(look_ahead > 0.0 && look_ahead.is_finite()) {
        return Err(Error::invalid("look_ahead", format!("expected a positive distance, got {look_ahead}")));
    }
    let mut cum = vec![0.0];
    for w in waypoints.windows(2) {
        cum.push(cum.last().unwrap() + norm(&sub(&w[1], &w[0])));
    }
    let total = *cum.last().unwrap();
    if !(total > 0.0) {
        return Err(Error::invalid("waypoints", "expected waypoints that are not all the same point"));
    }
    let at = |s: f64| -> [f64; 3] {
        let s = s.clamp(0.0, total);
        let k = cum.partition_point(|&c| c <= s).clamp(1, waypoints.len() - 1);
        let seg = cum[k] - cum[k - 1];
        let t = if seg > 0.0 { (s - cum[k - 1]) / seg } else { 0.0 };
        [0, 1, 2].map(|i| waypoints[k - 1][i] + t * (waypoints[k][i] - waypoints[k - 1][i]))
    };
    (0..frames)
        .map(|f| {
            let s = if frames == 1 { 0.0 } else { total * f as f64 / frames as f64 };
            let eye = at(s);
            let mut target = at(s + look_ahead);
            if norm(&sub(&target, &eye)) <= 1e-12 * (1.0 + total) {
                target = at(total);
            }
            Rigid3::look_at(&eye, &target, up)
        })
        .collect()
}

/// A zoom: the same camera with focal lengths scaled by each of `factors` (> 0), principal point
/// and skew ratio kept. Larger f, larger figure, smaller field of view (the chapter's Figure 3).
pub fn zoom(intrinsics: &Intrinsics, factors: &[f64]) -> Result<Vec<Intrinsics>> {
    check_count(factors.len())?;
    factors
        .iter()
        .map(|&k| {
            if !(k > 0.0 && k.is_finite()) {
                return Err(Error::invalid("factors", format!("expected positive zoom factors, got {k}")));
            }
            Intrinsics::new(intrinsics.fx * k, intrinsics.fy * k, intrinsics.cx, intrinsics.cy, intrinsics.skew * k)
        })
        .collect()
}

/// The dolly zoom: focal lengths scaled by `factors` while the camera moves along its viewing
/// axis so that the plane through `target` orthogonal to that axis keeps its image size (distance
/// to it scaled by the same factor). Returns (intrinsics, cam_from_world) per factor; the
/// background grows or shrinks, the subject stays.
pub fn dolly_zoom(
    intrinsics: &Intrinsics,
    cam_from_world: &Rigid3,
    target: &[f64; 3],
    factors: &[f64],
) -> Result<Vec<(Intrinsics, Rigid3)>> {
    let ks = zoom(intrinsics, factors)?;
    let z = cam_from_world.apply(target)[2];
    if !(z > 0.0) {
        return Err(Error::invalid("target", format!("expected a point in front of the camera, got depth {z}")));
    }
    Ok(ks
        .into_iter()
        .zip(factors)
        .map(|(k, &f)| {
            // Moving the camera back by (f - 1) z along its axis: P_cam' = P_cam + (0, 0, (f - 1) z).
            let mut pose = *cam_from_world;
            pose.t.z += (f - 1.0) * z;
            (k, pose)
        })
        .collect())
}
