//! Analytic propagation of tolerances through an equilibrium.
//!
//! For a response Y (one entry of z = [q; λ]), with g = ∂Y/∂b and
//! H = ∂²Y/∂b² at the nominal parameters b̄ (exact, from
//! [`crate::sensitivity`]) and C = Cov(b), the Taylor expansion
//! Y(b) ≈ Y(b̄) + gᵀΔb + ½ ΔbᵀHΔb gives:
//!
//! ```text
//! first-order mean   Y(b̄)
//! second-order mean  Y(b̄) + ½ tr(H C)
//! first-order var    gᵀ C g
//! second-order var   gᵀ C g + ½ tr(H C H C) + gᵀ C w + ¼ Σ_i κ_i H_ii² σ_i⁴ + ⅓ Σ_i κ_i g_i T_iii σ_i⁴
//! ```
//!
//! with T = ∂³Y/∂b³, w_i = Σ_jk T_ijk C_jk (= ∂ tr(H C)/∂b_i) and κ_i = β_i − 3
//! the excess kurtosis of input i (normal 0, uniform −6/5). This is the
//! variance of Y to the fourth order in the tolerances, consistently: the
//! variance of the Taylor expansion Y(b̄) + gᵀδ + ½ δᵀHδ + ⅙ T[δ, δ, δ]
//! with every term of order σ⁴ kept — ¼ Var(δᵀHδ) and the covariance of
//! gᵀδ with the cubic term, 2 Cov(gᵀδ, ⅙ T\[δ³\]) = gᵀ C w, whose Isserlis
//! expansion E[δ_l δ_i δ_j δ_k] = C_li C_jk + C_lj C_ik + C_lk C_ij has the
//! same order as the others (leaving it out, as the quadratic model alone
//! does, is an error of the same size as the correction). For independent
//! normal inputs gᵀ C w = Σ_ij g_i T_ijj σ_i² σ_j². Correlations are between
//! normal inputs; a non-normal input is independent of the rest and adds
//! its fourth cumulant κ σ⁴ to the diagonal terms. Symmetric inputs have no
//! third moments, so the odd cross terms vanish. T comes exactly from
//! Taylor arithmetic through the generic residual
//! ([`crate::sensitivity::third_along`]), w by polarisation over the
//! Cholesky columns l_m of C: w·u = Σ_m T[u, l_m, l_m], T[u, l, l] =
//! (D³\[u + l\] + D³\[u − l\] − 2 D³\[u\]) / 6 along scaled directions u = σ_i e_i.
//!
//! Contributions are the terms of gᵀCg divided by it (they sum to one); with
//! correlated inputs the covariance terms 2 g_i g_j C_ij are entries of their
//! own, signed. Worst case Σ |g_i| T_i and RSS √Σ (g_i T_i)² beside them.

use super::tolerances::Tolerances;
use crate::error::{Error, NonFiniteAt, Result};
use crate::model::ScalarResidual;
use crate::sensitivity::{second_order, sensitivities, third_along_all, SecondOrder, Sensitivities};
use crate::solve::Equilibrium;

/// One term of the first-order variance.
#[derive(Debug, Clone, PartialEq)]
pub struct Contribution {
    /// A parameter name, or `cov(a, b)` for a correlation term.
    pub label: String,
    /// Share of the first-order variance (signed for covariance terms).
    pub share: f64,
}

/// Statistics of one response (an entry of z = [q; λ]).
#[derive(Debug, Clone, PartialEq)]
pub struct ResponseStats {
    /// The entry's name: a coordinate, or `lambda_c` for the multiplier of
    /// constraint `c`.
    pub name: String,
    /// Y(b̄), which is also the first-order mean.
    pub nominal: f64,
    /// Y(b̄) + ½ tr(H C); None where it overflows f64 (absurdly wide tolerances).
    pub mean_second_order: Option<f64>,
    /// First-order standard deviation √(gᵀ C g), in the unit of Y.
    pub sigma_first_order: f64,
    /// Second-order standard deviation: √ of the variance to fourth order
    /// in the tolerances, with the third-derivative term (the formula of the
    /// module docs), in the unit of Y; None where it overflows f64 (absurdly
    /// wide tolerances) or where the truncated expansion gives a negative
    /// variance (tolerances beyond its reach: only Monte Carlo describes
    /// the spread there).
    pub sigma_second_order: Option<f64>,
    /// The term of the second-order variance that the Hessian H alone gives,
    /// ¼ Var(δᵀHδ) = ½ tr(HCHC) + ¼ Σ κ_i H_ii² σ_i⁴ (Y's unit squared).
    pub variance_quadratic: f64,
    /// The term that the third derivatives T give, the covariance of the
    /// linear and cubic terms: gᵀ C w + ⅓ Σ κ_i g_i T_iii σ_i⁴ (Y's unit
    /// squared; signed). σ₂² = σ₁² + `variance_quadratic` + `variance_cubic`.
    pub variance_cubic: f64,
    /// The terms of the first-order variance gᵀ C g as shares of it, one
    /// per toleranced parameter and one per correlated pair.
    pub contributions: Vec<Contribution>,
    /// Worst-case deviation Σ_k |g_k| T_k (T_k the half-widths), in the
    /// unit of Y.
    pub worst_case: f64,
    /// Root sum of squares √Σ_k (g_k T_k)², in the unit of Y.
    pub rss: f64,
    /// ∂Y/∂b_k for every parameter.
    pub gradient: Vec<f64>,
    /// The smallest spread of Y that f64 can resolve at its value (64 ε |Y|):
    /// a σ below it is round-off, not spread.
    pub resolution: f64,
    /// How far the second-order terms are from negligible: the larger of
    /// |mean shift| / σ₁ and |σ₂/σ₁ − 1| (0 without spread). Above about
    /// 0.5 the tolerances reach where the linearisation fails (near a
    /// critical point, say), and only Monte Carlo describes the spread.
    pub nonlinearity: f64,
}

impl ResponseStats {
    /// Whether the first-order σ is below the resolution of Y itself.
    pub fn below_resolution(&self) -> bool {
        self.sigma_first_order < self.resolution
    }

    /// The fraction of parts outside ±`half_width` of the nominal value
    /// that the propagation predicts for a normal Y: to first order (mean
    /// at nominal, σ₁) and, where computed, to second order (mean shifted
    /// to the second-order mean, σ₂). The fraction outside, not the yield,
    /// so that a defect rate of 10⁻¹² keeps its digits. An error for a
    /// half-width that is not positive and finite.
    pub fn outside(&self, half_width: f64) -> Result<SpecOutside> {
        if !(half_width > 0.0 && half_width.is_finite()) {
            return Err(crate::error::Error::InvalidInput(format!(
                "a spec ±{half_width} of `{}`: expected a positive, finite half-width",
                self.name
            )));
        }
        if !self.sigma_first_order.is_finite() {
            return Err(crate::error::Error::InvalidInput(format!(
                "σ of `{}` is not finite here, expected a response with statistics",
                self.name
            )));
        }
        let first_order = normal_outside(half_width, 0.0, self.sigma_first_order);
        let second_order = match (self.mean_second_order, self.sigma_second_order) {
            (Some(m), Some(s)) if m.is_finite() && s.is_finite() => {
                Some(normal_outside(half_width, m - self.nominal, s))
            }
            _ => None,
        };
        Ok(SpecOutside { half_width, first_order, second_order })
    }

    /// The capability of this response against limits `lo` and/or `hi`
    /// (in its unit) for a normal Y: the fraction outside, the yield, ppm,
    /// Cp (two-sided specs) and Cpk, to first order (mean at nominal, σ₁)
    /// and, where computed, to second order (second-order mean and σ₂).
    /// An error for no limit, a non-finite limit, LO ≥ HI, or a σ that is
    /// zero or not finite (no capability to state).
    pub fn capability(&self, lo: Option<f64>, hi: Option<f64>) -> Result<SpecCapability> {
        let bad = |what: String| Err(crate::error::Error::InvalidInput(format!("spec of `{}`: {what}", self.name)));
        match (lo, hi) {
            (None, None) => return bad("no limit, expected LO and/or HI".into()),
            (Some(l), Some(h)) if !(l < h) => return bad(format!("[{l}, {h}], expected LO < HI")),
            _ => {}
        }
        if lo.into_iter().chain(hi).any(|v| !v.is_finite()) {
            return bad("a limit is not finite, expected finite limits".into());
        }
        if !(self.sigma_first_order > 0.0 && self.sigma_first_order.is_finite()) {
            return bad(format!(
                "σ is {:e} here, expected a response the tolerances move (finite, positive σ)",
                self.sigma_first_order
            ));
        }
        let first_order = Capability::normal(self.nominal, self.sigma_first_order, lo, hi);
        let second_order = match (self.mean_second_order, self.sigma_second_order) {
            (Some(m), Some(s)) if m.is_finite() && s > 0.0 && s.is_finite() => Some(Capability::normal(m, s, lo, hi)),
            _ => None,
        };
        Ok(SpecCapability { lower: lo, upper: hi, first_order, second_order })
    }
}

/// A response's capability against a spec ([`ResponseStats::capability`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecCapability {
    /// The lower limit, if any.
    pub lower: Option<f64>,
    /// The upper limit, if any.
    pub upper: Option<f64>,
    /// To first order.
    pub first_order: Capability,
    /// To second order, where the propagation computed it.
    pub second_order: Option<Capability>,
}

/// The capability of a normal response N(μ, σ²) against limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capability {
    /// μ.
    pub mean: f64,
    /// σ.
    pub sigma: f64,
    /// P(Y < LO) + P(Y > HI), each tail accurate far out (a rate of 1e-12
    /// keeps its digits).
    pub outside: f64,
    /// 1 − outside.
    pub yield_fraction: f64,
    /// outside · 10⁶.
    pub ppm: f64,
    /// (HI − LO)/(6σ), for a two-sided spec.
    pub cp: Option<f64>,
    /// min((HI − μ)/(3σ), (μ − LO)/(3σ)) over the limits given.
    pub cpk: f64,
}

impl Capability {
    fn normal(mean: f64, sigma: f64, lo: Option<f64>, hi: Option<f64>) -> Capability {
        let upper = crate::stats::reliability::normal_upper;
        let below = lo.map_or(0.0, |l| upper((mean - l) / sigma));
        let above = hi.map_or(0.0, |h| upper((h - mean) / sigma));
        let outside = (below + above).min(1.0);
        let cpk = lo
            .map_or(f64::INFINITY, |l| (mean - l) / (3.0 * sigma))
            .min(hi.map_or(f64::INFINITY, |h| (h - mean) / (3.0 * sigma)));
        Capability {
            mean,
            sigma,
            outside,
            yield_fraction: 1.0 - outside,
            ppm: outside * 1e6,
            cp: lo.zip(hi).map(|(l, h)| (h - l) / (6.0 * sigma)),
            cpk,
        }
    }
}

/// The two-sided Wilson score interval of a binomial fraction: `k` of `n`
/// trials, at `confidence` (0.95 for 95 %). Never outside [0, 1], and not
/// degenerate at k = 0 or k = n (0 of 10⁴ gives [0, 3.8·10⁻⁴] at 95 %).
pub fn wilson_interval(k: usize, n: usize, confidence: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let z = -super::tolerances::probit(0.5 * (1.0 - confidence));
    let (nf, p) = (n as f64, k as f64 / n as f64);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * nf)) / (1.0 + z2 / nf);
    let half = z / (1.0 + z2 / nf) * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// P(|μ + σ X| > T) for a standard normal X (0 or 1 for σ = 0).
fn normal_outside(t: f64, mu: f64, sigma: f64) -> f64 {
    if sigma <= 0.0 {
        return if mu.abs() > t { 1.0 } else { 0.0 };
    }
    let upper = crate::stats::reliability::normal_upper;
    (upper((t - mu) / sigma) + upper((t + mu) / sigma)).min(1.0)
}

/// The predicted fraction of parts outside a spec ±T ([`ResponseStats::outside`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecOutside {
    /// T, in the response's unit.
    pub half_width: f64,
    /// To first order (normal, mean at nominal, σ₁).
    pub first_order: f64,
    /// To second order (normal, second-order mean and σ₂), where computed.
    pub second_order: Option<f64>,
}

/// The analytic tolerance study of one equilibrium.
#[derive(Debug, Clone)]
pub struct Propagation<const NZ: usize, const NP: usize> {
    /// Spin rate Ω of the equilibrium, rad/s.
    pub omega: f64,
    /// The statistics of every entry of z, in z order.
    pub responses: Vec<ResponseStats>,
    /// The statistics of every output of the model, in order; an error for
    /// an output that is not finite or not differentiable at the
    /// equilibrium (a radius at zero, where its square root has no
    /// derivative) or whose statistics overflow.
    pub outputs: Vec<Result<ResponseStats>>,
    /// The first-order sensitivities ∂z/∂b and ∂z/∂Ω they were computed
    /// from.
    pub first: Sensitivities<NZ, NP>,
    /// The second-order sensitivities ∂²z/∂b² (toleranced parameters only).
    pub second: SecondOrder<NZ, NP>,
}

impl<const NZ: usize, const NP: usize> Propagation<NZ, NP> {
    /// The statistics of one coordinate, multiplier or output by name
    /// (`"d"`, `"lambda_c"`, `"r_ball"`); an output without statistics at
    /// this equilibrium (not differentiable there) is its error.
    pub fn response(&self, name: &str) -> Result<&ResponseStats> {
        self.stats(self.first.info.response(name)?)
    }

    /// The statistics of a response (an entry of z or an output).
    pub fn stats(&self, r: crate::model::Response) -> Result<&ResponseStats> {
        match r {
            crate::model::Response::Z(i) => Ok(&self.responses[i]),
            crate::model::Response::Output(k) => self.outputs[k].as_ref().map_err(Clone::clone),
        }
    }
}

/// First-order σ of every entry of z, allocation free: √(gᵀ C g), computed
/// as m √(ãᵀ R ã) with a_k = g_k σ_k, R the correlation and ã = a / max|a|,
/// so that it overflows only if the result does.
pub fn first_order_sigma<const NZ: usize, const NP: usize>(
    dz_db: &[[f64; NP]; NZ],
    cov: &[[f64; NP]; NP],
) -> [f64; NZ] {
    let sigma: [f64; NP] = std::array::from_fn(|k| cov[k][k].max(0.0).sqrt());
    // The toleranced parameters, and whether any two are correlated (if
    // not, the quadratic form is a sum of squares: no NP² loop).
    let mut act = [0usize; NP];
    let mut n = 0;
    for k in 0..NP {
        if sigma[k] > 0.0 {
            act[n] = k;
            n += 1;
        }
    }
    let act = &act[..n];
    let correlated = act.iter().any(|&k| act.iter().any(|&l| l != k && cov[k][l] != 0.0));
    std::array::from_fn(|r| {
        let g = &dz_db[r];
        let a: [f64; NP] = std::array::from_fn(|k| g[k] * sigma[k]);
        // A NaN sensitivity gives a NaN σ (f64::max would skip it).
        if act.iter().any(|&k| a[k].is_nan()) {
            return f64::NAN;
        }
        let m = act.iter().fold(0.0_f64, |m, &k| m.max(a[k].abs()));
        if m == 0.0 || !m.is_finite() {
            return m;
        }
        if !correlated {
            let v: f64 = act.iter().map(|&k| (a[k] / m) * (a[k] / m)).sum();
            return m * sqrt_clamped(v);
        }
        let mut v = 0.0;
        for k in 0..NP {
            if a[k] == 0.0 {
                continue;
            }
            let mut ra = 0.0;
            for l in 0..NP {
                if a[l] != 0.0 {
                    ra += cov[k][l] / (sigma[k] * sigma[l]) * (a[l] / m);
                }
            }
            v += (a[k] / m) * ra;
        }
        m * sqrt_clamped(v)
    })
}

/// √v for a variance that round-off may have made slightly negative; NaN
/// stays NaN (so that callers see it) instead of becoming 0.
fn sqrt_clamped(v: f64) -> f64 {
    if v.is_nan() {
        v
    } else {
        v.max(0.0).sqrt()
    }
}

/// The third derivatives the second-order variance needs, for every entry
/// of z, in units of the inputs' σ: `trace[x][r]` = Σ_m T_r[u_x, l_m, l_m]
/// (u_x = σ_x e_x, l_m the Cholesky columns of C) and `diagonal[x][r]` =
/// T_r[u_x, u_x, u_x], x over the active parameters.
struct ThirdOrder<const NZ: usize> {
    trace: Vec<[f64; NZ]>,
    diagonal: Vec<[f64; NZ]>,
    /// The same for the model's outputs: `trace_y[x][k]`, `diagonal_y[x][k]`.
    trace_y: Vec<Vec<f64>>,
    diagonal_y: Vec<Vec<f64>>,
}

fn third_order<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    first: &Sensitivities<NZ, NP>,
    second: &SecondOrder<NZ, NP>,
    tol: &Tolerances<NP>,
    active: &[usize],
) -> ThirdOrder<NZ> {
    let n = active.len();
    let sig: Vec<f64> = active.iter().map(|&i| tol.sigma(i)).collect();
    let rho: Vec<f64> = (0..n * n).map(|k| tol.correlation[active[k / n]][active[k % n]]).collect();
    // `validate` has checked that the correlation is positive definite.
    let l = crate::linalg::cholesky_dyn(&rho, n).unwrap_or_else(|_| {
        let mut id = vec![0.0; n * n];
        (0..n).for_each(|i| id[i * n + i] = 1.0);
        id
    });
    let along = |f: &dyn Fn(usize) -> f64| -> [f64; NP] {
        let mut v = [0.0; NP];
        for (y, &k) in active.iter().enumerate() {
            v[k] = f(y);
        }
        v
    };
    let d3 = |v: &[f64; NP]| third_along_all(model, eq, first, second, v, true);
    let columns: Vec<[f64; NP]> = (0..n).map(|m| along(&|y| l[y * n + m] * sig[y])).collect();
    let ny = M::OUTPUTS.len();
    let mut out = ThirdOrder {
        trace: Vec::with_capacity(n),
        diagonal: Vec::with_capacity(n),
        trace_y: Vec::with_capacity(n),
        diagonal_y: Vec::with_capacity(n),
    };
    for x in 0..n {
        let u = along(&|y| if y == x { sig[x] } else { 0.0 });
        let (base, base_y) = d3(&u);
        let mut trace = [0.0; NZ];
        let mut trace_y = vec![0.0; ny];
        for lm in &columns {
            let (plus, plus_y) = d3(&std::array::from_fn(|k| u[k] + lm[k]));
            let (minus, minus_y) = d3(&std::array::from_fn(|k| u[k] - lm[k]));
            for r in 0..NZ {
                trace[r] += (plus[r] + minus[r] - 2.0 * base[r]) / 6.0;
            }
            for k in 0..ny {
                trace_y[k] += (plus_y[k] + minus_y[k] - 2.0 * base_y[k]) / 6.0;
            }
        }
        out.trace.push(trace);
        out.diagonal.push(base);
        out.trace_y.push(trace_y);
        out.diagonal_y.push(base_y);
    }
    out
}

/// Full analytic study: sensitivities (first, exact second and the third
/// order the variance needs), means, σ, contributions, worst case and RSS
/// for every coordinate and multiplier.
pub fn propagate<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
) -> Result<Propagation<NZ, NP>> {
    let names = M::INFO.param_names();
    tol.validate(&names)?;
    let first = sensitivities(model, eq);
    let active = tol.active();
    let second = second_order(model, eq, &first, &active);
    let third = third_order(model, eq, &first, &second, tol, &active);
    let mut responses = Vec::with_capacity(NZ + M::OUTPUTS.len());
    for (r, name) in M::INFO.z_names().into_iter().enumerate() {
        let t = Third {
            trace: third.trace.iter().map(|t| t[r]).collect(),
            diagonal: third.diagonal.iter().map(|t| t[r]).collect(),
        };
        let y = Derivatives {
            nominal: eq.z[r],
            size: eq.z[r].abs(),
            gradient: &first.dz_db[r],
            hessian: &second.d2z_db2[r],
        };
        responses.push(response(eq.omega, tol, &active, y, &t, NonFiniteAt::Entry(r), name, &names)?);
    }
    let mut outputs = Vec::with_capacity(M::OUTPUTS.len());
    // Each output's natural size, for the resolution of its value (an
    // output zero by cancellation still carries the round-off of its terms).
    let mut sizes = vec![0.0; M::OUTPUTS.len()];
    model.output_magnitudes(&eq.z, &eq.b, eq.omega, &mut sizes);
    for (k, o) in M::OUTPUTS.iter().enumerate() {
        let nominal = eq.outputs[k];
        let (g, h) = (&first.dy_db[k], &second.d2y_db2[k]);
        let at = NonFiniteAt::Output(o.name);
        // Only the toleranced parameters' derivatives enter.
        let finite = active.iter().all(|&i| g[i].is_finite() && active.iter().all(|&j| h[i][j].is_finite()));
        if !(nominal.is_finite() && finite) {
            outputs.push(Err(Error::NonFinite { what: "output or its derivatives", at, omega: eq.omega }));
            continue;
        }
        let t = Third {
            trace: third.trace_y.iter().map(|t| t[k]).collect(),
            diagonal: third.diagonal_y.iter().map(|t| t[k]).collect(),
        };
        let size = if sizes[k].is_finite() { sizes[k].max(nominal.abs()) } else { nominal.abs() };
        let y = Derivatives { nominal, size, gradient: g, hessian: h };
        outputs.push(response(eq.omega, tol, &active, y, &t, at, o.name.to_string(), &names));
    }
    Ok(Propagation { omega: eq.omega, responses, outputs, first, second })
}

/// A response's value and total derivatives at the equilibrium.
struct Derivatives<'a, const NP: usize> {
    nominal: f64,
    /// The natural size of the value (|value|, or an output's size of
    /// terms), for its resolution.
    size: f64,
    gradient: &'a [f64; NP],
    hessian: &'a [[f64; NP]; NP],
}

/// A response's third-derivative terms, by active parameter.
struct Third {
    trace: Vec<f64>,
    diagonal: Vec<f64>,
}

/// The statistics of one response.
#[allow(clippy::too_many_arguments)]
fn response<const NP: usize>(
    omega: f64,
    tol: &Tolerances<NP>,
    active: &[usize],
    y: Derivatives<NP>,
    third: &Third,
    at: NonFiniteAt,
    name: String,
    names: &[&str],
) -> Result<ResponseStats> {
    let (g, h, nominal, y_size) = (y.gradient, y.hessian, y.nominal, y.size);
    // Everything in units of the inputs' σ (a_i = g_i σ_i, B_ij = H_ij σ_i σ_j,
    // R the correlation, T̃ the third derivatives along σ-sized steps), each
    // sum scaled by its largest term, so that a statistic overflows only if
    // it is itself beyond f64.
    let sig: Vec<f64> = active.iter().map(|&i| tol.sigma(i)).collect();
    let rho = |x: usize, y: usize| tol.correlation[active[x]][active[y]];
    let kappa: Vec<f64> =
        active.iter().map(|&i| tol.get(i).expect("active parameters are toleranced").kurtosis() - 3.0).collect();
    let av: Vec<f64> = active.iter().zip(&sig).map(|(&i, s)| g[i] * s).collect();
    let n = active.len();
    let bm: Vec<Vec<f64>> =
        (0..n).map(|x| (0..n).map(|y| h[active[x]][active[y]] * sig[x] * sig[y]).collect()).collect();
    let (wv, dv) = (&third.trace, &third.diagonal);
    let largest = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0_f64, |m, x| m.max(x.abs()));
    let unit = |m: f64| if m > 0.0 && m.is_finite() { m } else { 1.0 };
    let ua = unit(largest(&mut av.iter().copied()));
    let ub = unit(largest(&mut bm.iter().flatten().copied()));
    let ut = unit(largest(&mut wv.iter().chain(dv.iter()).copied()));
    // var1 = ua² s1, ½ tr(HC) = ub t1.
    let s1: f64 = (0..n).map(|x| (0..n).map(|y| av[x] / ua * rho(x, y) * av[y] / ua).sum::<f64>()).sum();
    let t1: f64 = (0..n).map(|x| (0..n).map(|y| bm[x][y] / ub * rho(y, x)).sum::<f64>()).sum();
    let sigma1 = ua * sqrt_clamped(s1);
    // ¼ Var(δᵀHδ) = ub² eh: ½ tr(BRBR) + ¼ Σ κ B_xx².
    let mut eh = 0.0;
    for x in 0..n {
        for y in 0..n {
            let br_xy: f64 = (0..n).map(|k| bm[x][k] / ub * rho(k, y)).sum();
            let br_yx: f64 = (0..n).map(|k| bm[y][k] / ub * rho(k, x)).sum();
            eh += 0.5 * br_xy * br_yx;
        }
        eh += 0.25 * kappa[x] * (bm[x][x] / ub).powi(2);
    }
    // gᵀ C w + ⅓ Σ κ g T_xxx σ⁴ = ua ut c3.
    let c3: f64 = (0..n)
        .map(|x| av[x] / ua * ((0..n).map(|y| rho(x, y) * wv[y] / ut).sum::<f64>() + kappa[x] / 3.0 * dv[x] / ut))
        .sum();
    let sigma2 = root(&[(ua, s1), (ub, eh), ((ua * ut).sqrt(), c3)]);
    let mean2 = nominal + 0.5 * ub * t1;
    let mut contributions = Vec::new();
    if s1 > 0.0 {
        for x in 0..n {
            contributions.push(Contribution { label: names[active[x]].to_string(), share: (av[x] / ua).powi(2) / s1 });
            for y in x + 1..n {
                if rho(x, y) != 0.0 {
                    contributions.push(Contribution {
                        label: format!("cov({}, {})", names[active[x]], names[active[y]]),
                        share: 2.0 * (av[x] / ua) * (av[y] / ua) * rho(x, y) / s1,
                    });
                }
            }
        }
    }
    let half = |k: usize| tol.get(k).map_or(0.0, |t| t.half_width);
    let terms: Vec<f64> = active.iter().map(|&k| (g[k] * half(k)).abs()).collect();
    let worst_case: f64 = terms.iter().sum();
    let mt = terms.iter().fold(0.0_f64, |m, v| m.max(*v));
    let rss = if mt > 0.0 { mt * terms.iter().map(|v| (v / mt).powi(2)).sum::<f64>().sqrt() } else { 0.0 };
    if !(sigma1.is_finite() && worst_case.is_finite() && rss.is_finite()) {
        return Err(Error::NonFinite { what: "first-order statistics (tolerances too wide for f64)", at, omega });
    }
    Ok(ResponseStats {
        name,
        nominal,
        mean_second_order: mean2.is_finite().then_some(mean2),
        sigma_first_order: sigma1,
        sigma_second_order: sigma2,
        variance_quadratic: ub * ub * eh,
        variance_cubic: ua * ut * c3,
        resolution: 64.0 * f64::EPSILON * y_size,
        nonlinearity: if sigma1 > 0.0 {
            let shift = if mean2.is_finite() { (mean2 - nominal).abs() / sigma1 } else { f64::INFINITY };
            let spread = sigma2.map_or(f64::INFINITY, |s2| (s2 / sigma1 - 1.0).abs());
            shift.max(spread)
        } else {
            0.0
        },
        contributions,
        worst_case,
        rss,
        gradient: g.to_vec(),
    })
}

/// √(Σ s_k² c_k) without forming any s_k² (so that it overflows only if the
/// result does); None if it is not finite or the sum is negative beyond
/// round-off (a truncated expansion outside its reach).
fn root(terms: &[(f64, f64)]) -> Option<f64> {
    // A term that is zero sets no scale (its unit may be a placeholder 1
    // beside terms of 10⁻³⁰⁰).
    let big = terms.iter().filter(|(_, c)| *c != 0.0).fold(0.0_f64, |m, &(s, _)| m.max(s));
    if !(big > 0.0) {
        return Some(0.0);
    }
    let nonzero = || terms.iter().filter(|(_, c)| *c != 0.0);
    let v: f64 = nonzero().map(|&(s, c)| (s / big).powi(2) * c).sum();
    let size: f64 = nonzero().map(|&(s, c)| (s / big).powi(2) * c.abs()).sum();
    if v < -1e-12 * size {
        return None;
    }
    let r = big * sqrt_clamped(v);
    r.is_finite().then_some(r)
}

#[cfg(test)]
mod capability_tests {
    use super::*;

    fn stats(nominal: f64, sigma: f64) -> ResponseStats {
        ResponseStats {
            name: "y".into(),
            nominal,
            mean_second_order: None,
            sigma_first_order: sigma,
            sigma_second_order: None,
            variance_quadratic: 0.0,
            variance_cubic: 0.0,
            contributions: Vec::new(),
            worst_case: 3.0 * sigma,
            rss: 3.0 * sigma,
            gradient: Vec::new(),
            resolution: 0.0,
            nonlinearity: 0.0,
        }
    }

    /// Cpk of a normal output is min(HI − μ, μ − LO)/(3σ); the fraction
    /// outside is the two normal tails.
    #[test]
    fn capability_of_a_normal_response() {
        let c = stats(10.0, 0.5).capability(Some(9.0), Some(12.0)).unwrap().first_order;
        assert!((c.cpk - 1.0 / 1.5).abs() < 1e-15);
        assert!((c.cp.unwrap() - 1.0).abs() < 1e-15);
        // P(Z < −2) + P(Z > 4).
        let want = 0.022750131948179195 + 3.167124183311992e-5;
        assert!((c.outside / want - 1.0).abs() < 1e-13, "{:e}", c.outside);
        assert!((c.yield_fraction + c.outside - 1.0).abs() < 1e-16 && (c.ppm - 1e6 * c.outside).abs() < 1e-9);
        let one = stats(10.0, 0.5).capability(None, Some(13.0)).unwrap().first_order;
        assert!(one.cp.is_none() && (one.cpk - 2.0).abs() < 1e-15);
        // 6σ above: 9.87e-10 without cancellation.
        assert!((one.outside / 9.865876450376946e-10 - 1.0).abs() < 1e-12, "{:e}", one.outside);
        for (lo, hi) in [(None, None), (Some(2.0), Some(1.0)), (Some(f64::NAN), None)] {
            assert!(stats(10.0, 0.5).capability(lo, hi).is_err());
        }
        assert!(stats(10.0, 0.0).capability(Some(9.0), None).is_err());
    }

    #[test]
    fn wilson_interval_against_known_values() {
        // 0 of 10 000 at 95 %: [0, z²/(n + z²)].
        let (lo, hi) = wilson_interval(0, 10_000, 0.95);
        let z2 = 1.959963984540054f64.powi(2);
        assert!(lo == 0.0 && (hi - z2 / (10_000.0 + z2)).abs() < 1e-15);
        // 50 of 100 at 95 %: 0.5 ± 0.0960 (Wilson, 1927; Newcombe, 1998).
        let (lo, hi) = wilson_interval(50, 100, 0.95);
        assert!((lo - 0.4038315).abs() < 1e-6 && (hi - 0.5961685).abs() < 1e-6, "{lo} {hi}");
        assert_eq!(wilson_interval(0, 0, 0.95), (0.0, 1.0));
        let (lo, hi) = wilson_interval(7, 7, 0.95);
        assert!(hi == 1.0 && lo > 0.6);
    }
}
