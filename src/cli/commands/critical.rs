//! `spintol critical`: every critical (bifurcation) speed in a range, from
//! the traced branch and, for a state at rest, the linearized problem.

use crate::cli::args::{parse_range, CriticalArgs};
use crate::cli::commands::scatter;
use crate::cli::common::{emit, run_error, study, tolerance_list, with_tolerances, CliResult};
use crate::cli::json::{tolerances_used, CriticalJson, CriticalPointJson, DisagreementJson};
use crate::cli::table::{located, num, plain, table};
use spintol::model::ScalarResidual;

/// Runs `spintol critical` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &CriticalArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    // The Ω-independent equilibrium z = 0 (a hanging state), if it is one
    // and no --guess is given; otherwise the branch through the guess.
    let guessed = !a.model.guess.is_empty();
    let found = st
        .critical_speeds(lo, hi, !guessed)
        .map_err(|e| run_error(&format!("no equilibrium to follow from Ω = {} rad/s", plain(lo)), &e))?;
    // With tolerances: how each critical speed moves with the parameters —
    // the linearized ones from the crossing of J's zero eigenvalue at the
    // rest state, folds of the traced branch from the fold condition.
    let with_tol = !a.scatter.tol.tol.is_empty();
    let tst = if with_tol { Some(with_tolerances(st.clone(), &a.scatter.tol)?) } else { None };
    let mut scat = Vec::new();
    if let Some(t) = &tst {
        let mut rest: [f64; NZ] = if guessed { st.guess } else { [0.0; NZ] };
        let mut lin = found.linearized.clone().unwrap_or_default();
        // A guess that is not itself the rest state may still lead to one
        // (a pendulum guessed off the vertical settles on it at low speed):
        // the equilibrium at the range's start, if Ω-independent.
        if found.linearized.is_none() {
            if let Ok(e) = st.clone().at(lo).equilibrium() {
                if let Ok(speeds) = spintol::sweep::critical::critical_speeds_in(&t.model, &e.z, &t.params, (lo, hi)) {
                    rest = e.z;
                    lin = speeds;
                }
            }
        }
        // Critical points of the traced branch that the linearized problem
        // does not give (a state at rest whose J is not K − Ω² G, such as a
        // rotor at a fixed rate): moved along their own state.
        let close = |w: f64, e: &spintol::sweep::Bifurcation<NZ>| {
            (e.omega - w).abs() <= (1e-6 * e.omega.abs().max(w.abs())).max(2.0 * e.omega_error)
        };
        let traced: Vec<&spintol::sweep::Bifurcation<NZ>> = found
            .on_branch
            .iter()
            .filter(|e| {
                matches!(
                    e.kind,
                    spintol::sweep::BifurcationKind::Pitchfork | spintol::sweep::BifurcationKind::Transcritical
                ) && !lin.iter().any(|&w| close(w, e))
            })
            .collect();
        let total = lin.len()
            + traced.len()
            + found.on_branch.iter().filter(|b| b.kind == spintol::sweep::BifurcationKind::Fold).count();
        for (i, &w) in lin.iter().enumerate() {
            let g = spintol::design::critical_speed_gradient(&t.model, &rest, &t.params, w);
            let settings = spintol::solve::Settings::default();
            let mc = scatter::recompute(&t.tolerances, &t.params, &a.scatter, |p| {
                // The rest state at the sample (it moves with b unless it is z = 0).
                // Re-solved at each sample unless it is the b-independent z = 0.
                let zr =
                    if rest != [0.0; NZ] { spintol::solve::solve(&t.model, &rest, p, 0.0, &settings)?.z } else { rest };
                // A sample whose rates are no longer proportional to Ω (a
                // rotor's rate toleranced about 0) has no K − Ω² G problem:
                // Newton on its critical eigenvalue from the nominal speed.
                match spintol::sweep::critical::critical_speeds_in(&t.model, &zr, p, (f64::MIN, f64::MAX)) {
                    Ok(speeds) => speeds
                        .into_iter()
                        .min_by(|x, y| (x - w).abs().total_cmp(&(y - w).abs()))
                        .ok_or(spintol::Error::NoEquilibriumInRange { omega_min: w, omega_max: w }),
                    Err(_) => spintol::sweep::critical::critical_speed_near(&t.model, &zr, p, w),
                }
            })?;
            let xs = mc.as_ref().map(|m| m.0.clone());
            let mut row = scatter::scatter_of::<M, NZ, NP>(
                w,
                g,
                "crossing of the KKT matrix's zero eigenvalue at the rest state (exact second derivatives)",
                &t.tolerances,
                mc,
            );
            if let (Some(path), Some(xs)) = (&a.scatter.plot, xs) {
                let file = scatter::numbered(path, i, total);
                scatter::histogram(
                    &file,
                    &format!("{}: critical speed under the tolerances", M::NAME),
                    &xs,
                    w,
                    row.sigma_first_order_rad_s,
                )?;
                row.histogram = Some(file);
            }
            scat.push(row);
        }
        for (i, e) in traced.iter().enumerate() {
            let g = spintol::design::critical_speed_gradient(&t.model, &e.z, &t.params, e.omega);
            let settings = spintol::solve::Settings::default();
            let mc = match &g {
                Ok(_) => scatter::recompute(&t.tolerances, &t.params, &a.scatter, |p| {
                    let zr = spintol::solve::solve(&t.model, &e.z, p, 0.0, &settings)?.z;
                    spintol::sweep::critical::critical_speed_near(&t.model, &zr, p, e.omega)
                })?,
                Err(_) => None,
            };
            let xs = mc.as_ref().map(|m| m.0.clone());
            let mut row = scatter::scatter_of::<M, NZ, NP>(
                e.omega,
                g,
                &format!("{} of the traced branch on a state at rest: crossing of the KKT matrix's zero eigenvalue (exact second derivatives)", e.kind.label()),
                &t.tolerances,
                mc,
            );
            if let (Some(path), Some(xs)) = (&a.scatter.plot, xs) {
                let file = scatter::numbered(path, lin.len() + i, total);
                scatter::histogram(
                    &file,
                    &format!("{}: critical speed under the tolerances", M::NAME),
                    &xs,
                    e.omega,
                    row.sigma_first_order_rad_s,
                )?;
                row.histogram = Some(file);
            }
            scat.push(row);
        }
        for b in found.on_branch.iter().filter(|b| b.kind == spintol::sweep::BifurcationKind::Fold) {
            let g = spintol::design::fold_speed_gradient(&t.model, &b.z, &t.params, b.omega);
            scat.push(scatter::scatter_of::<M, NZ, NP>(
                b.omega,
                g,
                "fold condition ψᵀF_b db + ψᵀF_Ω dΩ = 0 (no Monte Carlo: only linearized speeds are recomputed)",
                &t.tolerances,
                None,
            ));
        }
    }
    let doc = CriticalJson {
        model: M::NAME,
        omega_range_rad_s: [lo, hi],
        from_linearized_problem: found.linearized.clone(),
        on_traced_branch: found
            .on_branch
            .iter()
            .map(|b| CriticalPointJson {
                omega_rad_s: b.omega,
                omega_error_rad_s: b.omega_error,
                kind: b.kind.label(),
                fold_indicator: b.fold_indicator,
            })
            .collect(),
        branch_start: match (guessed, found.from_rest_state) {
            (false, true) => "z = 0",
            (true, true) => "--guess (an equilibrium at every Ω)",
            (true, false) => "--guess",
            (false, false) => "model initial guess",
        },
        trace_stop: found.stop.to_string(),
        disagreements: found
            .disagreements
            .iter()
            .map(|&(omega_rad_s, found_only_by)| DisagreementJson { omega_rad_s, found_only_by })
            .collect(),
        scatter: tst.as_ref().map(|_| scat.clone()),
        tolerances: tst.as_ref().map(|t| tolerances_used::<M, NZ, NP>(&t.tolerances, &t.params)),
    };
    let mut text = format!("{}: critical speeds in [{}, {}] rad/s\n\n", M::NAME, plain(lo), plain(hi));
    if let Some(l) = &found.linearized {
        text.push_str(&format!(
            "linearized about {} (K φ = Ω² G φ): {}\n",
            if guessed { "the guess" } else { "z = 0" },
            if l.is_empty() {
                "none".to_string()
            } else {
                l.iter().map(|w| num(*w, 10)).collect::<Vec<_>>().join(", ")
            }
        ));
    }
    let rows: Vec<Vec<String>> =
        found.on_branch.iter().map(|b| vec![located(b.omega, b.omega_error), b.kind.label().into()]).collect();
    if rows.is_empty() {
        text.push_str("no critical point on the traced branch\n");
    } else {
        text.push_str(&format!("on the traced branch:\n{}", table(&["Ω [rad/s]", "kind"], &rows)));
    }
    text.push_str(&format!("trace: {}\n", found.stop));
    if let Some(t) = &tst {
        text.push_str(&format!("tolerances: {}", tolerance_list::<M, NZ, NP>(&t.tolerances)));
        if scat.is_empty() {
            text.push_str("\nno scatter: the traced branch is not an Ω-independent rest state with linearized critical speeds in the range, and it has no fold\n");
        } else {
            text.push_str(&scatter::text::<M, NZ, NP>("Ω_c", &scat, &t.tolerances));
        }
    }
    for (w, by) in &found.disagreements {
        text.push_str(&format!("disagreement: Ω = {} rad/s is found only by the {by}\n", num(*w, 10)));
    }
    emit(a.model.json, &doc, text)
}
