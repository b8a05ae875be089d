//! `spintol least-sigma`: the speed in a range at which an output's
//! combined first-order σ under the tolerances is least.

use crate::cli::args::{parse_range, LeastSigmaArgs};
use crate::cli::common::{
    domain_warnings, emit, run_error, study, tolerance_list, with_tolerances, CliError, CliResult,
};
use crate::cli::json::{tolerances_used, LeastSigmaJson, ToleranceUsedJson};
use crate::cli::table::{num, plain};
use spintol::StopReason;
use spintol::{MinSigma, ModelInfo, Response, ScalarResidual};

/// Runs `spintol least-sigma` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &LeastSigmaArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = with_tolerances(study(m, &a.model, lo)?, &a.tol)?;
    let r = M::INFO.response(&a.output).map_err(|e| CliError::Usage(e.to_string()))?;
    if st.tolerances().active().is_empty() {
        let names = M::INFO.param_names();
        return Err(CliError::Usage(format!(
            "no toleranced parameter: give --tol NAME=T[%] (parameters of `{}`: {})",
            M::NAME,
            names.join(", ")
        )));
    }
    let found =
        st.min_sigma_speed(&a.output, lo..=hi, a.samples).map_err(|e| run_error("least-σ search failed", &e))?;
    let warnings = domain_warnings(&st);
    let tolerances =
        (tolerance_list::<M, NZ, NP>(st.tolerances()), tolerances_used::<M, NZ, NP>(st.tolerances(), st.params()));
    report(&M::INFO, a, (lo, hi), r, &found, tolerances, warnings)
}

/// The JSON and the text of a least-σ search (compiled once for every
/// model).
fn report(
    info: &ModelInfo,
    a: &LeastSigmaArgs,
    (lo, hi): (f64, f64),
    r: Response,
    found: &MinSigma,
    (list, used): (String, Vec<ToleranceUsedJson>),
    warnings: Vec<String>,
) -> CliResult {
    let (name, unit) = (info.response_name(r), info.response_unit(r));
    let complete = matches!(found.stop, StopReason::LeftRange { .. }) && found.turned_at.is_none();
    let doc = LeastSigmaJson {
        model: info.name,
        output: name.clone(),
        omega_range_rad_s: [lo, hi],
        tolerances: used,
        omega_rad_s: found.omega,
        sigma_first_order: found.sigma,
        unit,
        trace_stop: found.stop.to_string(),
        whole_range_searched: complete,
        identically_zero: found.identically_zero,
        warnings: warnings.clone(),
    };
    let mut text = format!(
        "{}: least first-order σ of {} for Ω in [{}, {}] rad/s\ntolerances: {}\n\nΩ = {} rad/s, σ({}) = {} {unit}\n",
        info.name,
        name,
        plain(lo),
        plain(hi),
        list,
        num(found.omega, 10),
        name,
        num(found.sigma, 4)
    );
    if found.identically_zero {
        text = format!(
            "{}: σ of {} is zero all along the branch for Ω in [{}, {}] rad/s: the tolerances ({}) do not act on it, no speed is preferred\n",
            info.name,
            name,
            plain(lo),
            plain(hi),
            list
        );
    }
    if let Some(w) = found.turned_at {
        text.push_str(&format!(
            "warning: the branch turns back near Ω = {} rad/s (a fold); the search covered the part of the branch before it\n",
            num(w, 6)
        ));
    } else if !complete {
        text.push_str(&format!("warning: only part of the range was searched: {}\n", found.stop));
    }
    for w in &warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    emit(a.model.json, &doc, text)
}
