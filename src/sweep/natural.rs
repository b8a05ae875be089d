//! Natural continuation in Ω: a solve at each speed of a grid, warm-started
//! from the previous equilibrium with the tangent predictor dz/dΩ. Cheaper
//! than arclength continuation where the branch has no fold.

use crate::error::Error;
use crate::model::Model;
use crate::solve::{solve, Equilibrium, Settings};

/// The branch followed by natural continuation: the equilibrium at each Ω
/// in `omegas`, warm-started from the previous one with the tangent
/// predictor dz/dΩ. None where the solve failed (the sweep goes on from the
/// last good point).
pub fn natural_sweep<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omegas: &[f64],
    settings: &Settings,
) -> Vec<Option<Equilibrium<NZ, NP>>> {
    let mut out = Vec::with_capacity(omegas.len());
    let mut last: Option<(Equilibrium<NZ, NP>, [f64; NZ])> = None;
    for &w in omegas {
        let guess = match &last {
            Some((e, dzdw)) => std::array::from_fn(|i| e.z[i] + dzdw[i] * (w - e.omega)),
            None => *z0,
        };
        let r = solve(m, &guess, b, w, settings).or_else(|_| match &last {
            Some((e, _)) => solve(m, &e.z, b, w, settings),
            None => Err(Error::NoEquilibriumInRange { omega_min: w, omega_max: w }),
        });
        match r {
            Ok(e) => {
                // The tangent predictor needs ∂z/∂Ω only.
                let dzdw = crate::sensitivity::dz_domega(m, &e);
                last = Some((e.clone(), dzdw));
                out.push(Some(e));
            }
            Err(_) => out.push(None),
        }
    }
    out
}
