//! Sample buffers kept from one detection for the next. A detection's scale space is tens of
//! megabytes of planes (eleven of 8 MB for the upsampled octave of an 800 x 640 image), each
//! written once; fresh from the allocator, every page of them costs a fault and the kernel's
//! zero fill on first touch (a fifth of a detection's time). Buffers returned here are handed
//! out again already mapped, with stale but initialised contents: only planes whose every
//! sample is overwritten ask for them ([`super::plane::Plane::scratch`]). [`release`] gives
//! them back to the allocator.

use crate::memory::reuse::Pool;

/// Bytes kept at most between detections: the scale spaces of two 1000 x 1000 images detected
/// at once (an image pair), beyond which buffers go back to the allocator as before.
const KEEP_BYTES: usize = 320 << 20;
/// Buffers kept at most (the small planes of the last octaves are cheap to allocate anyway).
const KEEP_COUNT: usize = 96;
/// Buffers smaller than this are not kept: the allocator serves them from memory it holds.
const MIN_BYTES: usize = 64 << 10;

static POOL: Pool<f32> = Pool::new(KEEP_BYTES, KEEP_COUNT, MIN_BYTES);

/// A buffer of `n` initialised samples of unspecified values from `pool` (zeros when freshly
/// allocated): the smallest kept one that holds n without growing, none twice too large (it
/// would keep a large plane's memory for a small one).
fn take_from(pool: &Pool<f32>, n: usize) -> Vec<f32> {
    match pool.take(n, 2 * n) {
        Some(mut v) => {
            if v.len() >= n {
                v.truncate(n);
            } else {
                v.resize(n, 0.0);
            }
            v
        }
        None => vec![0.0; n],
    }
}

/// A buffer of `n` initialised samples of unspecified values (zeros when freshly allocated).
pub(crate) fn take(n: usize) -> Vec<f32> {
    take_from(&POOL, n)
}

/// Keep `v` for a later [`take`] if the pool has room.
pub(crate) fn give(v: Vec<f32>) {
    POOL.give(v)
}

/// Free every kept buffer; returns the bytes freed. Detections running meanwhile are
/// unaffected (their buffers are theirs until they end, and then kept again).
pub(crate) fn release() -> usize {
    POOL.release()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_comes_back_with_the_asked_length() {
        let pool = Pool::new(KEEP_BYTES, KEEP_COUNT, MIN_BYTES);
        let n = 100_000;
        pool.give(vec![1.0; n]);
        for m in [n, n - 10, n / 2 + 1] {
            let v = take_from(&pool, m);
            assert_eq!(v.len(), m);
            pool.give(v);
        }
        // Nothing fits: a fresh buffer, zeroed.
        let v = take_from(&pool, 10 * n + 3);
        assert_eq!(v.len(), 10 * n + 3);
        assert!(v.iter().all(|&s| s == 0.0));
        assert_eq!(pool.release(), 4 * n);
    }
}
