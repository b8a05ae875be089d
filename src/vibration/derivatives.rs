//! Exact derivatives of the eigenvalues of the linearized motion (SPEC §9)
//! with respect to the parameters and Ω, along the equilibrium: with the
//! bordered pencil B(s) = [s²M + sG + K, Φ_qᵀ; Φ_q, 0] (so that the
//! null-space basis need not be differentiated) and its right and left null
//! vectors v̂, ŵ,
//!
//! ```text
//! ds/db = − ŵᴴ B′ v̂ / ŵᴴ ∂B/∂s v̂,   B′ = [s²M′ + sG′, 0; 0, 0] + J′
//! ```
//!
//! with total derivatives M′ = M_b + M_q z_b (dual numbers through the
//! generated kinetic terms), J′ = J_b + J_z·z_b (the generated second
//! derivatives; J's upper-left block is K, its border Φ_q).

use super::modes::{smallest_singular, Mode, ModeKind, Modes, C64};
use crate::error::{Error, NoDerivativeReason, NoModesReason, Result};
use crate::model::ScalarResidual;
use crate::scalar::Dual;
use crate::sensitivity::Sensitivities;
use crate::solve::Equilibrium;
use nalgebra::DMatrix;

/// The exact derivatives of one mode's eigenvalue and frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSensitivity {
    /// ds/db_k, in the model's parameter order.
    pub ds_db: Vec<C64>,
    /// ds/dΩ.
    pub ds_domega: C64,
    /// dω/db_k of the frequency |Im s| (of the growth rate Re s for a
    /// divergent mode, whose frequency is 0).
    pub d_db: Vec<f64>,
    /// dω/dΩ (dRe s/dΩ for a divergent mode).
    pub d_domega: f64,
}

/// The total derivatives of M, G and J along the equilibrium, per
/// parameter and (last) Ω: what every mode's derivative needs, computed once.
struct Along {
    m: DMatrix<f64>,
    g: DMatrix<f64>,
    j: DMatrix<f64>,
    dm: Vec<DMatrix<f64>>,
    dg: Vec<DMatrix<f64>>,
    dj: Vec<DMatrix<f64>>,
}

fn along<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    sens: &Sensitivities<NZ, NP>,
) -> Result<Along> {
    let (z, b, w) = (&eq.z, &eq.b, eq.omega);
    let (m, g) = super::modes::kinetic_matrices(model, z, b, w)?;
    let nq = M::INFO.nq();
    let j = DMatrix::from_fn(NZ, NZ, |r, c| eq.jacobian()[r][c]);
    // ∂J/∂b_k column by column: d2_zp(e_c)[r][k] = ∂J_rc/∂b_k.
    let mut jb = vec![DMatrix::zeros(NZ, NZ); NP];
    let mut col = Box::new([[0.0; NP]; NZ]);
    for c in 0..NZ {
        let mut e = [0.0; NZ];
        e[c] = 1.0;
        model.d2_zp(z, b, w, &e, &mut col);
        for r in 0..NZ {
            for k in 0..NP {
                jb[k][(r, c)] = col[r][k];
            }
        }
    }
    let mut jw = Box::new([[0.0; NZ]; NZ]);
    model.jacobian_dw(z, b, w, &mut jw);
    let (mut dm, mut dg, mut dj) = (Vec::new(), Vec::new(), Vec::new());
    let mut jz = Box::new([[0.0; NZ]; NZ]);
    for k in 0..=NP {
        let dz: [f64; NZ] = std::array::from_fn(|r| if k < NP { sens.dz_db[r][k] } else { sens.dz_domega[r] });
        model.jacobian_dir(z, b, w, &dz, &mut jz);
        let direct: DMatrix<f64> = if k < NP { jb[k].clone() } else { DMatrix::from_fn(NZ, NZ, |r, c| jw[r][c]) };
        dj.push(direct + DMatrix::from_fn(NZ, NZ, |r, c| jz[r][c]));
        let zd: [Dual<1>; NZ] = std::array::from_fn(|r| Dual { re: z[r], eps: [dz[r]] });
        let bd: [Dual<1>; NP] =
            std::array::from_fn(|l| if l == k { Dual::variable(b[l], 0) } else { Dual::constant(b[l]) });
        let wd = if k == NP { Dual::variable(w, 0) } else { Dual::constant(w) };
        let (mut md, mut gd) = (vec![Dual::constant(0.0); nq * nq], vec![Dual::constant(0.0); nq * nq]);
        model.kinetic_generic(&zd, &bd, wd, &mut md, &mut gd);
        if md.iter().chain(&gd).any(|x| !x.eps[0].is_finite()) {
            return Err(Error::NoModes { omega: w, reason: NoModesReason::NonFinite });
        }
        dm.push(DMatrix::from_fn(nq, nq, |r, c| md[r * nq + c].eps[0]));
        dg.push(DMatrix::from_fn(nq, nq, |r, c| gd[r * nq + c].eps[0]));
    }
    Ok(Along { m, g, j, dm, dg, dj })
}

/// [s²M + sG, 0; 0, 0] + J, complex.
fn bordered(a: &Along, s: C64, m: &DMatrix<f64>, g: &DMatrix<f64>, j: &DMatrix<f64>) -> DMatrix<C64> {
    let nq = a.m.nrows();
    let mut b = j.map(C64::from);
    for r in 0..nq {
        for c in 0..nq {
            b[(r, c)] += s * s * m[(r, c)] + s * g[(r, c)];
        }
    }
    b
}

/// The exact derivatives of every mode's eigenvalue (in [`Modes::modes`]
/// order): a repeated or neutral mode is
/// [`NoDerivativeReason::RepeatedFrequency`] (its derivative is not
/// defined alone).
pub fn mode_sensitivities<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    sens: &Sensitivities<NZ, NP>,
    modes: &Modes,
) -> Result<Vec<Result<ModeSensitivity>>> {
    let a = along(model, eq, sens)?;
    Ok(modes.modes.iter().map(|md| one(&a, md, eq.omega)).collect())
}

fn one(a: &Along, md: &Mode, omega: f64) -> Result<ModeSensitivity> {
    if md.repeated || md.kind == ModeKind::Neutral {
        return Err(Error::NoDerivative {
            reason: NoDerivativeReason::RepeatedFrequency { omega, frequency: md.frequency },
        });
    }
    let s = md.s;
    let p = bordered(a, s, &a.m, &a.g, &a.j);
    let (w, v) = smallest_singular(&p);
    let ds_matrix = {
        let mut d = DMatrix::<C64>::zeros(a.j.nrows(), a.j.ncols());
        let nq = a.m.nrows();
        for r in 0..nq {
            for c in 0..nq {
                d[(r, c)] = s * 2.0 * a.m[(r, c)] + a.g[(r, c)];
            }
        }
        d
    };
    let den = (w.adjoint() * ds_matrix * &v)[0];
    if !(den.norm() > 0.0) {
        return Err(Error::NoDerivative {
            reason: NoDerivativeReason::RepeatedFrequency { omega, frequency: md.frequency },
        });
    }
    let ds: Vec<C64> = (0..a.dj.len())
        .map(|k| {
            let pk = bordered(a, s, &a.dm[k], &a.dg[k], &a.dj[k]);
            -(w.adjoint() * pk * &v)[0] / den
        })
        .collect();
    if ds.iter().any(|d| !(d.re.is_finite() && d.im.is_finite())) {
        return Err(Error::NonFinite { what: "eigenvalue derivative", at: crate::error::NonFiniteAt::Whole, omega });
    }
    let real = |d: &C64| if md.kind == ModeKind::Divergence { d.re } else { d.im * md.s.im.signum() };
    let np = ds.len() - 1;
    Ok(ModeSensitivity {
        ds_db: ds[..np].to_vec(),
        ds_domega: ds[np],
        d_db: ds[..np].iter().map(real).collect(),
        d_domega: real(&ds[np]),
    })
}
