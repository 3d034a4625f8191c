//! The arithmetic of the unprojection's fast path, on one `f64` or on two at once.
//!
//! [`Unprojector`](super::Unprojector) writes its fast path once, generic over [`Lanes`]: a
//! single pixel runs it on `f64`, [`Unprojector::unproject_many`](super::Unprojector::unproject_many)
//! on [`F64x2`], two pixels per instruction. Every operation here is one correctly rounded IEEE
//! operation per lane (no fused multiply-add, no reassociation), so both give the same bits.

use core::ops::{Add, BitAnd, Div, Mul, Sub};

/// One value or several, with the IEEE operations the fast path uses lane by lane.
pub(super) trait Lanes:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// The outcome of a comparison in each lane.
    type Mask: Copy + BitAnd<Output = Self::Mask>;
    /// `x` in every lane.
    fn splat(x: f64) -> Self;
    /// `|self|`.
    fn abs(self) -> Self;
    /// The correctly rounded square root.
    fn sqrt(self) -> Self;
    /// `self < other` (false where either is NaN).
    fn lt(self, other: Self) -> Self::Mask;
    /// `self <= other` (false where either is NaN).
    fn le(self, other: Self) -> Self::Mask;
}

impl Lanes for f64 {
    type Mask = bool;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }

    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }

    #[inline(always)]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }

    #[inline(always)]
    fn lt(self, other: Self) -> bool {
        self < other
    }

    #[inline(always)]
    fn le(self, other: Self) -> bool {
        self <= other
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
pub(super) use sse2::F64x2;

/// Two lanes in one SSE2 register. SSE2 is part of the x86-64 baseline, so these instructions
/// exist on every x86-64 processor and no run-time detection is needed.
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
#[allow(unsafe_code)] // The SSE2 intrinsics are `unsafe fn`s; each use is sound, see `sse2!`.
mod sse2 {
    use core::arch::x86_64::{
        __m128d, _mm_add_pd, _mm_and_pd, _mm_andnot_pd, _mm_cmple_pd, _mm_cmplt_pd, _mm_cvtsd_f64,
        _mm_div_pd, _mm_movemask_pd, _mm_mul_pd, _mm_set_pd, _mm_set1_pd, _mm_sqrt_pd, _mm_sub_pd,
        _mm_unpackhi_pd,
    };
    use core::ops::{Add, BitAnd, Div, Mul, Sub};

    /// Calls an SSE2 intrinsic.
    macro_rules! sse2 {
        ($call:expr) => {
            // SAFETY: this module is compiled only where `target_feature = "sse2"` is on (every
            // x86-64 target), and these intrinsics are register-only: no memory is accessed.
            unsafe { $call }
        };
    }

    /// Two `f64` lanes.
    #[derive(Debug, Clone, Copy)]
    pub struct F64x2(__m128d);

    /// Per-lane comparison outcomes: all bits set where true.
    #[derive(Debug, Clone, Copy)]
    pub struct Mask2(__m128d);

    impl F64x2 {
        /// Lanes `[a, b]`.
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> Self {
            Self(sse2!(_mm_set_pd(b, a)))
        }

        /// The two lanes.
        #[inline(always)]
        pub fn to_array(self) -> [f64; 2] {
            [
                sse2!(_mm_cvtsd_f64(self.0)),
                sse2!(_mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0))),
            ]
        }
    }

    impl Mask2 {
        /// The two lanes' outcomes.
        #[inline(always)]
        pub fn to_array(self) -> [bool; 2] {
            let bits = sse2!(_mm_movemask_pd(self.0));
            [bits & 1 != 0, bits & 2 != 0]
        }
    }

    /// `impl $trait for F64x2` by the packed intrinsic `$intrinsic`.
    macro_rules! packed_op {
        ($trait:ident, $method:ident, $intrinsic:ident) => {
            impl $trait for F64x2 {
                type Output = Self;
                #[inline(always)]
                fn $method(self, other: Self) -> Self {
                    Self(sse2!($intrinsic(self.0, other.0)))
                }
            }
        };
    }
    packed_op!(Add, add, _mm_add_pd);
    packed_op!(Sub, sub, _mm_sub_pd);
    packed_op!(Mul, mul, _mm_mul_pd);
    packed_op!(Div, div, _mm_div_pd);

    impl BitAnd for Mask2 {
        type Output = Self;
        #[inline(always)]
        fn bitand(self, other: Self) -> Self {
            Self(sse2!(_mm_and_pd(self.0, other.0)))
        }
    }

    impl super::Lanes for F64x2 {
        type Mask = Mask2;

        #[inline(always)]
        fn splat(x: f64) -> Self {
            Self(sse2!(_mm_set1_pd(x)))
        }

        #[inline(always)]
        fn abs(self) -> Self {
            // Clears the sign bit, as `f64::abs` does.
            Self(sse2!(_mm_andnot_pd(_mm_set1_pd(-0.0), self.0)))
        }

        #[inline(always)]
        fn sqrt(self) -> Self {
            Self(sse2!(_mm_sqrt_pd(self.0)))
        }

        #[inline(always)]
        fn lt(self, other: Self) -> Mask2 {
            Mask2(sse2!(_mm_cmplt_pd(self.0, other.0)))
        }

        #[inline(always)]
        fn le(self, other: Self) -> Mask2 {
            Mask2(sse2!(_mm_cmple_pd(self.0, other.0)))
        }
    }
}
