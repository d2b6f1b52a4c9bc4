//! One suite run on every lens model: Jacobians against central differences, the round trip
//! unproject -> project over the valid field, and refusal outside it.

use super::*;

/// Every lens with coefficients of a real lens of its kind (and a few strong ones).
pub(crate) fn examples() -> Vec<Lens> {
    let bc = |c: &[f64]| Lens::BrownConrady(brown_conrady::BrownConrady::from_opencv(c).unwrap());
    let kind = |k: LensKind, c: &[f64]| k.lens(c).unwrap();
    vec![
        Lens::Pinhole(pinhole::Pinhole),
        bc(&[-0.25403, 0.12143, -0.00021, 0.00002, 0.0]),
        bc(&[-0.3, 0.1, 0.0, 0.0]),
        bc(&[-0.28, 0.09, 0.001, -0.0007, -0.02, 0.1, 0.02, -0.01]),
        bc(&[-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002]),
        bc(&[-0.2, 0.05, 0.001, -0.002, 0.01, 0.02, -0.01, 0.005, 0.001, -0.0005, 0.0008, 0.0002, 0.02, -0.015]),
        kind(LensKind::ChapterRadial, &[0.2, 0.02]),
        kind(LensKind::ChapterRadial, &[-0.1, 0.0]),
        kind(LensKind::KannalaBrandt, &[0.0; 4]),
        kind(LensKind::KannalaBrandt, &[-0.013, -0.0034, 0.0021, -0.0005]),
        kind(LensKind::KannalaBrandt, &[0.08, -0.01, 0.002, 0.0]),
        kind(LensKind::ThinPrismFisheye, &[0.05, -0.01, 0.001, -0.002, 0.001, 0.0, 0.0007, -0.0004]),
        kind(LensKind::RadTanThinPrismFisheye, &[0.03, -0.01, 0.002, 0.0, 0.0, 0.0, 0.001, -0.0008, 0.0005, 0.0001, -0.0004, 0.0002]),
        kind(LensKind::Fov, &[0.9]),
        kind(LensKind::Division, &[-0.3]),
        kind(LensKind::Division, &[0.2]),
        kind(LensKind::Eucm, &[0.6, 1.1]),
        kind(LensKind::Eucm, &[0.5, 1.0]),
        kind(LensKind::DoubleSphere, &[-0.2, 0.59]),
        kind(LensKind::Equirectangular, &[]),
        kind(LensKind::Cylindrical, &[]),
        kind(LensKind::LatLon, &[]),
        kind(LensKind::Stereographic, &[]),
    ]
}

/// Directions at angles up to `frac` of the lens's valid field (capped at 175 degrees for
/// cylindrical and equirectangular sampling), over the azimuths.
fn directions(lens: &Lens, frac: f64) -> Vec<[f64; 3]> {
    let top = (lens.max_angle() * frac).min(175f64.to_radians());
    let mut v = vec![[0.0, 0.0, 1.0]];
    for i in 1..=40 {
        let t = top * i as f64 / 40.0;
        for a in 0..12 {
            let phi = a as f64 * std::f64::consts::PI / 6.0 + 0.1;
            let (s, c) = t.sin_cos();
            v.push([s * phi.cos(), s * phi.sin(), c]);
        }
    }
    v
}

#[test]
fn every_lens_round_trips_over_its_field() {
    for lens in examples() {
        for p in directions(&lens, 0.995) {
            let Some(d) = lens.project(&p) else {
                panic!("{lens:?} refuses {p:?} inside its field ({} rad)", lens.max_angle());
            };
            let ray = lens.unproject(d).unwrap_or_else(|| panic!("{lens:?}: no ray for {d:?} (from {p:?})"));
            let back = lens.project(&ray).unwrap();
            // the ray is the unit direction; the lens-plane point comes back at rounding level:
            // 1e-13 of a lens-plane unit is 1e-10 px at f = 1000
            let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
            let err = (back[0] - d[0]).abs().max((back[1] - d[1]).abs());
            assert!(err < 1e-13 * (1.0 + d[0].abs().max(d[1].abs())), "{lens:?} at {p:?}: {err:e}");
            assert!(ray.iter().zip(&p).all(|(r, q)| (r - q / n).abs() < 1e-12), "{lens:?}: ray {ray:?} vs {p:?}");
        }
    }
}

#[test]
fn points_past_the_field_are_refused() {
    for lens in examples() {
        let top = lens.max_angle();
        if top >= std::f64::consts::PI - 1e-9 {
            continue;
        }
        let t = top + 0.02;
        if t > std::f64::consts::PI {
            continue;
        }
        let p = [t.sin() * 0.6, t.sin() * 0.8, t.cos()];
        assert!(lens.project(&p).is_none(), "{lens:?} projects {p:?}, beyond its field of {top} rad");
    }
}

/// Central differences against the analytic Jacobian: |fd - J| <= 1e-7 max(|J|, 1e-3 |row|).
/// Steps of 1e-5 of the point's size (1e-4 of a coefficient's, most maps being nearly linear in
/// their coefficients): truncation ~1e-10, rounding ~1e-11 relative.
/// Differences of values of size `f` taken over 2h cannot resolve below ~eps f / h: that floor
/// is added.
///
/// Central differences extrapolated (Richardson: (4 D(h/2) - D(h)) / 3) so that the h^2 term of
/// strongly curved maps (a rational model far out) cancels; `None` where a step leaves the domain.
fn close(fd: f64, an: f64, row: f64, f: f64, h: f64) -> bool {
    (fd - an).abs() <= 1e-7 * an.abs().max(1e-3 * row) + 64.0 * f64::EPSILON * f.abs().max(1.0) / h
}

fn richardson(h: f64, f: impl Fn(f64) -> Option<[f64; 2]>) -> Option<[f64; 2]> {
    let d = |h: f64| -> Option<[f64; 2]> {
        let (a, b) = (f(h)?, f(-h)?);
        Some([(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)])
    };
    let (d1, d2) = (d(h)?, d(h / 2.0)?);
    Some([(4.0 * d2[0] - d1[0]) / 3.0, (4.0 * d2[1] - d1[1]) / 3.0])
}

#[test]
fn jacobians_match_central_differences() {
    for lens in examples() {
        let kind = lens.kind();
        let coeffs = lens.coefficients();
        for p in directions(&lens, 0.9).into_iter().step_by(7) {
            // off the unit sphere, so the scale derivative is exercised too
            let p = [p[0] * 1.7, p[1] * 1.7, p[2] * 1.7];
            let (mut jp, mut jc) = ([[0.0; 3]; 2], [[0.0; MAX_COEFFS]; 2]);
            let Some(d) = lens.project_jacobian(&p, &mut jp, &mut jc) else { continue };
            let q = lens.project(&p).unwrap();
            // the same map, evaluated in another order: rounding apart
            assert!(
                (q[0] - d[0]).abs().max((q[1] - d[1]).abs()) <= 8.0 * f64::EPSILON * (1.0 + d[0].abs().max(d[1].abs())),
                "{lens:?}: project_jacobian and project differ at {p:?}"
            );
            let rowp: [f64; 2] = std::array::from_fn(|i| jp[i].iter().fold(0.0f64, |m, v| m.max(v.abs())));
            for k in 0..3 {
                let h = 1e-5 * p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let Some(fd) = richardson(h, |t| {
                    let mut a = p;
                    a[k] += t;
                    lens.project(&a)
                }) else {
                    continue;
                };
                for i in 0..2 {
                    assert!(close(fd[i], jp[i][k], rowp[i], d[i], h), "{lens:?} d{i}/dp{k} at {p:?}: fd {} vs {}", fd[i], jp[i][k]);
                }
            }
            let rowc: [f64; 2] = std::array::from_fn(|i| jc[i][..coeffs.len()].iter().fold(0.0f64, |m, v| m.max(v.abs())));
            for s in 0..coeffs.len() {
                // a step that changes the point by ~1e-6 of its size (the analytic column only
                // sets the scale), at most 1e-4 of the coefficient
                let col = jc[0][s].abs().max(jc[1][s].abs());
                let size = d[0].abs().max(d[1].abs()).max(1e-3);
                let h = (1e-6 * size / col.max(1e-300)).min(1e-4 * coeffs[s].abs().max(1e-2));
                let Some(fd) = richardson(h, |t| {
                    let mut a = coeffs.clone();
                    a[s] += t;
                    kind.lens(&a).ok()?.project(&p)
                }) else {
                    continue;
                };
                for i in 0..2 {
                    assert!(
                        close(fd[i], jc[i][s], rowc[i], d[i], h),
                        "{lens:?} d{i}/d{} at {p:?}: fd {} vs {}",
                        kind.coefficient_names()[s],
                        fd[i],
                        jc[i][s]
                    );
                }
            }
        }
    }
}

#[test]
fn blocks_agree_with_single_points() {
    for lens in examples() {
        let pts: Vec<[f64; 2]> = directions(&lens, 0.99).iter().filter_map(|p| lens.project(p)).chain([[50.0, 3.0], [0.0, 0.0]]).collect();
        for ch in pts.chunks(crate::batch::LANES) {
            let mut out = [None; crate::batch::LANES];
            with_lens!(&lens, |l| l.unproject_block(ch, &mut out[..ch.len()]));
            for (d, o) in ch.iter().zip(&out) {
                match (lens.unproject(*d), o) {
                    // both roots at the iteration's rounding-level residual (4 eps of the
                    // lens-plane point), from different starts
                    (Some(a), Some(b)) => assert!(a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-14), "{lens:?} {d:?}: {a:?} vs {b:?}"),
                    (None, None) => {}
                    (a, b) => panic!("{lens:?} {d:?}: single {a:?} vs block {b:?}"),
                }
            }
        }
    }
}

#[test]
fn coefficients_are_checked() {
    assert!(LensKind::Eucm.lens(&[1.5, 1.0]).is_err());
    assert!(LensKind::Eucm.lens(&[0.5, 0.0]).is_err());
    assert!(LensKind::DoubleSphere.lens(&[2.0, 0.5]).is_err());
    assert!(LensKind::Fov.lens(&[-0.1]).is_err());
    assert!(LensKind::KannalaBrandt.lens(&[0.0, f64::NAN, 0.0, 0.0]).is_err());
    assert!(LensKind::KannalaBrandt.lens(&[0.0; 3]).is_err());
    for k in LensKind::ALL {
        assert_eq!(k.defaults().len(), k.coefficient_names().len(), "{k:?}");
        assert!(k.lens(k.defaults()).is_ok(), "{k:?}");
    }
}
