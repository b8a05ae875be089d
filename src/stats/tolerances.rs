//! Tolerance specifications: each parameter's distribution, their
//! correlations, and the standardized draws that map them to parameters.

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
        // From the tail, 0.5 (1 − R), which keeps every digit near R = 1.
        -probit(0.5 * (1.0 - reliability))
    }
}

/// The two-sided coverage of a standard normal variable X at `k` ≥ 0:
/// (P(|X| ≤ k), P(|X| > k)) = (erf(k/√2), erfc(k/√2)), the second to a
/// relative error of about 10⁻¹⁴ + k²ε far into the tail (the conditioning
/// of erfc: a defect rate of 10⁻³⁰⁰ is not rounded to 0 by 1 − P). NaN for a NaN `k`; a negative `k` counts as |k|.
pub fn normal_coverage(k: f64) -> (f64, f64) {
    let x = k.abs() / std::f64::consts::SQRT_2;
    if x.is_nan() {
        return (f64::NAN, f64::NAN);
    }
    if x.is_infinite() {
        return (1.0, 0.0);
    }
    let c = erfc(x);
    (if x < 1.0 { erf_series(x) } else { 1.0 - c }, c)
}

/// erf(x) for 0 ≤ x < 1 by the series 2/√π e^(−x²) Σ 2ⁿ x^(2n+1) / (2n+1)!!
/// (all terms positive: no cancellation).
fn erf_series(x: f64) -> f64 {
    let (mut term, mut sum, mut n) = (x, x, 0.0);
    while term > 1e-17 * sum {
        n += 1.0;
        term *= 2.0 * x * x / (2.0 * n + 1.0);
        sum += term;
    }
    std::f64::consts::FRAC_2_SQRT_PI * (-x * x).exp() * sum
}

/// erfc(x) for x ≥ 0: 1 − erf below 1 (where erfc > 0.15), above it the
/// continued fraction
/// e^(−x²)/√π · 1/(x + (1/2)/(x + 1/(x + (3/2)/(x + …)))) by Lentz's method.
fn erfc(x: f64) -> f64 {
    if x < 1.0 {
        return 1.0 - erf_series(x);
    }
    let tiny = 1e-300;
    let (mut f, mut c, mut d) = (x, x, 0.0);
    // At x = 1 the fraction needs about 150 terms for 10⁻¹⁶, far fewer
    // further out.
    for n in 1..2000 {
        let a = 0.5 * n as f64;
        d = x + a * d;
        d = if d.abs() < tiny { 1.0 / tiny } else { 1.0 / d };
        c = x + a / c;
        if c.abs() < tiny {
            c = tiny;
        }
        let delta = c * d;
        f *= delta;
        if (delta - 1.0).abs() < 1e-16 {
            break;
        }
    }
    (-x * x).exp() / (f * std::f64::consts::PI.sqrt())
}

/// Inverse of the standard normal CDF, Φ⁻¹(p): Wichura's algorithm AS 241
/// (PPND16, Applied Statistics 37, 1988), rational approximations with a
/// relative error of about 10⁻¹⁶ over (0, 1) (tested against 35-digit
/// values from 10⁻³⁰⁰ to 1 − 10⁻¹⁵). −∞ at 0, +∞ at 1, NaN outside.
// The coefficients as Wichura published them (20 digits; f64 rounds them).
#[allow(clippy::excessive_precision)]
pub fn probit(p: f64) -> f64 {
    const A: [f64; 8] = [
        3.387_132_872_796_366_608_0,
        1.331_416_678_917_843_774_5e2,
        1.971_590_950_306_551_442_7e3,
        1.373_169_376_550_946_112_5e4,
        4.592_195_393_154_987_145_7e4,
        6.726_577_092_700_870_085_3e4,
        3.343_057_558_358_812_810_5e4,
        2.509_080_928_730_122_672_7e3,
    ];
    const B: [f64; 8] = [
        1.0,
        4.231_333_070_160_091_125_2e1,
        6.871_870_074_920_579_083_0e2,
        5.394_196_021_424_751_107_7e3,
        2.121_379_430_158_659_586_7e4,
        3.930_789_580_009_271_061_0e4,
        2.872_908_573_572_194_267_4e4,
        5.226_495_278_852_854_561_0e3,
    ];
    const C: [f64; 8] = [
        1.423_437_110_749_683_577_34,
        4.630_337_846_156_545_295_90,
        5.769_497_221_460_691_405_50,
        3.647_848_324_763_204_605_04,
        1.270_458_252_452_368_382_58,
        2.417_807_251_774_506_117_70e-1,
        2.272_384_498_926_918_458_33e-2,
        7.745_450_142_783_414_076_40e-4,
    ];
    const D: [f64; 8] = [
        1.0,
        2.053_191_626_637_758_821_87,
        1.676_384_830_183_803_849_40,
        6.897_673_349_851_000_045_50e-1,
        1.481_039_764_274_800_745_90e-1,
        1.519_866_656_361_645_719_66e-2,
        5.475_938_084_995_344_946_00e-4,
        1.050_750_071_644_416_843_24e-9,
    ];
    const E: [f64; 8] = [
        6.657_904_643_501_103_777_20,
        5.463_784_911_164_114_369_90,
        1.784_826_539_917_291_335_80,
        2.965_605_718_285_048_912_30e-1,
        2.653_218_952_657_612_309_30e-2,
        1.242_660_947_388_078_438_60e-3,
        2.711_555_568_743_487_578_15e-5,
        2.010_334_399_292_288_132_65e-7,
    ];
    const F: [f64; 8] = [
        1.0,
        5.998_322_065_558_879_376_90e-1,
        1.369_298_809_227_358_053_10e-1,
        1.487_536_129_085_061_485_25e-2,
        7.868_691_311_456_132_591_00e-4,
        1.846_318_317_510_054_681_80e-5,
        1.421_511_758_316_445_888_70e-7,
        2.044_263_103_389_939_785_64e-15,
    ];
    fn poly(c: &[f64; 8], x: f64) -> f64 {
        c.iter().rev().fold(0.0, |s, &a| s * x + a)
    }
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p == 0.0 {
        return f64::NEG_INFINITY;
    }
    if p == 1.0 {
        return f64::INFINITY;
    }
    let q = p - 0.5;
    if q.abs() <= 0.425 {
        let r = 0.180625 - q * q;
        return q * poly(&A, r) / poly(&B, r);
    }
    // The smaller tail, exactly (1 − p is exact for p ≥ 0.5).
    let r = (-(if q < 0.0 { p } else { 1.0 - p }).ln()).sqrt();
    let v = if r <= 5.0 { poly(&C, r - 1.6) / poly(&D, r - 1.6) } else { poly(&E, r - 5.0) / poly(&F, r - 5.0) };
    if q < 0.0 {
        -v
    } else {
        v
    }
}

/// Tolerances on the parameters of a model, with optional correlations.
#[derive(Debug, Clone, PartialEq)]
pub struct Tolerances<const NP: usize> {
    /// The tolerance of each parameter, in the model's order (None: the
    /// parameter is held at its value).
    pub(crate) entries: [Option<Tolerance>; NP],
    /// Correlation matrix (identity when independent); on the heap, since
    /// NP² entries can be large.
    pub(crate) correlation: Box<[[f64; NP]; NP]>,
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

    /// The tolerance of parameter `k` (None if it has none).
    pub fn get(&self, k: usize) -> Option<Tolerance> {
        self.entries.get(k).copied().flatten()
    }

    /// The correlation coefficient of parameters `i` and `j` (1 on the
    /// diagonal, 0 for independent ones).
    pub fn correlation(&self, i: usize, j: usize) -> f64 {
        self.correlation[i][j]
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
        let uniform = |k: usize| self.entries[k].is_some_and(|t| t.distribution == ToleranceDistribution::Uniform);
        if rho != 0.0 && (uniform(i) || uniform(j)) {
            return Err(Error::InvalidInput(format!(
                "correlation {rho} between parameters {i} and {j}: one is uniform, expected correlations between normal tolerances only"
            )));
        }
        let old = self.correlation[i][j];
        self.correlation[i][j] = rho;
        self.correlation[j][i] = rho;
        // The correlations of the toleranced parameters must stay a
        // correlation matrix (positive definite).
        if self.is_correlated() && Standardized::new(self).is_err() {
            self.correlation[i][j] = old;
            self.correlation[j][i] = old;
            return Err(Error::InvalidInput(format!(
                "correlation {rho} between parameters {i} and {j}: with the others it is not positive definite, expected a valid correlation matrix"
            )));
        }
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
    #[allow(clippy::excessive_precision)]
    fn normal_coverage_matches_known_values_and_inverts_probit_into_the_far_tail() {
        for (k, outside) in [(1.0, 0.31731050786291415), (2.0, 0.04550026389635842), (3.0, 0.0026997960632601866)] {
            let (inside, out) = normal_coverage(k);
            assert!((out - outside).abs() <= 1e-14 * outside, "P(|X| > {k}) = {out}, expected {outside}");
            assert!((inside + out - 1.0).abs() <= 2e-16);
        }
        // Against AS 241 (tested above to a few ulps): the tail p at
        // k = −Φ⁻¹(p/2), from 0.5 to 10⁻³⁰⁰, on both sides of the switch
        // from the series to the continued fraction (k = √2).
        let mut p = 0.5;
        while p > 1e-300 {
            let k = -probit(0.5 * p);
            let (_, out) = normal_coverage(k);
            // k²·ε: the conditioning of erfc (k is itself rounded).
            let allowed = 1e-14 + k * k * 4.0 * f64::EPSILON;
            assert!((out - p).abs() <= allowed * p, "P(|X| > {k}) = {out}, expected {p}");
            p *= 0.37;
        }
        assert_eq!(normal_coverage(0.0), (0.0, 1.0));
        assert!(normal_coverage(f64::NAN).0.is_nan());
        assert_eq!(normal_coverage(1e3), (1.0, 0.0));
        assert_eq!(normal_coverage(f64::INFINITY), (1.0, 0.0));
        assert_eq!(normal_coverage(f64::NEG_INFINITY), (1.0, 0.0));
    }

    #[test]
    #[allow(clippy::excessive_precision)]
    fn probit_is_accurate_to_a_few_ulps_from_the_centre_to_the_far_tails() {
        // Φ⁻¹ of these f64 values, to 20 digits (mpmath, 40-digit
        // arithmetic, Newton on its ncdf).
        for (p, x) in [
            (0.5 + 1e-12, 2.5065728237018604669e-12),
            (0.975, 1.9599639845400538556),
            (0.9973, 2.7821504537846028608),
            (0.99865, 2.9999769927034016243),
            (1.0 - 1e-9, 5.9978070196016374264),
            (1.0 - 1e-15, 7.9414444874159788106),
            (1e-300, -37.047096299361199237),
            (0.001, -3.0902323061678135354),
        ] {
            let e = (probit(p) - x).abs() / x.abs();
            assert!(e <= 4.0 * f64::EPSILON, "probit({p:e}) = {:e}, expected {x:e}: relative error {e:e}", probit(p));
        }
        // Symmetric, and the limits.
        assert_eq!(probit(0.3), -probit(0.7));
        assert_eq!((probit(0.0), probit(1.0)), (f64::NEG_INFINITY, f64::INFINITY));
        assert!(probit(-0.1).is_nan() && probit(1.1).is_nan() && probit(f64::NAN).is_nan());
        // Two-sided: ±1.959963984540054 σ hold 95 %.
        assert!((sigmas_for(0.95) - 1.9599639845400538556).abs() <= 4.0 * f64::EPSILON * 2.0);
    }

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

/// The parameters at standard-normal coordinates u ([`Standardized::from_normal`]):
/// b(u) and its first and (diagonal) second derivatives.
pub struct NormalMap<const NP: usize> {
    /// b(u).
    pub b: [f64; NP],
    /// ∂b_k/∂u_c with k = `active[a]`, row-major over (a, c).
    pub db_du: Vec<f64>,
    /// ∂²b_k/∂u_a² with k = `active[a]` (the maps are one-dimensional per input
    /// after the correlation's linear mixing).
    pub d2b_du2: Vec<f64>,
}

impl Standardized {
    /// Whether the tolerances have a standard-normal form for FORM/SORM:
    /// normal inputs correlated or not, uniform ones independent of all
    /// others (the Monte Carlo mixes correlated uniform draws linearly,
    /// which has no such form); an error naming the case otherwise.
    pub fn check_normal_space(&self) -> Result<()> {
        let d = self.active.len();
        if let Some(l) = &self.chol {
            for a in (0..d).filter(|&a| self.uniform[a]) {
                if (0..d).any(|c| c != a && (l[a * d + c] != 0.0 || l[c * d + a] != 0.0)) {
                    return Err(Error::InvalidInput(
                        "a uniform tolerance correlated with another has no standard-normal form here (FORM/SORM take correlated normal tolerances and independent uniform ones)".into(),
                    ));
                }
            }
        }
        Ok(())
    }

    /// b(u) for standard-normal u (one entry per toleranced parameter,
    /// independent): a normal input is b̄ + σ (L u)_a with L the Cholesky
    /// factor of the correlation, a uniform one b̄ + T (2Φ(u_a) − 1) (the
    /// same distributions as [`Standardized::params`] draws). Assumes
    /// [`Standardized::check_normal_space`].
    pub fn from_normal<const NP: usize>(&self, b: &[f64; NP], u: &[f64]) -> NormalMap<NP> {
        let d = self.active.len();
        let mut out = NormalMap { b: *b, db_du: vec![0.0; d * d], d2b_du2: vec![0.0; d] };
        for (a, &k) in self.active.iter().enumerate() {
            if self.uniform[a] {
                let t = self.scale[a];
                let phi = crate::stats::reliability::normal_pdf(u[a]);
                out.b[k] += t * (1.0 - 2.0 * crate::stats::reliability::normal_upper(u[a]));
                out.db_du[a * d + a] = 2.0 * t * phi;
                out.d2b_du2[a] = -2.0 * t * u[a] * phi;
                continue;
            }
            let s = self.scale[a];
            match &self.chol {
                Some(l) => {
                    for c in 0..=a {
                        out.b[k] += s * l[a * d + c] * u[c];
                        out.db_du[a * d + c] = s * l[a * d + c];
                    }
                }
                None => {
                    out.b[k] += s * u[a];
                    out.db_du[a * d + a] = s;
                }
            }
        }
        out
    }
}
