//! Dual numbers against the generated derivatives, for every generated
//! model (models/*.yaml and tests/models/*.yaml, through the name lists).
//!
//! The generated residual is generic over `spintol::scalar::Scalar`, so it
//! runs in num-dual's `Dual64` (an implementation independent of spintol's
//! own `scalar::Dual` and of the generator's symbolic derivatives): seeding
//! z_j, b_k or Ω gives a column of ∂F/∂z, ∂F/∂b or ∂F/∂Ω exact to rounding,
//! compared with `jacobian`, `d_params` and `d_omega`. And spintol's
//! `sensitivity::by_dual_numbers` (Newton's iteration in its own dual
//! numbers, no generated derivative function) must reproduce the
//! implicit-function sensitivities.

use num_dual::{Dual64, DualNum};
use spintol::model::{Model, ScalarResidual};
use spintol::scalar::Scalar;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// |x| = x · sign(x) through num-dual's multiplication (sign(0) taken as
/// 0, the generated derivative x/|x| being undefined at the kink).
fn abs_dual(x: Dual64) -> Dual64 {
    let s = if x.re > 0.0 {
        1.0
    } else if x.re < 0.0 {
        -1.0
    } else {
        0.0
    };
    x * s
}

/// num-dual's `Dual64` as a spintol `Scalar` (a newtype: both the trait
/// and the type are foreign here).
#[derive(Clone, Copy, Debug)]
struct Nd(Dual64);

macro_rules! ops {
    ($($tr:ident $f:ident),*) => {$(
        impl $tr for Nd {
            type Output = Nd;
            fn $f(self, o: Nd) -> Nd {
                Nd($tr::$f(self.0, o.0))
            }
        }
        impl $tr<f64> for Nd {
            type Output = Nd;
            fn $f(self, o: f64) -> Nd {
                Nd($tr::$f(self.0, o))
            }
        }
    )*};
}
ops!(Add add, Sub sub, Mul mul, Div div);

impl Neg for Nd {
    type Output = Nd;
    fn neg(self) -> Nd {
        Nd(-self.0)
    }
}

impl Scalar for Nd {
    fn c(v: f64) -> Self {
        Nd(Dual64::from_re(v))
    }
    fn powi(self, n: i32) -> Self {
        Nd(self.0.powi(n))
    }
    fn sin(self) -> Self {
        Nd(self.0.sin())
    }
    fn cos(self) -> Self {
        Nd(self.0.cos())
    }
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.0.sin_cos();
        (Nd(s), Nd(c))
    }
    fn sqrt(self) -> Self {
        Nd(self.0.sqrt())
    }
    fn abs(self) -> Self {
        Nd(abs_dual(self.0))
    }
}

/// Which input a dual evaluation seeds.
#[derive(Clone, Copy, Debug)]
enum Seed {
    Z(usize),
    B(usize),
    Omega,
}

/// ∂F/∂(seed) at (z, b, Ω) by num-dual through the generic residual.
fn dual_column<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    seed: Seed,
) -> ([f64; NZ], [f64; NZ]) {
    let var = |x: f64, on: bool| Nd(if on { Dual64::new(x, 1.0) } else { Dual64::from_re(x) });
    let zd: [Nd; NZ] = std::array::from_fn(|i| var(z[i], matches!(seed, Seed::Z(j) if j == i)));
    let bd: [Nd; NP] = std::array::from_fn(|k| var(b[k], matches!(seed, Seed::B(j) if j == k)));
    let wd = var(w, matches!(seed, Seed::Omega));
    let mut out = [Nd::c(0.0); NZ];
    m.residual_generic(&zd, &bd, wd, &mut out);
    (std::array::from_fn(|i| out[i].0.re), std::array::from_fn(|i| out[i].0.eps))
}

/// Compares, at (z, b, Ω), every column of ∂F/∂z, ∂F/∂b and ∂F/∂Ω with
/// num-dual's and the f64 residual with the dual evaluation's value part.
/// Returns the worst relative error (each row measured against the largest
/// magnitude in that row of the three matrices).
fn compare_at<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> f64 {
    let mut j = [[0.0; NZ]; NZ];
    let mut fb = [[0.0; NP]; NZ];
    let mut fw = [0.0; NZ];
    let mut f = [0.0; NZ];
    m.jacobian(z, b, w, &mut j);
    m.d_params(z, b, w, &mut fb);
    m.d_omega(z, b, w, &mut fw);
    m.residual(z, b, w, &mut f);
    let scale: [f64; NZ] = std::array::from_fn(|i| {
        let row = j[i].iter().chain(fb[i].iter()).chain(std::iter::once(&fw[i]));
        row.fold(f[i].abs(), |a, x| a.max(x.abs())).max(f64::MIN_POSITIVE)
    });
    let mut worst = 0.0f64;
    let mut note = |got: &[f64; NZ], want: &dyn Fn(usize) -> f64, what: &str| {
        for i in 0..NZ {
            let e = (got[i] - want(i)).abs() / scale[i];
            assert!(e.is_finite(), "{}: {what}, row {i}: {} against {}", M::NAME, got[i], want(i));
            worst = worst.max(e);
        }
    };
    for c in 0..NZ {
        let (re, eps) = dual_column(m, z, b, w, Seed::Z(c));
        note(&re, &|i| f[i], "value");
        note(&eps, &|i| j[i][c], &format!("∂F/∂z_{c}"));
    }
    for k in 0..NP {
        let (_, eps) = dual_column(m, z, b, w, Seed::B(k));
        note(&eps, &|i| fb[i][k], &format!("∂F/∂{}", M::PARAMETERS[k].name));
    }
    let (_, eps) = dual_column(m, z, b, w, Seed::Omega);
    note(&eps, &|i| fw[i], "∂F/∂Ω");
    worst
}

/// At the model's guess (multipliers set to 1, so the constraint terms of
/// Π count), and at its equilibria at a few speeds where one is found.
fn check_model<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: &M) -> (f64, usize) {
    let mut z = M::INITIAL_GUESS;
    for l in &mut z[M::NQ..] {
        *l = 1.0;
    }
    let mut worst = 0.0f64;
    let mut points = 0;
    for w in [0.7, 3.3] {
        worst = worst.max(compare_at(m, &z, &M::NOMINAL, w));
        points += 1;
    }
    for w in [1.0, 4.0, 9.0] {
        if let Ok(eq) = spintol::solve::solve_nominal(m, w) {
            worst = worst.max(compare_at(m, &eq.z, &eq.b, w));
            points += 1;
        }
    }
    (worst, points)
}

#[test]
fn num_dual_columns_match_the_generated_derivatives_of_every_model() {
    let mut checked = 0;
    for name in spintol::models::NAMES {
        let (worst, points) = spintol::with_model!(*name, m => check_model(&m)).expect("a listed model");
        assert!(points >= 3, "{name}: no equilibrium at 1, 4 or 9 rad/s");
        eprintln!("{name}: worst relative difference {worst:.1e} over {points} points");
        assert!(worst <= 1e-12, "{name}: generated derivatives differ from num-dual's by {worst:e} (relative)");
        checked += 1;
    }
    for name in spintol::test_models::NAMES {
        let (worst, _) = spintol::with_test_model!(*name, m => check_model(&m)).expect("a listed test model");
        assert!(worst <= 1e-12, "{name}: generated derivatives differ from num-dual's by {worst:e} (relative)");
        checked += 1;
    }
    assert_eq!(checked, spintol::models::NAMES.len() + spintol::test_models::NAMES.len());
}

/// Worst relative difference between dual-number and implicit-function
/// sensitivities at the equilibrium at Ω (each z entry against the largest
/// of its row and 1e-6: at a symmetric rest state every sensitivity is zero
/// and both methods return rounding noise of order 1e-21).
fn dual_against_exact<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, w: f64) -> Option<f64> {
    let eq = spintol::solve::solve_nominal(m, w).ok()?;
    let ad = spintol::sensitivity::by_dual_numbers(m, &eq).expect("dual-number iteration settles");
    let ex = spintol::sensitivity::sensitivities(m, &eq);
    let mut worst = 0.0f64;
    for i in 0..NZ {
        let scale = ex.dz_db[i].iter().chain(std::iter::once(&ex.dz_domega[i])).fold(1e-6f64, |a, x| a.max(x.abs()));
        for k in 0..NP {
            worst = worst.max((ad.dz_db[i][k] - ex.dz_db[i][k]).abs() / scale);
        }
        worst = worst.max((ad.dz_domega[i] - ex.dz_domega[i]).abs() / scale);
    }
    Some(worst)
}

#[test]
fn dual_number_newton_reproduces_the_exact_sensitivities_of_every_model() {
    for name in spintol::models::NAMES {
        let mut solved = 0;
        for w in [1.0, 4.0, 9.0] {
            if let Some(e) = spintol::with_model!(*name, m => dual_against_exact(&m, w)).expect("a listed model") {
                // Both are exact; they differ by the rounding of two solves
                // with the same LU, amplified by J's condition number.
                assert!(e <= 1e-9, "{name} at {w} rad/s: dual-number sensitivities differ by {e:e}");
                solved += 1;
            }
        }
        assert!(solved > 0, "{name}: no equilibrium to compare at");
    }
}

#[test]
fn a_wrong_derivative_is_caught_by_the_num_dual_comparison() {
    // The comparison can fail: a Jacobian read off at a different Ω is off.
    use spintol::models::governor::Governor;
    let eq = spintol::solve::solve_nominal(&Governor, 4.0).expect("governor solves");
    let mut j = [[0.0; 5]; 5];
    Governor.jacobian(&eq.z, &eq.b, 4.1, &mut j);
    let (_, eps) = dual_column(&Governor, &eq.z, &eq.b, 4.0, Seed::Z(1));
    let err = (0..5).map(|i| (eps[i] - j[i][1]).abs()).fold(0.0, f64::max);
    assert!(err > 1e-3, "an Ω of 4.1 instead of 4 changes ∂F/∂θ2 by {err}");
}
