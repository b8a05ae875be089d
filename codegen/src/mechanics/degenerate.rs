//! Build-time rejection of mechanisms whose equilibrium system is singular
//! for every configuration, so that the mistake shows at the model's line
//! instead of as a singular matrix at run time:
//!
//! - a constraint that involves no free coordinate, or repeats the
//!   conditions of the constraints before it (its rows of Φᶜ_q are linearly
//!   dependent on theirs in every configuration);
//! - a free coordinate that nothing holds: neither the amended potential
//!   (beyond a constant force) nor any constraint depends on it, so its row of
//!   the Hessian and its column of Φᶜ_q vanish.
//!
//! The tests are numeric, at a few fixed pseudo-random configurations and
//! spin rates: a property that holds at all of them holds generically (the
//! rank of a matrix of analytic functions is maximal almost everywhere), and
//! a dependence that cancels (sin² + cos²) need not simplify symbolically.

use crate::diag::Diagnostic;
use crate::expr::{eval_all, ExprId, SymId};
use crate::schema::{CoordKind, Model};

/// Configurations tried.
const TRIALS: usize = 4;

/// `jacobian` and `magnitude` are the KKT Jacobian and its entries'
/// magnitude bounds: at λ = 0 its upper-left block is the Hessian of V_eff
/// and its lower-left block Φᶜ_q, so the test costs no symbolic work.
pub fn check(
    model: &mut Model,
    jacobian: &[Vec<ExprId>],
    magnitude: &[Vec<ExprId>],
    q_coords: &[usize],
    lambda: &[SymId],
) -> Result<(), Vec<Diagnostic>> {
    let nq = q_coords.len();
    let nm = lambda.len();
    // Roots: the Hessian of V_eff (row-major), Φ_q (row-major), then the
    // magnitudes of the same entries: an entry counts as zero where it
    // cancels to round-off of its own terms (no mixing of units across
    // coordinates, as a scale taken over all entries would).
    let mut roots = Vec::with_capacity(2 * (nq * nq + nm * nq));
    for m in [jacobian, magnitude] {
        for row in &m[..nq] {
            roots.extend_from_slice(&row[..nq]);
        }
        for row in &m[nq..nq + nm] {
            roots.extend_from_slice(&row[..nq]);
        }
    }
    let mut rand = crate::sample::uniform(0xD1B5_4A32_D192_ED03);
    let mut held = vec![false; nq];
    let mut independent = vec![false; nm];
    let mut involved = vec![false; nm];
    for _ in 0..TRIALS {
        let mut vals = model.nominal_symbols();
        for c in &model.coords {
            vals[c.sym.0 as usize] = match c.kind {
                CoordKind::Angle => (2.0 * rand() - 1.0) * 3.0,
                CoordKind::Length => c.initial + (2.0 * rand() - 1.0) * (0.5 * c.initial.abs() + 0.1),
            };
        }
        vals[model.omega.0 as usize] = 0.5 + 2.0 * rand();
        for l in lambda {
            vals[l.0 as usize] = 0.0;
        }
        let r = eval_all(&model.pool, &roots, &vals);
        if let Some(k) = r[..nq * nq + nm * nq].iter().position(|v| !v.is_finite()) {
            // Overflow (or a division by zero) in the model's values, not a
            // missing spring: say so, not "nothing holds".
            let what = if k < nq * nq { "the Hessian of the amended potential" } else { "the constraint Jacobian" };
            if let Some((path, size)) = model.largest_value.clone().filter(|(_, v)| *v > 1e100) {
                return Err(vec![model.diag_at(
                    &path,
                    format!("this value is {size:e} in size, and {what} overflows f64 at sample configurations ({}), expected values of a physical size (below about 1e100)", r[k]),
                )]);
            }
            return Err(vec![model.diag_at(
                "",
                format!("{what} is not finite at sample configurations near the nominal parameters ({}), expected values whose products stay within f64 (a parameter of 1e308, or a division by zero?)", r[k]),
            )]);
        }
        let (values, mag) = r.split_at(nq * nq + nm * nq);
        let (hess, jac) = values.split_at(nq * nq);
        let (mag_h, mag_j) = mag.split_at(nq * nq);
        let nonzero = |v: f64, m: f64| v.abs() > 1e-12 * m;
        for i in 0..nq {
            let h_row = (0..nq).any(|j| nonzero(hess[i * nq + j], mag_h[i * nq + j]));
            let j_col = (0..nm).any(|k| nonzero(jac[k * nq + i], mag_j[k * nq + i]));
            held[i] |= h_row || j_col;
        }
        // Incremental Gram–Schmidt on the rows of Φ_q, each row in its own
        // units (scaled by its largest entry).
        let mut basis: Vec<Vec<f64>> = Vec::new();
        for k in 0..nm {
            let mut row = jac[k * nq..(k + 1) * nq].to_vec();
            let row_involved = (0..nq).any(|j| nonzero(jac[k * nq + j], mag_j[k * nq + j]));
            involved[k] |= row_involved;
            let top = row.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            if top > 0.0 {
                row.iter_mut().for_each(|x| *x /= top);
            }
            let norm0 = row.iter().map(|x| x * x).sum::<f64>().sqrt();
            for b in &basis {
                let dot: f64 = row.iter().zip(b).map(|(x, y)| x * y).sum();
                for (x, y) in row.iter_mut().zip(b) {
                    *x -= dot * y;
                }
            }
            let norm = row.iter().map(|x| x * x).sum::<f64>().sqrt();
            if norm > 1e-9 * norm0.max(1e-300) && row_involved {
                independent[k] = true;
                basis.push(row.iter().map(|x| x / norm).collect());
            }
        }
    }
    let mut diags = Vec::new();
    let owners: Vec<(usize, String)> = model
        .constraints
        .iter()
        .enumerate()
        .flat_map(|(ci, c)| c.multiplier_names().into_iter().map(move |m| (ci, m)))
        .collect();
    let mut reported = vec![false; model.constraints.len()];
    for k in 0..nm {
        let (ci, _) = &owners[k];
        if independent[k] || reported[*ci] {
            continue;
        }
        reported[*ci] = true;
        let c = &model.constraints[*ci];
        let message = if involved[k] {
            format!("constraint `{}` repeats conditions of the constraints before it (its equations depend linearly on theirs in every configuration), expected independent constraints", c.name)
        } else {
            format!("constraint `{}` does not depend on any free coordinate, expected a constraint between points that the coordinates move", c.name)
        };
        diags.push(at(model, &format!("{}.name", c.path), message));
    }
    for (i, &ci) in q_coords.iter().enumerate() {
        if held[i] {
            continue;
        }
        let c = &model.coords[ci];
        let path = format!("joints[{}]", c.joint);
        diags.push(
            at(model, &format!("{path}.name"), format!("nothing holds coordinate `{}`: neither the amended potential (beyond a constant force) nor any constraint depends on it, so it has no equilibrium or only a neutral one, expected a spring, a constraint or a centrifugal effect acting on it", c.name))
                .with_hint("a prismatic joint along the spin axis needs a spring or a constraint; a joint whose child carries no mass needs one too"),
        );
    }
    if diags.is_empty() {
        Ok(())
    } else {
        Err(crate::diag::finish(diags, &model.source))
    }
}

/// A diagnostic at `path` without its source line (attached once for all
/// by [`crate::diag::finish`]).
fn at(model: &Model, path: &str, message: String) -> Diagnostic {
    let pos = model.index.value(path);
    Diagnostic::new(&model.file, pos.line, pos.column, message)
}
