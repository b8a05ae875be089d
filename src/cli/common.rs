//! What every subcommand shares: the error type and exit codes, the study
//! built from `--set`/`--guess`/`--tol`/`--corr`, warnings, headers and the
//! JSON-or-text output. Numerics stay in the library; this only translates
//! arguments into library calls and results into words.

use super::args::{parse_assignment, parse_correlation, parse_tolerance};
use super::args::{ModelArgs, SamplerArg, TolArgs, UsageError};
use super::table::{num, plain};
use serde::Serialize;
use spintol::{Error, Study};
use spintol::{McResult, McSettings, Sampler};
use spintol::{ScalarResidual, ToleranceDistribution, ToleranceSpec};
use spintol::{Tolerance, Tolerances};
use std::collections::HashSet;

/// What a command failed with: usage errors exit with 2, run-time ones with 1.
#[derive(Debug)]
pub enum CliError {
    /// A bad argument (exit code 2).
    Usage(String),
    /// A failed computation or output (exit code 1).
    Run(String),
    /// Standard output was closed by its reader: stop quietly.
    Closed,
}

impl From<UsageError> for CliError {
    fn from(e: UsageError) -> Self {
        CliError::Usage(e.0)
    }
}

/// The result of a subcommand.
pub type CliResult = Result<(), CliError>;

/// A library error as a one-line message for the user: a rejected argument
/// is a usage error in its own words; a failed computation gets its context.
///
/// The one place where library errors get their exit code: a rejected
/// argument (`InvalidInput`, `UnknownName`, `OutsideDomain`) exits with 2,
/// every failed computation (numeric failures and overflows among them)
/// with 1. Where a command-line flag would help, a hint names it.
pub fn run_error(context: &str, e: &Error) -> CliError {
    match e {
        Error::InvalidInput(m) => CliError::Usage(m.clone()),
        Error::UnknownName { .. } | Error::OutsideDomain { .. } => CliError::Usage(e.to_string()),
        _ => CliError::Run(match hint(e) {
            Some(h) => format!("{context}: {e}\nhint: {h}"),
            None => format!("{context}: {e}"),
        }),
    }
}

/// The flag that addresses an error, where there is one.
fn hint(e: &Error) -> Option<&'static str> {
    use spintol::{Infeasibility, PlacementFailure};
    match e {
        Error::NoPlacement {
            reason:
                PlacementFailure::NoConvergence { .. }
                | PlacementFailure::TrivialZero { .. }
                | PlacementFailure::HeadsForZero { .. },
            ..
        } => Some("give --range LO:HI to bracket the zero"),
        Error::Overflow { parameter: Some(_), .. } => {
            Some("give a spec of the output's physical size, or --max NAME=T to bound that tolerance")
        }
        Error::InfeasibleAllocation { reason: Infeasibility::BeyondExpansion { .. } } => {
            Some("give --max NAME=T upper bounds, or check the spread with `spintol tolerance --mc`")
        }
        _ => None,
    }
}

/// A failed solve of model `name` at Ω = `omega`: "no equilibrium near the
/// initial guess" only where that is what the error means.
pub fn solve_error(name: &str, omega: f64, e: &Error) -> CliError {
    let context = match e {
        Error::LineSearchFailed { .. }
        | Error::NoConvergence { .. }
        | Error::Singular { .. }
        | Error::NonFinite { .. } => {
            format!("no equilibrium near the initial guess of `{name}` at Ω = {} rad/s", plain(omega))
        }
        _ => format!("`{name}` at Ω = {} rad/s", plain(omega)),
    };
    run_error(&context, e)
}

/// The error for a model name that is not compiled in.
pub fn unknown_model(name: &str) -> CliError {
    CliError::Usage(format!(
        "unknown model `{name}`; the compiled-in models are: {}",
        spintol::models::NAMES.join(", ")
    ))
}

/// Index of a parameter by name, or a usage error listing them.
pub fn param<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(name: &str) -> Result<usize, CliError> {
    M::INFO.param_index(name).map_err(|e| CliError::Usage(e.to_string()))
}

/// The study of a model at Ω with --set and --guess applied.
pub fn study<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    a: &ModelArgs,
    omega: f64,
) -> Result<Study<M, NZ, NP>, CliError> {
    let mut s = Study::new(m, omega);
    let mut set_names = HashSet::new();
    for item in &a.set {
        let (name, v) = parse_assignment(item)?;
        if !set_names.insert(name.clone()) {
            return Err(CliError::Usage(format!("`{name}` is set twice, expected each --set NAME once")));
        }
        s = s.set(&name, v).map_err(|e| match e {
            Error::OutsideDomain { condition, value } => CliError::Usage(format!(
                "--set gives parameters outside the model's domain: {condition} does not hold (value {})",
                plain(value)
            )),
            e => CliError::Usage(e.to_string()),
        })?;
    }
    let mut guessed = HashSet::new();
    for item in &a.guess {
        let (name, v) = parse_assignment(item)?;
        if !guessed.insert(name.clone()) {
            return Err(CliError::Usage(format!("`{name}` is guessed twice, expected each --guess NAME once")));
        }
        s = s.guess(&name, v).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    Ok(s)
}

/// The study's tolerances from --tol (replacing the model file's) and
/// --corr. Percent tolerances, the model file's included, are taken of the
/// parameters' values after --set (by the library's `Study` calls).
pub fn with_tolerances<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: Study<M, NZ, NP>,
    t: &TolArgs,
) -> Result<Study<M, NZ, NP>, CliError> {
    let usage = |e: Error| run_error("tolerances", &e);
    let mut st = if t.tol.is_empty() { st.model_tolerances() } else { st.without_tolerances() };
    let mut seen = HashSet::new();
    for item in &t.tol {
        let spec = parse_tolerance(item)?;
        param::<M, NZ, NP>(&spec.name)?;
        if !seen.insert(spec.name.clone()) {
            return Err(CliError::Usage(format!("`{}` is toleranced twice, expected each --tol NAME once", spec.name)));
        }
        let s = ToleranceSpec { amount: spec.amount, percent: spec.percent, distribution: spec.distribution };
        st = st.tolerance_spec(&spec.name, s).map_err(usage)?;
    }
    let mut pairs = HashSet::new();
    for item in &t.corr {
        let (a, b, rho) = parse_correlation(item)?;
        let (i, j) = (param::<M, NZ, NP>(&a)?, param::<M, NZ, NP>(&b)?);
        if i == j {
            return Err(CliError::Usage(format!(
                "--corr {item}: a correlation of `{a}` with itself, expected two different parameters"
            )));
        }
        for (k, name) in [(i, &a), (j, &b)] {
            if !st.tolerances().get(k).is_some_and(|t| t.half_width > 0.0) {
                return Err(CliError::Usage(format!(
                    "--corr {item}: `{name}` has no tolerance, expected two toleranced parameters (give --tol {name}=T)"
                )));
            }
        }
        if !pairs.insert((i.min(j), i.max(j))) {
            return Err(CliError::Usage(format!(
                "--corr {item}: `{a}` and `{b}` are correlated twice, expected each pair once"
            )));
        }
        st = st.correlate(&a, &b, rho).map_err(usage)?;
    }
    Ok(st)
}

/// A warning when Monte Carlo left out more than 1 % of its samples: its
/// statistics are then those of the survivors.
pub fn mc_warnings(r: &McResult) -> Vec<String> {
    if r.excluded_fraction() > 0.01 {
        vec![format!(
            "Monte Carlo left out {} of {} samples ({} %: {} failed, {} on another branch); its statistics describe the {} that converged on the nominal branch, not the whole population",
            r.excluded(),
            r.samples,
            num(100.0 * r.excluded_fraction(), 3),
            r.failed,
            r.branch_jumps,
            r.valid
        )]
    } else {
        Vec::new()
    }
}

/// How a tolerance is stated in headers: `±3 (normal, ±T at 99.73 %, σ = T/3)`.
pub fn tolerance_label(t: &Tolerance) -> String {
    match t.distribution {
        ToleranceDistribution::Normal { reliability } => format!(
            "±{} (normal, ±T at {} %, σ = T/{})",
            num(t.half_width, 4),
            num(reliability * 100.0, 4),
            num(spintol::sigmas_for(reliability), 4)
        ),
        ToleranceDistribution::Uniform => format!("±{} (uniform on ±T, σ = T/√3)", num(t.half_width, 4)),
    }
}

/// The study's tolerances in one line: `k ±3 (normal, ...), a ±0.001 (...)`.
pub fn tolerance_list<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(t: &Tolerances<NP>) -> String {
    t.active()
        .iter()
        .filter_map(|&k| t.get(k).map(|e| format!("{} {}", M::PARAMETERS[k].name, tolerance_label(&e))))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Warnings about tolerances whose interval b̄ ± T leaves the model's
/// parameter domain (from the library's check).
pub fn domain_warnings<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
) -> Vec<String> {
    st.tolerance_domain_violations()
        .into_iter()
        .map(|(k, value, v)| {
            let name = M::PARAMETERS[k].name;
            format!(
                "the tolerance interval of `{name}` reaches {name} = {}, outside the model's domain ({} does not hold there)",
                plain(value),
                v.condition
            )
        })
        .collect()
}

/// Prints `value` as pretty JSON or `text` as it is.
pub fn emit(json: bool, value: &impl Serialize, text: String) -> CliResult {
    if json {
        let doc = serde_json::to_string_pretty(value).map_err(|e| CliError::Run(format!("cannot write JSON: {e}")))?;
        out!("{doc}\n");
    } else {
        out!("{text}");
    }
    Ok(())
}

/// The library's sampler for the command-line choice.
pub fn sampler_of(s: SamplerArg) -> Sampler {
    match s {
        SamplerArg::Plain => Sampler::Plain,
        SamplerArg::Lhs => Sampler::LatinHypercube,
        SamplerArg::Sobol => Sampler::Sobol,
        SamplerArg::ControlVariate => Sampler::ControlVariate,
    }
}

/// A progress bar on standard error, only when it is a terminal.
pub fn progress_bar(total: usize, what: &str) -> Option<indicatif::ProgressBar> {
    use std::io::IsTerminal;
    if !std::io::stderr().is_terminal() {
        return None;
    }
    let pb = indicatif::ProgressBar::new(total as u64);
    pb.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    Some(pb)
}

/// A Monte Carlo of the study with a progress bar on a terminal.
pub fn run_mc<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    mc: &McSettings,
) -> Result<McResult, CliError> {
    let pb = progress_bar(mc.samples(), "Monte Carlo");
    let cb = |done: usize, _: usize| {
        if let Some(p) = &pb {
            p.set_position(done as u64);
        }
    };
    let r = st.monte_carlo_with_progress(mc, Some(&cb)).map_err(|e| run_error("Monte Carlo failed", &e))?;
    if let Some(p) = pb {
        p.finish_and_clear();
    }
    Ok(r)
}

/// Writes an SVG figure, creating its directory if needed.
pub fn write_svg(path: &str, chart: &crate::cli::svg::Chart) -> CliResult {
    write_file(path, chart.to_svg().as_bytes())
}

/// Writes an output file (figure, CSV, golden values), creating its
/// directory if needed: every output path of the command behaves alike.
pub fn write_file(path: &str, contents: &[u8]) -> CliResult {
    if let Some(dir) = std::path::Path::new(path).parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir).map_err(|e| CliError::Run(format!("cannot create {}: {e}", dir.display())))?;
        }
    }
    std::fs::write(path, contents).map_err(|e| CliError::Run(format!("cannot write {path}: {e}")))
}
