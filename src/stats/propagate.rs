//! Analytic propagation of tolerances through an equilibrium (SPEC §3).
//!
//! With g = ∂Y/∂b, H = ∂²Y/∂b², C = Cov(b):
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
use crate::error::Result;
use crate::model::{z_names, Model};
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
    pub name: String,
    /// Y(b̄), which is also the first-order mean.
    pub nominal: f64,
    pub mean_second_order: f64,
    pub sigma_first_order: f64,
    /// None where the inputs' third and fourth moments do not determine it
    /// (correlated non-normal inputs).
    pub sigma_second_order: Option<f64>,
    pub contributions: Vec<Contribution>,
    pub worst_case: f64,
    pub rss: f64,
    /// ∂Y/∂b_k for every parameter.
    pub gradient: Vec<f64>,
}

/// The analytic tolerance study of one equilibrium.
#[derive(Debug, Clone)]
pub struct Propagation<const NZ: usize, const NP: usize> {
    pub omega: f64,
    pub responses: Vec<ResponseStats>,
    pub first: Sensitivities<NZ, NP>,
    pub second: SecondOrder<NZ, NP>,
}

/// First-order σ of every entry of z, allocation free: √(gᵀ C g).
pub fn first_order_sigma<const NZ: usize, const NP: usize>(
    dz_db: &[[f64; NP]; NZ],
    cov: &[[f64; NP]; NP],
) -> [f64; NZ] {
    std::array::from_fn(|r| {
        let g = &dz_db[r];
        let mut v = 0.0;
        for k in 0..NP {
            if g[k] == 0.0 {
                continue;
            }
            let mut cg = 0.0;
            for l in 0..NP {
                cg += cov[k][l] * g[l];
            }
            v += g[k] * cg;
        }
        v.max(0.0).sqrt()
    })
}

/// Full analytic study: sensitivities (first and exact second order), means,
/// σ, contributions, worst case and RSS for every coordinate and multiplier.
pub fn propagate<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
) -> Result<Propagation<NZ, NP>> {
    let names: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
    tol.validate(&names)?;
    let first = sensitivities(model, eq);
    let active = tol.active();
    let second = second_order(model, eq, &first, &active);
    let c = tol.covariance();
    let correlated = tol.is_correlated();
    let all_normal = active.iter().all(|&k| tol.entries[k].is_some_and(|t| t.is_normal()));
    let mut responses = Vec::with_capacity(NZ);
    for (r, name) in z_names::<M, NZ, NP>().into_iter().enumerate() {
        let g = &first.dz_db[r];
        let h = &second.d2z_db2[r];
        let var1: f64 = active.iter().map(|&i| active.iter().map(|&j| g[i] * c[i][j] * g[j]).sum::<f64>()).sum();
        let trhc: f64 = active.iter().map(|&i| active.iter().map(|&j| h[i][j] * c[j][i]).sum::<f64>()).sum();
        let sigma2 = if all_normal {
            // ½ tr(HCHC) = ½ Σ_ijkl H_ij C_jk H_kl C_li.
            let mut t = 0.0;
            for &i in &active {
                for &j in &active {
                    let mut hc_ij = 0.0;
                    for &k in &active {
                        hc_ij += h[i][k] * c[k][j];
                    }
                    let mut hc_ji = 0.0;
                    for &k in &active {
                        hc_ji += h[j][k] * c[k][i];
                    }
                    t += hc_ij * hc_ji;
                }
            }
            Some((var1 + 0.5 * t).max(0.0).sqrt())
        } else if !correlated {
            let mut v = 0.0;
            for (a, &i) in active.iter().enumerate() {
                let ti = tol.entries[i].expect("active parameters are toleranced");
                let si = ti.sigma();
                v += g[i] * g[i] * si * si + 0.25 * h[i][i] * h[i][i] * si.powi(4) * (ti.kurtosis() - 1.0);
                for &j in &active[a + 1..] {
                    let sj = tol.sigma(j);
                    v += h[i][j] * h[i][j] * si * si * sj * sj;
                }
            }
            Some(v.max(0.0).sqrt())
        } else {
            None
        };
        let mut contributions = Vec::new();
        if var1 > 0.0 {
            for (a, &i) in active.iter().enumerate() {
                contributions.push(Contribution { label: names[i].to_string(), share: g[i] * g[i] * c[i][i] / var1 });
                for &j in &active[a + 1..] {
                    if c[i][j] != 0.0 {
                        contributions.push(Contribution {
                            label: format!("cov({}, {})", names[i], names[j]),
                            share: 2.0 * g[i] * g[j] * c[i][j] / var1,
                        });
                    }
                }
            }
        }
        let half = |k: usize| tol.entries[k].map_or(0.0, |t| t.half_width);
        let worst_case = active.iter().map(|&k| (g[k] * half(k)).abs()).sum();
        let rss = active.iter().map(|&k| (g[k] * half(k)).powi(2)).sum::<f64>().sqrt();
        responses.push(ResponseStats {
            name,
            nominal: eq.z[r],
            mean_second_order: eq.z[r] + 0.5 * trhc,
            sigma_first_order: var1.max(0.0).sqrt(),
            sigma_second_order: sigma2,
            contributions,
            worst_case,
            rss,
            gradient: g.to_vec(),
        });
    }
    Ok(Propagation { omega: eq.omega, responses, first, second })
}
