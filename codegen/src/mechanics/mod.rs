//! Mechanics: from a validated [`Model`] to the symbolic equilibrium system.
//!
//! With z = [q; λ] the generated system is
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

mod constraints;
mod degenerate;
mod energy;
mod outputs;
mod pose;

use crate::diag::Diagnostic;
use crate::expr::{ExprId, SymId};
use crate::schema::Model;

pub use energy::Kinetic;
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
    /// KKT Jacobian ∂F/∂z (row-major, symmetric).
    pub jacobian: Vec<Vec<ExprId>>,
    /// The model's outputs Y(z; b, Ω), in file order.
    pub outputs: Vec<ExprId>,
    /// Magnitude bounds of the Jacobian's entries, of this form's sums (see
    /// [`crate::expr::ExprPool::magnitude`]).
    pub jacobian_magnitude: Vec<Vec<ExprId>>,
}

/// How Π = ∂L/∂q is differentiated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Reverse mode, one sweep for all coordinates: linear in the size of
    /// the mechanism.
    Reverse,
    /// One forward derivative per coordinate, each simplified on its own:
    /// often shorter on a few coordinates, quadratic or worse on many.
    Forward,
}

impl Equations {
    /// z = [q; λ].
    pub fn z(&self) -> Vec<SymId> {
        self.q.iter().chain(&self.lambda).copied().collect()
    }
}

pub fn equations(model: &mut Model, mode: Mode) -> Result<Equations, Vec<Diagnostic>> {
    let poses = pose::poses(model);
    let (v, force_terms) = energy::potential_terms(model, &poses);
    energy::check_forces_act(model, &force_terms)?;
    let t0 = energy::kinetic_at_rest(model, &poses);
    let mut v_eff = model.pool.sub(v, t0);
    let mut phi = constraints::constraint_equations(model, &poses);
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
    let lambda_names = model.multiplier_names();
    let lambda: Vec<SymId> = lambda_names.iter().map(|n| model.pool.symbol(&format!("lambda_{n}")).0).collect();
    let outputs = outputs::outputs(model, &poses, &lambda);

    // Π = ∂L/∂q for the Lagrangian L = V_eff + λ·Φᶜ, by reverse mode: one
    // sweep shares every intermediate adjoint between the rows.
    let pool = &mut model.pool;
    let z: Vec<SymId> = q.iter().chain(&lambda).copied().collect();
    let mut residual = match mode {
        // Π = ∂L/∂q for the Lagrangian L = V_eff + λ·Φᶜ: one sweep shares
        // every intermediate adjoint between the rows.
        Mode::Reverse => {
            let mut terms = vec![v_eff];
            for (k, &ph) in phi.iter().enumerate() {
                let l = pool.symbol_expr(lambda[k]);
                terms.push(pool.mul(l, ph));
            }
            let lagrangian = pool.sum(terms);
            pool.gradient(lagrangian, &q)
        }
        // Π_i = ∂V_eff/∂q_i + Σ_k λ_k ∂Φ_k/∂q_i.
        Mode::Forward => q
            .iter()
            .map(|&qi| {
                let mut terms = vec![pool.diff(v_eff, qi)];
                for (k, &ph) in phi.iter().enumerate() {
                    let d = pool.diff(ph, qi);
                    if !pool.is_zero(d) {
                        let l = pool.symbol_expr(lambda[k]);
                        terms.push(pool.mul(l, d));
                    }
                }
                pool.sum(terms)
            })
            .collect(),
    };
    residual.extend(phi.iter().copied());
    let jacobian = jacobian_of(pool, &residual, &z);
    let flat: Vec<ExprId> = jacobian.iter().flatten().copied().collect();
    let mags = pool.magnitudes(&flat);
    let jacobian_magnitude: Vec<Vec<ExprId>> = mags.chunks(z.len().max(1)).map(<[ExprId]>::to_vec).collect();
    if model.pool.exceeded() {
        return Err(vec![model.too_large()]);
    }
    degenerate::check(model, &jacobian, &jacobian_magnitude, &q_coords, &lambda)?;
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
        jacobian,
        outputs,
        jacobian_magnitude,
    })
}

/// The mass matrix M, the gyroscopic matrix G and the kinetic energy of
/// the free coordinates (SPEC §9), with the driven coordinates at zero.
pub fn kinetic(model: &mut Model, eqs: &Equations) -> Kinetic {
    let poses = pose::poses(model);
    energy::kinetic_matrices(model, &poses, &eqs.q)
}

/// ∂F/∂z. F = ∇_z L, so J = ∇²L is symmetric: one triangle is
/// differentiated and mirrored, which halves the work and makes J exactly
/// symmetric.
fn jacobian_of(pool: &mut crate::expr::ExprPool, residual: &[ExprId], z: &[SymId]) -> Vec<Vec<ExprId>> {
    symmetric(z.len(), |i, j| pool.diff(residual[i], z[j]))
}

/// The symmetric n × n matrix whose lower triangle (j ≤ i) is `entry(i, j)`.
pub fn symmetric(n: usize, mut entry: impl FnMut(usize, usize) -> ExprId) -> Vec<Vec<ExprId>> {
    let mut m = vec![vec![ExprId(0); n]; n];
    for i in 0..n {
        for j in 0..=i {
            let e = entry(i, j);
            m[i][j] = e;
            m[j][i] = e;
        }
    }
    m
}
