//! The instruction sets the engine is compiled for, and the one place that runs code built for
//! one of them.
//!
//! The hot loops (matrix products with their packing, the passes of a network, Adam, the
//! squashed Gaussian's sampling) are written once in plain Rust and `#[inline(always)]`, then
//! run through [`Isa::compiled_for`], which inlines them into a function built with AVX-512 or
//! AVX2+FMA enabled, so the compiler vectorizes them for that instruction set. Every build
//! gives the same bits: Rust fuses or reorders no floating-point operation (`mul_add` is one
//! correctly rounded operation everywhere), and the reductions have a fixed lane count.

/// The instruction set a [`crate::gemm::Workspace`] multiplies with, and the code around the
/// products is compiled for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// 12 x 32 tiles in 24 zmm accumulators.
    Avx512,
    /// 6 x 16 tiles in 12 ymm accumulators.
    Avx2Fma,
    /// 4 x 32 tiles in plain Rust, in strips of 8 columns (auto-vectorized for the baseline).
    Portable,
}

impl Isa {
    /// The fastest one this CPU runs.
    pub fn detect() -> Self {
        [Isa::Avx512, Isa::Avx2Fma]
            .into_iter()
            .find(|isa| isa.is_available())
            .unwrap_or(Isa::Portable)
    }

    /// Whether this CPU has every feature the code for this instruction set is compiled with
    /// (cached by std after the first call).
    pub fn is_available(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => {
                std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::is_x86_feature_detected!("avx2")
                    && std::is_x86_feature_detected!("fma")
            }
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2Fma => {
                std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
            }
            Isa::Portable => true,
            #[allow(unreachable_patterns)] // the x86 arms are compiled out elsewhere
            _ => false,
        }
    }

    /// Runs `f` compiled for this instruction set: `f` (and every `#[inline(always)]` function
    /// it calls) is inlined into a function built with the instruction set's target features.
    /// An instruction set this CPU lacks runs `f` as it is (the portable build).
    ///
    /// Mark the closure `#[inline(always)]` (`isa.compiled_for(#[inline(always)] || ..)`):
    /// it is called from three places here, and without the mark the compiler keeps it one
    /// function built for the baseline, which the wrappers only jump to.
    #[inline(always)]
    pub(crate) fn compiled_for<R>(self, f: impl FnOnce() -> R) -> R {
        #[cfg(target_arch = "x86_64")]
        match self {
            // SAFETY: `is_available` checked that the CPU has every feature these are built with.
            Isa::Avx512 if self.is_available() => return unsafe { with_avx512(f) },
            Isa::Avx2Fma if self.is_available() => return unsafe { with_avx2_fma(f) },
            _ => {}
        }
        f()
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx2,fma")]
unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
    f()
}
