//! The normalised direct linear transform (Hartley and Zisserman, Algorithm 4.2): each
//! correspondence x -> x' gives two rows of `A h = 0` (from x' x (H x) = 0), solved in
//! Hartley-normalised coordinates for the unit h minimising ||A h||.

use super::normalize::Similarity;
use nalgebra::{DMatrix, Matrix3, SMatrix, SymmetricEigen};

/// The two DLT rows of the normalised correspondence (x, y) -> (u, v).
#[inline]
fn rows(p: [f64; 2], q: [f64; 2]) -> [[f64; 9]; 2] {
    let ([x, y], [u, v]) = (p, q);
    [[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v], [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u]]
}

fn denormalize(h: &[f64], ts: &Similarity, td: &Similarity) -> Matrix3<f64> {
    let hn = Matrix3::from_row_slice(h);
    td.inverse_matrix() * hn * ts.matrix()
}

/// Ratio below which the second-smallest singular value of A (relative to the largest) means the
/// null space is more than one-dimensional: the correspondences do not determine H.
pub(crate) const RANK_TOLERANCE: f64 = 1e-9;

/// DLT by the SVD of A (accurate; used for the public least-squares fit). Returns `None` when the
/// correspondences do not determine a homography (rank of A below 8, all points coincide).
pub(crate) fn dlt_svd(src: &[[f64; 2]], dst: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let ts = Similarity::fit(src.iter())?;
    let td = Similarity::fit(dst.iter())?;
    let n = src.len();
    // At least 9 rows so that the thin SVD yields all 9 right singular vectors.
    let mut a = DMatrix::<f64>::zeros((2 * n).max(9), 9);
    for (i, (p, q)) in src.iter().zip(dst).enumerate() {
        let [r0, r1] = rows(ts.apply(p), td.apply(q));
        for j in 0..9 {
            a[(2 * i, j)] = r0[j];
            a[(2 * i + 1, j)] = r1[j];
        }
    }
    let svd = a.svd(false, true);
    let v_t = svd.v_t?;
    let mut order: Vec<usize> = (0..9).collect();
    order.sort_by(|&i, &j| svd.singular_values[i].total_cmp(&svd.singular_values[j]));
    let (smallest, second, largest) = (order[0], order[1], order[8]);
    if !(svd.singular_values[second] > RANK_TOLERANCE * svd.singular_values[largest]) {
        return None;
    }
    let h: Vec<f64> = (0..9).map(|j| v_t[(smallest, j)]).collect();
    Some(denormalize(&h, &ts, &td))
}

/// DLT by the eigenvectors of A^T A, accumulated without allocating (used for RANSAC's local
/// optimisation on many inliers, where the SVD of a 2N x 9 matrix would dominate the run time;
/// the geometric refinement that follows removes the small loss of precision).
pub(crate) fn dlt_normal(src: &[[f64; 2]], dst: &[[f64; 2]], idx: &[usize]) -> Option<Matrix3<f64>> {
    let ts = Similarity::fit(idx.iter().map(|&i| &src[i]))?;
    let td = Similarity::fit(idx.iter().map(|&i| &dst[i]))?;
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for &i in idx {
        for r in rows(ts.apply(&src[i]), td.apply(&dst[i])) {
            for a in 0..9 {
                if r[a] == 0.0 {
                    continue;
                }
                for b in a..9 {
                    ata[(a, b)] += r[a] * r[b];
                }
            }
        }
    }
    for a in 0..9 {
        for b in 0..a {
            ata[(a, b)] = ata[(b, a)];
        }
    }
    let eig = SymmetricEigen::new(ata);
    let k = eig.eigenvalues.imin();
    let mut h = [0.0; 9];
    for (j, v) in h.iter_mut().enumerate() {
        *v = eig.eigenvectors[(j, k)];
    }
    let m = denormalize(&h, &ts, &td);
    m.iter().all(|v| v.is_finite()).then_some(m)
}
