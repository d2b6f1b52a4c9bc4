//! Nearest-neighbour matching of 128-byte descriptors by Euclidean distance: exact brute force
//! (vectorised) or an approximate randomized kd-forest for large sets; Lowe's ratio test and an
//! optional mutual (cross) check.
//!
//! Distances are computed exactly in integers (`|a - b|^2 = |a|^2 + |b|^2 - 2 a.b`, the dot
//! products in 16-bit lanes summed into 32 bits), so the AVX2 path and the scalar path give the
//! same neighbours and distances, and ties are broken by the lower index.

use super::descriptor::LEN;
use super::in_pool;
use super::kdtree::KdForest;
use crate::simd::Isa;
use crate::{Error, Result};
use rayon::prelude::*;

pub type Descriptor = [u8; LEN];

/// How neighbours are found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Index {
    /// Every pair compared: exact.
    BruteForce,
    /// Randomized kd-trees searched best-bin-first, examining at most `checks` descriptors per
    /// query (Muja and Lowe 2009): approximate, for thousands of descriptors and more.
    KdForest { trees: usize, checks: usize },
    /// Brute force up to a few thousand descriptors a side, the forest beyond.
    Auto,
}

/// Options of [`match_descriptors`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MatchOptions {
    /// Lowe's ratio test: keep a match if its distance is below `ratio` times the second
    /// nearest's (in (0, 1]; 1 = no test).
    pub ratio: f64,
    /// Keep a match only if the query is also the nearest of its train descriptor.
    pub mutual: bool,
    pub index: Index,
    /// Seed of the forest's random splits.
    pub seed: u64,
    /// Worker threads: 0 = all (rayon's global pool), 1 = the calling thread only.
    pub threads: usize,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions { ratio: 0.8, mutual: false, index: Index::Auto, seed: 0, threads: 0 }
    }
}

/// A match: `query` (index into the first set) to `train` (into the second), Euclidean distance
/// in descriptor units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Match {
    pub query: usize,
    pub train: usize,
    pub distance: f64,
}

/// The `k` nearest of one query: (squared distance, index), nearest first.
pub(crate) type Neighbours = Vec<(u32, u32)>;

/// Descriptors as 16-bit integers with their squared norms, the form the kernels read.
pub(crate) struct Prepared {
    pub v: Vec<[i16; LEN]>,
    pub norm: Vec<u32>,
}

impl Prepared {
    pub fn new(d: &[Descriptor]) -> Prepared {
        let v: Vec<[i16; LEN]> = d.iter().map(|a| a.map(|x| x as i16)).collect();
        let norm = d.iter().map(|a| a.iter().map(|&x| x as u32 * x as u32).sum()).collect();
        Prepared { v, norm }
    }
    pub fn len(&self) -> usize {
        self.v.len()
    }
}

/// Squared distance from the dot product (exact: all terms are below 2^31).
#[inline(always)]
pub(crate) fn dist2(nq: u32, nt: u32, dot: i32) -> u32 {
    nq + nt - 2 * dot as u32
}

#[inline]
pub(crate) fn dot_scalar(a: &[i16; LEN], b: &[i16; LEN]) -> i32 {
    let mut s = 0i32;
    for i in 0..LEN {
        s += a[i] as i32 * b[i] as i32;
    }
    s
}

/// Insert (d, j) into the sorted list `best` of at most `k` entries (ties: earlier index first,
/// as indices arrive in increasing order).
#[inline(always)]
pub(crate) fn push_best(best: &mut Neighbours, k: usize, d: u32, j: u32) {
    if best.len() == k && d >= best[k - 1].0 {
        return;
    }
    let mut pos = best.len();
    while pos > 0 && (best[pos - 1].0 > d || (best[pos - 1].0 == d && best[pos - 1].1 > j)) {
        pos -= 1;
    }
    if best.len() == k {
        best.pop();
    }
    best.insert(pos, (d, j));
}

/// Queries per block of the brute-force kernel (their dot products with one train descriptor
/// are computed together).
const QB: usize = 4;

fn brute_block(q: &Prepared, t: &Prepared, q0: usize, k: usize, isa: Isa) -> Vec<Neighbours> {
    let nq = QB.min(q.len() - q0);
    let mut best: Vec<Neighbours> = (0..nq).map(|_| Vec::with_capacity(k + 1)).collect();
    let mut dots = [0i32; QB];
    for j in 0..t.len() {
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: Isa::Avx2 is only chosen after detecting AVX2.
            Isa::Avx2 if nq == QB => unsafe { avx2::dot4(&q.v[q0..q0 + QB], &t.v[j], &mut dots) },
            _ => {
                for (i, d) in dots.iter_mut().enumerate().take(nq) {
                    *d = dot_scalar(&q.v[q0 + i], &t.v[j]);
                }
            }
        }
        for i in 0..nq {
            push_best(&mut best[i], k, dist2(q.norm[q0 + i], t.norm[j], dots[i]), j as u32);
        }
    }
    best
}

/// The `k` nearest train descriptors of every query, by brute force.
pub(crate) fn knn_brute(q: &Prepared, t: &Prepared, k: usize, isa: Isa) -> Vec<Neighbours> {
    let blocks: Vec<usize> = (0..q.len()).step_by(QB).collect();
    blocks.par_iter().flat_map_iter(|&q0| brute_block(q, t, q0, k, isa)).collect()
}

#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::LEN;
    use std::arch::x86_64::*;

    /// `out[i] = q[i] . t` for 4 queries.
    ///
    /// # Safety
    /// AVX2 must be available; `q.len() == 4`.
    #[target_feature(enable = "avx2")]
    pub unsafe fn dot4(q: &[[i16; LEN]], t: &[i16; LEN], out: &mut [i32; 4]) {
        assert_eq!(q.len(), 4);
        let mut acc = [_mm256_setzero_si256(); 4];
        for c in 0..LEN / 16 {
            // SAFETY: c * 16 + 16 <= LEN, within every array.
            unsafe {
                let tv = _mm256_loadu_si256(t.as_ptr().add(16 * c) as *const __m256i);
                for i in 0..4 {
                    let qv = _mm256_loadu_si256(q[i].as_ptr().add(16 * c) as *const __m256i);
                    acc[i] = _mm256_add_epi32(acc[i], _mm256_madd_epi16(qv, tv));
                }
            }
        }
        // Horizontal sums of the four accumulators at once (integer additions: exact in any order).
        let s01 = _mm256_hadd_epi32(acc[0], acc[1]);
        let s23 = _mm256_hadd_epi32(acc[2], acc[3]);
        let s = _mm256_hadd_epi32(s01, s23);
        let lo = _mm256_castsi256_si128(s);
        let hi = _mm256_extracti128_si256(s, 1);
        let r = _mm_add_epi32(lo, hi);
        // SAFETY: out holds 4 i32.
        unsafe { _mm_storeu_si128(out.as_mut_ptr() as *mut __m128i, r) };
    }
}

fn check_k(k: usize) -> Result<()> {
    if !(1..=64).contains(&k) {
        return Err(Error::invalid("k", format!("expected 1 to 64 neighbours, got {k}")));
    }
    Ok(())
}

const AUTO_BRUTE_PAIRS: usize = 25_000_000;

fn knn_with(query: &[Descriptor], train: &[Descriptor], k: usize, index: Index, seed: u64, isa: Isa) -> Vec<Neighbours> {
    let q = Prepared::new(query);
    let t = Prepared::new(train);
    let index = match index {
        Index::Auto if query.len().saturating_mul(train.len()) <= AUTO_BRUTE_PAIRS => Index::BruteForce,
        Index::Auto => Index::KdForest { trees: 4, checks: 128 },
        i => i,
    };
    match index {
        Index::KdForest { trees, checks } => {
            let forest = KdForest::build(train, trees, seed);
            forest.knn(&q, &t, k, checks, isa)
        }
        _ => knn_brute(&q, &t, k, isa),
    }
}

fn check_index(index: Index) -> Result<()> {
    if let Index::KdForest { trees, checks } = index {
        if !(1..=64).contains(&trees) {
            return Err(Error::invalid("trees", format!("expected 1 to 64 trees, got {trees}")));
        }
        if checks == 0 {
            return Err(Error::invalid("checks", "expected at least 1 descriptor examined per query, got 0"));
        }
    }
    Ok(())
}

/// The `k` nearest train descriptors of each query: (index, distance) nearest first, fewer than
/// `k` when `train` is smaller.
pub fn knn_match(query: &[Descriptor], train: &[Descriptor], k: usize, index: Index, threads: usize) -> Result<Vec<Vec<(usize, f64)>>> {
    check_k(k)?;
    check_index(index)?;
    let nb = in_pool(threads, || knn_with(query, train, k, index, 0, Isa::best()));
    Ok(nb.into_iter().map(|v| v.into_iter().map(|(d, j)| (j as usize, (d as f64).sqrt())).collect()).collect())
}

/// Matches from `query` to `train`: each query's nearest train descriptor, kept if it passes the
/// ratio test (and the mutual check), in query order.
pub fn match_descriptors(query: &[Descriptor], train: &[Descriptor], options: &MatchOptions) -> Result<Vec<Match>> {
    match_with(query, train, options, Isa::best())
}

pub(crate) fn match_with(query: &[Descriptor], train: &[Descriptor], o: &MatchOptions, isa: Isa) -> Result<Vec<Match>> {
    if !(o.ratio > 0.0 && o.ratio <= 1.0) {
        return Err(Error::invalid("ratio", format!("expected a number in (0, 1], got {}", o.ratio)));
    }
    check_index(o.index)?;
    if o.threads > 1024 {
        return Err(Error::invalid("threads", format!("expected 0 (all) to 1024 threads, got {}", o.threads)));
    }
    if query.is_empty() || train.is_empty() {
        return Ok(Vec::new());
    }
    Ok(in_pool(o.threads, || {
        let k = if o.ratio < 1.0 { 2 } else { 1 };
        let fwd = knn_with(query, train, k, o.index, o.seed, isa);
        let back = o.mutual.then(|| knn_with(train, query, 1, o.index, o.seed, isa));
        let r2 = o.ratio * o.ratio;
        fwd.iter()
            .enumerate()
            .filter_map(|(i, nb)| {
                let &(d1, j) = nb.first()?;
                if let Some(&(d2, _)) = nb.get(1) {
                    if k == 2 && !((d1 as f64) < r2 * d2 as f64) {
                        return None;
                    }
                }
                if let Some(back) = &back {
                    if back[j as usize].first().map(|b| b.1 as usize) != Some(i) {
                        return None;
                    }
                }
                Some(Match { query: i, train: j as usize, distance: (d1 as f64).sqrt() })
            })
            .collect()
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_set(n: usize, seed: u64) -> Vec<Descriptor> {
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        (0..n).map(|_| std::array::from_fn(|_| r.random_range(0..=255u8))).collect()
    }

    #[test]
    fn brute_force_is_exact_and_the_same_on_every_isa() {
        let (a, b) = (random_set(37, 1), random_set(53, 2));
        let reference: Vec<Neighbours> = a
            .iter()
            .map(|q| {
                let mut all: Vec<(u32, u32)> = b
                    .iter()
                    .enumerate()
                    .map(|(j, t)| (q.iter().zip(t).map(|(&x, &y)| (x as i32 - y as i32).pow(2) as u32).sum(), j as u32))
                    .collect();
                all.sort();
                all.truncate(3);
                all
            })
            .collect();
        let (pa, pb) = (Prepared::new(&a), Prepared::new(&b));
        for isa in Isa::available() {
            assert_eq!(knn_brute(&pa, &pb, 3, isa), reference, "{isa:?}");
        }
    }

    #[test]
    fn ratio_and_mutual_checks() {
        let b = random_set(40, 3);
        // Queries: noisy copies of b[0..20], plus two equidistant ambiguities.
        let mut a: Vec<Descriptor> = b[..20].iter().map(|d| d.map(|x| x.saturating_add(2))).collect();
        a.push(b[30]);
        let m = match_descriptors(&a, &b, &MatchOptions { index: Index::BruteForce, ..Default::default() }).unwrap();
        assert_eq!(m.len(), 21);
        assert!(m.iter().take(20).enumerate().all(|(i, m)| m.query == i && m.train == i));
        // A duplicated train descriptor makes its query ambiguous: the ratio test drops it.
        let mut b2 = b.clone();
        b2.push(b[30]);
        let m2 = match_descriptors(&a, &b2, &MatchOptions { index: Index::BruteForce, ..Default::default() }).unwrap();
        assert_eq!(m2.len(), 20);
        // Two queries with the same nearest: the mutual check keeps the closer one only.
        let mut a3 = a.clone();
        a3.push(b[5].map(|x| x.saturating_sub(9)));
        let opts = MatchOptions { ratio: 1.0, mutual: true, index: Index::BruteForce, ..Default::default() };
        let m3 = match_descriptors(&a3, &b, &opts).unwrap();
        assert!(m3.iter().all(|m| m.query != 21), "{m3:?}");
        assert!(matches!(
            match_descriptors(&a, &b, &MatchOptions { ratio: 0.0, ..Default::default() }),
            Err(Error::InvalidArgument { .. })
        ));
    }

    #[test]
    fn forest_finds_most_true_neighbours() {
        let b = random_set(3000, 4);
        let mut r = ChaCha8Rng::seed_from_u64(5);
        let a: Vec<Descriptor> = b[..300].iter().map(|d| d.map(|x| x.saturating_add(r.random_range(0..12u8)))).collect();
        let exact = knn_match(&a, &b, 1, Index::BruteForce, 0).unwrap();
        let approx = knn_match(&a, &b, 1, Index::KdForest { trees: 4, checks: 256 }, 0).unwrap();
        let same = exact.iter().zip(&approx).filter(|(e, p)| e[0].0 == p[0].0).count();
        // Random 128-d bytes are the hardest case for kd-trees (no low-dimensional structure);
        // with the true neighbour much closer than the rest, most are still found.
        assert!(same >= 270, "{same} of 300");
    }
}
