//! The arithmetic of the unprojection's fast path, on one `f64` or on several at once.
//!
//! [`Unprojector`](super::Unprojector) writes its fast path once, generic over [`Lanes`]: a
//! single pixel runs it on `f64`, [`Unprojector::unproject_many`](super::Unprojector::unproject_many)
//! on a `Packed` register of two (SSE2) or four (AVX) pixels when the crate's `simd` feature
//! is on and the target is x86-64 (else it is only ever `f64`). Every operation here is one
//! correctly rounded IEEE operation per lane (no fused multiply-add, no reassociation), so all
//! of them give the same bits.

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

/// A register of [`Self::WIDTH`] lanes, filled from and spilled to memory.
#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
pub(super) trait Packed: Lanes {
    /// The number of lanes.
    const WIDTH: usize;
    /// The lanes as an array, `[f64; WIDTH]`.
    type Array: Copy + Default + core::ops::IndexMut<usize, Output = f64>;
    /// The lanes `values`.
    fn from_array(values: Self::Array) -> Self;
    /// The lanes.
    fn to_array(self) -> Self::Array;
    /// Bit `i` set where lane `i` of `mask` is true.
    fn mask_bits(mask: Self::Mask) -> u32;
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

/// Defines a [`Packed`] type `$name` (with its comparison mask `$mask`) over the x86 register
/// `$register` of `$width` lanes, from the packed intrinsics named. Each intrinsic is an
/// `unsafe fn` only because its instructions may be missing: the module that invokes this macro
/// must document why they are present wherever the type is used.
#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
macro_rules! packed {
    (
        $(#[$meta:meta])*
        $name:ident, $mask:ident, $register:ty, $width:literal;
        $loadu:ident, $storeu:ident, $set1:ident, $add:ident, $sub:ident, $mul:ident, $div:ident,
        $sqrt:ident, $and:ident, $andnot:ident, $lt:expr, $le:expr, $movemask:ident
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy)]
        pub(in crate::camera) struct $name($register);

        /// Per-lane comparison outcomes: all bits set where true.
        #[derive(Debug, Clone, Copy)]
        pub(in crate::camera) struct $mask($register);

        packed!(@op $name, Add, add, $add);
        packed!(@op $name, Sub, sub, $sub);
        packed!(@op $name, Mul, mul, $mul);
        packed!(@op $name, Div, div, $div);

        impl core::ops::BitAnd for $mask {
            type Output = Self;
            #[inline(always)]
            fn bitand(self, other: Self) -> Self {
                // SAFETY: register-only instruction, present (see the macro's docs).
                Self(unsafe { $and(self.0, other.0) })
            }
        }

        impl $crate::camera::lanes::Lanes for $name {
            type Mask = $mask;

            #[inline(always)]
            fn splat(x: f64) -> Self {
                // SAFETY: register-only instruction, present (see the macro's docs).
                Self(unsafe { $set1(x) })
            }

            #[inline(always)]
            fn abs(self) -> Self {
                // Clears the sign bit, as `f64::abs` does.
                // SAFETY: register-only instructions, present (see the macro's docs).
                Self(unsafe { $andnot($set1(-0.0), self.0) })
            }

            #[inline(always)]
            fn sqrt(self) -> Self {
                // SAFETY: register-only instruction, present (see the macro's docs).
                Self(unsafe { $sqrt(self.0) })
            }

            #[inline(always)]
            fn lt(self, other: Self) -> $mask {
                // SAFETY: register-only instruction, present (see the macro's docs).
                $mask(unsafe { $lt(self.0, other.0) })
            }

            #[inline(always)]
            fn le(self, other: Self) -> $mask {
                // SAFETY: register-only instruction, present (see the macro's docs).
                $mask(unsafe { $le(self.0, other.0) })
            }
        }

        impl $crate::camera::lanes::Packed for $name {
            const WIDTH: usize = $width;
            type Array = [f64; $width];

            #[inline(always)]
            fn from_array(values: [f64; $width]) -> Self {
                // SAFETY: reads the `$width` f64 of `values`; the instruction is present.
                Self(unsafe { $loadu(values.as_ptr()) })
            }

            #[inline(always)]
            fn to_array(self) -> [f64; $width] {
                let mut values = [0.0; $width];
                // SAFETY: writes the `$width` f64 of `values`; the instruction is present.
                unsafe { $storeu(values.as_mut_ptr(), self.0) };
                values
            }

            #[inline(always)]
            fn mask_bits(mask: $mask) -> u32 {
                // SAFETY: register-only instruction, present (see the macro's docs).
                let bits = unsafe { $movemask(mask.0) };
                // One bit per lane, the rest zero: the sign cannot be set.
                bits.unsigned_abs()
            }
        }
    };
    (@op $name:ident, $trait:ident, $method:ident, $intrinsic:ident) => {
        impl core::ops::$trait for $name {
            type Output = Self;
            #[inline(always)]
            fn $method(self, other: Self) -> Self {
                // SAFETY: register-only instruction, present (see the macro's docs).
                Self(unsafe { $intrinsic(self.0, other.0) })
            }
        }
    };
}
#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
pub(super) use packed;

#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
pub(super) use sse2::F64x2;

/// Two lanes in one SSE2 register. SSE2 is part of the x86-64 baseline (`target_feature =
/// "sse2"` is on for every x86-64 target), so these instructions are present on every processor
/// this code can run on, and no run-time detection is needed.
#[cfg(all(feature = "simd", target_arch = "x86_64", target_feature = "sse2"))]
#[allow(unsafe_code)] // The SSE2 intrinsics are `unsafe fn`s; present, see above.
mod sse2 {
    use core::arch::x86_64::{
        __m128d, _mm_add_pd, _mm_and_pd, _mm_andnot_pd, _mm_cmple_pd, _mm_cmplt_pd, _mm_div_pd,
        _mm_loadu_pd, _mm_movemask_pd, _mm_mul_pd, _mm_set1_pd, _mm_sqrt_pd, _mm_storeu_pd,
        _mm_sub_pd,
    };

    super::packed!(
        /// Two `f64` lanes (SSE2).
        F64x2, Mask2, __m128d, 2;
        _mm_loadu_pd, _mm_storeu_pd, _mm_set1_pd, _mm_add_pd, _mm_sub_pd, _mm_mul_pd, _mm_div_pd,
        _mm_sqrt_pd, _mm_and_pd, _mm_andnot_pd, _mm_cmplt_pd, _mm_cmple_pd, _mm_movemask_pd
    );
}
