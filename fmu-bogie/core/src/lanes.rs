//! SIMD lanes: the one trait the track's synthesis kernel is written against.
//!
//! [`Lanes`] is a vector of `N` f64 lanes with the operations the kernel needs. Three
//! implementations:
//! - `f64`, one lane: the portable path, and the reference the others are tested
//!   against;
//! - [`Sse2`], two lanes (part of the x86-64 baseline);
//! - [`Avx`], four lanes (detected at run time).
//!
//! A kernel is written once, generic over `L: Lanes` and `#[inline(always)]`, and
//! instantiated inside a `#[target_feature]` function per instruction set (see
//! `track::simd`), where the intrinsics inline. Every operation is a plain IEEE multiply,
//! add or subtract, never fused, so each lane gives the bits of the scalar path.

/// `N` f64 lanes.
///
/// The methods are `unsafe`: the SIMD implementations need their instruction set, which
/// the caller guarantees (by running inside a function compiled for it), and `load`/
/// `store` read or write `N` f64 through a raw pointer, which must be valid for them.
pub trait Lanes: Copy {
    /// Lanes per vector.
    const N: usize;
    /// # Safety
    /// The CPU supports the implementation's instruction set.
    unsafe fn splat(x: f64) -> Self;
    /// # Safety
    /// As [`Lanes::splat`]; `p` is valid for reading `N` f64.
    unsafe fn load(p: *const f64) -> Self;
    /// # Safety
    /// As [`Lanes::splat`]; `p` is valid for writing `N` f64.
    unsafe fn store(self, p: *mut f64);
    /// # Safety
    /// As [`Lanes::splat`].
    unsafe fn add(self, o: Self) -> Self;
    /// # Safety
    /// As [`Lanes::splat`].
    unsafe fn sub(self, o: Self) -> Self;
    /// # Safety
    /// As [`Lanes::splat`].
    unsafe fn mul(self, o: Self) -> Self;
}

impl Lanes for f64 {
    const N: usize = 1;
    #[inline(always)]
    unsafe fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    unsafe fn load(p: *const f64) -> Self {
        // SAFETY: the caller's contract.
        unsafe { *p }
    }
    #[inline(always)]
    unsafe fn store(self, p: *mut f64) {
        // SAFETY: the caller's contract.
        unsafe { *p = self }
    }
    #[inline(always)]
    unsafe fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    unsafe fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    unsafe fn mul(self, o: Self) -> Self {
        self * o
    }
}

#[cfg(target_arch = "x86_64")]
pub use x86::{Avx, Sse2};

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::Lanes;
    use std::arch::x86_64::*;

    /// Both lanes of an SSE2 register.
    #[derive(Clone, Copy)]
    pub struct Sse2(__m128d);

    /// The four lanes of an AVX register.
    #[derive(Clone, Copy)]
    pub struct Avx(__m256d);

    /// One implementation per register type, from its intrinsics.
    macro_rules! lanes {
        ($t:ident, $n:literal, $set1:ident, $load:ident, $store:ident, $add:ident, $sub:ident, $mul:ident) => {
            impl Lanes for $t {
                const N: usize = $n;
                #[inline(always)]
                unsafe fn splat(x: f64) -> Self {
                    // SAFETY: the caller's contract (the instruction set).
                    $t(unsafe { $set1(x) })
                }
                #[inline(always)]
                unsafe fn load(p: *const f64) -> Self {
                    // SAFETY: the caller's contract (the instruction set, p valid).
                    $t(unsafe { $load(p) })
                }
                #[inline(always)]
                unsafe fn store(self, p: *mut f64) {
                    // SAFETY: the caller's contract (the instruction set, p valid).
                    unsafe { $store(p, self.0) }
                }
                #[inline(always)]
                unsafe fn add(self, o: Self) -> Self {
                    // SAFETY: the caller's contract (the instruction set).
                    $t(unsafe { $add(self.0, o.0) })
                }
                #[inline(always)]
                unsafe fn sub(self, o: Self) -> Self {
                    // SAFETY: the caller's contract (the instruction set).
                    $t(unsafe { $sub(self.0, o.0) })
                }
                #[inline(always)]
                unsafe fn mul(self, o: Self) -> Self {
                    // SAFETY: the caller's contract (the instruction set).
                    $t(unsafe { $mul(self.0, o.0) })
                }
            }
        };
    }

    lanes!(Sse2, 2, _mm_set1_pd, _mm_loadu_pd, _mm_storeu_pd, _mm_add_pd, _mm_sub_pd, _mm_mul_pd);
    lanes!(Avx, 4, _mm256_set1_pd, _mm256_loadu_pd, _mm256_storeu_pd, _mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
}
