//! Tolerances and their statistics: tolerance specifications, the
//! covariance of the parameters, first- and second-order propagation
//! ([`propagate`]) and Monte Carlo ([`monte_carlo`]).
//!
//! A tolerance ±T on a parameter b_k with nominal b̄_k is a distribution
//! around b̄_k: normal with ±T covering a stated fraction of the parts
//! (σ = T/3 at the conventional 99.73 %, so Var = T²/9), or uniform on
//! [b̄_k − T, b̄_k + T] (Var = T²/3). Correlated parameters have
//! Cov(b_k, b_l) = ρ_kl σ_k σ_l.

pub mod monte_carlo;
pub mod propagate;
pub mod sobol;
pub mod streaming;

use crate::error::{Error, Result};
use crate::model::{Model, ToleranceDistribution, ToleranceSpec};

/// The distribution of one toleranced parameter, with an absolute half-width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Absolute half-width T (parameter units).
    pub half_width: f64,
    /// Normal (with the fraction of parts within ±T) or uniform.
    pub distribution: ToleranceDistribution,
}

impl Tolerance {
    /// Normal with ±T at 99.73 % (T = 3σ).
    pub fn normal(half_width: f64) -> Tolerance {
        Tolerance { half_width, distribution: ToleranceDistribution::Normal { reliability: 0.9973 } }
    }

    /// Normal with ±T covering `reliability` of the parts (0.95 ⇒ T = 1.96σ).
    pub fn normal_at(half_width: f64, reliability: f64) -> Tolerance {
        Tolerance { half_width, distribution: ToleranceDistribution::Normal { reliability } }
    }

    /// Uniform on [b̄ − T, b̄ + T].
    pub fn uniform(half_width: f64) -> Tolerance {
        Tolerance { half_width, distribution: ToleranceDistribution::Uniform }
    }

    /// From a model file's specification at the given nominal value.
    pub fn from_spec(spec: &ToleranceSpec, nominal: f64) -> Tolerance {
        Tolerance { half_width: spec.half_width(nominal), distribution: spec.distribution }
    }

    /// Standard deviation: T/k for normal with k = Φ⁻¹((1 + reliability)/2)
    /// (exactly 3 for the conventional 99.73 %), T/√3 for uniform.
    pub fn sigma(&self) -> f64 {
        match self.distribution {
            ToleranceDistribution::Normal { reliability } => self.half_width / sigmas_for(reliability),
            ToleranceDistribution::Uniform => self.half_width / 3f64.sqrt(),
        }
    }

    /// Kurtosis β (normal 3, uniform 9/5); both are symmetric, skewness 0.
    pub fn kurtosis(&self) -> f64 {
        match self.distribution {
            ToleranceDistribution::Normal { .. } => 3.0,
            ToleranceDistribution::Uniform => 9.0 / 5.0,
        }
    }

    /// Whether the distribution is normal.
    pub fn is_normal(&self) -> bool {
        matches!(self.distribution, ToleranceDistribution::Normal { .. })
    }

    /// Checks the half-width (finite, ≥ 0) and the reliability (in
    /// [0.01, 1)); `name` is the parameter's, for the message.
    pub fn validate(&self, name: &str) -> Result<()> {
        if !(self.half_width >= 0.0 && self.half_width.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "tolerance of `{name}` is {} , expected a finite half-width ≥ 0",
                self.half_width
            )));
        }
        if let ToleranceDistribution::Normal { reliability } = self.distribution {
            if !(0.01..1.0).contains(&reliability) {
                return Err(Error::InvalidInput(format!(
                    "reliability {reliability} of `{name}` is outside [0.01, 1), expected a probability such as 0.9973"
                )));
            }
        }
        Ok(())
    }
}

/// Number of standard deviations in ±T at a two-sided `reliability`.
pub fn sigmas_for(reliability: f64) -> f64 {
    // The conventional statement "±T at 99.73 %" means T = 3σ exactly.
    if (reliability - 0.9973).abs() < 1e-12 {
        3.0
    } else {
        probit(0.5 + 0.5 * reliability)
    }
}

/// Inverse of the standard normal CDF (Acklam's rational approximation,
/// relative error below 1.2e-9 over (0, 1)).
pub fn probit(p: f64) -> f64 {
    const A: [f64; 6] = [
        -3.969683028665376e1,
        2.209460984245205e2,
        -2.759285104469687e2,
        1.38357751867269e2,
        -3.066479806614716e1,
        2.506628277459239,
    ];
    const B: [f64; 5] =
        [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1];
    const C: [f64; 6] = [
        -7.784894002430293e-3,
        -3.223964580411365e-1,
        -2.400758277161838,
        -2.549732539343734,
        4.374664141464968,
        2.938163982698783,
    ];
    const D: [f64; 4] = [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416];
    const LOW: f64 = 0.02425;
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    if p < LOW {
        let q = (-2.0 * p.ln()).sqrt();
        (((((C[0] * q + C[1]) * q + C[2]) * q + C[3]) * q + C[4]) * q + C[5])
            / ((((D[0] * q + D[1]) * q + D[2]) * q + D[3]) * q + 1.0)
    } else if p <= 1.0 - LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -probit(1.0 - p)
    }
}

/// Tolerances on the parameters of a model, with optional correlations.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances<const NP: usize> {
    /// The tolerance of each parameter, in the model's order (None: the
    /// parameter is held at its value).
    pub entries: [Option<Tolerance>; NP],
    /// Correlation matrix (identity when independent); on the heap, since
    /// NP² entries can be large.
    pub correlation: Box<[[f64; NP]; NP]>,
}

impl<const NP: usize> Tolerances<NP> {
    /// No parameter toleranced.
    pub fn none() -> Tolerances<NP> {
        let mut correlation = crate::linalg::zeroed_box::<[[f64; NP]; NP]>();
        for (i, row) in correlation.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        Tolerances { entries: [None; NP], correlation }
    }

    /// The default tolerances stated in the model file, at the nominal
    /// values: `Tolerances::from_model(&Governor)`.
    pub fn from_model<M: Model<NZ, NP>, const NZ: usize>(model: &M) -> Tolerances<NP> {
        Self::from_model_at(model, &M::NOMINAL)
    }

    /// The model file's default tolerances for parameters set to `params`:
    /// a percentage is of the value used, not of the file's nominal.
    pub fn from_model_at<M: Model<NZ, NP>, const NZ: usize>(_model: &M, params: &[f64; NP]) -> Tolerances<NP> {
        let mut t = Tolerances::none();
        for (k, p) in M::PARAMETERS.iter().enumerate() {
            t.entries[k] = p.tolerance.as_ref().map(|s| Tolerance::from_spec(s, params[k]));
        }
        t
    }

    /// Only parameter `k`, with tolerance `tol`.
    pub fn single(k: usize, tol: Tolerance) -> Tolerances<NP> {
        let mut t = Tolerances::none();
        t.entries[k] = Some(tol);
        t
    }

    /// Sets (or, with None, removes) the tolerance of parameter `k`.
    pub fn set(&mut self, k: usize, tol: Option<Tolerance>) -> &mut Self {
        self.entries[k] = tol;
        self
    }

    /// Sets the correlation coefficient of parameters `i` and `j`.
    pub fn correlate(&mut self, i: usize, j: usize, rho: f64) -> Result<&mut Self> {
        if i == j || i >= NP || j >= NP || !(rho.abs() < 1.0) {
            return Err(Error::InvalidInput(format!(
                "correlation {rho} between parameters {i} and {j}: expected two different parameters and −1 < ρ < 1"
            )));
        }
        self.correlation[i][j] = rho;
        self.correlation[j][i] = rho;
        Ok(self)
    }

    /// Indices of the toleranced parameters with a non-zero half-width.
    pub fn active(&self) -> Vec<usize> {
        (0..NP).filter(|&k| self.entries[k].is_some_and(|t| t.half_width > 0.0)).collect()
    }

    /// Standard deviation σ_k of parameter `k` (0 if it has no tolerance).
    pub fn sigma(&self, k: usize) -> f64 {
        self.entries[k].map_or(0.0, |t| t.sigma())
    }

    /// Whether two active parameters have a non-zero correlation.
    pub fn is_correlated(&self) -> bool {
        let act = self.active();
        act.iter().any(|&i| act.iter().any(|&j| i != j && self.correlation[i][j] != 0.0))
    }

    /// Cov(b_k, b_l) = ρ_kl σ_k σ_l (on the heap, like the correlation).
    pub fn covariance(&self) -> Box<[[f64; NP]; NP]> {
        let mut c = crate::linalg::zeroed_box::<[[f64; NP]; NP]>();
        let sigma: [f64; NP] = std::array::from_fn(|k| self.sigma(k));
        for k in 0..NP {
            for l in 0..NP {
                c[k][l] = self.correlation[k][l] * sigma[k] * sigma[l];
            }
        }
        c
    }

    /// Checks half-widths, reliabilities and that the correlation matrix of
    /// the active parameters is symmetric positive definite.
    pub fn validate(&self, names: &[&str]) -> Result<()> {
        for k in 0..NP {
            if let Some(t) = &self.entries[k] {
                t.validate(names.get(k).copied().unwrap_or("?"))?;
            }
        }
        let act = self.active();
        let n = act.len();
        let mut m = nalgebra::DMatrix::<f64>::zeros(n, n);
        for (a, &i) in act.iter().enumerate() {
            for (c, &j) in act.iter().enumerate() {
                if self.correlation[i][j] != self.correlation[j][i] {
                    return Err(Error::InvalidInput(format!("correlation matrix is not symmetric at ({i}, {j})")));
                }
                m[(a, c)] = self.correlation[i][j];
            }
        }
        if n > 0 && m.cholesky().is_none() {
            return Err(Error::InvalidInput(
                "correlation matrix of the toleranced parameters is not positive definite".into(),
            ));
        }
        // A correlation involving a uniform tolerance (the sampler draws
        // correlated normals only); uncorrelated uniform ones are fine.
        let correlated = |k: usize| act.iter().any(|&l| l != k && self.correlation[k][l] != 0.0);
        if act.iter().any(|&k| correlated(k) && !self.entries[k].is_some_and(|t| t.is_normal())) {
            return Err(Error::InvalidInput("correlations are supported between normal tolerances only".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn probit_inverts_known_quantiles() {
        for (p, x) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.99865, 2.999976992703),
            (0.001, -3.090232306167814),
            (0.8413447460685429, 1.0),
        ] {
            assert!((probit(p) - x).abs() < 3e-9 * (1.0 + x.abs()), "probit({p}) = {} vs {x}", probit(p));
        }
        assert_eq!(sigmas_for(0.9973), 3.0);
        assert!((sigmas_for(0.95) - 1.959963984540054).abs() < 1e-8);
    }

    #[test]
    fn tolerance_variances_follow_spec() {
        // SPEC §3: normal ±T at 99.73 % ⇒ Var = T²/9; uniform ⇒ Var = T²/3.
        assert!((Tolerance::normal(0.3).sigma().powi(2) - 0.09 / 9.0).abs() < 1e-17);
        assert!((Tolerance::uniform(0.3).sigma().powi(2) - 0.09 / 3.0).abs() < 1e-17);
    }
}

/// How tolerances turn standardized draws into parameter values: ξ_a ~
/// N(0, 1) for a normal tolerance and U(−1, 1) for a uniform one, mixed by
/// the Cholesky factor of the toleranced parameters' correlation matrix
/// (when any are correlated), scaled by σ (normal) or the half-width
/// (uniform) and added to the nominal values. The one definition the Monte
/// Carlo and the draws for derived quantities
/// ([`crate::design::draw_parameters`]) share.
#[derive(Debug, Clone)]
pub struct Standardized {
    /// The toleranced parameters, in index order: one draw each.
    pub active: Vec<usize>,
    /// Whether each draw is uniform (else normal).
    pub uniform: Vec<bool>,
    /// Row-major lower Cholesky factor of the correlation of `active`, if
    /// any two are correlated.
    chol: Option<Vec<f64>>,
    /// σ or half-width of each draw.
    scale: Vec<f64>,
}

impl Standardized {
    /// The map of `tol`; an error if its correlation matrix is not
    /// positive definite.
    pub fn new<const NP: usize>(tol: &Tolerances<NP>) -> Result<Standardized> {
        let active = tol.active();
        let d = active.len();
        let entry = |k: usize| tol.entries[k].expect("active parameters are toleranced");
        let uniform: Vec<bool> =
            active.iter().map(|&k| matches!(entry(k).distribution, ToleranceDistribution::Uniform)).collect();
        let scale = active
            .iter()
            .zip(&uniform)
            .map(|(&k, &u)| if u { entry(k).half_width } else { entry(k).sigma() })
            .collect();
        let chol = if tol.is_correlated() {
            let mut r = vec![0.0; d * d];
            for (a, &i) in active.iter().enumerate() {
                for (c, &j) in active.iter().enumerate() {
                    r[a * d + c] = tol.correlation[i][j];
                }
            }
            Some(
                crate::linalg::cholesky_dyn(&r, d)
                    .map_err(|_| Error::InvalidInput("correlation matrix is not positive definite".into()))?,
            )
        } else {
            None
        };
        Ok(Standardized { active, uniform, chol, scale })
    }

    /// Fills `xi` (one entry per toleranced parameter) with independent
    /// standardized draws.
    #[inline]
    pub fn draw(&self, rng: &mut impl rand::Rng, xi: &mut [f64]) {
        for (x, &u) in xi.iter_mut().zip(&self.uniform) {
            *x = if u { rng.gen_range(-1.0..1.0) } else { rng.sample(rand_distr::StandardNormal) };
        }
    }

    /// The parameters of standardized draws `xi` about `b`.
    #[inline]
    pub fn params<const NP: usize>(&self, b: &[f64; NP], xi: &[f64]) -> [f64; NP] {
        let d = self.active.len();
        let mut p = *b;
        for (a, &k) in self.active.iter().enumerate() {
            let x = match &self.chol {
                Some(l) => (0..=a).map(|c| l[a * d + c] * xi[c]).sum::<f64>(),
                None => xi[a],
            };
            p[k] += self.scale[a] * x;
        }
        p
    }
}
