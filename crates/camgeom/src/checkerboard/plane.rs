//! A float image plane with the few operations the detector needs: Gaussian smoothing, bilinear
//! sampling and central-difference gradients. Pixel (0, 0) is the centre of the top-left pixel.

use rayon::prelude::*;

/// Row-major f32 samples, `width * height` of them.
#[derive(Debug, Clone)]
pub(crate) struct Plane {
    pub width: usize,
    pub height: usize,
    pub data: Vec<f32>,
}

impl Plane {
    pub fn from_u8(data: &[u8], width: usize, height: usize) -> Plane {
        Plane { width, height, data: data.iter().map(|&v| v as f32).collect() }
    }

    /// The 2 x 2 averages of an 8-bit image (as [`Plane::half`] of its plane, without making it).
    pub fn half_of_u8(data: &[u8], width: usize, height: usize) -> Plane {
        let (w, h) = (width / 2, height / 2);
        let mut out = vec![0f32; w * h];
        out.par_chunks_mut(w.max(1)).enumerate().for_each(|(v, row)| {
            let a = &data[2 * v * width..][..2 * w];
            let b = &data[(2 * v + 1) * width..][..2 * w];
            for (u, o) in row.iter_mut().enumerate() {
                let sum = a[2 * u] as u32 + a[2 * u + 1] as u32 + b[2 * u] as u32 + b[2 * u + 1] as u32;
                *o = 0.25 * sum as f32;
            }
        });
        Plane { width: w, height: h, data: out }
    }

    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear sample at (x, y); coordinates outside the image are clamped to the border, which
    /// callers avoid by checking `inside` first where it matters.
    #[inline]
    pub fn sample(&self, x: f64, y: f64) -> f32 {
        let xm = (self.width - 1) as f64;
        let ym = (self.height - 1) as f64;
        let x = x.clamp(0.0, xm);
        let y = y.clamp(0.0, ym);
        // x, y >= 0 here: truncation is the floor (without a call to libm's floor).
        let x0 = (x as usize).min(self.width.saturating_sub(2));
        let y0 = (y as usize).min(self.height.saturating_sub(2));
        let fx = (x - x0 as f64) as f32;
        let fy = (y - y0 as f64) as f32;
        let x1 = (x0 + 1).min(self.width - 1);
        let y1 = (y0 + 1).min(self.height - 1);
        let top = self.at(x0, y0) * (1.0 - fx) + self.at(x1, y0) * fx;
        let bottom = self.at(x0, y1) * (1.0 - fx) + self.at(x1, y1) * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// True if a disc of radius `margin` around (x, y) lies inside the pixel centres.
    #[inline]
    /// The level at (u, v) of the quadrilateral with corners `q` (p00, p10, p01, p11; u along
    /// p00 -> p10, v along p00 -> p01), bilinear in the corners.
    pub fn sample_in(&self, q: [[f64; 2]; 4], u: f64, v: f64) -> f32 {
        let p = [0, 1].map(|k| (1.0 - v) * ((1.0 - u) * q[0][k] + u * q[1][k]) + v * ((1.0 - u) * q[2][k] + u * q[3][k]));
        self.sample(p[0], p[1])
    }

    pub fn inside(&self, x: f64, y: f64, margin: f64) -> bool {
        x >= margin && y >= margin && x <= self.width as f64 - 1.0 - margin && y <= self.height as f64 - 1.0 - margin
    }

    /// Separable Gaussian smoothing (kernel truncated at 3 sigma, borders replicated), rows in
    /// parallel. `sigma <= 0` returns a copy.
    pub fn gaussian(&self, sigma: f64) -> Plane {
        if sigma <= 0.0 {
            return self.clone();
        }
        let kernel = gaussian_kernel(sigma);
        let radius = kernel.len() / 2;
        let (w, h) = (self.width, self.height);
        // Both passes as sums of shifted rows (out += k * row[shift..]), which vectorise; the
        // horizontal pass reads a copy of the row with `radius` replicated pixels each side.
        let mut horizontal = vec![0f32; self.data.len()];
        horizontal.par_chunks_mut(w).enumerate().for_each_init(
            || vec![0f32; w + 2 * radius],
            |padded, (y, row)| {
                let src = &self.data[y * w..(y + 1) * w];
                padded[..radius].fill(src[0]);
                padded[radius..radius + w].copy_from_slice(src);
                padded[radius + w..].fill(src[w - 1]);
                for (k, &kv) in kernel.iter().enumerate() {
                    for (o, &s) in row.iter_mut().zip(&padded[k..k + w]) {
                        *o += kv * s;
                    }
                }
            },
        );
        let mut out = vec![0f32; self.data.len()];
        out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
            for (k, &kv) in kernel.iter().enumerate() {
                let yi = (y + k).saturating_sub(radius).min(h - 1);
                let src = &horizontal[yi * w..(yi + 1) * w];
                for (o, &s) in row.iter_mut().zip(src) {
                    *o += kv * s;
                }
            }
        });
        Plane { width: w, height: h, data: out }
    }

    /// Half the size in each direction by 2 x 2 averages: pixel (u, v) is the mean of pixels
    /// (2u..2u+1, 2v..2v+1), centred at (2u + 0.5, 2v + 0.5) of this plane. An odd last row or
    /// column is dropped.
    pub fn half(&self) -> Plane {
        let (w, h) = (self.width / 2, self.height / 2);
        let mut data = vec![0f32; w * h];
        data.par_chunks_mut(w.max(1)).enumerate().for_each(|(v, row)| {
            let a = &self.data[2 * v * self.width..][..2 * w];
            let b = &self.data[(2 * v + 1) * self.width..][..2 * w];
            for (u, o) in row.iter_mut().enumerate() {
                *o = 0.25 * (a[2 * u] + a[2 * u + 1] + b[2 * u] + b[2 * u + 1]);
            }
        });
        Plane { width: w, height: h, data }
    }

    /// Twice the size in each direction by bilinear interpolation: pixel (u, v) samples this
    /// plane at ((u - 0.5) / 2, (v - 0.5) / 2), borders replicated.
    pub fn double(&self) -> Plane {
        let (w, h) = (2 * self.width, 2 * self.height);
        let (sw, sh) = (self.width, self.height);
        let mut data = vec![0f32; w * h];
        if sw == 0 || sh == 0 {
            return Plane { width: w, height: h, data };
        }
        // Output pixel 2a samples a - 1/4 and 2a + 1 samples a + 1/4: fixed weights 1/4 and 3/4
        // between a source pixel and its neighbour (the border pixel repeated past the edge).
        data.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            let (a, b) = (v / 2, if v % 2 == 0 { (v / 2).saturating_sub(1) } else { (v / 2 + 1).min(sh - 1) });
            let (near, far) = (&self.data[a * sw..][..sw], &self.data[b * sw..][..sw]);
            for (x, pair) in row.chunks_exact_mut(2).enumerate() {
                let (left, right) = (x.saturating_sub(1), (x + 1).min(sw - 1));
                let col = |i: usize| 0.75 * near[i] + 0.25 * far[i];
                let c = col(x);
                pair[0] = 0.75 * c + 0.25 * col(left);
                pair[1] = 0.75 * c + 0.25 * col(right);
            }
        });
        Plane { width: w, height: h, data }
    }

    /// Central-difference gradients (d/dx, d/dy); one-sided at the border.
    pub fn gradients(&self) -> (Plane, Plane) {
        let (w, h) = (self.width, self.height);
        let mut gx = vec![0f32; w * h];
        let mut gy = vec![0f32; w * h];
        gx.par_chunks_mut(w).zip(gy.par_chunks_mut(w)).enumerate().for_each(|(y, (rx, ry))| {
            let row = &self.data[y * w..(y + 1) * w];
            let up = &self.data[y.saturating_sub(1) * w..][..w];
            let down = &self.data[(y + 1).min(h - 1) * w..][..w];
            let dy_scale = if y == 0 || y == h - 1 { 1.0 } else { 0.5 };
            for x in 0..w {
                ry[x] = (down[x] - up[x]) * dy_scale;
            }
            if w >= 2 {
                for x in 1..w - 1 {
                    rx[x] = 0.5 * (row[x + 1] - row[x - 1]);
                }
                rx[0] = row[1] - row[0];
                rx[w - 1] = row[w - 1] - row[w - 2];
            }
        });
        (Plane { width: w, height: h, data: gx }, Plane { width: w, height: h, data: gy })
    }
}

/// Normalised Gaussian taps from -3 sigma to 3 sigma (rounded up).
pub(crate) fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let radius = (3.0 * sigma).ceil() as isize;
    let mut kernel: Vec<f32> = (-radius..=radius).map(|i| (-(i as f64).powi(2) / (2.0 * sigma * sigma)).exp() as f32).collect();
    let total: f32 = kernel.iter().sum();
    kernel.iter_mut().for_each(|k| *k /= total);
    kernel
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_samples_between_the_pixel_centres() {
        let (w, h) = (7, 5);
        let p = Plane { width: w, height: h, data: (0..w * h).map(|k| ((k * 37) % 23) as f32).collect() };
        let d = p.double();
        assert_eq!((d.width, d.height), (2 * w, 2 * h));
        for v in 0..2 * h {
            for u in 0..2 * w {
                let want = p.sample((u as f64 - 0.5) / 2.0, (v as f64 - 0.5) / 2.0);
                // The same bilinear weights in another order: float rounding only.
                assert!((d.at(u, v) - want).abs() < 1e-4, "{u} {v}");
            }
        }
    }

    #[test]
    fn gaussian_keeps_a_constant_image_and_mass() {
        let p = Plane { width: 9, height: 7, data: vec![3.0; 63] };
        let g = p.gaussian(1.5);
        assert!(g.data.iter().all(|&v| (v - 3.0).abs() < 1e-5));
    }

    #[test]
    fn bilinear_sample_reproduces_a_linear_ramp() {
        let data: Vec<f32> = (0..20).flat_map(|y| (0..30).map(move |x| 2.0 * x as f32 + 0.5 * y as f32)).collect();
        let p = Plane { width: 30, height: 20, data };
        let v = p.sample(3.25, 4.75);
        assert!((v - (6.5 + 2.375)).abs() < 1e-5);
        let (gx, gy) = p.gradients();
        assert!((gx.at(10, 10) - 2.0).abs() < 1e-6 && (gy.at(10, 10) - 0.5).abs() < 1e-6);
    }
}
