//! `spintol critical`: every critical (bifurcation) speed in a range, from
//! the traced branch and, for a state at rest, the linearized problem.

use crate::cli::args::{parse_range, CriticalArgs};
use crate::cli::commands::scatter::{self, Tolerated};
use crate::cli::common::{emit, run_error, study, with_tolerances, CliResult};
use crate::cli::json::{CriticalJson, CriticalPointJson, DisagreementJson};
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
    let tolerances = match &tst {
        Some(t) => {
            let found_scatter = t
                .critical_scatter(&found, scatter::samples(&a.scatter)?)
                .map_err(|e| run_error("scatter of the critical speeds", &e))?;
            let title = format!("{}: critical speed under the tolerances", M::NAME);
            Some(Tolerated::of(t, &found_scatter, a.scatter.plot.as_deref(), &title)?)
        }
        None => None,
    };
    let view = Found {
        linearized: &found.linearized,
        on_branch: found.on_branch.iter().map(|b| (b.omega, b.omega_error, b.kind, b.fold_indicator)).collect(),
        stop: found.stop.to_string(),
        disagreements: &found.disagreements,
        from_rest_state: found.from_rest_state,
        start_is_zero: found.start.iter().all(|&x| x == 0.0),
    };
    report(&M::INFO, a, (lo, hi), (guessed, at_rest), &view, tolerances)
}

/// What the search found, with the sizes erased (the report below is
/// compiled once for every model).
struct Found<'a> {
    linearized: &'a Option<Vec<f64>>,
    /// (Ω, its error, kind, fold indicator) of each critical point on the
    /// traced branch.
    on_branch: Vec<(f64, f64, spintol::BifurcationKind, f64)>,
    stop: String,
    disagreements: &'a [(f64, &'static str)],
    from_rest_state: bool,
    start_is_zero: bool,
}

fn report(
    info: &spintol::ModelInfo,
    a: &CriticalArgs,
    (lo, hi): (f64, f64),
    (guessed, at_rest): (bool, bool),
    found: &Found,
    tol: Option<Tolerated>,
) -> CliResult {
    let (rows_json, list, used, active) = Tolerated::parts(tol);
    let doc = CriticalJson {
        model: info.name,
        omega_range_rad_s: [lo, hi],
        from_linearized_problem: found.linearized.clone(),
        on_traced_branch: found
            .on_branch
            .iter()
            .map(|&(omega_rad_s, omega_error_rad_s, kind, fold_indicator)| CriticalPointJson {
                omega_rad_s,
                omega_error_rad_s,
                kind: kind.label(),
                fold_indicator,
            })
            .collect(),
        branch_start: match (guessed, at_rest, found.from_rest_state) {
            (false, true, true) if found.start_is_zero => "z = 0",
            (false, true, _) => "q = 0 (the multipliers balancing it)",
            (true, _, true) => "--guess (an equilibrium at every Ω)",
            (true, _, false) => "--guess",
            (false, false, _) => "model initial guess",
        },
        trace_stop: found.stop.clone(),
        disagreements: found
            .disagreements
            .iter()
            .map(|&(omega_rad_s, found_only_by)| DisagreementJson { omega_rad_s, found_only_by })
            .collect(),
        scatter: rows_json.clone(),
        tolerances: used,
    };
    let mut text = format!("{}: critical speeds in [{}, {}] rad/s\n\n", info.name, plain(lo), plain(hi));
    if let Some(l) = found.linearized {
        text.push_str(&format!(
            "linearized about {} (K φ = Ω² G φ): {}\n",
            match (guessed, at_rest) {
                (true, _) => "the guess",
                (false, true) if found.start_is_zero => "z = 0",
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
    let rows: Vec<Vec<String>> = found.on_branch.iter().map(|b| vec![located(b.0, b.1), b.2.label().into()]).collect();
    if rows.is_empty() {
        text.push_str("no critical point on the traced branch\n");
    } else {
        text.push_str(&format!("on the traced branch:\n{}", table(&["Ω [rad/s]", "kind"], &rows)));
    }
    text.push_str(&format!("trace: {}\n", found.stop));
    if let (Some(list), Some(rows_json)) = (&list, &rows_json) {
        text.push_str(&format!("tolerances: {list}"));
        if rows_json.is_empty() {
            text.push_str("\nno scatter: the traced branch is not an Ω-independent rest state with linearized critical speeds in the range, and it has no fold\n");
        } else {
            text.push_str(&scatter::text(info, "Ω_c", rows_json, &active));
        }
    }
    for (w, by) in found.disagreements {
        text.push_str(&format!("disagreement: Ω = {} rad/s is found only by the {by}\n", num(*w, 10)));
    }
    emit(a.model.json, &doc, text)
}
