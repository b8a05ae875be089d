//! `spintol verify`: the exact-derivative check of every generated function
//! of a model (or of every compiled-in model), and golden values.

use crate::cli::args::VerifyArgs;
use crate::cli::common::{run_error, CliError, CliResult};
use crate::cli::json::{FunctionCheckJson, GoldenJson, VerifyJson};
use spintol::verify::{check_with_kinetic, compare_golden, golden_values, VerifyReport, VerifySettings};
use spintol::ScalarResidual;

/// What `--golden` did: a line for the user, and whether it failed.
pub struct Golden {
    /// The file.
    pub file: String,
    /// `written`, `match` or `differ`.
    pub outcome: &'static str,
    /// Values written or compared.
    pub values: usize,
    /// The differences (at most 20 shown in text).
    pub mismatches: Vec<String>,
}

/// Checks model `m` and, with `--golden`, writes or compares its golden
/// values. A golden file that cannot be read or written is a usage error.
pub fn run_one<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    a: &VerifyArgs,
) -> Result<(VerifyReport, Option<Golden>), CliError> {
    let settings = VerifySettings::default().with_seed(a.seed);
    let report = check_with_kinetic(&m, &settings).map_err(|e| run_error("verify", &e))?;
    let Some(path) = &a.golden else { return Ok((report, None)) };
    let now = golden_values(&m);
    if a.bless {
        crate::cli::common::write_file(path, now.as_bytes())?;
        let values = now.lines().count();
        return Ok((report, Some(Golden { file: path.clone(), outcome: "written", values, mismatches: Vec::new() })));
    }
    let expected = match std::fs::read(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(CliError::Usage(format!("golden file {path} does not exist (write it with --bless)")))
        }
        Err(e) => return Err(CliError::Usage(format!("cannot read golden file {path}: {e}"))),
        Ok(bytes) => String::from_utf8(bytes).map_err(|_| {
            CliError::Usage(format!("golden file {path} is not UTF-8 text, expected a file written by --bless"))
        })?,
    };
    // A file of another model is said to be one, not listed line by line.
    let first_model = expected.lines().find_map(|l| l.split_whitespace().next());
    if let Some(other) = first_model.filter(|n| *n != M::NAME) {
        return Err(CliError::Usage(format!("golden file {path} holds values of model `{other}`, not `{}`", M::NAME)));
    }
    let c = compare_golden(&expected, &now, 1e-13);
    let outcome = if c.passed() { "match" } else { "differ" };
    Ok((report, Some(Golden { file: path.clone(), outcome, values: c.compared, mismatches: c.mismatches })))
}

/// JSON of one report.
pub fn json(r: &VerifyReport, g: &Option<Golden>) -> VerifyJson {
    VerifyJson {
        model: r.model,
        passed: r.passed() && g.as_ref().is_none_or(|g| g.outcome != "differ"),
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
        golden: g.as_ref().map(|g| GoldenJson {
            file: g.file.clone(),
            outcome: g.outcome,
            values: g.values,
            mismatches: g.mismatches.clone(),
        }),
    }
}

/// Prints the reports and fails (exit 1) if a check or a golden
/// comparison did.
pub fn finish(reports: Vec<(VerifyReport, Option<Golden>)>, as_json: bool) -> CliResult {
    if as_json {
        let docs: Vec<VerifyJson> = reports.iter().map(|(r, g)| json(r, g)).collect();
        crate::cli::common::emit(true, &docs, String::new())?;
    } else {
        for (r, g) in &reports {
            out!("{r}");
            if let Some(g) = g {
                match g.outcome {
                    "written" => outln!("golden values of `{}` written to {} ({} values)", r.model, g.file, g.values),
                    "match" => outln!("golden values of `{}`: {} values match {} to 1e-13", r.model, g.values, g.file),
                    _ => {
                        outln!(
                            "golden values of `{}` differ from {} in {} entries:",
                            r.model,
                            g.file,
                            g.mismatches.len()
                        );
                        for m in g.mismatches.iter().take(20) {
                            outln!("  {m}");
                        }
                        if g.mismatches.len() > 20 {
                            outln!("  ... and {} more", g.mismatches.len() - 20);
                        }
                    }
                }
            }
            outln!("");
        }
    }
    let failed: Vec<&str> = reports.iter().filter(|(r, _)| !r.passed()).map(|(r, _)| r.model).collect();
    let golden_failed: Vec<&str> = reports
        .iter()
        .filter(|(_, g)| g.as_ref().is_some_and(|g| g.outcome == "differ"))
        .map(|(r, _)| r.model)
        .collect();
    if !failed.is_empty() {
        return Err(CliError::Run(format!(
            "generated functions of {} disagree with their references",
            failed.join(", ")
        )));
    }
    if let Some(m) = golden_failed.first() {
        let g = reports.iter().find(|(r, _)| r.model == *m).and_then(|(_, g)| g.as_ref()).expect("a golden result");
        return Err(CliError::Run(format!(
            "golden values of `{m}` differ from {} in {} entries (first: {})",
            g.file,
            g.mismatches.len(),
            g.mismatches.first().map_or("", String::as_str)
        )));
    }
    Ok(())
}
