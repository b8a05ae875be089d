//! The bordered-system primitives of pseudo-arclength continuation in
//! x = (z, Ω): the augmented Jacobian [J F_Ω], the bordered matrix
//! \[\[J, F_Ω\], \[rowᵀ\]\], the unit tangent of a branch and the Newton corrector
//! on F = 0, nᵀ(x − x_pred) = 0. Continuation, bifurcation location and
//! critical-speed refinement all stand on these.

use crate::model::Model;
use nalgebra::{DMatrix, DVector};

/// x = (z, Ω) as one vector.
pub(crate) fn vec_of<const NZ: usize>(z: &[f64; NZ], w: f64) -> DVector<f64> {
    DVector::from_iterator(NZ + 1, z.iter().copied().chain(std::iter::once(w)))
}

/// z and Ω of x = (z, Ω).
pub(crate) fn split<const NZ: usize>(x: &DVector<f64>) -> ([f64; NZ], f64) {
    (std::array::from_fn(|i| x[i]), x[NZ])
}

/// [J F_Ω] at x.
pub(crate) fn augmented<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> DMatrix<f64> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut j);
    let mut fw = [0.0; NZ];
    m.d_omega(z, b, w, &mut fw);
    DMatrix::from_fn(NZ, NZ + 1, |r, c| if c < NZ { j[r][c] } else { fw[r] })
}

/// The bordered matrix \[\[J, F_Ω\], \[rowᵀ\]\] at (z, Ω).
pub(crate) fn bordered<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    row: &DVector<f64>,
) -> DMatrix<f64> {
    let mut jac = DMatrix::zeros(NZ + 1, NZ + 1);
    jac.view_mut((0, 0), (NZ, NZ + 1)).copy_from(&augmented(m, z, b, w));
    jac.row_mut(NZ).copy_from(&row.transpose());
    jac
}

/// Unit tangent of the branch at x, oriented along `prev`.
pub(crate) fn tangent<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    prev: &DVector<f64>,
) -> Option<DVector<f64>> {
    let mut rhs = DVector::zeros(NZ + 1);
    rhs[NZ] = 1.0;
    let t = bordered(m, z, b, w, prev).lu().solve(&rhs)?;
    let n = t.norm();
    if !(n.is_finite() && n > 0.0) {
        return None;
    }
    let t = t / n;
    Some(if t.dot(prev) < 0.0 { -t } else { t })
}

/// Newton on the bordered system F = 0, nᵀ(x − x_pred) = 0 from `x_pred`.
pub(crate) fn correct<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    x_pred: &DVector<f64>,
    n: &DVector<f64>,
) -> Option<(DVector<f64>, usize)> {
    let mut x = x_pred.clone();
    let mut f = [0.0; NZ];
    for it in 0..15 {
        let (z, w) = split::<NZ>(&x);
        m.residual(&z, b, w, &mut f);
        let g = DVector::from_iterator(NZ + 1, f.iter().copied().chain(std::iter::once(n.dot(&(&x - x_pred)))));
        if !g.iter().all(|v| v.is_finite()) {
            return None;
        }
        let dx = bordered(m, &z, b, w, n).lu().solve(&g)?;
        x -= &dx;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        if dx.amax() <= 1e-13 * (1.0 + x.amax()) {
            return Some((x, it + 1));
        }
    }
    None
}
