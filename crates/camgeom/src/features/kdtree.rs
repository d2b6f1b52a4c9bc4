//! A randomized kd-forest for approximate nearest neighbours of descriptors (Silpa-Anan and
//! Hartley 2008; Muja and Lowe 2009): each tree splits at the mean of a dimension drawn among
//! the five of largest variance, so the trees partition the space differently; a query descends
//! every tree, then keeps visiting the unexplored branches nearest to it in all trees together
//! (best bin first) until it has examined `checks` descriptors.

use super::descriptor::LEN;
use super::matching::{dist2, dot_scalar, push_best, Descriptor, Neighbours, Prepared};
use crate::simd::Isa;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

const LEAF: usize = 8;
/// Dimensions among which a split is drawn, and points sampled to rank them.
const TOP_DIMS: usize = 5;
const SAMPLE: usize = 128;

enum Node {
    Split { dim: u8, thr: f32, left: u32, right: u32 },
    Leaf { start: u32, end: u32 },
}

struct Tree {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

pub(crate) struct KdForest {
    trees: Vec<Tree>,
}

fn build_node(pts: &[Descriptor], order: &mut [u32], offset: usize, nodes: &mut Vec<Node>, rng: &mut ChaCha8Rng) -> u32 {
    let id = nodes.len() as u32;
    let leaf = Node::Leaf { start: offset as u32, end: (offset + order.len()) as u32 };
    if order.len() <= LEAF {
        nodes.push(leaf);
        return id;
    }
    let step = order.len().div_ceil(SAMPLE);
    let mut mean = [0f64; LEN];
    let mut sq = [0f64; LEN];
    let mut n = 0.0;
    for &i in order.iter().step_by(step) {
        for (d, &v) in pts[i as usize].iter().enumerate() {
            mean[d] += v as f64;
            sq[d] += (v as f64) * (v as f64);
        }
        n += 1.0;
    }
    let mut dims: Vec<(f64, usize)> = (0..LEN).map(|d| (sq[d] / n - (mean[d] / n).powi(2), d)).collect();
    dims.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
    let dim = dims[rng.random_range(0..TOP_DIMS)].1;
    let thr = (mean[dim] / n) as f32;
    // Partition in place: values below the threshold first.
    let mut lo = 0;
    for k in 0..order.len() {
        if (pts[order[k] as usize][dim] as f32) < thr {
            order.swap(lo, k);
            lo += 1;
        }
    }
    if lo == 0 || lo == order.len() {
        nodes.push(leaf);
        return id;
    }
    nodes.push(Node::Leaf { start: 0, end: 0 });
    let (a, b) = order.split_at_mut(lo);
    let left = build_node(pts, a, offset, nodes, rng);
    let right = build_node(pts, b, offset + lo, nodes, rng);
    nodes[id as usize] = Node::Split { dim: dim as u8, thr, left, right };
    id
}

impl KdForest {
    pub fn build(pts: &[Descriptor], trees: usize, seed: u64) -> KdForest {
        let trees = (0..trees)
            .into_par_iter()
            .map(|t| {
                let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(t as u64));
                let mut order: Vec<u32> = (0..pts.len() as u32).collect();
                let mut nodes = Vec::new();
                if !pts.is_empty() {
                    build_node(pts, &mut order, 0, &mut nodes, &mut rng);
                }
                Tree { nodes, order }
            })
            .collect();
        KdForest { trees }
    }

    /// The `k` nearest (approximately) of every query among the train set the forest was built
    /// on (`t`, prepared).
    pub fn knn(&self, q: &Prepared, t: &Prepared, k: usize, checks: usize, _isa: Isa) -> Vec<Neighbours> {
        (0..q.len())
            .into_par_iter()
            .map_init(|| (vec![u32::MAX; t.len()], BinaryHeap::new()), |(seen, heap), i| self.search(q, t, i, k, checks, seen, heap))
            .collect()
    }

    #[allow(clippy::too_many_arguments)]
    fn search(
        &self,
        q: &Prepared,
        t: &Prepared,
        i: usize,
        k: usize,
        checks: usize,
        seen: &mut [u32],
        heap: &mut BinaryHeap<Reverse<(u32, u32, u32)>>,
    ) -> Neighbours {
        let qv = &q.v[i];
        let mut best: Neighbours = Vec::with_capacity(k + 1);
        let mut examined = 0;
        heap.clear();
        // Heap entries: (lower bound on the squared distance, tree, node).
        for tr in 0..self.trees.len() {
            if !self.trees[tr].nodes.is_empty() {
                heap.push(Reverse((0, tr as u32, 0)));
            }
        }
        while let Some(Reverse((bound, tr, mut node))) = heap.pop() {
            if examined >= checks || (best.len() == k && bound >= best[k - 1].0) {
                break;
            }
            let tree = &self.trees[tr as usize];
            loop {
                match tree.nodes[node as usize] {
                    Node::Split { dim, thr, left, right } => {
                        let diff = qv[dim as usize] as f32 - thr;
                        let (near, far) = if diff < 0.0 { (left, right) } else { (right, left) };
                        let b = bound.saturating_add((diff * diff) as u32);
                        heap.push(Reverse((b, tr, far)));
                        node = near;
                    }
                    Node::Leaf { start, end } => {
                        for &j in &tree.order[start as usize..end as usize] {
                            if seen[j as usize] == i as u32 {
                                continue;
                            }
                            seen[j as usize] = i as u32;
                            examined += 1;
                            let d = dist2(q.norm[i], t.norm[j as usize], dot_scalar(qv, &t.v[j as usize]));
                            push_best(&mut best, k, d, j);
                        }
                        break;
                    }
                }
            }
        }
        // Ties were inserted in visiting order; the answer lists equal distances by index.
        best.sort();
        best
    }
}
