//! Which instruction set a hand-vectorised loop runs with, chosen at run time.
//!
//! Every loop written with AVX2 intrinsics has a scalar twin that does the same arithmetic in
//! the same order (no fused multiply-adds on either side unless both use them), so the two give
//! bit-identical results and a test can hold them to it; [`Isa::available`] lists the versions
//! a CPU can run for such tests.

/// A compiled version of a vectorised loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    /// Plain Rust, any CPU.
    Scalar,
    /// AVX2 and FMA (x86-64 since 2013-2015).
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The fastest version this CPU runs.
    pub(crate) fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            return Isa::Avx2;
        }
        Isa::Scalar
    }

    /// Every version this CPU can run (for tests comparing them).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        let mut v = vec![Isa::Scalar];
        if Isa::best() != Isa::Scalar {
            v.push(Isa::best());
        }
        v
    }
}
