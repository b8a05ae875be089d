//! Rare defect rates in standard-normal space: the design point of a limit
//! state by the improved Hasofer–Lind–Rackwitz–Fiessler iteration (FORM,
//! P ≈ Φ(−β)), the second-order corrections of Breitung and of Hohenbichler
//! and Rackwitz from the limit state's curvatures there (SORM), and
//! importance sampling about the design point as the check.
//!
//! Size-erased: a [`LimitState`] is any g(u) with its gradient and Hessian,
//! u ∈ ℝⁿ standard normal and g(u) ≤ 0 the defect. The mechanisms' limit
//! states are in [`crate::stats::defects`]; the tests also run closed-form
//! ones through the same code.

use crate::error::{DesignPointFailure, Result};
use crate::stats::tolerances::normal_coverage;

/// P(X > x) for a standard normal X, accurate far into both tails.
pub fn normal_upper(x: f64) -> f64 {
    let tail = 0.5 * normal_coverage(x).1;
    if x >= 0.0 {
        tail
    } else {
        1.0 - tail
    }
}

/// The standard normal density φ(x).
pub fn normal_pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// A limit state in standard-normal space: g(u) ≤ 0 is a defect.
pub trait LimitState {
    /// The dimension n of u.
    fn dim(&self) -> usize;
    /// g(u) and its gradient ∇g(u).
    fn gradient(&mut self, u: &[f64]) -> Result<(f64, Vec<f64>)>;
    /// The Hessian ∇²g(u), row-major n × n.
    fn hessian(&mut self, u: &[f64]) -> Result<Vec<f64>>;
    /// g(u) alone (importance sampling).
    fn value(&mut self, u: &[f64]) -> Result<f64>;
    /// The last point given to [`LimitState::gradient`] is the new iterate
    /// of the design-point search (a limit state that continues from its
    /// iterates, as a mechanism's equilibrium does, moves its start there;
    /// rejected line-search trials do not).
    fn accept(&mut self) {}
}

/// The design point u* (the most probable defect: the point of g = 0
/// nearest the origin) and the reliability index β.
#[derive(Debug, Clone, PartialEq)]
pub struct DesignPoint {
    /// u*, standard normal coordinates.
    pub u: Vec<f64>,
    /// β = ±|u*|: positive when the origin (the nominal design) is not a
    /// defect.
    pub beta: f64,
    /// g(u*) (zero to the convergence tolerance).
    pub g: f64,
    /// ∇g(u*).
    pub gradient: Vec<f64>,
    /// Iterations (each one evaluation of g and ∇g, plus line-search trials).
    pub iterations: usize,
    /// Evaluations of g and ∇g in all.
    pub evaluations: usize,
}

impl DesignPoint {
    /// The first-order estimate Φ(−β).
    pub fn form(&self) -> f64 {
        normal_upper(self.beta)
    }
}

/// Most HL-RF iterations before [`DesignPointFailure::NoConvergence`].
pub const MAX_DESIGN_POINT_ITERATIONS: usize = 100;

/// The farthest |u| the design-point search goes
/// ([`DesignPointFailure::BeyondReach`]).
pub const MAX_BETA: f64 = 37.5;

/// Most importance samples per limit.
pub const MAX_IMPORTANCE_SAMPLES: usize = 10_000_000;

/// The design point by the improved HL-RF iteration (Zhang and Der
/// Kiureghian): the HL-RF step u ← ((∇g·u − g)/|∇g|²) ∇g, shortened by
/// halving until the merit ½|u|² + c|g| decreases (c the largest
/// 2|u|/|∇g| + 10/|∇g| met so far), from u = 0. Converged when
/// |g| ≤ 10⁻¹⁰ |g(0)| and u is parallel to ∇g to 10⁻⁶ (β then holds to
/// about 10⁻¹²), or, where no shortened step lowers the merit any more
/// (the evaluations' rounding), to 10⁻⁸ and 10⁻⁵.
pub fn design_point(ls: &mut dyn LimitState) -> std::result::Result<DesignPoint, DesignPointFailure> {
    let n = ls.dim();
    let mut evaluations = 0usize;
    let origin = std::cell::Cell::new(false);
    let eval = |ls: &mut dyn LimitState, u: &[f64], evaluations: &mut usize| {
        *evaluations += 1;
        let at = norm(u);
        if at > MAX_BETA {
            return Err(DesignPointFailure::BeyondReach { at, origin_defective: origin.get() });
        }
        match ls.gradient(u) {
            Ok((g, d)) if g.is_finite() && d.iter().all(|x| x.is_finite()) => Ok((g, d)),
            Ok(_) => Err(DesignPointFailure::Evaluation { at, error: "non-finite limit state".into() }),
            Err(crate::error::Error::NoDesignPoint { reason, .. }) => Err(reason),
            Err(e) => Err(DesignPointFailure::Evaluation { at, error: e.to_string() }),
        }
    };
    let mut u = vec![0.0; n];
    let (mut g, mut grad) = eval(ls, &u, &mut evaluations)?;
    let g0 = g.abs().max(f64::MIN_POSITIVE);
    let origin_safe = g > 0.0;
    origin.set(!origin_safe);
    let mut c = 0.0f64;
    let (mut residual, mut misalignment) = (f64::INFINITY, f64::INFINITY);
    for it in 0..MAX_DESIGN_POINT_ITERATIONS {
        let gn = norm(&grad);
        if !(gn > 0.0) {
            return Err(DesignPointFailure::FlatLimitState { at: norm(&u) });
        }
        // g is in units of σ₁: relative to |g(0)|, but not below one unit
        // (a limit close to nominal converges to the same absolute g).
        residual = g.abs() / g0.max(1.0);
        let along: f64 = dot(&u, &grad) / gn;
        misalignment =
            u.iter().zip(&grad).map(|(x, d)| (x - along * d / gn).powi(2)).sum::<f64>().sqrt() / norm(&u).max(1.0);
        let done = |u: Vec<f64>, g: f64, gradient: Vec<f64>, evaluations: usize| {
            let beta = if origin_safe { norm(&u) } else { -norm(&u) };
            Ok(DesignPoint { beta, u, g, gradient, iterations: it, evaluations })
        };
        // u must point from the origin toward the other side of g = 0
        // (a point on the line of ∇g on the wrong side is no design point).
        let toward = norm(&u) == 0.0 || (dot(&u, &grad) <= 0.0) == origin_safe;
        if residual <= 1e-10 && misalignment <= 1e-6 && toward {
            return done(u, g, grad, evaluations);
        }
        let t = (dot(&grad, &u) / gn - g / gn) / gn;
        let d: Vec<f64> = grad.iter().zip(&u).map(|(gi, ui)| t * gi - ui).collect();
        c = c.max(2.0 * norm(&u) / gn + 10.0 / gn);
        let merit = |u: &[f64], g: f64| 0.5 * dot(u, u) + c * g.abs();
        let m0 = merit(&u, g);
        let mut step = 1.0;
        let mut accepted = None;
        let (mut last_error, mut any_evaluated) = (None, false);
        for _ in 0..30 {
            let trial: Vec<f64> = u.iter().zip(&d).map(|(x, di)| x + step * di).collect();
            match eval(ls, &trial, &mut evaluations) {
                Ok((gt, dt)) if merit(&trial, gt) < m0 || step < 1e-6 && merit(&trial, gt) <= m0 => {
                    accepted = Some((trial, gt, dt));
                    break;
                }
                Ok(_) => any_evaluated = true,
                Err(e) => last_error = Some(e),
            }
            step *= 0.5;
        }
        // A step that no longer moves u ends the search like a failed one.
        let moved = step * norm(&d) > 1e-12 * norm(&u).max(1.0);
        match accepted.filter(|_| moved) {
            Some((t, gt, dt)) => {
                ls.accept();
                u = t;
                g = gt;
                grad = dt;
            }
            None if residual <= 1e-8 && misalignment <= 1e-5 && toward => return done(u, g, grad, evaluations),
            None => {
                let stalled = DesignPointFailure::NoConvergence { iterations: it + 1, residual, misalignment };
                // An error only where no shortened step could be evaluated
                // at all (a full step past reach is no reason to give up).
                return Err(match last_error {
                    Some(e) if !any_evaluated => e,
                    _ => stalled,
                });
            }
        }
    }
    Err(DesignPointFailure::NoConvergence { iterations: MAX_DESIGN_POINT_ITERATIONS, residual, misalignment })
}

/// Second-order estimates at a design point.
#[derive(Debug, Clone, PartialEq)]
pub struct Sorm {
    /// The principal curvatures κ_i of the limit state at u* (positive:
    /// bending away from the origin, a smaller defect region than FORM's
    /// half-space, for β > 0; for β < 0 positive bends away from the
    /// origin too, a larger defect region).
    pub curvatures: Vec<f64>,
    /// Breitung: Φ(−β) Π (1 + β κ_i)^(−1/2); `None` where some
    /// 1 + β κ_i ≤ 0 (the asymptotic formula does not apply) or β ≤ 0.
    pub breitung: Option<f64>,
    /// Hohenbichler–Rackwitz: Φ(−β) Π (1 + κ_i φ(β)/Φ(−β))^(−1/2), more
    /// accurate at moderate β; `None` where it does not apply.
    pub hohenbichler: Option<f64>,
}

/// The principal curvatures of g = 0 at the design point, from ∇²g (row
/// major): the eigenvalues of the Hessian restricted to the tangent plane,
/// divided by |∇g|, and the SORM estimates from them.
pub fn sorm(dp: &DesignPoint, hessian: &[f64]) -> Sorm {
    let n = dp.u.len();
    let gn = norm(&dp.gradient);
    let normal: Vec<f64> = dp.gradient.iter().map(|x| x / gn).collect();
    // An orthonormal basis of the tangent plane, by Gram–Schmidt on the unit
    // vectors (the one most parallel to the normal left out).
    let skip = (0..n).max_by(|&a, &b| normal[a].abs().total_cmp(&normal[b].abs())).unwrap_or(0);
    let mut basis: Vec<Vec<f64>> = vec![normal.clone()];
    for e in (0..n).filter(|&e| e != skip) {
        let mut v = vec![0.0; n];
        v[e] = 1.0;
        for _ in 0..2 {
            for b in &basis {
                let p = dot(&v, b);
                v.iter_mut().zip(b).for_each(|(x, bi)| *x -= p * bi);
            }
        }
        let l = norm(&v);
        basis.push(v.into_iter().map(|x| x / l).collect());
    }
    let m = n.saturating_sub(1);
    let a = nalgebra::DMatrix::from_fn(m, m, |i, j| {
        let (r, s) = (&basis[i + 1], &basis[j + 1]);
        let mut acc = 0.0;
        for p in 0..n {
            for q in 0..n {
                acc += r[p] * hessian[p * n + q] * s[q];
            }
        }
        acc / gn
    });
    let sym = 0.5 * (&a + a.transpose());
    let mut curvatures: Vec<f64> =
        if m == 0 { Vec::new() } else { nalgebra::SymmetricEigen::new(sym).eigenvalues.iter().copied().collect() };
    if dp.beta < 0.0 {
        // ∇g points away from the origin here: the same convention as β > 0.
        curvatures.iter_mut().for_each(|k| *k = -*k);
    }
    curvatures.sort_by(|x, y| y.total_cmp(x));
    let beta = dp.beta;
    let p1 = dp.form();
    let product = |factor: f64| -> Option<f64> {
        let mut p = p1;
        for k in &curvatures {
            let f = 1.0 + factor * k;
            if !(f > 0.0) {
                return None;
            }
            p /= f.sqrt();
        }
        (p.is_finite() && p <= 1.0).then_some(p)
    };
    let positive = beta > 0.0;
    Sorm {
        breitung: if positive { product(beta) } else { None },
        hohenbichler: if positive && p1 > 0.0 { product(normal_pdf(beta) / p1) } else { None },
        curvatures,
    }
}

/// An importance-sampling estimate of P(g ≤ 0) with samples u ~ N(u*, I).
#[derive(Debug, Clone, PartialEq)]
pub struct ImportanceSampling {
    /// Samples drawn.
    pub samples: usize,
    /// Samples in the defect region.
    pub defects: usize,
    /// Samples whose limit state could not be evaluated (not counted as
    /// defects; their weight is in `unevaluated_weight`).
    pub failed: usize,
    /// The estimate Σ w_j 1[g(u_j) ≤ 0] / N, w = φ(u)/φ(u − u*). With no
    /// defect among the samples it is 0 with a standard error of 0, which
    /// resolves nothing: read `defects` first.
    pub probability: f64,
    /// Its standard error.
    pub standard_error: f64,
    /// Σ w_j / N over the samples that could not be evaluated: the most
    /// they could add to `probability`.
    pub unevaluated_weight: f64,
}

/// Importance sampling about the design point: N samples u = u* + ε,
/// ε ~ N(0, I), weighted by w = exp(−u·u* + |u*|²/2).
///
/// At most [`MAX_IMPORTANCE_SAMPLES`] (an error beyond).
pub fn importance_sampling(
    ls: &mut dyn LimitState,
    centre: &[f64],
    samples: usize,
    seed: u64,
) -> Result<ImportanceSampling> {
    if samples > MAX_IMPORTANCE_SAMPLES {
        return Err(crate::error::Error::InvalidInput(format!(
            "{samples} importance samples: expected at most {MAX_IMPORTANCE_SAMPLES}"
        )));
    }
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let n = centre.len();
    let half = 0.5 * dot(centre, centre);
    let (mut s1, mut s2, mut lost) = (0.0, 0.0, 0.0);
    let (mut defects, mut failed) = (0usize, 0usize);
    let mut u = vec![0.0; n];
    for _ in 0..samples {
        for (x, c) in u.iter_mut().zip(centre) {
            *x = c + rng.sample::<f64, _>(rand_distr::StandardNormal);
        }
        let w = (half - dot(&u, centre)).exp();
        match ls.value(&u) {
            Ok(g) if g.is_finite() => {
                if g <= 0.0 {
                    defects += 1;
                    s1 += w;
                    s2 += w * w;
                }
            }
            _ => {
                failed += 1;
                lost += w;
            }
        }
    }
    let nf = samples.max(1) as f64;
    let mean = s1 / nf;
    let var = (s2 / nf - mean * mean).max(0.0) / (nf - 1.0).max(1.0);
    Ok(ImportanceSampling {
        samples,
        defects,
        failed,
        probability: mean,
        standard_error: var.sqrt(),
        unevaluated_weight: lost / nf,
    })
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// g(u) = β − u_n + ½ Σ_{i<n} κ_i u_i² (a paraboloid; linear for κ = 0).
    struct Paraboloid {
        beta: f64,
        kappa: Vec<f64>,
    }

    impl LimitState for Paraboloid {
        fn dim(&self) -> usize {
            self.kappa.len() + 1
        }
        fn gradient(&mut self, u: &[f64]) -> Result<(f64, Vec<f64>)> {
            let mut d: Vec<f64> = self.kappa.iter().zip(u).map(|(k, x)| k * x).collect();
            d.push(-1.0);
            Ok((self.value(u)?, d))
        }
        fn hessian(&mut self, _u: &[f64]) -> Result<Vec<f64>> {
            let n = self.dim();
            let mut h = vec![0.0; n * n];
            for (i, k) in self.kappa.iter().enumerate() {
                h[i * n + i] = *k;
            }
            Ok(h)
        }
        fn value(&mut self, u: &[f64]) -> Result<f64> {
            let n = self.kappa.len();
            Ok(self.beta - u[n] + 0.5 * self.kappa.iter().zip(u).map(|(k, x)| k * x * x).sum::<f64>())
        }
    }

    /// A linear limit state in rotated coordinates: β − a·u/|a|.
    struct Linear {
        beta: f64,
        a: Vec<f64>,
    }

    impl LimitState for Linear {
        fn dim(&self) -> usize {
            self.a.len()
        }
        fn gradient(&mut self, u: &[f64]) -> Result<(f64, Vec<f64>)> {
            let l = norm(&self.a);
            Ok((self.value(u)?, self.a.iter().map(|x| -x / l).collect()))
        }
        fn hessian(&mut self, _u: &[f64]) -> Result<Vec<f64>> {
            Ok(vec![0.0; self.a.len().pow(2)])
        }
        fn value(&mut self, u: &[f64]) -> Result<f64> {
            Ok(self.beta - dot(&self.a, u) / norm(&self.a))
        }
    }

    /// P(u_n ≥ β + ½κu₁²) for one curvature: ∫ φ(x) Φ(−β − ½κx²) dx by
    /// composite Simpson on [−14, 14] (the integrand is smooth and below
    /// 10⁻⁴² outside).
    fn parabola_exact(beta: f64, kappa: f64) -> f64 {
        let (a, b, m) = (-14.0, 14.0, 20_000);
        let h = (b - a) / m as f64;
        let f = |x: f64| normal_pdf(x) * normal_upper(beta + 0.5 * kappa * x * x);
        let mut s = f(a) + f(b);
        for i in 1..m {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn form_is_exact_for_a_linear_limit_state() {
        for beta in [1.0, 3.0, 6.0, 9.0] {
            let mut ls = Linear { beta, a: vec![0.3, -1.2, 2.0, 0.5] };
            let dp = design_point(&mut ls).unwrap();
            assert!((dp.beta - beta).abs() < 1e-10 * beta, "β {} vs {beta}", dp.beta);
            let want = normal_upper(beta);
            assert!((dp.form() / want - 1.0).abs() < 1e-9);
            let h = ls.hessian(&dp.u).unwrap();
            let s = sorm(&dp, &h);
            assert!(s.curvatures.iter().all(|k| k.abs() < 1e-12));
            assert!((s.breitung.unwrap() / want - 1.0).abs() < 1e-9);
            let is = importance_sampling(&mut ls, &dp.u, 4000, 7).unwrap();
            assert!((is.probability - want).abs() < 4.0 * is.standard_error, "{is:?} vs {want:e}");
            // The relative variance of IS about u* grows like β (about
            // 5 % at β = 9 with 4 000 samples for a half-space).
            assert!(is.standard_error < 0.08 * want, "{is:?}");
        }
    }

    #[test]
    fn sorm_on_a_paraboloid_against_quadrature() {
        let mut last_error = f64::INFINITY;
        for beta in [2.0, 4.0, 6.0] {
            for kappa in [0.3, -0.1] {
                let mut ls = Paraboloid { beta, kappa: vec![kappa] };
                let dp = design_point(&mut ls).unwrap();
                assert!((dp.beta - beta).abs() < 1e-9, "β {}", dp.beta);
                let s = sorm(&dp, &ls.hessian(&dp.u).unwrap());
                assert!((s.curvatures[0] - kappa).abs() < 1e-9, "κ {:?}", s.curvatures);
                let exact = parabola_exact(beta, kappa);
                let hr = s.hohenbichler.unwrap() / exact - 1.0;
                let br = s.breitung.unwrap() / exact - 1.0;
                // Asymptotic formulas: measured errors 0.4–2.2 % (HR) and
                // 0.2–4.5 % (Breitung) over these cases, FORM 12–69 %.
                assert!(hr.abs() < 0.03, "β {beta}, κ {kappa}: HR {hr:e}");
                assert!(br.abs() < 0.05, "β {beta}, κ {kappa}: Breitung {br:e}");
                // FORM is wrong by the curvature's factor, SORM is not.
                let form = dp.form() / exact - 1.0;
                assert!(form.abs() > 3.0 * hr.abs(), "β {beta}, κ {kappa}: FORM {form:e}, HR {hr:e}");
                let is = importance_sampling(&mut ls, &dp.u, 20_000, 11).unwrap();
                assert!((is.probability - exact).abs() < 4.0 * is.standard_error, "{is:?} vs {exact:e}");
                if kappa > 0.0 {
                    // Breitung's formula is asymptotic: better as β grows.
                    assert!(br.abs() < last_error);
                    last_error = br.abs();
                }
            }
        }
    }

    #[test]
    fn a_paraboloid_in_several_dimensions_has_all_its_curvatures() {
        let mut ls = Paraboloid { beta: 3.5, kappa: vec![0.2, -0.05, 0.1] };
        let dp = design_point(&mut ls).unwrap();
        let s = sorm(&dp, &ls.hessian(&dp.u).unwrap());
        let want = [0.2, 0.1, -0.05];
        for (k, w) in s.curvatures.iter().zip(want) {
            assert!((k - w).abs() < 1e-9, "{:?}", s.curvatures);
        }
        let b = s.breitung.unwrap();
        let expect = dp.form() / ((1.0 + 3.5 * 0.2) * (1.0 + 3.5 * 0.1) * (1.0 - 3.5 * 0.05_f64)).sqrt();
        assert!((b / expect - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_flat_limit_state_is_an_error() {
        struct Flat;
        impl LimitState for Flat {
            fn dim(&self) -> usize {
                2
            }
            fn gradient(&mut self, _u: &[f64]) -> Result<(f64, Vec<f64>)> {
                Ok((1.0, vec![0.0, 0.0]))
            }
            fn hessian(&mut self, _u: &[f64]) -> Result<Vec<f64>> {
                Ok(vec![0.0; 4])
            }
            fn value(&mut self, _u: &[f64]) -> Result<f64> {
                Ok(1.0)
            }
        }
        assert!(matches!(design_point(&mut Flat), Err(DesignPointFailure::FlatLimitState { .. })));
    }

    #[test]
    fn a_defective_nominal_has_a_negative_beta() {
        let mut ls = Linear { beta: -1.5, a: vec![1.0, 1.0] };
        let dp = design_point(&mut ls).unwrap();
        assert!((dp.beta + 1.5).abs() < 1e-10);
        assert!((dp.form() - normal_upper(-1.5)).abs() < 1e-12);
        assert_eq!(sorm(&dp, &[0.0; 4]).breitung, None);
    }

    #[test]
    fn a_far_defect_is_a_tiny_probability_and_one_past_reach_an_error() {
        let mut ls = Linear { beta: 30.0, a: vec![1.0, 2.0] };
        let dp = design_point(&mut ls).unwrap();
        assert!(dp.form() > 0.0 && dp.form() < 1e-190, "{:e}", dp.form());
        let mut ls = Linear { beta: 40.0, a: vec![1.0, 2.0] };
        assert!(matches!(design_point(&mut ls), Err(DesignPointFailure::BeyondReach { origin_defective: false, .. })));
        let mut ls = Linear { beta: -40.0, a: vec![1.0, 2.0] };
        assert!(matches!(design_point(&mut ls), Err(DesignPointFailure::BeyondReach { origin_defective: true, .. })));
        assert!(importance_sampling(&mut ls, &[0.0, 0.0], MAX_IMPORTANCE_SAMPLES + 1, 1).is_err());
    }
}
