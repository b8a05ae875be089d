//! Global sensitivity: first-order and total Sobol indices of a response
//! under independent tolerances, sampled (Saltelli's first-order and
//! Jansen's total-effect estimators over a scrambled Sobol design, with
//! bootstrap intervals) and in closed form for the quadratic model
//! g·x + ½ xᵀHx of the exact first and second derivatives.
//!
//! Where the tolerances are small and the response nearly linear, the
//! indices equal the first-order variance shares; they part where the
//! second order carries the variance (near a critical or zero-sensitivity
//! speed, or with large tolerances), and there the shares mislead.

use crate::error::{Error, Result};

/// Most base samples N of a sampled estimate (N(d + 2) evaluations).
pub const MAX_SOBOL_SAMPLES: usize = 1 << 20;

/// Bootstrap resamples of the intervals.
const BOOTSTRAP: usize = 200;

/// The first-order and total Sobol index of one input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SobolIndex {
    /// S_i = Var(E[Y | x_i]) / Var(Y).
    pub first: f64,
    /// S_Ti = E[Var(Y | x_~i)] / Var(Y).
    pub total: f64,
    /// 95 % bootstrap interval of `first` (sampled estimates only).
    pub first_interval: Option<(f64, f64)>,
    /// 95 % bootstrap interval of `total` (sampled estimates only).
    pub total_interval: Option<(f64, f64)>,
}

/// Sobol indices of one response, one per input.
#[derive(Debug, Clone, PartialEq)]
pub struct SobolIndices {
    /// Var(Y) the indices are shares of.
    pub variance: f64,
    /// One per input, in order.
    pub indices: Vec<SobolIndex>,
    /// Base samples N (0 for a closed form).
    pub samples: usize,
    /// Rows of the design dropped because an evaluation failed.
    pub failed: usize,
}

/// Saltelli/Jansen estimates over a scrambled Sobol design of 2d
/// dimensions (matrices A and B its halves, A_B^i = A with column i from B):
/// S_i = mean((f(B) − f̄)(f(A_B^i) − f(A)))/V, S_Ti = mean((f(A) −
/// f(A_B^i))²)/(2V), f̄ and V the mean and variance of f(A) and f(B)
/// together (f(B) centred: the same expectation as Saltelli's form, without
/// its noise for a response whose mean is large against its spread). `input(i, u)` maps a unit
/// coordinate to input i; `f` evaluates the response at the inputs (None
/// for a failed evaluation, which drops its row). Bootstrap intervals from
/// 200 resamples of the rows.
pub fn sobol_indices(
    d: usize,
    n: usize,
    seed: u64,
    input: &dyn Fn(usize, f64) -> f64,
    f: &mut dyn FnMut(&[f64]) -> Option<f64>,
) -> Result<SobolIndices> {
    use rand::{Rng, SeedableRng};
    if d == 0 || 2 * d > crate::stats::sobol::MAX_DIMENSION {
        return Err(Error::InvalidInput(format!(
            "{d} inputs: expected 1 to {} for Sobol indices",
            crate::stats::sobol::MAX_DIMENSION / 2
        )));
    }
    if !(16..=MAX_SOBOL_SAMPLES).contains(&n) {
        return Err(Error::InvalidInput(format!("{n} samples: expected 16 to {MAX_SOBOL_SAMPLES}")));
    }
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let (rows, failed) = design_rows(d, n, &mut rng, input, f);
    if rows.len() < 16 {
        return Err(Error::InvalidInput(format!(
            "only {} of {n} rows of the Sobol design could be evaluated",
            rows.len()
        )));
    }
    let m = rows.len();
    let (variance, point) = estimate(&rows, d, &|j| j);
    if !(variance > 0.0) {
        return Err(Error::InvalidInput("the response does not vary over the design: no Sobol indices".into()));
    }
    let mut boot: Vec<Vec<(f64, f64)>> = Vec::with_capacity(BOOTSTRAP);
    for _ in 0..BOOTSTRAP {
        let pick: Vec<usize> = (0..m).map(|_| rng.gen_range(0..m)).collect();
        boot.push(estimate(&rows, d, &|j| pick[j]).1);
    }
    let indices = (0..d)
        .map(|i| SobolIndex {
            first: point[i].0,
            total: point[i].1,
            first_interval: percentile_interval(boot.iter().map(|b| b[i].0).collect()),
            total_interval: percentile_interval(boot.iter().map(|b| b[i].1).collect()),
        })
        .collect();
    Ok(SobolIndices { variance, indices, samples: n, failed })
}

/// The design's rows [f(A), f(B), f(A_B^1), …, f(A_B^d)] over `n` scrambled
/// Sobol points of 2d dimensions, and the number of rows dropped because an
/// evaluation failed.
fn design_rows(
    d: usize,
    n: usize,
    rng: &mut rand::rngs::StdRng,
    input: &dyn Fn(usize, f64) -> f64,
    f: &mut dyn FnMut(&[f64]) -> Option<f64>,
) -> (Vec<Vec<f64>>, usize) {
    let u = crate::stats::sobol::scrambled_points(n, 2 * d, rng);
    let mut rows: Vec<Vec<f64>> = Vec::with_capacity(n);
    let mut x = vec![0.0; d];
    for j in 0..n {
        let a: Vec<f64> = (0..d).map(|i| input(i, u[j * 2 * d + i])).collect();
        let b: Vec<f64> = (0..d).map(|i| input(i, u[j * 2 * d + d + i])).collect();
        let mut row = Vec::with_capacity(d + 2);
        for k in 0..d + 2 {
            for i in 0..d {
                x[i] = if k == 1 || k == i + 2 { b[i] } else { a[i] };
            }
            match f(&x) {
                Some(y) if y.is_finite() => row.push(y),
                _ => break,
            }
        }
        if row.len() == d + 2 {
            rows.push(row);
        }
    }
    let failed = n - rows.len();
    (rows, failed)
}

/// (V, [(S_i, S_Ti)]) over the rows `take(0..m)` (the identity, or a
/// bootstrap resample).
fn estimate(rows: &[Vec<f64>], d: usize, take: &dyn Fn(usize) -> usize) -> (f64, Vec<(f64, f64)>) {
    let m = rows.len();
    let (mut s1, mut s2) = (0.0, 0.0);
    for j in 0..m {
        let r = &rows[take(j)];
        s1 += r[0] + r[1];
        s2 += r[0] * r[0] + r[1] * r[1];
    }
    let mean = s1 / (2 * m) as f64;
    let var = (s2 / (2 * m) as f64 - mean * mean).max(0.0);
    let idx = (0..d)
        .map(|i| {
            let (mut first, mut total) = (0.0, 0.0);
            for j in 0..m {
                let r = &rows[take(j)];
                // f(B) centred: the same expectation, far less noise for a
                // response with a large mean.
                first += (r[1] - mean) * (r[2 + i] - r[0]);
                total += (r[0] - r[2 + i]).powi(2);
            }
            (first / m as f64 / var, total / (2 * m) as f64 / var)
        })
        .collect();
    (var, idx)
}

/// The 2.5 % and 97.5 % points of bootstrap values (the finite ones).
fn percentile_interval(values: Vec<f64>) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        return None;
    }
    let at = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    Some((at(0.025), at(0.975)))
}

/// The Sobol indices of the quadratic model y = g·x + ½ xᵀHx in
/// independent, symmetric inputs of standard deviations `sigma` and
/// kurtoses `kurtosis` (3 normal, 9/5 uniform): V_i = g_i²σ_i² +
/// ¼H_ii²(β_i − 1)σ_i⁴ alone, H_ij²σ_i²σ_j² for each pair, Var their sum;
/// S_i = V_i/Var and S_Ti = (V_i + Σ_j H_ij²σ_i²σ_j²)/Var. `h` row-major
/// d × d.
pub fn quadratic_sobol(g: &[f64], h: &[f64], sigma: &[f64], kurtosis: &[f64]) -> Result<SobolIndices> {
    let d = g.len();
    let alone: Vec<f64> = (0..d)
        .map(|i| {
            let s2 = sigma[i] * sigma[i];
            g[i] * g[i] * s2 + 0.25 * h[i * d + i].powi(2) * (kurtosis[i] - 1.0) * s2 * s2
        })
        .collect();
    let pair = |i: usize, j: usize| (h[i * d + j] * sigma[i] * sigma[j]).powi(2);
    let variance: f64 = alone.iter().sum::<f64>()
        + (0..d).flat_map(|i| (i + 1..d).map(move |j| (i, j))).map(|(i, j)| pair(i, j)).sum::<f64>();
    if !(variance > 0.0 && variance.is_finite()) {
        return Err(Error::InvalidInput(format!("the quadratic model's variance is {variance:e}: no Sobol indices")));
    }
    let indices = (0..d)
        .map(|i| SobolIndex {
            first: alone[i] / variance,
            total: (alone[i] + (0..d).filter(|&j| j != i).map(|j| pair(i, j)).sum::<f64>()) / variance,
            first_interval: None,
            total_interval: None,
        })
        .collect();
    Ok(SobolIndices { variance, indices, samples: 0, failed: 0 })
}

/// The global sensitivity of one response of a mechanism: the first-order
/// variance shares beside the Sobol indices of the quadratic model and the
/// sampled ones ([`crate::Study::sobol_indices`]).
#[derive(Debug, Clone, PartialEq)]
pub struct GlobalSensitivity {
    /// The response's name.
    pub response: String,
    /// The toleranced parameters, in order (one index each).
    pub parameters: Vec<&'static str>,
    /// Each parameter's share of the first-order variance.
    pub shares: Vec<f64>,
    /// The Sobol indices of the quadratic model (exact derivatives).
    pub quadratic: SobolIndices,
    /// The sampled indices (equilibria re-solved over the design).
    pub sampled: SobolIndices,
}

impl GlobalSensitivity {
    /// The parameters whose first-order share differs from the sampled
    /// first-order or total Sobol index by more than 0.05 and lies outside
    /// its bootstrap interval: where the linear shares mislead.
    pub fn disagreements(&self) -> Vec<&'static str> {
        let apart = |share: f64, value: f64, interval: Option<(f64, f64)>| {
            (share - value).abs() > 0.05 && interval.is_none_or(|(lo, hi)| share < lo || share > hi)
        };
        self.parameters
            .iter()
            .zip(&self.shares)
            .zip(&self.sampled.indices)
            .filter(|((_, &share), s)| {
                apart(share, s.first, s.first_interval) || apart(share, s.total, s.total_interval)
            })
            .map(|((&p, _), _)| p)
            .collect()
    }
}

/// [`GlobalSensitivity`] of response `r` of `nominal` under independent
/// tolerances `tol`: `n` base samples (n(d + 2) warm re-solves).
pub fn global_sensitivity<M: crate::model::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    nominal: &crate::solve::Equilibrium<NZ, NP>,
    tol: &crate::stats::tolerances::Tolerances<NP>,
    settings: &crate::solve::Settings,
    r: crate::model::Response,
    n: usize,
    seed: u64,
) -> Result<GlobalSensitivity> {
    let info = &nominal.info;
    tol.validate(&info.param_names())?;
    if tol.is_correlated() {
        return Err(Error::InvalidInput(
            "Sobol indices need independent tolerances (the indices of correlated inputs are not shares of the variance)"
                .into(),
        ));
    }
    let map = crate::stats::tolerances::Standardized::new(tol)?;
    let active = map.active.clone();
    if active.is_empty() {
        return Err(Error::InvalidInput("no toleranced parameter: nothing to apportion".into()));
    }
    let p = crate::stats::propagate::propagate(model, nominal, tol)?;
    let stats = p.stats(r)?;
    if stats.below_resolution() {
        return Err(Error::InvalidInput(format!(
            "σ of `{}` ({:e}) is below the resolution of its value ({:e}): round-off, not spread, has no Sobol indices",
            stats.name, stats.sigma_first_order, stats.resolution
        )));
    }
    let (g, h) = (p.first.gradient(r), p.second.hessian(r));
    let d = active.len();
    let gk: Vec<f64> = active.iter().map(|&k| g[k]).collect();
    let hk: Vec<f64> = active.iter().flat_map(|&a| active.iter().map(move |&b| h[a][b])).collect();
    let entry = |k: usize| tol.get(k).expect("active parameters are toleranced");
    let sigma: Vec<f64> = active.iter().map(|&k| entry(k).sigma()).collect();
    let kurt: Vec<f64> = active.iter().map(|&k| entry(k).kurtosis()).collect();
    let quadratic = quadratic_sobol(&gk, &hk, &sigma, &kurt)?;
    let names: Vec<&'static str> = active.iter().map(|&k| info.parameters[k].name).collect();
    let shares =
        names.iter().map(|n| stats.contributions.iter().find(|c| c.label == *n).map_or(0.0, |c| c.share)).collect();
    let warm = crate::solve::WarmStart::new(model, nominal, &p.first.dz_db, settings);
    let det0 = nominal.lu.determinant_sign();
    let mut out = vec![0.0; info.outputs.len()];
    let uniform = map.uniform.clone();
    let input = move |i: usize, u: f64| if uniform[i] { 2.0 * u - 1.0 } else { crate::stats::tolerances::probit(u) };
    let mut f = |xi: &[f64]| -> Option<f64> {
        let b = map.params(&nominal.b, xi);
        let w = warm.solve(&b).ok()?;
        if w.det_sign.is_some_and(|s| s != det0) {
            return None;
        }
        match r {
            crate::model::Response::Z(i) => Some(w.z[i]),
            crate::model::Response::Output(k) => {
                model.outputs(&w.z, &b, nominal.omega, &mut out);
                Some(out[k])
            }
        }
    };
    let sampled = sobol_indices(d, n, seed, &input, &mut f)?;
    Ok(GlobalSensitivity { response: info.response_name(r), parameters: names, shares, quadratic, sampled })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Ishigami function sin x₁ + a sin² x₂ + b x₃⁴ sin x₁ on
    /// [−π, π]³ (a = 7, b = 0.1): S = (0.3139, 0.4424, 0), S_T = (0.5576,
    /// 0.4424, 0.2437) (Ishigami and Homma 1990; Saltelli et al. 2008).
    #[test]
    fn ishigami_indices() {
        let pi = std::f64::consts::PI;
        let (a, b) = (7.0, 0.1);
        let v = a * a / 8.0 + b * pi.powi(4) / 5.0 + b * b * pi.powi(8) / 18.0 + 0.5;
        let v1 = 0.5 * (1.0 + b * pi.powi(4) / 5.0).powi(2);
        let v2 = a * a / 8.0;
        let v13 = b * b * pi.powi(8) * (1.0 / 18.0 - 1.0 / 50.0);
        let exact = [(v1 / v, (v1 + v13) / v), (v2 / v, v2 / v), (0.0, v13 / v)];
        let r = sobol_indices(3, 1 << 13, 5, &|_, u| pi * (2.0 * u - 1.0), &mut |x| {
            Some(x[0].sin() + a * x[1].sin().powi(2) + b * x[2].powi(4) * x[0].sin())
        })
        .unwrap();
        for (i, (s, st)) in exact.iter().enumerate() {
            let e = r.indices[i];
            assert!((e.first - s).abs() < 0.02, "S{} {} vs {s}", i + 1, e.first);
            assert!((e.total - st).abs() < 0.02, "ST{} {} vs {st}", i + 1, e.total);
            let (lo, hi) = e.total_interval.unwrap();
            assert!(lo <= e.total && e.total <= hi && hi - lo < 0.1);
        }
        assert!((r.variance / v - 1.0).abs() < 0.02);
    }

    /// A quadratic in normal inputs: the sampled estimator against the closed
    /// form.
    #[test]
    fn a_quadratic_against_its_closed_form() {
        let g = [1.0, 0.5, 0.0];
        let h = [0.0, 0.8, 0.0, 0.8, 0.0, 0.6, 0.0, 0.6, 1.2];
        let sigma = [1.0, 1.0, 1.0];
        let exact = quadratic_sobol(&g, &h, &sigma, &[3.0; 3]).unwrap();
        let probit = crate::stats::tolerances::probit;
        let r = sobol_indices(3, 1 << 13, 3, &|_, u| probit(u), &mut |x| {
            let mut y = g.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
            for i in 0..3 {
                for j in 0..3 {
                    y += 0.5 * h[i * 3 + j] * x[i] * x[j];
                }
            }
            Some(y)
        })
        .unwrap();
        for i in 0..3 {
            let (e, s) = (exact.indices[i], r.indices[i]);
            assert!((e.first - s.first).abs() < 0.02, "S{i}: {} vs {}", s.first, e.first);
            assert!((e.total - s.total).abs() < 0.02, "ST{i}: {} vs {}", s.total, e.total);
        }
        // x₃ acts only through its square and its pair with x₂.
        assert!(exact.indices[2].first > 0.0 && exact.indices[2].total > exact.indices[2].first);
        assert!((exact.variance - (1.25 + 0.5 * 1.44 + 0.64 + 0.36)).abs() < 1e-12);
    }

    #[test]
    fn bad_requests_are_errors() {
        let id = |_: usize, u: f64| u;
        assert!(sobol_indices(0, 64, 1, &id, &mut |_| Some(1.0)).is_err());
        assert!(sobol_indices(2, 8, 1, &id, &mut |_| Some(1.0)).is_err());
        assert!(sobol_indices(2, 64, 1, &id, &mut |_| Some(1.0)).is_err(), "constant response");
        assert!(sobol_indices(2, 64, 1, &id, &mut |_| None).is_err());
        assert!(quadratic_sobol(&[0.0], &[0.0], &[1.0], &[3.0]).is_err());
    }
}
