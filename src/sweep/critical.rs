//! Critical speeds of an Ω-independent equilibrium (such as a pendulum
//! hanging straight down) from the linearized problem. There the KKT matrix
//! is J(Ω) = K − Ω² G with K = J(0) (stiffness) and G = −½ ∂²J/∂Ω²
//! (centrifugal), both projected onto the null space of Φᶜ_q, and the
//! critical speeds solve the generalized eigenproblem K φ = Ω² G φ.

use crate::error::{Error, NoDerivativeReason, NonFiniteAt, NotRestReason, Result};
use crate::model::Model;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Critical speeds Ω > 0 of the equilibrium `z0`, ascending (J depends on
/// Ω², so each has its mirror −Ω at the same state: [`critical_speeds_in`]
/// gives both signs within a range). Fails if `z0` is not an equilibrium at
/// every Ω, or if J is not of the form K − Ω² G — in particular when a rate
/// is not proportional to Ω (a rotor spinning at a fixed rate s adds terms
/// linear in Ω; such critical speeds are found on the traced branch and
/// moved by [`critical_speed_near`]).
pub fn critical_speeds<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
) -> Result<Vec<f64>> {
    let mut f = [0.0; NZ];
    let mut j0 = [[0.0; NZ]; NZ];
    m.jacobian(z0, b, 0.0, &mut j0);
    let scale = crate::linalg::max_abs(0.0, j0.as_flattened()).max(1e-300);
    for w in [0.0, 1.0, 3.7] {
        m.residual(z0, b, w, &mut f);
        // (`!(≤)` also catches a residual that is not finite there.)
        if let Some(i) = f.iter().position(|x| !(x.abs() <= 1e-10 * scale)) {
            return Err(Error::NotARestState {
                reason: NotRestReason::NotAnEquilibrium { omega: w, residual: f[i], equation: i },
            });
        }
    }
    // No term linear in Ω: ∂J/∂Ω = −2ΩG vanishes at Ω = 0 (a quadratic with a
    // linear term would pass the check at Ω = 2 below).
    let mut jw0 = [[0.0; NZ]; NZ];
    m.jacobian_dw(z0, b, 0.0, &mut jw0);
    if let Some(x) = jw0.iter().flatten().find(|x| !(x.abs() <= 1e-10 * scale)) {
        return Err(Error::NotARestState { reason: NotRestReason::LinearInOmega { value: *x } });
    }
    // G from ∂J/∂Ω at Ω = 1 (= −2G if J is quadratic in Ω); check at Ω = 2.
    let mut jw = [[0.0; NZ]; NZ];
    m.jacobian_dw(z0, b, 1.0, &mut jw);
    let mut j2 = [[0.0; NZ]; NZ];
    m.jacobian(z0, b, 2.0, &mut j2);
    for r in 0..NZ {
        for c in 0..NZ {
            let g = -0.5 * jw[r][c];
            if (j2[r][c] - (j0[r][c] - 4.0 * g)).abs() > 1e-10 * scale {
                return Err(Error::NotARestState { reason: NotRestReason::NotQuadratic });
            }
        }
    }
    let nq = M::NQ;
    let nm = NZ - nq;
    let k = DMatrix::from_fn(nq, nq, |r, c| 0.5 * (j0[r][c] + j0[c][r]));
    let g = DMatrix::from_fn(nq, nq, |r, c| -0.25 * (jw[r][c] + jw[c][r]));
    // Null space of Φ_q.
    let z = if nm == 0 {
        DMatrix::identity(nq, nq)
    } else {
        let a = DMatrix::from_fn(nm, nq, |r, c| j0[nq + r][c]);
        let eig = SymmetricEigen::new(a.transpose() * &a);
        let max = eig.eigenvalues.amax();
        let cols: Vec<usize> = (0..nq).filter(|&i| eig.eigenvalues[i] <= 1e-20 * max).collect();
        DMatrix::from_fn(nq, cols.len(), |r, c| eig.eigenvectors[(r, cols[c])])
    };
    let kr = z.transpose() * &k * &z;
    let gr = z.transpose() * &g * &z;
    let Some(chol) = kr.clone().cholesky() else {
        return Err(Error::NotARestState { reason: NotRestReason::UnstableAtRest });
    };
    // μ = 1/Ω²: eigenvalues of L⁻¹ G L⁻ᵀ.
    let l = chol.l();
    let linv = l.clone().try_inverse().ok_or(Error::NotARestState { reason: NotRestReason::SingularStiffness })?;
    let s = &linv * &gr * linv.transpose();
    let sym = 0.5 * (&s + s.transpose());
    let mu = SymmetricEigen::new(sym).eigenvalues;
    let tiny = 1e-12 * mu.amax();
    let mut speeds: Vec<f64> = mu.iter().filter(|&&u| u > tiny).map(|&u| 1.0 / u.sqrt()).collect();
    speeds.sort_by(f64::total_cmp);
    Ok(speeds)
}

/// The critical speeds of K φ = Ω² G φ about `z0` ([`critical_speeds`])
/// with both signs (Ω and −Ω are critical alike) that lie in [lo, hi],
/// ascending.
pub fn critical_speeds_in<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    (lo, hi): (f64, f64),
) -> Result<Vec<f64>> {
    let mut v: Vec<f64> =
        critical_speeds(m, z0, b)?.into_iter().flat_map(|w| [-w, w]).filter(|w| *w >= lo && *w <= hi).collect();
    v.sort_by(f64::total_cmp);
    Ok(v)
}

/// The critical speed of the Ω-independent state `z_rest` nearest `omega0`,
/// for any dependence of J on Ω (rates not proportional to Ω included): Newton
/// on the eigenvalue μ(Ω) of the symmetric KKT matrix J(z_rest; b, Ω)
/// closest to zero, μ′ = vᵀ (∂J/∂Ω) v with v its unit eigenvector, to 1e-13
/// relative. Errors where μ′ vanishes or Newton does not settle in 50 steps.
pub fn critical_speed_near<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z_rest: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
) -> Result<f64> {
    let mut w = omega0;
    let mut j = [[0.0; NZ]; NZ];
    let mut jw_v = [0.0; NZ];
    for _ in 0..50 {
        m.jacobian(z_rest, b, w, &mut j);
        let jm = DMatrix::from_fn(NZ, NZ, |r, c| 0.5 * (j[r][c] + j[c][r]));
        if jm.iter().any(|x| !x.is_finite()) {
            let k = jm.iter().position(|x| !x.is_finite()).unwrap_or(0);
            return Err(Error::NonFinite { what: "Jacobian", at: NonFiniteAt::Matrix(k % NZ, k / NZ), omega: w });
        }
        let eig = SymmetricEigen::new(jm);
        let k = (0..NZ).min_by(|&a, &c| eig.eigenvalues[a].abs().total_cmp(&eig.eigenvalues[c].abs())).unwrap_or(0);
        let v: [f64; NZ] = std::array::from_fn(|i| eig.eigenvectors[(i, k)]);
        m.d2_zw(z_rest, b, w, &v, &mut jw_v);
        let slope: f64 = (0..NZ).map(|i| v[i] * jw_v[i]).sum();
        if !(slope.abs() > 0.0) || !slope.is_finite() {
            return Err(Error::NoDerivative { reason: NoDerivativeReason::FlatEigenvalue { omega: w, slope } });
        }
        let step = eig.eigenvalues[k] / slope;
        w -= step;
        if step.abs() <= 1e-13 * w.abs().max(1e-300) {
            return Ok(w);
        }
    }
    Err(Error::NoDerivative { reason: NoDerivativeReason::EigenvalueUnsettled { omega: omega0 } })
}

/// Critical speeds in a range found two ways, and where they disagree.
#[derive(Debug, Clone)]
pub struct CriticalSearch<const NZ: usize> {
    /// From the linearized problem K φ = Ω² G φ, when the start state is an
    /// equilibrium at every Ω (None otherwise), inside the range.
    pub linearized: Option<Vec<f64>>,
    /// Critical points detected on the branch traced through the range.
    pub on_branch: Vec<super::bifurcation::Bifurcation<NZ>>,
    /// Why the trace ended.
    pub stop: super::continuation::StopReason,
    /// Speeds one method finds and the other does not (relative tolerance
    /// 1e-6), each with the method that found it.
    pub disagreements: Vec<(f64, &'static str)>,
    /// Whether the trace started from an Ω-independent equilibrium, about
    /// which `linearized` was solved.
    pub from_rest_state: bool,
    /// The state the trace started from at the range's lower end.
    pub start: [f64; NZ],
    /// The searched range [lo, hi], rad/s.
    pub range: (f64, f64),
}

/// Every critical speed in [lo, hi]: on the branch through `z0` at Ω = lo,
/// detected by continuation, and, when `z0` is an equilibrium at every Ω
/// (a state at rest), also from the linearized eigenproblem K φ = Ω² G φ
/// about it; the two lists are compared.
pub fn find_critical_speeds<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    (lo, hi): (f64, f64),
    settings: &crate::solve::Settings,
) -> Result<CriticalSearch<NZ>> {
    let linear = critical_speeds(m, z0, b).ok();
    let from_rest_state = linear.is_some();
    let start = *z0;
    let mut cs = super::continuation::ContinuationSettings::new(lo, hi);
    cs.newton = *settings;
    let branch = super::continuation::continuation(m, &start, b, lo, &cs)?;
    let linearized: Option<Vec<f64>> = if from_rest_state {
        linear.map(|v| {
            let mut v: Vec<f64> = v.into_iter().flat_map(|w| [-w, w]).filter(|w| *w >= lo && *w <= hi).collect();
            v.sort_by(f64::total_cmp);
            v
        })
    } else {
        None
    };
    let mut disagreements = Vec::new();
    if let Some(lin) = &linearized {
        // Agreement within 1e-6 relative or the event's own error estimate;
        // a singular configuration is not a critical speed of K φ = Ω² G φ.
        let critical: Vec<&super::bifurcation::Bifurcation<NZ>> = branch
            .bifurcations
            .iter()
            .filter(|e| e.kind != super::bifurcation::BifurcationKind::SingularConfiguration)
            .collect();
        let close = |e: &super::bifurcation::Bifurcation<NZ>, w: f64| {
            (e.omega - w).abs() <= (1e-6 * e.omega.abs().max(w.abs())).max(2.0 * e.omega_error)
        };
        for &w in lin {
            if !critical.iter().any(|e| close(e, w)) {
                disagreements.push((w, "linearized problem"));
            }
        }
        for e in &critical {
            if !lin.iter().any(|&w| close(e, w)) {
                disagreements.push((e.omega, "traced branch"));
            }
        }
    }
    Ok(CriticalSearch {
        linearized,
        on_branch: branch.bifurcations,
        stop: branch.stop,
        disagreements,
        from_rest_state,
        start,
        range: (lo, hi),
    })
}

/// The state at rest: every coordinate q = 0 and the multipliers that
/// balance the loads there (what [`crate::Study::with_rest_guess`] starts from).
/// z = [0; λ] with λ the least-squares solution of Π(0, λ) = 0 at Ω (Π is
/// linear in λ: Π = ∂V_eff/∂q + Φᶜ_qᵀ λ). An error if q = 0 does not close
/// the constraints (Φᶜ(0) ≠ 0) or no λ balances the loads there, each to
/// 10⁻¹⁰ of the largest term of J and F.
pub fn rest_state<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    omega: f64,
) -> Result<[f64; NZ]> {
    crate::solve::check_inputs(&[0.0; NZ], b, omega)?;
    let nq = M::NQ;
    let mut z = [0.0; NZ];
    let mut f = [0.0; NZ];
    let mut j = [[0.0; NZ]; NZ];
    m.residual(&z, b, omega, &mut f);
    m.jacobian(&z, b, omega, &mut j);
    let scale = crate::linalg::max_abs(crate::linalg::max_abs(0.0, j.as_flattened()), &f).max(1e-300);
    let fails = |f: &[f64; NZ]| f.iter().position(|x| !(x.abs() <= 1e-10 * scale));
    if NZ > nq {
        let a = DMatrix::from_fn(nq, NZ - nq, |r, c| j[r][nq + c]);
        let rhs = DVector::from_iterator(nq, f[..nq].iter().map(|x| -x));
        if let Ok(lambda) = a.svd(true, true).solve(&rhs, 1e-12) {
            for (k, l) in lambda.iter().enumerate() {
                z[nq + k] = *l;
            }
        }
        m.residual(&z, b, omega, &mut f);
    }
    match fails(&f) {
        Some(i) => {
            Err(Error::NotARestState { reason: NotRestReason::NotAnEquilibrium { omega, residual: f[i], equation: i } })
        }
        None => Ok(z),
    }
}
