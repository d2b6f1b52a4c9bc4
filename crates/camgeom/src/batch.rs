//! The one loop over points: a function applied to every row of an (N, A) input, in parallel
//! chunks, writing an (N, B) output and a validity mask. Every per-point map of the crate
//! (projection, back-projection, distortion, plane back-projection) runs through it, so the input
//! check, the NaN-and-false convention and the threading are written once.

use crate::error::{Error, Result};
use crate::image::as_uninit_mut;
use rayon::prelude::*;
use std::mem::MaybeUninit;

/// Points per block handed to a block function: enough independent dependency chains to keep
/// the core busy in an interleaved Newton iteration, few enough to stay in registers.
pub const LANES: usize = 8;

/// Points per parallel task: large enough to amortise scheduling, small enough to balance.
pub const CHUNK: usize = 8192;

/// `f` over all points in parallel chunks, writing into preallocated outputs; `None` and
/// non-finite results (overflow far from the optical axis) become NaN and `false`, and so does a
/// non-finite input row (never passed to `f`): one bad point does not cost the others their
/// answer, and a NaN never comes out flagged valid. `arg` names the input in errors.
pub fn map_points<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    f: impl Fn(&[f64; A]) -> Option<[f64; B]> + Sync,
) -> Result<(Vec<[f64; B]>, Vec<bool>)> {
    map_blocks(arg, points, |src, dst| {
        for (d, p) in dst.iter_mut().zip(src) {
            *d = f(p);
        }
    })
}

/// As [`map_points`], with `f` mapping blocks of up to [`LANES`] points at a time.
pub fn map_blocks<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    f: impl Fn(&[[f64; A]], &mut [Option<[f64; B]>]) + Sync,
) -> Result<(Vec<[f64; B]>, Vec<bool>)> {
    let n = points.len();
    let (mut out, mut ok) = (Vec::with_capacity(n), Vec::with_capacity(n));
    map_blocks_uninit(arg, points, &mut out.spare_capacity_mut()[..n], &mut ok.spare_capacity_mut()[..n], f)?;
    // SAFETY: `map_blocks_uninit` wrote all n entries of both (the buffers have the input's
    // length, so it cannot fail), and the capacities are n.
    unsafe {
        out.set_len(n);
        ok.set_len(n);
    }
    Ok((out, ok))
}

/// [`map_blocks`] into caller-provided outputs of the input's length (for callers that reuse
/// buffers, e.g. a renderer's tiles). `out` and `ok` are overwritten entirely.
pub fn map_blocks_into<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    out: &mut [[f64; B]],
    ok: &mut [bool],
    f: impl Fn(&[[f64; A]], &mut [Option<[f64; B]>]) + Sync,
) -> Result<()> {
    // SAFETY: `map_blocks_uninit` writes only initialised values.
    map_blocks_uninit(arg, points, unsafe { as_uninit_mut(out) }, unsafe { as_uninit_mut(ok) }, f)
}

/// [`map_blocks_into`] into outputs that need not be initialised (memory handed out without a
/// zero-fill pass): every entry of `out` and `ok` is written once.
pub fn map_blocks_uninit<const A: usize, const B: usize>(
    arg: &str,
    points: &[[f64; A]],
    out: &mut [MaybeUninit<[f64; B]>],
    ok: &mut [MaybeUninit<bool>],
    f: impl Fn(&[[f64; A]], &mut [Option<[f64; B]>]) + Sync,
) -> Result<()> {
    if out.len() != points.len() || ok.len() != points.len() {
        return Err(Error::invalid(
            "out",
            format!("expected output buffers of {} rows (those of {arg}), got {} and {}", points.len(), out.len(), ok.len()),
        ));
    }
    let task = |src: &[[f64; A]], dst: &mut [MaybeUninit<[f64; B]>], flags: &mut [MaybeUninit<bool>]| {
        let mut res = [None; LANES];
        let mut clean = [[0.0; A]; LANES];
        for ((s, d), fl) in src.chunks(LANES).zip(dst.chunks_mut(LANES)).zip(flags.chunks_mut(LANES)) {
            let finite = |p: &[f64; A]| p.iter().all(|v| v.is_finite());
            let all_finite = s.iter().all(finite);
            if all_finite {
                f(s, &mut res[..s.len()]);
            } else {
                // a non-finite row never reaches `f` (an iteration on NaN proves nothing): it is
                // replaced by the origin for the block call and its answer discarded
                for (c, p) in clean.iter_mut().zip(s) {
                    *c = if finite(p) { *p } else { [0.0; A] };
                }
                f(&clean[..s.len()], &mut res[..s.len()]);
                for (r, p) in res.iter_mut().zip(s) {
                    if !finite(p) {
                        *r = None;
                    }
                }
            }
            for ((q, flag), r) in d.iter_mut().zip(fl.iter_mut()).zip(&res) {
                match r {
                    Some(v) if v.iter().all(|c| c.is_finite()) => {
                        q.write(*v);
                        flag.write(true);
                    }
                    _ => {
                        q.write([f64::NAN; B]);
                        flag.write(false);
                    }
                }
            }
        }
    };
    if points.len() <= CHUNK {
        task(points, out, ok);
    } else {
        points
            .par_chunks(CHUNK)
            .zip(out.par_chunks_mut(CHUNK))
            .zip(ok.par_chunks_mut(CHUNK))
            .for_each(|((src, dst), flags)| task(src, dst, flags));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failures_are_nan_and_false_and_bad_rows_are_named() {
        let pts: Vec<[f64; 1]> = (0..3 * CHUNK + 5).map(|i| [i as f64]).collect();
        let (out, ok) = map_points("x", &pts, |p| (!(p[0] as usize).is_multiple_of(3)).then(|| [p[0], 1.0 / (p[0] - 7.0)])).unwrap();
        for (i, (o, k)) in out.iter().zip(&ok).enumerate() {
            // i = 7 gives an infinite result: refused like a None
            let want = i % 3 != 0 && i != 7;
            assert_eq!(*k, want, "{i}");
            assert_eq!(o[0].is_nan(), !want);
        }
        let mut bad = pts.clone();
        bad[2 * CHUNK + 1][0] = f64::NAN;
        bad[5][0] = f64::INFINITY;
        let (out, ok) = map_points("x", &bad, |p| {
            assert!(p[0].is_finite(), "a non-finite row reached f");
            Some(*p)
        })
        .unwrap();
        for (i, (o, k)) in out.iter().zip(&ok).enumerate() {
            let want = i != 5 && i != 2 * CHUNK + 1;
            assert_eq!(*k, want, "{i}");
            assert_eq!(o[0].is_nan(), !want, "{i}");
        }
    }
}
