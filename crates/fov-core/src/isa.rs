//! The instruction set a hot loop runs in: the AVX2 build where the processor has it, else the
//! generic x86-64 build, chosen at run time by the loop itself (`is_x86_feature_detected!`, cached
//! by the standard library): the fused pass, and in the phased step the adaptive gains' edge lanes,
//! the relative-sensing edge lanes, the adaptive law, the per-robot phase and the detector's plain
//! sample. Each has the same three parts: the entry that chooses, a
//! `#[target_feature(enable = "avx2")]` twin and the `#[inline(always)]` body both compile. (A
//! closure handed to one generic AVX2 trampoline is not inlined into it: that form measured slower
//! than the generic build.)
//!
//! Both builds give the same numbers bit for bit: Rust never contracts a multiplication and an
//! addition into a fused multiply-add (AVX2 does not enable FMA), and every operation is
//! IEEE-exact in either encoding, so a 4-wide AVX2 operation on lanes gives each lane what the
//! generic build gives it. The one place that does use FMA, the exponential on lanes
//! ([`crate::libm_lanes`]), reproduces the C library's own fused operations, and the generic
//! build (which calls the library) gives the same bits.

#[cfg(test)]
thread_local! {
    /// Tests only: every hot loop of this thread takes the generic build even where the
    /// processor has AVX2, to compare the two.
    pub(crate) static GENERIC_ONLY: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Whether this thread must take the generic build (tests only; `GENERIC_ONLY`).
#[inline(always)]
pub(crate) fn generic_only() -> bool {
    #[cfg(test)]
    return GENERIC_ONLY.with(|g| g.get());
    #[cfg(not(test))]
    false
}
