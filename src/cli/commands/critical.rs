//! `spintol critical`: every critical (bifurcation) speed in a range, from
//! the traced branch and, for a state at rest, the linearized problem.

use crate::cli::args::{parse_range, CriticalArgs};
use crate::cli::commands::scatter;
use crate::cli::common::{emit, run_error, study, tolerance_list, with_tolerances, CliResult};
use crate::cli::json::{tolerances_used, CriticalJson, CriticalPointJson, DisagreementJson};
use crate::cli::table::{located, num, plain, table};
use spintol::ScalarResidual;

/// Runs `spintol critical` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &CriticalArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    // Without --guess, the state at rest (q = 0 with the multipliers that
    // balance it) if it is an equilibrium at every Ω with a linearized
    // problem, else the model's initial guess; with one, the branch through
    // the guess.
    let guessed = !a.model.guess.is_empty();
    let rest = (!guessed).then(|| st.clone().with_rest_guess().ok()).flatten();
    let (st, at_rest) = match rest.filter(|r| r.linearized_critical_speeds().is_ok()) {
        Some(rest) => (rest, true),
        None => (st, false),
    };
    let found = st
        .critical_speeds(lo..=hi)
        .map_err(|e| run_error(&format!("no equilibrium to follow from Ω = {} rad/s", plain(lo)), &e))?;
    // With tolerances: how each critical speed moves with the parameters —
    // the linearized ones from the crossing of J's zero eigenvalue at the
    // rest state, folds of the traced branch from the fold condition.
    let with_tol = !a.scatter.tol.tol.is_empty();
    let tst = if with_tol { Some(with_tolerances(st.clone(), &a.scatter.tol)?) } else { None };
    let scat = match &tst {
        Some(t) => {
            let found_scatter = t
                .critical_scatter(&found, scatter::samples(&a.scatter)?)
                .map_err(|e| run_error("scatter of the critical speeds", &e))?;
            let title = format!("{}: critical speed under the tolerances", M::NAME);
            scatter::rows::<M, NZ, NP>(&found_scatter, a.scatter.plot.as_deref(), &title)?
        }
        None => Vec::new(),
    };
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
        branch_start: match (guessed, at_rest, found.from_rest_state) {
            (false, true, true) if found.start.iter().all(|&x| x == 0.0) => "z = 0",
            (false, true, _) => "q = 0 (the multipliers balancing it)",
            (true, _, true) => "--guess (an equilibrium at every Ω)",
            (true, _, false) => "--guess",
            (false, false, _) => "model initial guess",
        },
        trace_stop: found.stop.to_string(),
        disagreements: found
            .disagreements
            .iter()
            .map(|&(omega_rad_s, found_only_by)| DisagreementJson { omega_rad_s, found_only_by })
            .collect(),
        scatter: tst.as_ref().map(|_| scat.clone()),
        tolerances: tst.as_ref().map(|t| tolerances_used::<M, NZ, NP>(t.tolerances(), t.params())),
    };
    let mut text = format!("{}: critical speeds in [{}, {}] rad/s\n\n", M::NAME, plain(lo), plain(hi));
    if let Some(l) = &found.linearized {
        text.push_str(&format!(
            "linearized about {} (K φ = Ω² G φ): {}\n",
            match (guessed, at_rest) {
                (true, _) => "the guess",
                (false, true) if found.start.iter().all(|&x| x == 0.0) => "z = 0",
                (false, true) => "q = 0",
                (false, false) => "the model's initial guess",
            },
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
        text.push_str(&format!("tolerances: {}", tolerance_list::<M, NZ, NP>(t.tolerances())));
        if scat.is_empty() {
            text.push_str("\nno scatter: the traced branch is not an Ω-independent rest state with linearized critical speeds in the range, and it has no fold\n");
        } else {
            text.push_str(&scatter::text::<M, NZ, NP>("Ω_c", &scat, t.tolerances()));
        }
    }
    for (w, by) in &found.disagreements {
        text.push_str(&format!("disagreement: Ω = {} rad/s is found only by the {by}\n", num(*w, 10)));
    }
    emit(a.model.json, &doc, text)
}
