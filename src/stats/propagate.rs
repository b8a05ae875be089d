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
//! second-order var   gᵀ C g + ½ tr(H C H C)                         (normal inputs, correlated allowed)
//!                    Σ_i [g_i² σ_i² + ¼ H_ii² σ_i⁴ (β_i − 1)] + Σ_{i<j} H_ij² σ_i² σ_j²
//!                                                                  (independent symmetric inputs, kurtosis β_i)
//! ```
//!
//! Contributions are the terms of gᵀCg divided by it (they sum to one); with
//! correlated inputs the covariance terms 2 g_i g_j C_ij are entries of their
//! own, signed. Worst case Σ |g_i| T_i and RSS √Σ (g_i T_i)² beside them.

use super::Tolerances;
use crate::error::{Error, Result};
use crate::model::Model;
use crate::sensitivity::{second_order, sensitivities, SecondOrder, Sensitivities};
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
    /// Second-order standard deviation (the formulas of the module docs),
    /// in the unit of Y; None where it overflows f64 (absurdly wide
    /// tolerances).
    pub sigma_second_order: Option<f64>,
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
}

/// The analytic tolerance study of one equilibrium.
#[derive(Debug, Clone)]
pub struct Propagation<const NZ: usize, const NP: usize> {
    /// Spin rate Ω of the equilibrium, rad/s.
    pub omega: f64,
    /// The statistics of every entry of z, in z order.
    pub responses: Vec<ResponseStats>,
    /// The first-order sensitivities ∂z/∂b and ∂z/∂Ω they were computed
    /// from.
    pub first: Sensitivities<NZ, NP>,
    /// The second-order sensitivities ∂²z/∂b² (toleranced parameters only).
    pub second: SecondOrder<NZ, NP>,
}

impl<const NZ: usize, const NP: usize> Propagation<NZ, NP> {
    /// The statistics of one coordinate or multiplier by name (`"d"`,
    /// `"lambda_c"`).
    pub fn response(&self, name: &str) -> Result<&ResponseStats> {
        let i = self.first.info.z_index(name)?;
        Ok(&self.responses[i])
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

/// Full analytic study: sensitivities (first and exact second order), means,
/// σ, contributions, worst case and RSS for every coordinate and multiplier.
pub fn propagate<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
) -> Result<Propagation<NZ, NP>> {
    let names = M::INFO.param_names();
    tol.validate(&names)?;
    let first = sensitivities(model, eq);
    let active = tol.active();
    let second = second_order(model, eq, &first, &active);
    let all_normal = active.iter().all(|&k| tol.entries[k].is_some_and(|t| t.is_normal()));
    let mut responses = Vec::with_capacity(NZ);
    for (r, name) in M::INFO.z_names().into_iter().enumerate() {
        let g = &first.dz_db[r];
        let h = &second.d2z_db2[r];
        // Everything in units of the inputs' σ (a_i = g_i σ_i, B_ij = H_ij σ_i σ_j,
        // R the correlation), each sum scaled by its largest term, so that
        // a statistic overflows only if it is itself beyond f64.
        let sig: Vec<f64> = active.iter().map(|&i| tol.sigma(i)).collect();
        let rho = |x: usize, y: usize| tol.correlation[active[x]][active[y]];
        let av: Vec<f64> = active.iter().zip(&sig).map(|(&i, s)| g[i] * s).collect();
        let n = active.len();
        let bm: Vec<Vec<f64>> =
            (0..n).map(|x| (0..n).map(|y| h[active[x]][active[y]] * sig[x] * sig[y]).collect()).collect();
        let ma = av.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let mb = bm.iter().flatten().fold(0.0_f64, |m, v| m.max(v.abs()));
        let unit = |m: f64| if m > 0.0 && m.is_finite() { m } else { 1.0 };
        let (ua, ub) = (unit(ma), unit(mb));
        // var1 = ua² s1, ½ tr(HC) = ub t1.
        let s1: f64 = (0..n).map(|x| (0..n).map(|y| av[x] / ua * rho(x, y) * av[y] / ua).sum::<f64>()).sum();
        let t1: f64 = (0..n).map(|x| (0..n).map(|y| bm[x][y] / ub * rho(y, x)).sum::<f64>()).sum();
        let sigma1 = ua * sqrt_clamped(s1);
        // √(var1 + extra), extra = ub² e, without forming either square.
        let root = |e: f64| {
            let big = ua.max(ub);
            let v = (ua / big).powi(2) * s1 + (ub / big).powi(2) * e;
            let r = big * sqrt_clamped(v);
            r.is_finite().then_some(r)
        };
        // Correlations are accepted between normal inputs only
        // (`Tolerances::validate`), so one of these two forms always applies.
        let sigma2 = if all_normal {
            // ½ tr(BRBR) in units of ub².
            let mut t = 0.0;
            for x in 0..n {
                for y in 0..n {
                    let br_xy: f64 = (0..n).map(|k| bm[x][k] / ub * rho(k, y)).sum();
                    let br_yx: f64 = (0..n).map(|k| bm[y][k] / ub * rho(k, x)).sum();
                    t += br_xy * br_yx;
                }
            }
            root(0.5 * t)
        } else {
            let mut e = 0.0;
            for x in 0..n {
                let ti = tol.entries[active[x]].expect("active parameters are toleranced");
                e += 0.25 * (bm[x][x] / ub).powi(2) * (ti.kurtosis() - 1.0);
                for y in x + 1..n {
                    e += (bm[x][y] / ub).powi(2);
                }
            }
            root(e)
        };
        let mean2 = eq.z[r] + 0.5 * ub * t1;
        let mut contributions = Vec::new();
        if s1 > 0.0 {
            for x in 0..n {
                contributions
                    .push(Contribution { label: names[active[x]].to_string(), share: (av[x] / ua).powi(2) / s1 });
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
        let half = |k: usize| tol.entries[k].map_or(0.0, |t| t.half_width);
        let terms: Vec<f64> = active.iter().map(|&k| (g[k] * half(k)).abs()).collect();
        let worst_case: f64 = terms.iter().sum();
        let mt = terms.iter().fold(0.0_f64, |m, v| m.max(*v));
        let rss = if mt > 0.0 { mt * terms.iter().map(|v| (v / mt).powi(2)).sum::<f64>().sqrt() } else { 0.0 };
        if !(sigma1.is_finite() && worst_case.is_finite() && rss.is_finite()) {
            return Err(Error::NonFinite {
                what: "first-order statistics (tolerances too wide for f64)",
                index: r,
                omega: eq.omega,
            });
        }
        responses.push(ResponseStats {
            name,
            nominal: eq.z[r],
            mean_second_order: mean2.is_finite().then_some(mean2),
            sigma_first_order: sigma1,
            sigma_second_order: sigma2,
            resolution: 64.0 * f64::EPSILON * eq.z[r].abs(),
            nonlinearity: if sigma1 > 0.0 {
                let shift = if mean2.is_finite() { (mean2 - eq.z[r]).abs() / sigma1 } else { f64::INFINITY };
                let spread = sigma2.map_or(f64::INFINITY, |s2| (s2 / sigma1 - 1.0).abs());
                shift.max(spread)
            } else {
                0.0
            },
            contributions,
            worst_case,
            rss,
            gradient: g.to_vec(),
        });
    }
    Ok(Propagation { omega: eq.omega, responses, first, second })
}
