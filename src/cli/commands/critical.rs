//! `spintol critical`: every critical (bifurcation) speed in a range, from
//! the traced branch and, for a state at rest, the linearized problem.

use crate::cli::args::{parse_range, CriticalArgs};
use crate::cli::common::{emit, run_error, study, CliResult};
use crate::cli::json::{CriticalJson, CriticalPointJson, DisagreementJson};
use crate::cli::table::{located, num, plain, table};
use spintol::model::Model;

/// Runs `spintol critical` on model `m`.
pub fn run<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &CriticalArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    // The Ω-independent equilibrium z = 0 (a hanging state), if it is one
    // and no --guess is given; otherwise the branch through the guess.
    let guessed = !a.model.guess.is_empty();
    let found = st
        .critical_speeds(lo, hi, !guessed)
        .map_err(|e| run_error(&format!("no equilibrium to follow from Ω = {lo} rad/s"), &e))?;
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
    for (w, by) in &found.disagreements {
        text.push_str(&format!("disagreement: Ω = {} rad/s is found only by the {by}\n", num(*w, 10)));
    }
    emit(a.model.json, &doc, text)
}
