//! Which instruction set the vectorised loops run with, detected at run time.
//!
//! Every SIMD kernel in camgeom has a scalar twin that is the reference: the same operations in
//! the same order (fused multiply-adds where the vector code fuses), so both give the same bits,
//! and tests compare them on every [`Isa`] the CPU has.

/// Which compiled version of a loop runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Isa {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The fastest version this CPU runs (AVX2 needs FMA too).
    pub(crate) fn best() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            return Isa::Avx2;
        }
        Isa::Baseline
    }

    /// Every version this CPU can run (for tests comparing them).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        let mut v = vec![Isa::Baseline];
        #[cfg(target_arch = "x86_64")]
        {
            if Isa::best() != Isa::Baseline {
                v.push(Isa::Avx2);
            }
        }
        v
    }
}
