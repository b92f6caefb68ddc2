//! The two arithmetics of evaluation, `f64` and `f32`, behind one private trait, and the
//! precision a table stores its numbers in.
//!
//! Written by hand rather than taken from a numeric-traits crate: the runtime has no
//! dependencies on purpose (auditable, any target), and only these few operations are used.
//! Evaluation is generic over [`Real`], so an `f32` caller of an `f32` table runs `f32`
//! arithmetic only (no `f64` operation, hence no soft-float call on a single-precision FPU),
//! while the `f64` API reads an `f32` table exactly (every `f32` is an `f64`).

use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub};

/// How a table stores its floating-point numbers (header flag [`crate::format::FLAG_F32`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Precision {
    /// IEEE 754 binary64, 8 bytes per number (the default).
    #[default]
    F64,
    /// IEEE 754 binary32, 4 bytes per number (format version 3, flag `FLAG_F32`).
    F32,
}

impl Precision {
    /// Bytes per stored number.
    pub const fn bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for f64 {}
    impl Sealed for f32 {}
}

/// Arithmetic of one evaluation (`f64` or `f32`); sealed.
pub trait Real:
    sealed::Sealed
    + Copy
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + MulAssign
    + DivAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// +∞.
    const INFINITY: Self;
    /// −∞.
    const NEG_INFINITY: Self;
    /// [`crate::THETA_TOL`] in this arithmetic.
    const THETA_TOL: Self;
    /// Decodes one stored little-endian number: 8 bytes are an `f64`, 4 bytes an `f32`
    /// (widened exactly by the `f64` arithmetic); any other length, and an `f64` read by the
    /// `f32` arithmetic (never asked: `f32` evaluation needs an `f32` table), give NaN.
    fn decode(chunk: &[u8]) -> Self;
    /// `true` unless NaN or infinite.
    fn finite(self) -> bool;
    /// `true` for NaN.
    fn nan(self) -> bool;
    /// |x|.
    fn magnitude(self) -> Self;
    /// The larger (the other one when one is NaN, as `f64::max`).
    fn larger(self, other: Self) -> Self;
    /// The smaller (as `f64::min`).
    fn smaller(self, other: Self) -> Self;
    /// The one of two stored copies of a constant (an `f64` and its `f32` rounding, both
    /// made at parse time) that is of this arithmetic: no conversion at run time.
    fn pick(wide: f64, narrow: f32) -> Self;
    /// Widened to `f64` (exact). Used only for the figures that errors carry, so that a
    /// successful `f32` evaluation has no `f64` operation.
    fn widen(self) -> f64;
}

/// The methods both arithmetics implement the same way, by their inherent methods.
macro_rules! same_in_both {
    ($t:ty) => {
        #[inline]
        fn finite(self) -> bool {
            self.is_finite()
        }
        #[inline]
        fn nan(self) -> bool {
            self.is_nan()
        }
        #[inline]
        fn magnitude(self) -> $t {
            self.abs()
        }
        #[inline]
        fn larger(self, other: $t) -> $t {
            self.max(other)
        }
        #[inline]
        fn smaller(self, other: $t) -> $t {
            self.min(other)
        }
    };
}

impl Real for f64 {
    const ZERO: f64 = 0.0;
    const ONE: f64 = 1.0;
    const INFINITY: f64 = f64::INFINITY;
    const NEG_INFINITY: f64 = f64::NEG_INFINITY;
    const THETA_TOL: f64 = crate::eval::THETA_TOL;
    same_in_both!(f64);

    #[inline]
    fn decode(chunk: &[u8]) -> f64 {
        if let Ok(c) = <[u8; 8]>::try_from(chunk) {
            f64::from_le_bytes(c)
        } else if let Ok(c) = <[u8; 4]>::try_from(chunk) {
            f64::from(f32::from_le_bytes(c))
        } else {
            f64::NAN
        }
    }
    #[inline]
    fn pick(wide: f64, _: f32) -> f64 {
        wide
    }
    #[inline]
    fn widen(self) -> f64 {
        self
    }
}

impl Real for f32 {
    const ZERO: f32 = 0.0;
    const ONE: f32 = 1.0;
    const INFINITY: f32 = f32::INFINITY;
    const NEG_INFINITY: f32 = f32::NEG_INFINITY;
    // 1e-6 rounded to f32 at compile time (no conversion at run time).
    const THETA_TOL: f32 = crate::eval::THETA_TOL as f32;
    same_in_both!(f32);

    #[inline]
    fn decode(chunk: &[u8]) -> f32 {
        match <[u8; 4]>::try_from(chunk) {
            Ok(c) => f32::from_le_bytes(c),
            Err(_) => f32::NAN,
        }
    }
    #[inline]
    fn pick(_: f64, narrow: f32) -> f32 {
        narrow
    }
    #[inline]
    fn widen(self) -> f64 {
        f64::from(self)
    }
}
