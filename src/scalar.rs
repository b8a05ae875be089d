//! Number types the generated residual runs in.
//!
//! [`ScalarResidual::residual_generic`](crate::model::ScalarResidual) is
//! generic over [`Scalar`]: `f64` (what [`Model::residual`](crate::Model)
//! calls), and [`Dual`] numbers, which carry exact first derivatives
//! along N directions through every operation (forward-mode automatic
//! differentiation, independent of the symbolic derivatives the generator
//! emits).
//!
//! ```
//! use spintol::scalar::{Dual, Scalar};
//! // d/dx (x² sin x) at x = 0.5, exactly.
//! let x = Dual::<1>::variable(0.5, 0);
//! let y = x.powi(2) * x.sin();
//! let exact = 2.0 * 0.5 * 0.5f64.sin() + 0.25 * 0.5f64.cos();
//! assert!((y.eps[0] - exact).abs() < 1e-16);
//! ```

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the generated residual needs of its numbers: field operations
/// among themselves and with `f64` constants on the right, and `powi`,
/// `sin`, `cos`, `sin_cos`, `sqrt`, `abs`.
pub trait Scalar:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// The constant `v`.
    fn c(v: f64) -> Self;
    /// `self` to the integer power `n`.
    fn powi(self, n: i32) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Sine and cosine together.
    fn sin_cos(self) -> (Self, Self);
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
}

impl Scalar for f64 {
    #[inline(always)]
    fn c(v: f64) -> Self {
        v
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

/// A dual number `re + Σ eps[k] ε_k` with ε_j ε_k = 0: every operation
/// applies the chain rule to the N derivative parts, so a function
/// evaluated at [`Dual::variable`]s returns its value and its exact
/// gradient in those variables (to rounding).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual<const N: usize> {
    /// The value.
    pub re: f64,
    /// The derivatives along the N directions.
    pub eps: [f64; N],
}

impl<const N: usize> Dual<N> {
    /// A constant (zero derivatives).
    pub fn constant(re: f64) -> Self {
        Dual { re, eps: [0.0; N] }
    }
    /// The k-th variable at value `re`: derivative 1 along direction k.
    pub fn variable(re: f64, k: usize) -> Self {
        let mut eps = [0.0; N];
        eps[k] = 1.0;
        Dual { re, eps }
    }
    /// The chain rule: `f(re)` with derivative `df` = f′(re).
    #[inline(always)]
    fn chain(self, f: f64, df: f64) -> Self {
        let mut eps = self.eps;
        for e in &mut eps {
            // A direction the argument does not depend on keeps a zero
            // derivative even where f′ is infinite (√x at 0), not 0·∞.
            if *e != 0.0 {
                *e *= df;
            }
        }
        Dual { re: f, eps }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, o: Self) -> Self {
        self.re += o.re;
        for k in 0..N {
            self.eps[k] += o.eps[k];
        }
        self
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, o: Self) -> Self {
        self.re -= o.re;
        for k in 0..N {
            self.eps[k] -= o.eps[k];
        }
        self
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut eps = [0.0; N];
        for k in 0..N {
            eps[k] = self.eps[k] * o.re + self.re * o.eps[k];
        }
        Dual { re: self.re * o.re, eps }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let re = self.re / o.re;
        let mut eps = [0.0; N];
        for k in 0..N {
            eps[k] = (self.eps[k] - re * o.eps[k]) / o.re;
        }
        Dual { re, eps }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.re, -1.0)
    }
}

impl<const N: usize> Add<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(mut self, c: f64) -> Self {
        self.re += c;
        self
    }
}

impl<const N: usize> Sub<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(mut self, c: f64) -> Self {
        self.re -= c;
        self
    }
}

impl<const N: usize> Mul<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, c: f64) -> Self {
        self.chain(self.re * c, c)
    }
}

impl<const N: usize> Div<f64> for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, c: f64) -> Self {
        self.chain(self.re / c, 1.0 / c)
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn c(v: f64) -> Self {
        Dual::constant(v)
    }
    #[inline(always)]
    fn powi(self, n: i32) -> Self {
        // d/dx xⁿ = n xⁿ⁻¹ (n = 0: the constant 1).
        if n == 0 {
            return Dual::constant(1.0);
        }
        let p = self.re.powi(n - 1);
        self.chain(p * self.re, f64::from(n) * p)
    }
    #[inline(always)]
    fn sin(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(s, c)
    }
    #[inline(always)]
    fn cos(self) -> Self {
        let (s, c) = self.re.sin_cos();
        self.chain(c, -s)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.re.sin_cos();
        (self.chain(s, c), self.chain(c, -s))
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let r = self.re.sqrt();
        self.chain(r, 0.5 / r)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        // d|x|/dx = sign(x); at the kink x = 0, where the generated
        // derivative x/|x| is undefined, 0.
        let s = if self.re > 0.0 {
            1.0
        } else if self.re < 0.0 {
            -1.0
        } else {
            0.0
        };
        self.chain(self.re.abs(), s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dual_rules_match_their_closed_forms() {
        let x = Dual::<2>::variable(0.7, 0);
        let y = Dual::<2>::variable(-1.3, 1);
        // d(x/y) = (1/y, −x/y²); d(x³ y) = (3x² y, x³).
        let q = x / y;
        assert!((q.eps[0] - 1.0 / -1.3).abs() < 1e-15 && (q.eps[1] - (-0.7 / (1.3 * 1.3))).abs() < 1e-15);
        let p = x.powi(3) * y;
        assert!((p.eps[0] - 3.0 * 0.49 * -1.3).abs() < 1e-14 && (p.eps[1] - 0.343).abs() < 1e-15);
        // sin_cos and abs.
        let (s, c) = y.sin_cos();
        assert!((s.eps[1] - (-1.3f64).cos()).abs() < 1e-15 && (c.eps[1] + (-1.3f64).sin()).abs() < 1e-15);
        assert_eq!(y.abs().eps[1], -1.0);
        // √ at 0: infinite along the argument, zero along another direction.
        let z = Dual::<2> { re: 0.0, eps: [1.0, 0.0] };
        let r = z.sqrt();
        assert_eq!(r.re, 0.0);
        assert!(r.eps[0].is_infinite() && r.eps[1] == 0.0);
    }
}
