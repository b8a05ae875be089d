//! Mechanics: from a validated [`Model`] to the symbolic equilibrium system.
//!
//! With z = [q; λ] the generated system is (SPEC §2)
//!
//! ```text
//! Π(q, λ; b, Ω) = ∂V_eff/∂q + Φᶜ_qᵀ λ = 0,   V_eff = V − T₀
//! Φᶜ(q; b)      = 0
//! ```
//!
//! where T₀ is the kinetic energy at q̇ = 0 with every driven coordinate
//! turning at Ω, and V holds gravity and spring energies. Poses come from the
//! spanning tree (`pose.rs`); the energies are in `energy.rs`. A model whose
//! V_eff or constraints depend on a driven coordinate has no steady
//! equilibrium and is rejected here.

mod degenerate;
mod energy;
mod pose;

use crate::diag::Diagnostic;
use crate::expr::{ExprId, SymId};
use crate::schema::{ConstraintKind, Model};

pub use pose::Pose;

/// The equilibrium system of one model, as expressions in its pool.
pub struct Equations {
    /// Free coordinates q (driven ones removed), in model order.
    pub q: Vec<SymId>,
    /// Indices into `model.coords` of the free coordinates.
    pub q_coords: Vec<usize>,
    /// Multipliers λ, one per constraint equation.
    pub lambda: Vec<SymId>,
    pub lambda_names: Vec<String>,
    pub params: Vec<SymId>,
    pub omega: SymId,
    /// Amended potential V − T₀ with the driven coordinates set to zero.
    pub v_eff: ExprId,
    /// Constraint equations Φᶜ(q).
    pub phi: Vec<ExprId>,
    /// Residual F = [Π; Φᶜ].
    pub residual: Vec<ExprId>,
}

impl Equations {
    /// z = [q; λ].
    pub fn z(&self) -> Vec<SymId> {
        self.q.iter().chain(&self.lambda).copied().collect()
    }
}

pub fn equations(model: &mut Model) -> Result<Equations, Vec<Diagnostic>> {
    let poses = pose::poses(model);
    let v = energy::potential(model, &poses);
    let t0 = energy::kinetic_at_rest(model, &poses);
    let mut v_eff = model.pool.sub(v, t0);
    let mut phi = constraint_equations(model, &poses);
    if model.pool.exceeded() {
        return Err(vec![model.too_large()]);
    }

    energy::check_cyclic(model, v_eff, &phi)?;

    // The driven coordinates are cyclic: any value gives the same equations.
    let zero = model.pool.zero();
    let subst: Vec<(SymId, ExprId)> = model.coords.iter().filter(|c| c.driven).map(|c| (c.sym, zero)).collect();
    v_eff = model.pool.substitute(v_eff, &subst);
    for p in phi.iter_mut() {
        *p = model.pool.substitute(*p, &subst);
    }

    let q_coords: Vec<usize> = (0..model.coords.len()).filter(|&i| !model.coords[i].driven).collect();
    let q: Vec<SymId> = q_coords.iter().map(|&i| model.coords[i].sym).collect();
    degenerate::check(model, v_eff, &phi, &q, &q_coords)?;
    if model.pool.exceeded() {
        return Err(vec![model.too_large()]);
    }
    let lambda_names = model.multiplier_names();
    let lambda: Vec<SymId> = lambda_names.iter().map(|n| model.pool.symbol(&format!("lambda_{n}")).0).collect();

    let pool = &mut model.pool;
    let mut residual = Vec::with_capacity(q.len() + phi.len());
    for &qi in &q {
        let mut terms = vec![pool.diff(v_eff, qi)];
        for (k, &ph) in phi.iter().enumerate() {
            let d = pool.diff(ph, qi);
            if !pool.is_zero(d) {
                let l = pool.symbol_expr(lambda[k]);
                terms.push(pool.mul(l, d));
            }
        }
        residual.push(pool.sum(terms));
    }
    residual.extend(phi.iter().copied());
    Ok(Equations {
        q,
        q_coords,
        lambda,
        lambda_names,
        params: model.params.iter().map(|p| p.sym).collect(),
        omega: model.omega,
        v_eff,
        phi,
        residual,
    })
}

/// Φᶜ: distance constraints as (|r_A − r_B|² − ℓ²)/(2ℓ), which to first
/// order is |r_A − r_B| − ℓ, so that its multiplier is the link force in
/// newtons, without a square root; coincidence as world components of
/// r_A − r_B.
fn constraint_equations(model: &mut Model, poses: &[Pose]) -> Vec<ExprId> {
    let mut out = Vec::new();
    for ci in 0..model.constraints.len() {
        let c = model.constraints[ci].clone();
        let a = pose::point_world(model, poses, c.points[0]);
        let b = pose::point_world(model, poses, c.points[1]);
        let pool = &mut model.pool;
        let d: Vec<ExprId> = (0..3).map(|i| pool.sub(a[i], b[i])).collect();
        match c.kind {
            ConstraintKind::Distance => {
                let l = c.length.expect("validated distance constraints have a length");
                let sq: Vec<ExprId> = d.iter().map(|&x| pool.powi(x, 2)).collect();
                let s = pool.sum(sq);
                let l2 = pool.powi(l, 2);
                let num = pool.sub(s, l2);
                let den = pool.scale(2.0, l);
                out.push(pool.div(num, den));
            }
            ConstraintKind::Coincident => {
                for axis in &c.axes {
                    out.push(d[*axis as usize]);
                }
            }
        }
    }
    out
}
