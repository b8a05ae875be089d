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

pub use crate::kinds::Stability;

/// The stability verdict with the eigenvalues it was read from.
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityReport {
    /// The verdict.
    pub verdict: Stability,
    /// Eigenvalues of the constrained Hessian, ascending.
    pub eigenvalues: Vec<f64>,
}

/// Orthonormal basis of the null space of A (m × n): its rank r counts the
/// singular values above 10⁻¹⁰ σ_max, and the basis is the n − r
/// eigenvectors of AᵀA with the smallest eigenvalues. (Selecting
/// eigenvalues of AᵀA by a threshold instead misses null vectors whose
/// eigenvalues round-off leaves near 10⁻¹⁶ max.)
pub(crate) fn null_space(a: &DMatrix<f64>, n: usize) -> DMatrix<f64> {
    if a.nrows() == 0 {
        return DMatrix::identity(n, n);
    }
    let sv = a.clone().singular_values();
    let smax = sv.iter().fold(0.0_f64, |m, x| m.max(*x));
    let rank = sv.iter().filter(|&&x| x > 1e-10 * smax).count();
    let eig = SymmetricEigen::new(a.transpose() * a);
    let order = crate::linalg::order_by(eig.eigenvalues.as_slice());
    let cols = &order[..n - rank.min(n)];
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

/// The directions in q of the negative eigenvalues of the constrained
/// Hessian (each Z·φ, unit length, tangent to the constraints), with their
/// eigenvalues, most negative first.
pub fn descent_directions<const NZ: usize>(j: &[[f64; NZ]; NZ], nq: usize) -> Vec<(f64, Vec<f64>)> {
    let (h, a) = blocks(j, nq);
    let z = null_space(&a, nq);
    if z.ncols() == 0 {
        return Vec::new();
    }
    let eig = SymmetricEigen::new(z.transpose() * &h * &z);
    let scale = h.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let mut out: Vec<(f64, Vec<f64>)> = (0..eig.eigenvalues.len())
        .filter(|&k| eig.eigenvalues[k] < -1e-10 * scale)
        .map(|k| {
            let d = &z * eig.eigenvectors.column(k);
            // Unit length, its largest component positive (so that "the +
            // side" of a mode is the same whatever the eigensolver's sign).
            let big = d.iter().fold(0.0_f64, |m, x| if x.abs() > m.abs() { *x } else { m });
            let n = d.norm() * big.signum();
            (eig.eigenvalues[k], d.iter().map(|x| x / n).collect())
        })
        .collect();
    crate::linalg::sort_by_f64(&mut out, |x| x.0);
    out
}

/// The inertia (positive, negative) of a symmetric matrix by a
/// Bunch–Kaufman LDLᵀ factorization (symmetric pivoting with 1×1 and 2×2
/// pivots, α = (1 + √17)/8), or None when a pivot is not clearly nonzero
/// (below `rel` times max|a_ij|; a 2×2 pivot by its smaller eigenvalue's
/// size): then the matrix may be singular and the caller decides otherwise.
/// By Sylvester's law of inertia the signs of D are those of the
/// eigenvalues; a 2×2 pivot always has one of each sign.
pub fn inertia<const N: usize>(a: &[[f64; N]; N], rel: f64) -> Option<(usize, usize)> {
    let mut m = *a;
    let scale = crate::linalg::max_abs(0.0, a.as_flattened());
    if !scale.is_finite() || scale == 0.0 {
        return None;
    }
    let tiny = rel * scale;
    let alpha = (1.0 + 17f64.sqrt()) / 8.0;
    let swap = |m: &mut [[f64; N]; N], p: usize, q: usize| {
        if p != q {
            m.swap(p, q);
            for row in m.iter_mut() {
                row.swap(p, q);
            }
        }
    };
    let (mut pos, mut neg) = (0, 0);
    let mut k = 0;
    while k < N {
        let (mut lambda, mut r) = (0.0_f64, k);
        for i in k + 1..N {
            if m[i][k].abs() > lambda {
                lambda = m[i][k].abs();
                r = i;
            }
        }
        let akk = m[k][k].abs();
        let mut two = false;
        if akk < alpha * lambda {
            let sigma = (k..N).filter(|&i| i != r).fold(0.0_f64, |s, i| s.max(m[i][r].abs()));
            if akk * sigma >= alpha * lambda * lambda {
                // 1×1 pivot at k.
            } else if m[r][r].abs() >= alpha * sigma {
                swap(&mut m, k, r);
            } else {
                swap(&mut m, k + 1, r);
                two = true;
            }
        }
        if !two {
            let d = m[k][k];
            if !(d.abs() > tiny) {
                return None;
            }
            if d > 0.0 {
                pos += 1;
            } else {
                neg += 1;
            }
            for i in k + 1..N {
                let l = m[i][k] / d;
                for j in k + 1..=i {
                    m[i][j] -= l * m[j][k];
                    m[j][i] = m[i][j];
                }
            }
            k += 1;
        } else {
            let (a11, a21, a22) = (m[k][k], m[k + 1][k], m[k + 1][k + 1]);
            let det = a11 * a22 - a21 * a21;
            // The 2×2 pivot's smaller eigenvalue in size: |det| / its larger one.
            let big = 0.5 * (a11 + a22).abs() + (0.25 * (a11 - a22).powi(2) + a21 * a21).sqrt();
            if !(det.abs() > tiny * big) {
                return None;
            }
            if det < 0.0 {
                pos += 1;
                neg += 1;
            } else if a11 + a22 > 0.0 {
                pos += 2;
            } else {
                neg += 2;
            }
            for i in k + 2..N {
                let (x, y) = (m[i][k], m[i][k + 1]);
                let (p, q) = ((a22 * x - a21 * y) / det, (a11 * y - a21 * x) / det);
                for j in k + 2..=i {
                    m[i][j] -= p * m[j][k] + q * m[j][k + 1];
                    m[j][i] = m[i][j];
                }
            }
            k += 2;
        }
    }
    Some((pos, neg))
}

/// The verdict and the number of negative modes of the constrained Hessian
/// from the inertia of the symmetric KKT matrix alone, without an
/// eigen-decomposition: with Φᶜ_q of full rank, K = [[H, Φ_qᵀ], [Φ_q, 0]] has
/// exactly NM more negative and NM more positive eigenvalues than Zᵀ H Z
/// (Sylvester and Haynsworth). None, for the eigenvalue route, when a pivot
/// is not clearly nonzero (within 1e-7 of the matrix's scale: near a
/// critical point or a rank loss, where the eigenvalues decide).
pub fn fast_verdict<const NZ: usize>(j: &[[f64; NZ]; NZ], nq: usize) -> Option<(Stability, usize)> {
    let k: [[f64; NZ]; NZ] = std::array::from_fn(|r| std::array::from_fn(|c| 0.5 * (j[r][c] + j[c][r])));
    let (pos, neg) = inertia(&k, 1e-7)?;
    let nm = NZ - nq;
    if pos < nm || neg < nm {
        return None;
    }
    let n = neg - nm;
    let verdict = match n {
        0 => Stability::Stable,
        n if n % 2 == 1 => Stability::Unstable { negative: n },
        n => Stability::Undecided { negative: n },
    };
    Some((verdict, n))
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Symmetric matrices of random eigenvalues: the inertia from LDLᵀ
    /// is the count of eigenvalue signs.
    #[test]
    fn inertia_counts_eigenvalue_signs() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..2000 {
            let a: [[f64; 5]; 5] = {
                let mut a = [[0.0; 5]; 5];
                for r in 0..5 {
                    for c in 0..=r {
                        // Zero blocks like a KKT matrix's, sometimes.
                        let v = if r >= 3 && c >= 3 && rnd() > 0.0 { 0.0 } else { rnd() * 10f64.powf(2.0 * rnd()) };
                        a[r][c] = v;
                        a[c][r] = v;
                    }
                }
                a
            };
            let eig = SymmetricEigen::new(DMatrix::from_fn(5, 5, |r, c| a[r][c])).eigenvalues;
            let scale = crate::linalg::max_abs(0.0, a.as_flattened());
            if let Some((p, n)) = inertia(&a, 1e-7) {
                let (ep, en) = (eig.iter().filter(|&&e| e > 0.0).count(), eig.iter().filter(|&&e| e < 0.0).count());
                assert_eq!((p, n), (ep, en), "{a:?}: eigenvalues {eig:?}");
            } else {
                // Declined only near singular matrices.
                assert!(eig.iter().any(|e| e.abs() < 1e-3 * scale), "{a:?}: {eig:?}");
            }
        }
    }

    /// Random dense KKT matrices (Φ_q of full rank, not axis-aligned):
    /// the constrained Hessian's negative eigenvalues are K's minus NM, by
    /// both routes.
    #[test]
    fn dense_kkt_matrices_both_routes_count_k_minus_nm() {
        let mut seed = 777u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let (mut unstable, mut checked) = (0, 0);
        for _ in 0..3000 {
            let mut j = [[0.0; 5]; 5];
            for r in 0..3 {
                for c in 0..=r {
                    let v = 3.0 * rnd();
                    j[r][c] = v;
                    j[c][r] = v;
                }
            }
            for r in 3..5 {
                for c in 0..3 {
                    let v = rnd();
                    j[r][c] = v;
                    j[c][r] = v;
                }
            }
            let k = DMatrix::from_fn(5, 5, |r, c| j[r][c]);
            let eig = SymmetricEigen::new(k).eigenvalues;
            if eig.iter().any(|e| e.abs() < 1e-6) {
                continue;
            }
            let neg_k = eig.iter().filter(|&&e| e < 0.0).count();
            let expected = neg_k - 2;
            let slow = classify(&j, 3);
            assert_eq!(slow.eigenvalues.len(), 1, "one free direction: {j:?}");
            assert_eq!(slow.eigenvalues.iter().filter(|&&e| e < 0.0).count(), expected, "{j:?}");
            if let Some((_, n)) = fast_verdict(&j, 3) {
                assert_eq!(n, expected, "{j:?}");
            }
            unstable += usize::from(expected > 0);
            checked += 1;
        }
        assert!(checked > 2000 && unstable > 300, "{checked} checked, {unstable} unstable");
    }

    #[test]
    fn fast_verdict_agrees_with_the_eigenvalues_of_the_constrained_hessian() {
        // H = diag(2, −1, 3), one constraint q2 = 0 removes the negative mode.
        let j = [[2.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.0, 0.0, 3.0, 0.0], [0.0, 1.0, 0.0, 0.0]];
        assert_eq!(fast_verdict(&j, 3), Some((Stability::Stable, 0)));
        assert_eq!(classify(&j, 3).verdict, Stability::Stable);
        // The same H unconstrained (a multiplier-free 3 × 3): one negative mode.
        let h = [[2.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 3.0]];
        assert_eq!(fast_verdict(&h, 3), Some((Stability::Unstable { negative: 1 }, 1)));
        // A singular one is declined.
        let s = [[1.0, 0.0], [0.0, 0.0]];
        assert_eq!(fast_verdict(&s, 2), None);
    }
}
