//! Stability of an equilibrium in the rotating frame: the inertia of the
//! constrained Hessian Zᵀ Π_q Z, Z a basis of the null space of Φᶜ_q, where
//! Π_q = ∂²(V_eff + λ·Φᶜ)/∂q² is the upper-left block of the KKT matrix. A
//! strict minimum of V_eff = V − T₀ on the constraint manifold is stable.
//!
//! Positive definite ⇒ stable. An odd number of negative eigenvalues ⇒
//! unstable (gyroscopic coupling cannot stabilize it). An even, non-zero
//! number ⇒ this test cannot decide: gyroscopic stabilization is possible.
//! A (numerically) zero eigenvalue ⇒ a critical point.

use nalgebra::{DMatrix, SymmetricEigen};

/// The stability verdict from the eigenvalues of the constrained Hessian
/// Zᵀ Π_q Z; an eigenvalue counts as zero when |e| ≤ 10⁻¹⁰ max|Π_q,ij|.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// All eigenvalues positive: a strict minimum of V_eff on the
    /// constraint manifold.
    Stable,
    /// Odd number of negative eigenvalues of the constrained Hessian.
    Unstable {
        /// Number of negative eigenvalues.
        negative: usize,
    },
    /// Even, non-zero number: gyroscopic stabilization possible; undecided.
    Undecided {
        /// Number of negative eigenvalues.
        negative: usize,
    },
    /// A zero eigenvalue to working precision: at a bifurcation or fold.
    Critical,
}

impl Stability {
    /// The verdict in words, for reports.
    pub fn label(&self) -> &'static str {
        match self {
            Stability::Stable => "stable",
            Stability::Unstable { .. } => "unstable",
            Stability::Undecided { .. } => {
                "undecided (even number of negative modes; gyroscopic stabilization possible)"
            }
            Stability::Critical => "critical (zero mode)",
        }
    }
}

/// The stability verdict with the eigenvalues it was read from.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityReport {
    /// The verdict.
    pub verdict: Stability,
    /// Eigenvalues of the constrained Hessian, ascending.
    pub eigenvalues: Vec<f64>,
}

/// Orthonormal basis of the null space of A (m × n), from the eigenvectors of
/// AᵀA whose eigenvalues are below (1e-10 σ_max)².
fn null_space(a: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    if a.nrows() == 0 {
        return DMatrix::identity(n, n);
    }
    let ata = a.transpose() * a;
    let eig = SymmetricEigen::new(ata);
    let max = eig.eigenvalues.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let cols: Vec<usize> = (0..n).filter(|&i| eig.eigenvalues[i] <= 1e-20 * max).collect();
    let mut z = DMatrix::zeros(n, cols.len());
    for (c, &i) in cols.iter().enumerate() {
        z.set_column(c, &eig.eigenvectors.column(i));
    }
    z
}

fn blocks<const NZ: usize>(j: &[[f64; NZ]; NZ], nq: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let nm = NZ - nq;
    let h = DMatrix::from_fn(nq, nq, |r, c| 0.5 * (j[r][c] + j[c][r]));
    let a = DMatrix::from_fn(nm, nq, |r, c| j[nq + r][c]);
    (h, a)
}

pub fn classify<const NZ: usize>(j: &[[f64; NZ]; NZ], nq: usize) -> StabilityReport {
    let (h, a) = blocks(j, nq);
    let z = null_space(&a, nq);
    let reduced = z.transpose() * &h * &z;
    let mut eigenvalues: Vec<f64> = if reduced.nrows() == 0 {
        Vec::new()
    } else {
        SymmetricEigen::new(reduced).eigenvalues.iter().copied().collect()
    };
    eigenvalues.sort_by(f64::total_cmp);
    let scale = h.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let zero = 1e-10 * scale;
    let verdict = if eigenvalues.iter().any(|e| e.abs() <= zero) {
        Stability::Critical
    } else {
        match eigenvalues.iter().filter(|&&e| e < 0.0).count() {
            0 => Stability::Stable,
            n if n % 2 == 1 => Stability::Unstable { negative: n },
            n => Stability::Undecided { negative: n },
        }
    };
    StabilityReport { verdict, eigenvalues }
}

/// Smallest and largest singular values of Φᶜ_q, or None without constraints.
pub fn constraint_singular_values<const NZ: usize>(j: &[[f64; NZ]; NZ], nq: usize) -> Option<(f64, f64)> {
    if NZ == nq {
        return None;
    }
    let (_, a) = blocks(j, nq);
    let sv = a.singular_values();
    let lo = sv.iter().fold(f64::INFINITY, |m, x| m.min(*x));
    let hi = sv.iter().fold(0.0_f64, |m, x| m.max(*x));
    Some((lo, hi))
}
