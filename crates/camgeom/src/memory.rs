//! Sizes checked against memory before allocating.
//!
//! A size a user passes in (an output of 100000 x 100000 pixels, a canvas grown by a homography)
//! must not become an allocation that aborts the process ("memory allocation of N bytes failed")
//! or lets the kernel's out-of-memory killer end it. Large buffers go through [`check`], which
//! refuses a request above the memory available now (from `/proc/meminfo` and the cgroup limit,
//! where readable), saying how much it would take, and through [`try_vec`], which turns an
//! allocation failure (an address-space limit, an overcommit refusal) into the same error.

use crate::error::{Error, Result};

pub mod reuse;

/// Requests below this are not compared with the available memory (reading it costs a file
/// read; a small allocation that fails still fails through `try_reserve`).
const CHECK_ABOVE_BYTES: u128 = 64 << 20;

/// Bytes as a short human figure ("3.2 GB").
pub fn human_bytes(b: u128) -> String {
    const UNITS: [&str; 6] = ["B", "kB", "MB", "GB", "TB", "PB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < UNITS.len() {
        v /= 1000.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{v:.1} {}", UNITS[u])
    }
}

fn read_u128(path: &str) -> Option<u128> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// The memory a new allocation can take now, in bytes: `MemAvailable` and, inside a cgroup with
/// a limit, what is left under it. `None` where neither can be read (then only the allocator's
/// own failure protects).
pub fn available_bytes() -> Option<u128> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok().and_then(|s| {
        s.lines().find(|l| l.starts_with("MemAvailable:")).and_then(|l| {
            let kb: u128 = l.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb * 1024)
        })
    });
    let cgroup =
        read_u128("/sys/fs/cgroup/memory.max").map(|max| max.saturating_sub(read_u128("/sys/fs/cgroup/memory.current").unwrap_or(0)));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// Refuse a request of `bytes` (None: beyond what a size can express) for `what` when it exceeds
/// the memory available, naming the argument `arg` that asked for it.
pub fn check(arg: &str, what: &dyn Fn() -> String, bytes: Option<u128>) -> Result<()> {
    let Some(bytes) = bytes.filter(|&b| b <= isize::MAX as u128) else {
        return Err(Error::invalid(arg, format!("{} is larger than any memory can hold", what())));
    };
    if bytes < CHECK_ABOVE_BYTES {
        return Ok(());
    }
    match available_bytes() {
        Some(avail) if bytes > avail => Err(Error::invalid(
            arg,
            format!("{} needs {}, more than the {} of memory available", what(), human_bytes(bytes), human_bytes(avail)),
        )),
        _ => Ok(()),
    }
}

/// The bytes of `count` values of `T`, `None` on overflow.
pub fn bytes_of<T>(count: usize) -> Option<u128> {
    (count as u128).checked_mul(std::mem::size_of::<T>() as u128)
}

/// An empty vector with room for `n` values, checked by [`check`] first; an allocation failure
/// is the same error, never an abort.
pub fn try_vec<T>(arg: &str, what: &dyn Fn() -> String, n: usize) -> Result<Vec<T>> {
    let bytes = bytes_of::<T>(n);
    check(arg, what, bytes)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        Error::invalid(arg, format!("{} needs {}, which could not be allocated", what(), human_bytes(bytes.unwrap_or(u128::MAX))))
    })?;
    Ok(v)
}

/// `n` copies of `value`, allocated as [`try_vec`].
pub fn try_filled<T: Clone>(arg: &str, what: &dyn Fn() -> String, n: usize, value: T) -> Result<Vec<T>> {
    let mut v = try_vec(arg, what, n)?;
    v.resize(n, value);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_sizes_beyond_memory_with_the_amount() {
        let what = || "a 1048576 x 1048576 x 3 uint8 image".to_string();
        let e = check("size", &what, Some(3 << 40)).unwrap_err().to_string();
        assert!(e.starts_with("size: a 1048576 x 1048576 x 3 uint8 image needs 3.3 TB"), "{e}");
        assert!(check("size", &what, None).is_err());
        assert!(try_vec::<u8>("size", &what, usize::MAX / 2).is_err());
        assert!(check("size", &what, Some(1000)).is_ok());
        assert_eq!(try_filled("n", &what, 3, 7u8).unwrap(), vec![7, 7, 7]);
    }

    #[test]
    fn reads_the_available_memory_on_linux() {
        if cfg!(target_os = "linux") {
            assert!(available_bytes().is_some_and(|b| b > 0));
        }
    }
}
