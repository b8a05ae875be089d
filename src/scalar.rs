//! Number types the generated residual runs in.
//!
//! [`ScalarResidual::residual_generic`](crate::model::ScalarResidual) is
//! generic over [`Scalar`]: `f64` (what [`Model::residual`](crate::Model)
//! calls), and [`Dual`] numbers, which carry exact first derivatives
//! along N directions through every operation (forward-mode automatic
//! differentiation, independent of the symbolic derivatives the generator
//! emits), and [`Jet`]s, truncated Taylor series along one direction
//! (derivatives of any order along a line).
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

/// A truncated Taylor series `c[0] + c[1] t + … + c[N−1] t^(N−1)` in one
/// variable t: every operation is carried out on the series and truncated
/// after t^(N−1), so that a function evaluated along a line x(t) = x₀ + t v
/// returns its derivatives along v up to order N − 1 (`c[k] = f^(k)(0)/k!`),
/// exactly to rounding (univariate Taylor arithmetic, Griewank & Walther,
/// *Evaluating Derivatives*, ch. 13). The second-order statistics use it for
/// the third derivatives of the equilibrium ([`crate::sensitivity`]).
///
/// ```
/// use spintol::scalar::{Jet, Scalar};
/// // sin(x²) along x = 0.5 + t: its first three derivatives at t = 0.
/// let x = Jet::<4>::variable(0.5);
/// let y = x.powi(2).sin();
/// let (c, s) = (0.25f64.cos(), 0.25f64.sin());
/// let d3 = -12.0 * 0.5 * s - 8.0 * 0.125 * c; // d³/dx³ sin(x²) = −12x sin x² − 8x³ cos x²
/// assert!((y.c[1] - 2.0 * 0.5 * c).abs() < 1e-15);
/// assert!((6.0 * y.c[3] - d3).abs() < 1e-14);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet<const N: usize> {
    /// The Taylor coefficients, `c[k] = f^(k)(0)/k!`.
    pub c: [f64; N],
}

impl<const N: usize> Jet<N> {
    /// A constant.
    pub fn constant(v: f64) -> Self {
        let mut c = [0.0; N];
        c[0] = v;
        Jet { c }
    }

    /// The variable itself at value `v`: v + t.
    pub fn variable(v: f64) -> Self {
        let mut c = [0.0; N];
        c[0] = v;
        if N > 1 {
            c[1] = 1.0;
        }
        Jet { c }
    }

    fn map(mut self, f: impl Fn(f64) -> f64) -> Self {
        for x in &mut self.c {
            *x = f(*x);
        }
        self
    }

    fn recip(self) -> Self {
        Jet::constant(1.0) / self
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    #[inline]
    fn add(mut self, o: Self) -> Self {
        for k in 0..N {
            self.c[k] += o.c[k];
        }
        self
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    #[inline]
    fn sub(mut self, o: Self) -> Self {
        for k in 0..N {
            self.c[k] -= o.c[k];
        }
        self
    }
}

impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    #[inline]
    fn mul(self, o: Self) -> Self {
        let mut c = [0.0; N];
        for k in 0..N {
            for j in 0..=k {
                c[k] += self.c[j] * o.c[k - j];
            }
        }
        Jet { c }
    }
}

impl<const N: usize> Div for Jet<N> {
    type Output = Self;
    #[inline]
    fn div(self, o: Self) -> Self {
        // q·o = self, coefficient by coefficient.
        let mut q = [0.0; N];
        for k in 0..N {
            let mut r = self.c[k];
            for j in 1..=k {
                r -= o.c[j] * q[k - j];
            }
            q[k] = r / o.c[0];
        }
        Jet { c: q }
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    #[inline]
    fn neg(self) -> Self {
        self.map(|x| -x)
    }
}

impl<const N: usize> Add<f64> for Jet<N> {
    type Output = Self;
    #[inline]
    fn add(mut self, v: f64) -> Self {
        self.c[0] += v;
        self
    }
}

impl<const N: usize> Sub<f64> for Jet<N> {
    type Output = Self;
    #[inline]
    fn sub(mut self, v: f64) -> Self {
        self.c[0] -= v;
        self
    }
}

impl<const N: usize> Mul<f64> for Jet<N> {
    type Output = Self;
    #[inline]
    fn mul(self, v: f64) -> Self {
        self.map(|x| x * v)
    }
}

impl<const N: usize> Div<f64> for Jet<N> {
    type Output = Self;
    #[inline]
    fn div(self, v: f64) -> Self {
        self.map(|x| x / v)
    }
}

impl<const N: usize> Scalar for Jet<N> {
    fn c(v: f64) -> Self {
        Jet::constant(v)
    }
    fn powi(self, n: i32) -> Self {
        let mut base = if n < 0 { self.recip() } else { self };
        let mut e = n.unsigned_abs();
        let mut acc = Jet::constant(1.0);
        while e > 0 {
            if e & 1 == 1 {
                acc = acc * base;
            }
            e >>= 1;
            if e > 0 {
                base = base * base;
            }
        }
        acc
    }
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    fn sin_cos(self) -> (Self, Self) {
        // s' = c x', c' = −s x': k s_k = Σ_{j=1..k} j x_j c_{k−j}.
        let (mut s, mut c) = ([0.0; N], [0.0; N]);
        (s[0], c[0]) = self.c[0].sin_cos();
        for k in 1..N {
            let (mut sk, mut ck) = (0.0, 0.0);
            for j in 1..=k {
                let jx = j as f64 * self.c[j];
                sk += jx * c[k - j];
                ck -= jx * s[k - j];
            }
            s[k] = sk / k as f64;
            c[k] = ck / k as f64;
        }
        (Jet { c: s }, Jet { c })
    }
    fn sqrt(self) -> Self {
        // y·y = x: 2 y_0 y_k = x_k − Σ_{j=1..k−1} y_j y_{k−j}.
        let mut y = [0.0; N];
        y[0] = self.c[0].sqrt();
        for k in 1..N {
            let mut r = self.c[k];
            for j in 1..k {
                r -= y[j] * y[k - j];
            }
            y[k] = r / (2.0 * y[0]);
        }
        Jet { c: y }
    }
    fn abs(self) -> Self {
        // The sign of the series where t > 0 is small: of its first
        // non-zero coefficient.
        match self.c.iter().find(|x| **x != 0.0) {
            Some(x) if *x < 0.0 => -self,
            _ => self,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jet_rules_match_their_closed_forms() {
        // Along x = 0.7 + t: derivatives of x⁻², √x, sin x cos x, x/(1 + x²)
        // up to the third, against their closed forms.
        let x0: f64 = 0.7;
        let x = Jet::<4>::variable(x0);
        let close = |j: Jet<4>, d: [f64; 4]| {
            let f = [1.0, 1.0, 2.0, 6.0];
            for k in 0..4 {
                assert!((j.c[k] * f[k] - d[k]).abs() <= 1e-13 * d[k].abs().max(1.0), "{k}: {:?} vs {d:?}", j.c);
            }
        };
        close(x.powi(-2), [x0.powi(-2), -2.0 * x0.powi(-3), 6.0 * x0.powi(-4), -24.0 * x0.powi(-5)]);
        close(x.sqrt(), [x0.sqrt(), 0.5 * x0.powf(-0.5), -0.25 * x0.powf(-1.5), 0.375 * x0.powf(-2.5)]);
        let (s, c) = x.sin_cos();
        let s2 = (2.0 * x0).sin();
        let c2 = (2.0 * x0).cos();
        close(s * c, [0.5 * s2, c2, -2.0 * s2, -4.0 * c2]);
        let g = x / (x * x + 1.0);
        let h = |x: f64| x / (1.0 + x * x);
        // Third derivative of x/(1 + x²): −6 (x⁴ − 6x² + 1)/(1 + x²)⁴.
        let d1 = (1.0 - x0 * x0) / (1.0 + x0 * x0).powi(2);
        let d2 = 2.0 * x0 * (x0 * x0 - 3.0) / (1.0 + x0 * x0).powi(3);
        let d3 = -6.0 * (x0.powi(4) - 6.0 * x0 * x0 + 1.0) / (1.0 + x0 * x0).powi(4);
        close(g, [h(x0), d1, d2, d3]);
        assert_eq!((-x).abs().c[1], 1.0);
    }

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

/// A value with the size of the terms that made it: |a| + |b| for a ± b,
/// the product of sizes for a product, 1 for a sine or cosine. Round-off
/// in a value is a few ulps of its size, however much of it cancels: the
/// generated outputs evaluated in this arithmetic give each output's
/// natural size ([`crate::Model::output_magnitudes`]), as
/// `jacobian_magnitude` does for the Jacobian.
#[derive(Debug, Clone, Copy)]
pub struct Magnitude {
    /// The value.
    pub v: f64,
    /// The size of the terms it was computed from (≥ |v|).
    pub m: f64,
}

impl Magnitude {
    /// A number of size |v|.
    pub fn of(v: f64) -> Self {
        Magnitude { v, m: v.abs() }
    }
}

impl std::ops::Add for Magnitude {
    type Output = Magnitude;
    fn add(self, o: Magnitude) -> Magnitude {
        Magnitude { v: self.v + o.v, m: self.m + o.m }
    }
}

impl std::ops::Sub for Magnitude {
    type Output = Magnitude;
    fn sub(self, o: Magnitude) -> Magnitude {
        Magnitude { v: self.v - o.v, m: self.m + o.m }
    }
}

impl std::ops::Mul for Magnitude {
    type Output = Magnitude;
    fn mul(self, o: Magnitude) -> Magnitude {
        Magnitude { v: self.v * o.v, m: self.m * o.m }
    }
}

impl std::ops::Div for Magnitude {
    type Output = Magnitude;
    fn div(self, o: Magnitude) -> Magnitude {
        Magnitude { v: self.v / o.v, m: self.m / o.v.abs() }
    }
}

impl std::ops::Neg for Magnitude {
    type Output = Magnitude;
    fn neg(self) -> Magnitude {
        Magnitude { v: -self.v, m: self.m }
    }
}

impl std::ops::Add<f64> for Magnitude {
    type Output = Magnitude;
    fn add(self, c: f64) -> Magnitude {
        Magnitude { v: self.v + c, m: self.m + c.abs() }
    }
}

impl std::ops::Sub<f64> for Magnitude {
    type Output = Magnitude;
    fn sub(self, c: f64) -> Magnitude {
        Magnitude { v: self.v - c, m: self.m + c.abs() }
    }
}

impl std::ops::Mul<f64> for Magnitude {
    type Output = Magnitude;
    fn mul(self, c: f64) -> Magnitude {
        Magnitude { v: self.v * c, m: self.m * c.abs() }
    }
}

impl std::ops::Div<f64> for Magnitude {
    type Output = Magnitude;
    fn div(self, c: f64) -> Magnitude {
        Magnitude { v: self.v / c, m: self.m / c.abs() }
    }
}

impl Scalar for Magnitude {
    fn c(v: f64) -> Self {
        Magnitude::of(v)
    }
    fn powi(self, n: i32) -> Self {
        // A negative power is a division: sized by its value, as `/` is.
        let m = if n >= 0 { self.m.powi(n) } else { self.v.powi(n).abs() };
        Magnitude { v: self.v.powi(n), m }
    }
    fn sin(self) -> Self {
        Magnitude { v: self.v.sin(), m: 1.0 }
    }
    fn cos(self) -> Self {
        Magnitude { v: self.v.cos(), m: 1.0 }
    }
    fn sin_cos(self) -> (Self, Self) {
        (self.sin(), self.cos())
    }
    fn sqrt(self) -> Self {
        Magnitude { v: self.v.sqrt(), m: self.m.sqrt() }
    }
    fn abs(self) -> Self {
        Magnitude { v: self.v.abs(), m: self.m }
    }
}

/// The generated outputs of `m` in [`Magnitude`] arithmetic: each output's
/// natural size at (z, b, Ω) into `out`.
pub fn output_magnitudes<M: crate::model::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    out: &mut [f64],
) {
    let zm: [Magnitude; NZ] = std::array::from_fn(|i| Magnitude::of(z[i]));
    let bm: [Magnitude; NP] = std::array::from_fn(|k| Magnitude::of(b[k]));
    let mut y = vec![Magnitude::of(0.0); out.len()];
    m.outputs_generic(&zm, &bm, Magnitude::of(omega), &mut y);
    for (o, v) in out.iter_mut().zip(&y) {
        *o = v.m;
    }
}
