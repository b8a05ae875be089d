//! `spintol verify`: the exact-derivative check of every generated function
//! of a model (or of every compiled-in model), and golden values.

use crate::cli::args::VerifyArgs;
use crate::cli::common::{CliError, CliResult};
use crate::cli::json::{FunctionCheckJson, VerifyJson};
use spintol::model::Model;
use spintol::verify::{check, compare_golden, golden_values, VerifyReport, VerifySettings};

/// Checks model `m` and, with `--golden`, writes or compares its golden
/// values; the report and the golden outcome.
pub fn run_one<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    a: &VerifyArgs,
) -> Result<(VerifyReport, Option<String>), CliError> {
    let mut settings = VerifySettings::default();
    settings.seed = a.seed;
    let report = check(&m, &settings);
    let golden = match &a.golden {
        None => None,
        Some(path) => {
            let now = golden_values(&m);
            if a.bless {
                std::fs::write(path, &now).map_err(|e| CliError::Run(format!("cannot write {path}: {e}")))?;
                Some(format!("golden values of `{}` written to {path} ({} values)", M::NAME, now.lines().count()))
            } else {
                let expected = std::fs::read_to_string(path)
                    .map_err(|e| CliError::Usage(format!("cannot read {path}: {e} (write it first with --bless)")))?;
                let c = compare_golden(&expected, &now, 1e-13);
                if c.passed() {
                    Some(format!("golden values of `{}`: {} values match {path} to 1e-13", M::NAME, c.compared))
                } else {
                    let shown: Vec<&String> = c.mismatches.iter().take(20).collect();
                    return Err(CliError::Run(format!(
                        "golden values of `{}` differ from {path} in {} of {} values: {}{}",
                        M::NAME,
                        c.mismatches.len(),
                        c.compared,
                        shown.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("; "),
                        if c.mismatches.len() > shown.len() { "; ..." } else { "" }
                    )));
                }
            }
        }
    };
    Ok((report, golden))
}

/// JSON of one report.
pub fn json(r: &VerifyReport) -> VerifyJson {
    VerifyJson {
        model: r.model,
        passed: r.passed(),
        points: r.points,
        functions: r
            .functions
            .iter()
            .map(|f| FunctionCheckJson {
                function: f.function,
                worst_error: f.worst_error,
                tolerance: f.tolerance,
                comparisons: f.comparisons,
                passed: f.passed(),
                at: f.at.as_ref().map(|p| format!("{} (Ω = {} rad/s), {}", p.label, p.omega, p.entry)),
                non_finite: f.non_finite.clone(),
            })
            .collect(),
        notes: r.notes.clone(),
    }
}

/// Prints the reports and fails (exit 1) if any did.
pub fn finish(reports: Vec<(VerifyReport, Option<String>)>, as_json: bool) -> CliResult {
    if as_json {
        let docs: Vec<VerifyJson> = reports.iter().map(|(r, _)| json(r)).collect();
        crate::cli::common::emit(true, &docs, String::new())?;
    } else {
        for (r, g) in &reports {
            out!("{r}");
            if let Some(g) = g {
                outln!("{g}");
            }
            outln!("");
        }
    }
    let failed: Vec<&str> = reports.iter().filter(|(r, _)| !r.passed()).map(|(r, _)| r.model).collect();
    if failed.is_empty() {
        Ok(())
    } else {
        Err(CliError::Run(format!("generated functions of {} disagree with their references", failed.join(", "))))
    }
}
