//! The state at rest: every coordinate q = 0 and the multipliers that
//! balance the loads there.

use crate::error::{Error, NotRestReason, Result};
use crate::model::Model;
use nalgebra::{DMatrix, DVector};

/// z = [0; λ] with λ the least-squares solution of Π(0, λ) = 0 at Ω (Π is
/// linear in λ: Π = ∂V_eff/∂q + Φᶜ_qᵀ λ). An error if q = 0 does not close
/// the constraints (Φᶜ(0) ≠ 0) or no λ balances the loads there, each to
/// 10⁻¹⁰ of the largest term of J and F.
pub fn rest_state<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    omega: f64,
) -> Result<[f64; NZ]> {
    super::check_inputs(&[0.0; NZ], b, omega)?;
    let nq = M::NQ;
    let mut z = [0.0; NZ];
    let mut f = [0.0; NZ];
    let mut j = [[0.0; NZ]; NZ];
    m.residual(&z, b, omega, &mut f);
    m.jacobian(&z, b, omega, &mut j);
    let scale = j.iter().flatten().chain(f.iter()).fold(0.0_f64, |a, x| a.max(x.abs())).max(1e-300);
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
