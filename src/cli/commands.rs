//! The subcommands, each generic over the generated models (dispatched by
//! name with `with_model!`). Each builds one serializable result and prints
//! it as JSON or as aligned tables.

use super::args::*;
use super::svg::{Chart, Series, Style};
use super::table::{located, num, plain, table};
use serde_json::{json, Value};
use spintol::model::{param_index, z_index, z_names, Model, ToleranceDistribution};
use spintol::solve::Settings;
use spintol::stats::monte_carlo::{McResult, McSettings, Sampler};
use spintol::stats::{Tolerance, Tolerances};
use spintol::sweep::critical::find_critical_speeds;
use spintol::sweep::zero::zero_sensitivity_speeds;
use spintol::sweep::{ContinuationSettings, StopReason};
use spintol::{Error, Study};

/// What a command failed with: usage errors exit with 2, run-time ones with 1.
#[derive(Debug)]
pub enum CliError {
    Usage(String),
    Run(String),
    /// Standard output was closed by its reader: stop quietly.
    Closed,
}

impl From<UsageError> for CliError {
    fn from(e: UsageError) -> Self {
        CliError::Usage(e.0)
    }
}

pub type CliResult = Result<(), CliError>;

/// A library error as a one-line message for the user: a rejected input is
/// a usage error in its own words; a failed computation gets its context.
pub fn run_error(context: &str, e: &Error) -> CliError {
    match e {
        Error::InvalidInput(m) => CliError::Usage(m.clone()),
        _ => CliError::Run(format!("{context}: {e}")),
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

pub fn unknown_model(name: &str) -> CliError {
    CliError::Usage(format!(
        "unknown model `{name}`; the compiled-in models are: {}",
        spintol::models::NAMES.join(", ")
    ))
}

fn names_of<M: Model<NZ, NP>, const NZ: usize, const NP: usize>() -> (String, String) {
    let p: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
    (p.join(", "), z_names::<M, NZ, NP>().join(", "))
}

pub fn param<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(name: &str) -> Result<usize, CliError> {
    param_index::<M, NZ, NP>(name).ok_or_else(|| {
        CliError::Usage(format!(
            "model `{}` has no parameter `{name}`; its parameters are: {}",
            M::NAME,
            names_of::<M, NZ, NP>().0
        ))
    })
}

pub fn output<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(name: &str) -> Result<usize, CliError> {
    let stripped = name.strip_prefix("lambda_").unwrap_or(name);
    z_index::<M, NZ, NP>(name).or_else(|| z_index::<M, NZ, NP>(stripped)).ok_or_else(|| {
        CliError::Usage(format!(
            "model `{}` has no coordinate or multiplier `{name}`; it has: {}",
            M::NAME,
            names_of::<M, NZ, NP>().1
        ))
    })
}

/// The study of a model at Ω with --set and --guess applied.
pub fn study<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    a: &ModelArgs,
    omega: f64,
) -> Result<Study<M, NZ, NP>, CliError> {
    let mut s = Study::new(m, omega);
    let mut set_names = std::collections::HashSet::new();
    for item in &a.set {
        let (name, v) = parse_assignment(item)?;
        if !set_names.insert(name.clone()) {
            return Err(CliError::Usage(format!("`{name}` is set twice, expected each --set NAME once")));
        }
        s.params[param::<M, NZ, NP>(&name)?] = v;
    }
    if let Some(v) = s.model.parameter_domain(&s.params) {
        return Err(CliError::Usage(format!(
            "--set gives parameters outside the model's domain: {} does not hold (value {})",
            v.condition,
            plain(v.value)
        )));
    }
    let mut guessed = std::collections::HashSet::new();
    for item in &a.guess {
        let (name, v) = parse_assignment(item)?;
        if !guessed.insert(name.clone()) {
            return Err(CliError::Usage(format!("`{name}` is guessed twice, expected each --guess NAME once")));
        }
        s.guess[output::<M, NZ, NP>(&name)?] = v;
    }
    Ok(s)
}

/// Tolerances from --tol (replacing the model file's) and --corr. Percent
/// tolerances, the model file's included, are taken of the parameters'
/// values after --set.
pub fn tolerances<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    t: &TolArgs,
    params: &[f64; NP],
) -> Result<Tolerances<NP>, CliError> {
    let mut tol = if t.tol.is_empty() { Tolerances::from_model_at::<M, NZ>(params) } else { Tolerances::none() };
    let mut seen = std::collections::HashSet::new();
    for item in &t.tol {
        let spec = parse_tolerance(item)?;
        let k = param::<M, NZ, NP>(&spec.name)?;
        if !seen.insert(k) {
            return Err(CliError::Usage(format!("`{}` is toleranced twice, expected each --tol NAME once", spec.name)));
        }
        let half = if spec.percent { spec.amount / 100.0 * params[k].abs() } else { spec.amount };
        tol.entries[k] = Some(match spec.distribution {
            ToleranceDistribution::Uniform => Tolerance::uniform(half),
            ToleranceDistribution::Normal { reliability } => Tolerance::normal_at(half, reliability),
        });
    }
    let mut pairs = std::collections::HashSet::new();
    for item in &t.corr {
        let (a, b, rho) = parse_correlation(item)?;
        let (i, j) = (param::<M, NZ, NP>(&a)?, param::<M, NZ, NP>(&b)?);
        if i == j {
            return Err(CliError::Usage(format!(
                "--corr {item}: a correlation of `{a}` with itself, expected two different parameters"
            )));
        }
        for (k, name) in [(i, &a), (j, &b)] {
            if !tol.entries[k].is_some_and(|t| t.half_width > 0.0) {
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
        tol.correlate(i, j, rho).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    Ok(tol)
}

/// A warning when Monte Carlo left out more than 1 % of its samples: its
/// statistics are then those of the survivors.
pub fn mc_warnings(r: &McResult) -> Vec<String> {
    let excluded = r.failed + r.branch_jumps;
    if excluded as f64 > 0.01 * r.samples as f64 {
        vec![format!(
            "Monte Carlo left out {excluded} of {} samples ({} %: {} failed, {} on another branch); its statistics describe the {} that converged on the nominal branch, not the whole population",
            r.samples,
            num(100.0 * excluded as f64 / r.samples as f64, 3),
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
            num(spintol::stats::sigmas_for(reliability), 4)
        ),
        ToleranceDistribution::Uniform => format!("±{} (uniform on ±T, σ = T/√3)", num(t.half_width, 4)),
    }
}

/// Warnings about tolerances whose interval b̄ ± T leaves the model's
/// parameter domain (a sample there fails, and first-order statistics are
/// not meaningful that far out).
pub fn domain_warnings<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    params: &[f64; NP],
    tol: &Tolerances<NP>,
) -> Vec<String> {
    let mut out = Vec::new();
    for k in tol.active() {
        let t = tol.entries[k].expect("active");
        for sign in [-1.0, 1.0] {
            let mut b = *params;
            b[k] += sign * t.half_width;
            if let Some(v) = m.parameter_domain(&b) {
                out.push(format!(
                    "the tolerance interval of `{}` reaches {} = {}, outside the model's domain ({} does not hold there)",
                    M::PARAMETERS[k].name,
                    M::PARAMETERS[k].name,
                    plain(b[k]),
                    v.condition
                ));
                break;
            }
        }
    }
    out
}

fn unit_of<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(r: usize) -> &'static str {
    if r < M::NQ {
        M::COORDINATES[r].kind.unit()
    } else {
        "N"
    }
}

fn emit(json: bool, value: Value, text: String) -> CliResult {
    if json {
        out!("{}\n", serde_json::to_string_pretty(&value).expect("JSON of plain data"));
    } else {
        out!("{text}");
    }
    Ok(())
}

fn tol_json(t: &Option<Tolerance>) -> Value {
    match t {
        None => Value::Null,
        Some(t) => json!({
            "half_width": t.half_width,
            "sigma": t.sigma(),
            "distribution": match t.distribution { ToleranceDistribution::Normal { .. } => "normal", ToleranceDistribution::Uniform => "uniform" },
            "reliability": match t.distribution { ToleranceDistribution::Normal { reliability } => Some(reliability), ToleranceDistribution::Uniform => None },
        }),
    }
}

pub fn models_json<M: Model<NZ, NP>, const NZ: usize, const NP: usize>() -> Value {
    let tol = Tolerances::<NP>::from_model::<M, NZ>();
    json!({
        "name": M::NAME,
        "file": M::FILE,
        "description": M::DESCRIPTION,
        "coordinates": M::COORDINATES.iter().map(|c| json!({"name": c.name, "unit": c.kind.unit(), "initial_guess": c.initial})).collect::<Vec<_>>(),
        "multipliers": M::MULTIPLIERS.iter().map(|m| json!({"name": format!("lambda_{m}"), "unit": "N"})).collect::<Vec<_>>(),
        "parameters": M::PARAMETERS.iter().enumerate().map(|(k, p)| json!({
            "name": p.name, "nominal": p.nominal, "unit": p.unit, "description": p.description, "default_tolerance": tol_json(&tol.entries[k]),
        })).collect::<Vec<_>>(),
        "operation_counts": M::OPS.iter().map(|(n, c)| json!({"function": n, "total": c.total(), "add": c.add, "mul": c.mul, "div": c.div, "sqrt": c.sqrt, "trig": c.trig})).collect::<Vec<_>>(),
    })
}

pub fn models_text<M: Model<NZ, NP>, const NZ: usize, const NP: usize>() -> String {
    let mut s = format!("{} ({})\n  {}\n", M::NAME, M::FILE, M::DESCRIPTION);
    let coords: Vec<String> = M::COORDINATES.iter().map(|c| format!("{} [{}]", c.name, c.kind.unit())).collect();
    s.push_str(&format!("  coordinates: {}\n", coords.join(", ")));
    if !M::MULTIPLIERS.is_empty() {
        let m: Vec<String> = M::MULTIPLIERS.iter().map(|m| format!("lambda_{m} [N]")).collect();
        s.push_str(&format!("  multipliers: {}\n", m.join(", ")));
    }
    let rows: Vec<Vec<String>> = M::PARAMETERS
        .iter()
        .map(|p| {
            let tol = p.tolerance.map_or("-".to_string(), |t| {
                let amount = if t.percent { format!("±{}%", t.amount) } else { format!("±{}", t.amount) };
                match t.distribution {
                    ToleranceDistribution::Normal { reliability } => {
                        format!("{amount} normal ({} %)", num(reliability * 100.0, 4))
                    }
                    ToleranceDistribution::Uniform => format!("{amount} uniform"),
                }
            });
            vec![format!("  {}", p.name), num(p.nominal, 6), p.unit.to_string(), tol, p.description.to_string()]
        })
        .collect();
    s.push_str(&table(&["  parameter", "nominal", "unit", "default tolerance", "description"], &rows));
    s.push('\n');
    s
}

pub fn solve_cmd<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SolveArgs) -> CliResult {
    let st = study(m, &a.model, a.omega)?;
    let eq = st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let stab = eq.stability(M::NQ);
    let names = z_names::<M, NZ, NP>();
    let value = json!({
        "model": M::NAME,
        "omega_rad_s": a.omega,
        "parameters": M::PARAMETERS.iter().enumerate().map(|(k, p)| (p.name.to_string(), json!(st.params[k]))).collect::<serde_json::Map<_, _>>(),
        "coordinates": (0..M::NQ).map(|r| json!({"name": names[r], "value": eq.z[r], "unit": unit_of::<M, NZ, NP>(r)})).collect::<Vec<_>>(),
        "multipliers": (M::NQ..NZ).map(|r| json!({"name": names[r], "value": eq.z[r], "unit": "N"})).collect::<Vec<_>>(),
        "iterations": eq.iterations,
        "scaled_residual": eq.residual,
        "max_abs_residual": eq.max_abs_residual,
        "condition_number": eq.condition(),
        "stability": {"verdict": stab.verdict.label(), "constrained_hessian_eigenvalues": stab.eigenvalues},
    });
    let rows: Vec<Vec<String>> =
        (0..NZ).map(|r| vec![names[r].clone(), num(eq.z[r], 9), unit_of::<M, NZ, NP>(r).to_string()]).collect();
    let text = format!(
        "{} at Ω = {} rad/s\n\n{}\nNewton: {} iterations, scaled residual {:.1e}, max |F| {:.1e}, condition number {:.2e}\nstability: {} (constrained Hessian eigenvalues {})\n",
        M::NAME,
        plain(a.omega),
        table(&["", "value", "unit"], &rows),
        eq.iterations,
        eq.residual,
        eq.max_abs_residual,
        eq.condition(),
        stab.verdict.label(),
        stab.eigenvalues.iter().map(|e| num(*e, 4)).collect::<Vec<_>>().join(", ")
    );
    emit(a.model.json, value, text)
}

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

pub fn run_mc<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    mc: &McSettings,
) -> Result<McResult, CliError> {
    let pb = progress_bar(mc.samples, "Monte Carlo");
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

pub fn tolerance_cmd<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ToleranceArgs) -> CliResult {
    let mut st = study(m, &a.model, a.omega)?;
    st.tolerances = tolerances::<M, NZ, NP>(&a.tol, &st.params)?;
    if st.tolerances.active().is_empty() {
        return Err(CliError::Usage(format!(
            "no toleranced parameter: give --tol NAME=T[%] (parameters of `{}`: {})",
            M::NAME,
            names_of::<M, NZ, NP>().0
        )));
    }
    let t0 = std::time::Instant::now();
    st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let p = st.propagate().map_err(|e| run_error("tolerance statistics failed", &e))?;
    let analytic_s = t0.elapsed().as_secs_f64();
    let mc = match a.mc {
        Some(n) => Some(run_mc(&st, &McSettings::new(n, a.seed, sampler_of(a.sampler)))?),
        None => None,
    };
    let names: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
    let active = st.tolerances.active();
    let correlations: Vec<(&str, &str, f64)> = active
        .iter()
        .enumerate()
        .flat_map(|(x, &i)| active[x + 1..].iter().map(move |&j| (i, j)))
        .filter(|&(i, j)| st.tolerances.correlation[i][j] != 0.0)
        .map(|(i, j)| (names[i], names[j], st.tolerances.correlation[i][j]))
        .collect();
    let mut warnings = domain_warnings(&st.model, &st.params, &st.tolerances);
    for x in &p.responses {
        if x.nonlinearity > 0.5 {
            warnings.push(format!(
                "second-order terms of `{}` are not small against first-order ones (mean shift or σ change of {} σ): the tolerances reach where the linear model fails (near a critical point?); trust Monte Carlo here",
                x.name,
                num(x.nonlinearity, 2)
            ));
        }
        if x.below_resolution() && x.sigma_first_order > 0.0 {
            warnings.push(format!(
                "σ of `{}` is below the resolution of its value ({}): round-off, not spread",
                x.name,
                num(x.resolution, 2)
            ));
        }
    }
    if let Some(r) = &mc {
        warnings.extend(mc_warnings(r));
    }
    let tol_list: Vec<Value> = st.tolerances.active().iter().map(|&k| json!({"parameter": names[k], "nominal": st.params[k], "tolerance": tol_json(&st.tolerances.entries[k])})).collect();
    let responses: Vec<Value> = p
        .responses
        .iter()
        .enumerate()
        .map(|(r, x)| {
            let mut v = json!({
                "name": x.name, "unit": unit_of::<M, NZ, NP>(r), "nominal": x.nominal, "mean_first_order": x.nominal,
                "mean_second_order": x.mean_second_order, "sigma_first_order": x.sigma_first_order, "sigma_second_order": x.sigma_second_order,
                "worst_case": x.worst_case, "rss": x.rss, "resolution": x.resolution, "nonlinearity": x.nonlinearity,
                "contributions": x.contributions.iter().map(|c| json!({"term": c.label, "share": c.share})).collect::<Vec<_>>(),
                "gradient": names.iter().zip(&x.gradient).map(|(n, g)| (n.to_string(), json!(g))).collect::<serde_json::Map<_, _>>(),
            });
            if let Some(mc) = &mc {
                let o = &mc.outputs[r];
                v["monte_carlo"] = json!({"mean": o.mean, "sigma": o.sigma, "sigma_standard_error": o.sigma_standard_error,
                    "resolution": o.resolution, "quantile_resolution": o.quantile_resolution,
                    "quantiles": o.quantiles.iter().map(|(p, q)| json!({"p": p, "value": q})).collect::<Vec<_>>()});
            }
            v
        })
        .collect();
    let mc_json = mc.as_ref().map(|r| {
        json!({"sampler": r.sampler.name(), "samples": r.samples, "seed": a.seed, "valid": r.valid, "failed": r.failed, "branch_jumps": r.branch_jumps,
               "newton_fallbacks": r.newton_fallbacks, "failure_messages": r.failure_messages, "seconds": r.seconds})
    });
    let value = json!({"model": M::NAME, "omega_rad_s": a.omega, "tolerances": tol_list,
        "correlations": correlations.iter().map(|(x, y, r)| json!({"a": x, "b": y, "rho": r})).collect::<Vec<_>>(),
        "responses": responses, "analytic_seconds": analytic_s, "monte_carlo": mc_json, "warnings": warnings});
    let mut text = format!(
        "{} at Ω = {} rad/s, tolerances: {}\n",
        M::NAME,
        plain(a.omega),
        st.tolerances
            .active()
            .iter()
            .map(|&k| format!("{} {}", names[k], tolerance_label(&st.tolerances.entries[k].expect("active"))))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if !correlations.is_empty() {
        text.push_str(&format!(
            "correlations: {}\n",
            correlations.iter().map(|(x, y, r)| format!("ρ({x}, {y}) = {r}")).collect::<Vec<_>>().join(", ")
        ));
    }
    for w in &warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    text.push('\n');
    let mut rows = Vec::new();
    for (r, x) in p.responses.iter().enumerate() {
        // A spread below the resolution of the value is shown as such.
        let spread =
            |v: f64| if v > 0.0 && v < x.resolution { format!("< {}", num(x.resolution, 1)) } else { num(v, 4) };
        let mut row = vec![
            x.name.clone(),
            num(x.nominal, 7),
            x.mean_second_order.map_or("-".into(), |v| num(v, 7)),
            spread(x.sigma_first_order),
            x.sigma_second_order.map_or("-".into(), spread),
            spread(x.worst_case),
            spread(x.rss),
        ];
        if let Some(mc) = &mc {
            let o = &mc.outputs[r];
            row.push(num(o.sigma, 4));
            row.push(num(o.sigma_standard_error, 2));
        }
        rows.push(row);
    }
    let mut headers = vec!["output", "nominal", "mean (2nd)", "σ (1st)", "σ (2nd)", "worst case", "RSS"];
    if mc.is_some() {
        headers.extend(["σ (MC)", "± SE"]);
    }
    text.push_str(&table(&headers, &rows));
    text.push_str("\ncontributions to the first-order variance:\n");
    let crow: Vec<Vec<String>> = p
        .responses
        .iter()
        .map(|x| {
            let mut r = vec![x.name.clone()];
            r.push(
                x.contributions
                    .iter()
                    .map(|c| format!("{} {:.1}%", c.label, 100.0 * c.share))
                    .collect::<Vec<_>>()
                    .join(", "),
            );
            r
        })
        .collect();
    text.push_str(&table(&["output", "shares"], &crow));
    text.push_str(&format!("\nanalytic (solve, first and second order, statistics): {:.1} µs\n", analytic_s * 1e6));
    if let Some(r) = &mc {
        text.push_str(&format!(
            "Monte Carlo ({}, N = {}, seed {}): {} valid, {} failed, {} on another branch, {:.1} ms\n",
            r.sampler.name(),
            r.samples,
            a.seed,
            r.valid,
            r.failed,
            r.branch_jumps,
            r.seconds * 1e3
        ));
        for m in &r.failure_messages {
            text.push_str(&format!("  {m}\n"));
        }
    }
    emit(a.model.json, value, text)
}

pub fn sweep_cmd<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SweepArgs) -> CliResult {
    let (w0, w1, step) = parse_range(&a.omega, true)?;
    let step = step.expect("range with step");
    let mut st = study(m, &a.model, w0)?;
    let tol =
        if a.tol.tol.is_empty() && a.mc.is_none() { None } else { Some(tolerances::<M, NZ, NP>(&a.tol, &st.params)?) };
    let (lo, hi) = (w0.min(w1), w0.max(w1));
    let mut cs = ContinuationSettings::new(lo, hi).grid(step);
    cs.tolerances = tol.clone();
    let branch = spintol::sweep::sweep(&st.model, &st.params, &st.guess, (w0, w1), cs, a.switch)
        .map_err(|e| run_error(&format!("sweep of `{}` from Ω = {} rad/s failed", M::NAME, plain(w0)), &e))?;
    let names = z_names::<M, NZ, NP>();
    let grid = branch.points.clone();
    let mut mc_sigma: Vec<Option<Vec<f64>>> = vec![None; grid.len()];
    let mut warnings: Vec<String> = tol.as_ref().map(|t| domain_warnings(&st.model, &st.params, t)).unwrap_or_default();
    if let (Some(n), Some(t)) = (a.mc, &tol) {
        st.tolerances = t.clone();
        let pb = progress_bar(grid.len(), "sweep Monte Carlo");
        for (i, p) in grid.iter().enumerate() {
            let mut s = st.clone();
            s.omega = p.omega;
            s.guess = p.z;
            match s.monte_carlo(&McSettings::new(n, a.seed, Sampler::Plain)) {
                Ok(r) => {
                    warnings
                        .extend(mc_warnings(&r).into_iter().map(|w| format!("at Ω = {} rad/s: {w}", num(p.omega, 6))));
                    mc_sigma[i] = Some(r.outputs.iter().map(|o| o.sigma).collect());
                }
                Err(e) => warnings.push(format!("at Ω = {} rad/s: Monte Carlo failed: {e}", num(p.omega, 6))),
            }
            if let Some(pb) = &pb {
                pb.set_position(i as u64 + 1);
            }
        }
        if let Some(pb) = pb {
            pb.finish_and_clear();
        }
    }
    let points: Vec<Value> = grid.iter().zip(&mc_sigma).map(|(p, mc)| json!({
        "omega_rad_s": p.omega,
        "values": names.iter().zip(p.z).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "stability": p.stability.label(),
        "sigma_first_order": p.sigma.map(|s| names.iter().zip(s).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>()),
        "sigma_monte_carlo": mc.as_ref().map(|s| names.iter().zip(s).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>()),
    })).collect();
    let bifs: Vec<Value> = branch.bifurcations.iter().map(|b| json!({"omega_rad_s": b.omega, "omega_error_rad_s": b.omega_error, "kind": b.kind.label(), "values": names.iter().zip(b.z).map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>()})).collect();
    let value = json!({"model": M::NAME, "points": points, "bifurcations": bifs, "stop": branch.stop.to_string(), "warnings": warnings,
        "switched_at_rad_s": branch.switched_at.as_ref().map(|b| b.omega),
        "skipped_grid_points": branch.skipped_grid.iter().map(|(w, why)| json!({"omega_rad_s": w, "reason": why})).collect::<Vec<_>>()});
    if let Some(path) = &a.csv {
        let mut csv = format!("omega_rad_s,{},stability", names.join(","));
        if tol.is_some() {
            csv.push_str(&names.iter().map(|n| format!(",sigma_{n}")).collect::<String>());
        }
        if a.mc.is_some() {
            csv.push_str(&names.iter().map(|n| format!(",sigma_mc_{n}")).collect::<String>());
        }
        csv.push('\n');
        for (p, mc) in grid.iter().zip(&mc_sigma) {
            csv.push_str(&format!(
                "{},{},{}",
                p.omega,
                p.z.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(","),
                p.stability.label().split(' ').next().unwrap_or("")
            ));
            if let Some(s) = p.sigma {
                csv.push_str(&s.iter().map(|v| format!(",{v}")).collect::<String>());
            }
            if a.mc.is_some() {
                match mc {
                    Some(s) => csv.push_str(&s.iter().map(|v| format!(",{v}")).collect::<String>()),
                    None => csv.push_str(&",".repeat(NZ)),
                }
            }
            csv.push('\n');
        }
        std::fs::write(path, csv).map_err(|e| CliError::Run(format!("cannot write {path}: {e}")))?;
    }
    if let Some(path) = &a.plot {
        let chart = Chart {
            title: format!("{}: equilibrium against spin rate", M::NAME),
            x_label: "Ω [rad/s]".into(),
            y_label: "coordinates [rad or m]".into(),
            series: (0..M::NQ)
                .map(|r| {
                    Series::new(
                        format!("{} [{}]", names[r], unit_of::<M, NZ, NP>(r)),
                        grid.iter().map(|p| (p.omega, p.z[r])).collect(),
                        Style::Line,
                    )
                })
                .collect(),
            markers: branch
                .bifurcations
                .iter()
                .map(|b| (b.omega, format!("{} {:.4}", b.kind.label(), b.omega)))
                .collect(),
        };
        std::fs::write(path, chart.to_svg()).map_err(|e| CliError::Run(format!("cannot write {path}: {e}")))?;
    }
    let mut headers: Vec<String> = vec!["Ω [rad/s]".into()];
    headers.extend((0..M::NQ).map(|r| format!("{} [{}]", names[r], unit_of::<M, NZ, NP>(r))));
    if tol.is_some() {
        headers.extend((0..M::NQ).map(|r| format!("σ {}", names[r])));
    }
    if a.mc.is_some() {
        headers.extend((0..M::NQ).map(|r| format!("σ MC {}", names[r])));
    }
    headers.push("stability".into());
    let rows: Vec<Vec<String>> = grid
        .iter()
        .zip(&mc_sigma)
        .map(|(p, mc)| {
            let mut r = vec![num(p.omega, 6)];
            r.extend((0..M::NQ).map(|i| num(p.z[i], 7)));
            if let Some(s) = p.sigma {
                r.extend((0..M::NQ).map(|i| num(s[i], 4)));
            }
            if a.mc.is_some() {
                r.extend((0..M::NQ).map(|i| mc.as_ref().map_or("-".into(), |s| num(s[i], 4))));
            }
            r.push(p.stability.label().split(' ').next().unwrap_or("").to_string());
            r
        })
        .collect();
    let hdr: Vec<&str> = headers.iter().map(String::as_str).collect();
    let mut text = format!("{}: branch from Ω = {} to {} rad/s\n", M::NAME, plain(w0), plain(w1));
    if let Some(t) = &tol {
        let pnames: Vec<&str> = M::PARAMETERS.iter().map(|p| p.name).collect();
        let list: Vec<String> = t
            .active()
            .iter()
            .map(|&k| format!("{} {}", pnames[k], tolerance_label(&t.entries[k].expect("active"))))
            .collect();
        text.push_str(&format!("tolerances: {}\n", list.join(", ")));
    }
    text.push('\n');
    text.push_str(&table(&hdr, &rows));
    for b in &branch.bifurcations {
        text.push_str(&format!("{} at Ω = {} rad/s\n", b.kind.label(), located(b.omega, b.omega_error)));
    }
    if let Some(b) = &branch.switched_at {
        text.push_str(&format!(
            "switched to the other branch at the {} at Ω = {} rad/s\n",
            b.kind.label(),
            num(b.omega, 10)
        ));
    }
    for (w, why) in &branch.skipped_grid {
        text.push_str(&format!("grid point Ω = {} rad/s skipped: {why}\n", num(*w, 6)));
    }
    text.push_str(&format!("trace: {}\n", branch.stop));
    for w in &warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    emit(a.model.json, value, text)
}

pub fn zero_cmd<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ZeroArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    let r = output::<M, NZ, NP>(&a.output)?;
    let k = param::<M, NZ, NP>(&a.param)?;
    let found =
        zero_sensitivity_speeds(&st.model, &st.params, &st.guess, (lo, hi), r, k, a.samples, &Settings::default())
            .map_err(|e| run_error("zero-sensitivity search failed", &e))?;
    let zs = &found.speeds;
    let names = z_names::<M, NZ, NP>();
    let (yname, bname) = (&names[r], M::PARAMETERS[k].name);
    let complete = matches!(found.stop, StopReason::LeftRange { .. });
    let value = json!({
        "model": M::NAME, "output": yname, "parameter": bname, "omega_range_rad_s": [lo, hi],
        "speeds": zs.iter().map(|z| json!({"omega_rad_s": z.omega, "value": z.z[r], "d2_output_dparam_domega": z.slope, "newton_iterations": z.newton_iterations})).collect::<Vec<_>>(),
        "identically_zero": found.identically_zero,
        "trace_stop": found.stop.to_string(),
        "whole_range_searched": complete,
        "sign_changes_without_zero": found.poles.iter().map(|(a, c)| json!([a, c])).collect::<Vec<_>>(),
    });
    let rows: Vec<Vec<String>> = zs.iter().map(|z| vec![num(z.omega, 10), num(z.z[r], 7), num(z.slope, 4)]).collect();
    let mut text = if found.identically_zero {
        format!("∂{yname}/∂{bname} vanishes all along the branch for Ω in [{lo}, {hi}] rad/s: `{bname}` does not act on `{yname}` there\n")
    } else if zs.is_empty() {
        format!("∂{yname}/∂{bname} does not vanish on the branch for Ω in [{lo}, {hi}] rad/s\n")
    } else {
        format!(
            "speeds where ∂{yname}/∂{bname} = 0 ({}):\n\n{}",
            M::NAME,
            table(&["Ω [rad/s]", &format!("{yname} [{}]", unit_of::<M, NZ, NP>(r)), "∂²/∂b∂Ω"], &rows)
        )
    };
    if !complete {
        text.push_str(&format!("warning: only part of the range was searched: {}\n", found.stop));
    }
    for (a, c) in &found.poles {
        text.push_str(&format!(
            "note: ∂{yname}/∂{bname} changes sign between {} and {} rad/s without vanishing (a critical point), not a zero speed\n",
            num(*a, 8),
            num(*c, 8)
        ));
    }
    emit(a.model.json, value, text)
}

pub fn critical_cmd<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &CriticalArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    // The Ω-independent equilibrium z = 0 (a hanging state), if it is one
    // and no --guess is given; otherwise the branch through the guess.
    let z0 = (!a.model.guess.is_empty()).then_some(&st.guess);
    let found = find_critical_speeds(&st.model, &st.params, z0, (lo, hi), &Settings::default())
        .map_err(|e| run_error(&format!("no equilibrium to follow from Ω = {lo} rad/s"), &e))?;
    let value = json!({
        "model": M::NAME, "omega_range_rad_s": [lo, hi],
        "from_linearized_problem": found.linearized,
        "on_traced_branch": found.on_branch.iter().map(|b| json!({"omega_rad_s": b.omega, "omega_error_rad_s": b.omega_error, "kind": b.kind.label(), "fold_indicator": b.fold_indicator})).collect::<Vec<_>>(),
        "branch_start": if found.from_rest_state { "z = 0" } else if z0.is_some() { "--guess" } else { "model initial guess" },
        "trace_stop": found.stop.to_string(),
        "disagreements": found.disagreements.iter().map(|(w, by)| json!({"omega_rad_s": w, "found_only_by": by})).collect::<Vec<_>>(),
    });
    let mut text = format!("{}: critical speeds in [{}, {}] rad/s\n\n", M::NAME, plain(lo), plain(hi));
    if let Some(l) = &found.linearized {
        text.push_str(&format!(
            "linearized about z = 0 (K φ = Ω² G φ): {}\n",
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
    emit(a.model.json, value, text)
}
