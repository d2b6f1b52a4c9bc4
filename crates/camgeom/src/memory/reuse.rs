//! Buffers kept after use for a later one of about the same size. Fresh memory from the
//! allocator costs a page fault and the kernel's zero fill per 4 kB on first touch; a large
//! buffer freed at the top of the heap goes back to the kernel (glibc trims it), so a loop that
//! makes and drops same-sized outputs pays that again every time. Measured on a 1920 x 1080
//! gray warp (2 MB image and 2 MB mask): 980 faults a call, about a third of its time on this
//! machine, where `cv2.warpPerspective`'s one 2 MB output is reused by the allocator without a
//! fault. A [`Pool`] hands such buffers out again already mapped.

use std::sync::{Mutex, MutexGuard};

/// Kept buffers of one element type, within limits fixed at construction.
pub struct Pool<T> {
    bufs: Mutex<Vec<Vec<T>>>,
    /// Bytes kept at most (capacity, not length).
    keep_bytes: usize,
    /// Buffers kept at most.
    keep_count: usize,
    /// Smaller buffers are not kept: the allocator serves them from memory it holds.
    min_bytes: usize,
}

fn bytes_of<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

impl<T> Pool<T> {
    pub const fn new(keep_bytes: usize, keep_count: usize, min_bytes: usize) -> Pool<T> {
        Pool { bufs: Mutex::new(Vec::new()), keep_bytes, keep_count, min_bytes }
    }

    fn lock(&self) -> MutexGuard<'_, Vec<Vec<T>>> {
        // A poisoned pool only means another thread panicked while holding it; the buffers
        // are still whole vectors.
        self.bufs.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The kept buffer of the smallest capacity in `n ..= max_capacity` elements, with its old
    /// length and contents; None if there is none.
    pub fn take(&self, n: usize, max_capacity: usize) -> Option<Vec<T>> {
        let mut bufs = self.lock();
        let best = bufs.iter().enumerate().filter(|(_, v)| (n..=max_capacity).contains(&v.capacity())).min_by_key(|(_, v)| v.capacity());
        best.map(|(i, _)| i).map(|i| bufs.swap_remove(i))
    }

    /// Keep `v` for a later [`Pool::take`] if it is large enough, in place of the buffers kept
    /// longest where the pool has no room for it (the newest are the likeliest to be asked for
    /// again); otherwise free it.
    pub fn give(&self, v: Vec<T>) {
        let bytes = bytes_of(&v);
        if bytes < self.min_bytes || bytes > self.keep_bytes || self.keep_count == 0 {
            return;
        }
        let evicted = {
            let mut bufs = self.lock();
            let mut held: usize = bufs.iter().map(bytes_of).sum();
            let mut k = 0;
            while bufs.len() - k >= self.keep_count || held + bytes > self.keep_bytes {
                held -= bytes_of(&bufs[k]);
                k += 1;
            }
            let evicted: Vec<Vec<T>> = bufs.drain(..k).collect();
            bufs.push(v);
            evicted
        };
        // Freed after the lock, as in `release`.
        drop(evicted);
    }

    /// Free every kept buffer; returns the bytes freed.
    pub fn release(&self) -> usize {
        // Taken out under the lock, freed after it: other threads need not wait for munmap.
        let kept = std::mem::take(&mut *self.lock());
        kept.iter().map(bytes_of).sum()
    }
}

/// Element types of outputs whose buffers are recycled: one pool each, of at most
/// [`OUTPUT_KEEP_COUNT`] buffers and [`OUTPUT_KEEP_BYTES`] bytes.
pub trait Recycled: Copy + Send + 'static {
    fn pool() -> &'static Pool<Self>;
}

/// Buffers of output kept per element type: a few images at a time (an image and its mask,
/// colour and gray), in case they are dropped and made again.
pub const OUTPUT_KEEP_COUNT: usize = 4;
/// Bytes of output kept per element type: two 1920 x 1080 RGB float32 images.
pub const OUTPUT_KEEP_BYTES: usize = 48 << 20;
/// Outputs smaller than this are left to the allocator, which keeps such memory mapped.
const OUTPUT_MIN_BYTES: usize = 256 << 10;

macro_rules! recycled {
    ($($t:ty),*) => {$(
        impl Recycled for $t {
            fn pool() -> &'static Pool<$t> {
                static POOL: Pool<$t> = Pool::new(OUTPUT_KEEP_BYTES, OUTPUT_KEEP_COUNT, OUTPUT_MIN_BYTES);
                &POOL
            }
        }
    )*};
}
recycled!(u8, u16, f32, i32, bool);

/// An empty vector with room for `n` values: a recycled buffer (at most a quarter larger, so
/// that a kept buffer does not hold much more memory than its new use), else None.
pub fn take_output<T: Recycled>(n: usize) -> Option<Vec<T>> {
    let mut v = T::pool().take(n, n.saturating_add(n / 4))?;
    v.clear();
    Some(v)
}

/// Hand an output's buffer back once its owner is done with it (the Python binding does when
/// numpy frees the array): the next output of about its size reuses it.
pub fn recycle<T: Recycled>(v: Vec<T>) {
    T::pool().give(v)
}

/// Free the kept output buffers of every type; returns the bytes freed.
pub fn release_outputs() -> usize {
    u8::pool().release() + u16::pool().release() + f32::pool().release() + i32::pool().release() + bool::pool().release()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buffers_come_back_within_the_limits() {
        let pool: Pool<f32> = Pool::new(2 << 20, 3, 64 << 10);
        pool.give(vec![1.0; 100_000]);
        // Too small to keep.
        pool.give(vec![0.0; 100]);
        let v = pool.take(90_000, 200_000).expect("kept");
        assert_eq!((v.len(), v.capacity()), (100_000, 100_000));
        assert!(pool.take(90_000, 200_000).is_none());
        pool.give(v);
        // Outside the asked capacities: not handed out.
        assert!(pool.take(100_001, 200_000).is_none() && pool.take(10, 99_999).is_none());
        // Beyond the byte limit (2 MB) alone: not kept.
        pool.give(vec![0.0; 600_000]);
        assert_eq!(pool.release(), 4 * 100_000);
        assert_eq!(pool.release(), 0);
        // Beyond the limits with the others: the oldest make room.
        pool.give(vec![0.0; 300_000]);
        pool.give(vec![0.0; 200_000]);
        pool.give(vec![0.0; 150_000]);
        assert!(pool.take(300_000, 300_000).is_none(), "evicted by the byte limit");
        assert_eq!(pool.release(), 4 * 350_000);
        for n in [20_000, 30_000, 40_000, 50_000] {
            pool.give(vec![0.0f32; n]);
        }
        assert!(pool.take(20_000, 20_000).is_none(), "evicted by the count limit");
        assert_eq!(pool.release(), 4 * 120_000);
    }

    #[test]
    fn a_recycled_output_is_reused_empty() {
        // A size no other test of this process asks for (they share the pools).
        let n = 5_555_555;
        let v = vec![7u16; n];
        let p = v.as_ptr();
        recycle(v);
        let w: Vec<u16> = take_output(n - 1000).expect("recycled");
        assert!(w.is_empty() && w.capacity() == n && w.as_ptr() == p);
        // More than a quarter too large for the request: not reused for it.
        recycle(w);
        assert!(take_output::<u16>(n / 2).is_none());
        assert!(take_output::<u16>(n).is_some());
    }
}
