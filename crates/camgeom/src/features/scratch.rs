//! Sample buffers kept from one detection for the next. A detection's scale space is tens of
//! megabytes of planes (eleven of 8 MB for the upsampled octave of an 800 x 640 image), each
//! written once; fresh from the allocator, every page of them costs a fault and the kernel's
//! zero fill on first touch (a fifth of a detection's time). Buffers returned here are handed
//! out again already mapped, with stale but initialised contents: only planes whose every
//! sample is overwritten ask for them ([`super::plane::Plane::scratch`]).

use std::sync::Mutex;

/// Bytes kept at most between detections: the scale spaces of two 1000 x 1000 images detected
/// at once (an image pair), beyond which buffers go back to the allocator as before.
const KEEP_BYTES: usize = 320 << 20;
/// Buffers kept at most (the small planes of the last octaves are cheap to allocate anyway).
const KEEP_COUNT: usize = 96;
/// Buffers smaller than this are not kept: the allocator serves them from memory it holds.
const MIN_BYTES: usize = 64 << 10;

static POOL: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());

/// A buffer of `n` initialised samples of unspecified values (zeros when freshly allocated).
pub(crate) fn take(n: usize) -> Vec<f32> {
    let reused = {
        // A poisoned pool only means another thread panicked while holding it; the buffers
        // are still whole vectors.
        let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
        // The smallest buffer that holds n without growing; none twice too large (it would
        // keep a large plane's memory for a small one).
        let best = pool.iter().enumerate().filter(|(_, v)| v.capacity() >= n && v.capacity() <= 2 * n).min_by_key(|(_, v)| v.capacity());
        best.map(|(i, _)| i).map(|i| pool.swap_remove(i))
    };
    match reused {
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

/// Keep `v` for a later [`take`] if the pool has room.
pub(crate) fn give(v: Vec<f32>) {
    let bytes = v.capacity() * std::mem::size_of::<f32>();
    if bytes < MIN_BYTES {
        return;
    }
    let mut pool = POOL.lock().unwrap_or_else(|e| e.into_inner());
    let held: usize = pool.iter().map(|b| b.capacity() * std::mem::size_of::<f32>()).sum();
    if pool.len() < KEEP_COUNT && held + bytes <= KEEP_BYTES {
        pool.push(v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_buffer_comes_back_with_the_asked_length() {
        let n = 100_000;
        give(vec![1.0; n]);
        for m in [n, n - 10, n / 2 + 1] {
            let v = take(m);
            assert_eq!(v.len(), m);
            give(v);
        }
        // Nothing fits: a fresh buffer, zeroed.
        let v = take(10 * n + 3);
        assert_eq!(v.len(), 10 * n + 3);
    }
}
