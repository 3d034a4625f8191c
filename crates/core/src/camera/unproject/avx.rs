//! [`Unprojector::unproject_many`] on four pixels at once with AVX, where the processor has it.
//!
//! tscal builds for the x86-64 baseline (SSE2), so AVX is detected at run time (`cpuid` and
//! `xgetbv`: `no_std` has no `is_x86_feature_detected!`). Without fused multiply-adds, AVX's
//! operations round exactly as SSE2's and the scalar path's do: the results are the same bits.
#![allow(unsafe_code)] // AVX intrinsics and the `target_feature` function that runs them.

use core::arch::x86_64::{
    __cpuid, __m256d, _CMP_LE_OQ, _CMP_LT_OQ, _mm256_add_pd, _mm256_and_pd, _mm256_andnot_pd,
    _mm256_cmp_pd, _mm256_div_pd, _mm256_loadu_pd, _mm256_movemask_pd, _mm256_mul_pd,
    _mm256_set1_pd, _mm256_sqrt_pd, _mm256_storeu_pd, _mm256_sub_pd, _xgetbv,
};
use core::sync::atomic::{AtomicU8, Ordering};

use nalgebra::Vector3;

use super::{Pixel, UnprojectError, Unprojector};
use crate::camera::lanes::packed;

packed!(
    /// Four `f64` lanes (AVX). Its instructions exist only where [`has_avx`] says so: this type
    /// is private to this module and used only inside [`unproject_quads`], which runs only then.
    F64x4, Mask4, __m256d, 4;
    _mm256_loadu_pd, _mm256_storeu_pd, _mm256_set1_pd, _mm256_add_pd, _mm256_sub_pd,
    _mm256_mul_pd, _mm256_div_pd, _mm256_sqrt_pd, _mm256_and_pd, _mm256_andnot_pd,
    _mm256_cmp_pd::<_CMP_LT_OQ>, _mm256_cmp_pd::<_CMP_LE_OQ>, _mm256_movemask_pd
);

/// Unprojects `pixels` into `beams` (slices of equal length) four at a time and returns true
/// if the processor has AVX; else does nothing and returns false.
pub(super) fn unproject_many<const STEPS: usize>(
    unprojector: &Unprojector,
    pixels: &[Pixel],
    beams: &mut [Result<Vector3<f64>, UnprojectError>],
) -> bool {
    if !has_avx() {
        return false;
    }
    // SAFETY: the processor and the operating system support AVX (just checked).
    unsafe { unproject_quads::<STEPS>(unprojector, pixels, beams) };
    true
}

/// The batch path on [`F64x4`], compiled with AVX enabled.
///
/// # Safety
/// The processor must support AVX ([`has_avx`]).
#[target_feature(enable = "avx")]
unsafe fn unproject_quads<const STEPS: usize>(
    unprojector: &Unprojector,
    pixels: &[Pixel],
    beams: &mut [Result<Vector3<f64>, UnprojectError>],
) {
    unprojector.unproject_chunks::<F64x4, STEPS>(pixels, beams);
}

/// Whether AVX can be used: the processor has it and the operating system saves the upper
/// halves of the YMM registers across context switches. Detected once, then remembered.
fn has_avx() -> bool {
    const UNKNOWN: u8 = 0;
    const NO: u8 = 1;
    const YES: u8 = 2;
    static STATE: AtomicU8 = AtomicU8::new(UNKNOWN);
    match STATE.load(Ordering::Relaxed) {
        UNKNOWN => {
            let yes = detect_avx();
            STATE.store(if yes { YES } else { NO }, Ordering::Relaxed);
            yes
        }
        state => state == YES,
    }
}

/// [`has_avx`] without the memory (Intel SDM Vol. 1 §14.3, "Detection of Intel AVX").
fn detect_avx() -> bool {
    // CPUID.1:ECX bit 27 OSXSAVE (the OS has enabled XGETBV), bit 28 AVX.
    const OSXSAVE_AND_AVX: u32 = (1 << 27) | (1 << 28);
    if __cpuid(1).ecx & OSXSAVE_AND_AVX != OSXSAVE_AND_AVX {
        return false;
    }
    // SAFETY: OSXSAVE says the operating system has enabled XGETBV.
    let xcr0 = unsafe { _xgetbv(0) };
    // XCR0 bit 1 SSE state, bit 2 AVX (upper YMM) state.
    xcr0 & 0b110 == 0b110
}

#[cfg(test)]
mod tests {
    extern crate std;

    #[test]
    fn detection_agrees_with_std() {
        let std_says = std::is_x86_feature_detected!("avx");
        assert_eq!(super::detect_avx(), std_says);
        // Asked twice: the second answer is the remembered one.
        assert_eq!(super::has_avx(), std_says);
        assert_eq!(super::has_avx(), std_says);
    }
}
