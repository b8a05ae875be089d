//! `spintol tolerance`: first- and second-order statistics of every output
//! under tolerances, optionally against Monte Carlo.

use crate::cli::args::ToleranceArgs;
use crate::cli::common::{
    domain_warnings, emit, mc_warnings, run_error, run_mc, sampler_of, solve_error, study, tolerance_list,
    with_tolerances, CliError, CliResult,
};
use crate::cli::json::{
    by_name, tolerances_used, ContributionJson, CorrelationJson, McOutputJson, McRunJson, QuantileJson, ResponseJson,
    SpecJson, ToleranceReportJson,
};
use crate::cli::table::{num, plain, table};
use spintol::{McSettings, SpecLimit};
use spintol::{ModelInfo, Response, ResponseStats, ScalarResidual};

/// Runs `spintol tolerance` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ToleranceArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.omega)?, &a.tol)?;
    let names = M::INFO.param_names();
    if st.tolerances().active().is_empty() {
        return Err(CliError::Usage(format!(
            "no toleranced parameter: give --tol NAME=T[%] (parameters of `{}`: {})",
            M::NAME,
            names.join(", ")
        )));
    }
    let t0 = std::time::Instant::now();
    st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let p = st.propagate().map_err(|e| run_error("tolerance statistics failed", &e))?;
    let analytic_s = t0.elapsed().as_secs_f64();
    let eq = st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let specs = spec_entries(&M::INFO, &a.spec, |r| eq.response_value(r).ok())?;
    let limits: Vec<SpecLimit> = specs
        .iter()
        .map(|s| SpecLimit { index: M::INFO.mc_index(s.response), lower: s.lower, upper: s.upper })
        .collect();
    let mc = match a.mc {
        Some(n) => Some(run_mc(&st, &McSettings::new(n, a.seed, sampler_of(a.sampler)).with_spec_limits(limits))?),
        None => None,
    };
    // Rates below what the Monte Carlo resolves, by FORM, SORM and
    // importance sampling.
    let resolvable = 10.0 / a.mc.unwrap_or(30_000) as f64;
    let rare: Vec<Option<Result<spintol::SpecDefects, String>>> = specs
        .iter()
        .map(|s| {
            let predicted = p.stats(s.response).ok()?.capability(s.lower, s.upper).ok()?;
            let rate = predicted.second_order.unwrap_or(predicted.first_order).outside;
            (rate < resolvable)
                .then(|| st.spec_defects(&s.name, s.lower, s.upper, 2000, a.seed).map_err(|e| e.to_string()))
        })
        .collect();
    let active = st.tolerances().active();
    let correlations: Vec<CorrelationJson> = active
        .iter()
        .enumerate()
        .flat_map(|(x, &i)| active[x + 1..].iter().map(move |&j| (i, j)))
        .filter(|&(i, j)| st.tolerances().correlation(i, j) != 0.0)
        .map(|(i, j)| CorrelationJson { a: names[i], b: names[j], rho: st.tolerances().correlation(i, j) })
        .collect();
    let mut warnings = domain_warnings(&st);
    let rows = rows_of(&M::INFO, &p, &mut warnings);
    warnings.extend(warnings_of(&rows, mc.as_ref()));
    let responses = responses_json(&M::INFO, &rows, mc.as_ref());
    let specs = specs_json(&p, &specs, mc.as_ref(), &rare, &mut warnings)?;
    let doc = ToleranceReportJson {
        model: M::NAME,
        omega_rad_s: a.omega,
        tolerances: tolerances_used::<M, NZ, NP>(st.tolerances(), st.params()),
        correlations,
        responses,
        analytic_seconds: analytic_s,
        monte_carlo: mc.as_ref().map(|r| McRunJson {
            sampler: r.sampler.name(),
            samples: r.samples,
            seed: a.seed,
            valid: r.valid,
            failed: r.failed,
            branch_jumps: r.branch_jumps,
            newton_fallbacks: r.newton_fallbacks,
            failure_messages: r.failures.iter().map(|(s, e)| format!("sample {s}: {e}")).collect(),
            seconds: r.seconds,
        }),
        specs,
        warnings: warnings.clone(),
    };
    let text =
        text_report(&M::INFO, &tolerance_list::<M, NZ, NP>(st.tolerances()), a, &rows, mc.as_ref(), &doc, analytic_s);
    emit(a.model.json, &doc, text)
}

/// One response of the report: its statistics, unit and index among the
/// Monte Carlo's responses (z, then the outputs).
struct Row<'a> {
    stats: &'a ResponseStats,
    unit: &'static str,
    index: usize,
}

/// The coordinates, multipliers and outputs with statistics; an output
/// without (not finite or not differentiable here) is a warning.
fn rows_of<'a, const NZ: usize, const NP: usize>(
    info: &ModelInfo,
    p: &'a spintol::Propagation<NZ, NP>,
    warnings: &mut Vec<String>,
) -> Vec<Row<'a>> {
    let mut rows: Vec<Row> =
        p.responses.iter().enumerate().map(|(r, x)| Row { stats: x, unit: info.z_unit(r), index: r }).collect();
    for (k, o) in p.outputs.iter().enumerate() {
        match o {
            Ok(x) => rows.push(Row { stats: x, unit: info.outputs[k].unit, index: info.mc_index(Response::Output(k)) }),
            Err(e) => warnings.push(format!("output `{}` has no statistics here: {e}", info.outputs[k].name)),
        }
    }
    rows
}

/// The warnings of a tolerance report after the domain's: second-order
/// terms that are not small, σ below the value's
/// resolution, and the Monte Carlo's exclusions.
fn warnings_of(rows: &[Row], mc: Option<&spintol::McResult>) -> Vec<String> {
    let mut warnings = Vec::new();
    for x in rows.iter().map(|r| r.stats) {
        if x.nonlinearity > 0.5 {
            // (An infinite ratio: the second-order terms overflow f64.)
            let size = if x.nonlinearity.is_finite() {
                format!("of {} σ", num(x.nonlinearity, 2))
            } else {
                "beyond f64".to_string()
            };
            warnings.push(format!(
                "second-order terms of `{}` are not small against first-order ones (mean shift or σ change {size}): the tolerances reach where the linear model fails (near a critical point?); trust Monte Carlo here",
                x.name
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
    if let Some(r) = mc {
        warnings.extend(mc_warnings(r));
    }
    warnings
}

/// Each output's statistics for the JSON report, with its Monte Carlo
/// statistics when run.
fn responses_json(info: &ModelInfo, rows: &[Row], mc: Option<&spintol::McResult>) -> Vec<ResponseJson> {
    let pnames: Vec<String> = info.param_names().iter().map(|n| n.to_string()).collect();
    rows.iter()
        .map(|row| (row.index, row.stats, row.unit))
        .map(|(r, x, unit)| ResponseJson {
            name: x.name.clone(),
            unit,
            nominal: x.nominal,
            mean_first_order: x.nominal,
            mean_second_order: x.mean_second_order,
            sigma_first_order: x.sigma_first_order,
            sigma_second_order: x.sigma_second_order,
            worst_case: x.worst_case,
            rss: x.rss,
            resolution: x.resolution,
            nonlinearity: x.nonlinearity,
            contributions: x
                .contributions
                .iter()
                .map(|c| ContributionJson { term: c.label.clone(), share: c.share })
                .collect(),
            gradient: by_name(&pnames, &x.gradient),
            monte_carlo: mc.map(|mc| {
                let o = &mc.outputs[r];
                McOutputJson {
                    mean: o.mean,
                    sigma: o.sigma,
                    sigma_standard_error: o.sigma_standard_error,
                    resolution: o.resolution,
                    quantile_resolution: o.quantile_resolution,
                    quantiles: o.quantiles.iter().map(|&(p, value)| QuantileJson { p, value }).collect(),
                }
            }),
        })
        .collect()
}

/// One spec of the report: the response, its limits, and the model
/// file's half-width and reliability when it is the model's.
struct SpecEntry {
    response: Response,
    name: String,
    lower: Option<f64>,
    upper: Option<f64>,
    half_width: Option<f64>,
    reliability: Option<f64>,
}

/// The specs of `--spec`, and the model file's output specs not replaced
/// by one (±T about the nominal value `value(r)`; an output not finite
/// here has none).
fn spec_entries(
    info: &ModelInfo,
    given: &[String],
    value: impl Fn(Response) -> Option<f64>,
) -> Result<Vec<SpecEntry>, CliError> {
    let mut out = Vec::new();
    for g in given {
        let (name, spec) = crate::cli::args::parse_spec(g).map_err(CliError::Usage)?;
        let r = info.response(&name).map_err(|e| CliError::Usage(e.to_string()))?;
        if out.iter().any(|e: &SpecEntry| e.response == r) {
            return Err(CliError::Usage(format!("`{name}` has two --spec: expected one spec per response")));
        }
        let (lower, upper, half_width) = match spec {
            crate::cli::args::SpecArg::Range(lo, hi) => (lo, hi, None),
            crate::cli::args::SpecArg::Within(t) => match value(r) {
                Some(y) => (Some(y - t), Some(y + t), Some(t)),
                None => return Err(CliError::Run(format!("`{name}` has no finite value here for a spec ±{t}"))),
            },
        };
        out.push(SpecEntry { response: r, name, lower, upper, half_width, reliability: None });
    }
    for (k, o) in info.outputs.iter().enumerate() {
        let (Some(spec), Some(y)) = (o.spec, value(Response::Output(k))) else { continue };
        if out.iter().any(|e| e.response == Response::Output(k)) {
            continue;
        }
        out.push(SpecEntry {
            response: Response::Output(k),
            name: o.name.to_string(),
            lower: Some(y - spec.half_width),
            upper: Some(y + spec.half_width),
            half_width: Some(spec.half_width),
            reliability: Some(spec.reliability),
        });
    }
    Ok(out)
}

/// Each spec's predicted capability, the sampled fraction outside with its
/// interval, and the rare-defect estimates where computed.
fn specs_json<const NZ: usize, const NP: usize>(
    p: &spintol::Propagation<NZ, NP>,
    specs: &[SpecEntry],
    mc: Option<&spintol::McResult>,
    rare: &[Option<Result<spintol::SpecDefects, String>>],
    warnings: &mut Vec<String>,
) -> Result<Vec<SpecJson>, CliError> {
    let mut out = Vec::new();
    for (s, rare) in specs.iter().zip(rare) {
        // A response without statistics here is already a warning.
        let Ok(stats) = p.stats(s.response) else { continue };
        // A response the tolerances do not move has no capability to state.
        let c = match stats.capability(s.lower, s.upper) {
            Ok(c) => c,
            Err(e) => {
                warnings.push(format!("no spec statistics of `{}`: {e}", s.name));
                continue;
            }
        };
        let (one, two) = (c.first_order, c.second_order);
        let sampled = mc.and_then(|r| {
            let f = r.outputs.get(p.first.info.mc_index(s.response))?.outside_fraction?;
            let n = r.valid.max(1);
            let (lo, hi) = spintol::wilson_interval((f * n as f64).round() as usize, n, 0.95);
            Some((f, (f * (1.0 - f) / n as f64).sqrt(), [lo, hi]))
        });
        let rare = match rare {
            Some(Ok(d)) => Some(d),
            Some(Err(e)) => {
                warnings.push(format!("no rare-defect estimate of `{}`: {e}", s.name));
                None
            }
            None => None,
        };
        out.push(SpecJson {
            output: s.name.clone(),
            lower: s.lower,
            upper: s.upper,
            half_width: s.half_width,
            reliability: s.reliability,
            outside_first_order: one.outside,
            outside_second_order: two.map(|c| c.outside),
            yield_first_order: one.yield_fraction,
            yield_second_order: two.map(|c| c.yield_fraction),
            ppm_first_order: one.ppm,
            ppm_second_order: two.map(|c| c.ppm),
            cp_first_order: one.cp,
            cpk_first_order: one.cpk,
            cpk_second_order: two.map(|c| c.cpk),
            outside_monte_carlo: sampled.map(|s| s.0),
            outside_monte_carlo_standard_error: sampled.map(|s| s.1),
            outside_monte_carlo_interval_95: sampled.map(|s| s.2),
            rare_form: rare.map(|d| d.form()),
            rare_sorm: rare.and_then(|d| d.sorm()),
            rare_importance_sampling: rare.and_then(|d| d.importance()).map(|x| x.0),
            rare_importance_sampling_standard_error: rare.and_then(|d| d.importance()).map(|x| x.1),
            met: s.reliability.map(|rel| two.unwrap_or(one).outside <= 1.0 - rel),
        });
    }
    Ok(out)
}

/// The text report: the tolerances and correlations, the warnings, each
/// output's statistics (with Monte Carlo when run), the variance
/// contributions and the timings.
fn text_report(
    info: &ModelInfo,
    tolerances: &str,
    a: &ToleranceArgs,
    responses: &[Row],
    mc: Option<&spintol::McResult>,
    doc: &ToleranceReportJson,
    analytic_s: f64,
) -> String {
    let mut text = format!("{} at Ω = {} rad/s, tolerances: {tolerances}\n", info.name, plain(a.omega));
    if !doc.correlations.is_empty() {
        text.push_str(&format!(
            "correlations: {}\n",
            doc.correlations.iter().map(|c| format!("ρ({}, {}) = {}", c.a, c.b, c.rho)).collect::<Vec<_>>().join(", ")
        ));
    }
    for w in &doc.warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    text.push('\n');
    let mut rows = Vec::new();
    for (r, x) in responses.iter().map(|row| (row.index, row.stats)) {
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
        if let Some(mc) = mc {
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
    let crow: Vec<Vec<String>> = responses
        .iter()
        .map(|row| row.stats)
        .map(|x| {
            vec![
                x.name.clone(),
                x.contributions
                    .iter()
                    .map(|c| format!("{} {:.1}%", c.label, 100.0 * c.share))
                    .collect::<Vec<_>>()
                    .join(", "),
            ]
        })
        .collect();
    text.push_str(&table(&["output", "shares"], &crow));
    if !doc.specs.is_empty() {
        text.push_str(&specs_text(info, &doc.specs));
    }
    text.push_str(&format!("\nanalytic (solve, first and second order, statistics): {:.1} µs\n", analytic_s * 1e6));
    if let Some(r) = mc {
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
        for (s, e) in &r.failures {
            text.push_str(&format!("  sample {s}: {e}\n"));
        }
    }
    text
}

/// The specs table: limits, fraction outside and Cpk to first and second
/// order, the sampled fraction with its 95 % interval, and SORM /
/// importance sampling where the rate is below what Monte Carlo resolves.
fn specs_text(info: &ModelInfo, specs: &[SpecJson]) -> String {
    let opt = |v: Option<f64>, d: usize| v.map_or("-".into(), |x| num(x, d));
    let rows: Vec<Vec<String>> = specs
        .iter()
        .map(|s| {
            let unit = info.response(&s.output).map_or("", |r| info.response_unit(r));
            let spec = match (s.half_width, s.lower, s.upper) {
                (Some(t), _, _) => format!("±{} {unit}", num(t, 4)),
                (None, Some(l), Some(h)) => format!("[{}, {}] {unit}", num(l, 6), num(h, 6)),
                (None, Some(l), None) => format!("> {} {unit}", num(l, 6)),
                (None, None, Some(h)) => format!("< {} {unit}", num(h, 6)),
                _ => "-".into(),
            };
            let mc = match (s.outside_monte_carlo, s.outside_monte_carlo_interval_95) {
                (Some(f), Some([lo, hi])) => format!("{} [{}, {}]", num(f, 3), num(lo, 2), num(hi, 2)),
                _ => "-".into(),
            };
            let rare = match (s.rare_sorm, s.rare_importance_sampling, s.rare_importance_sampling_standard_error) {
                (Some(sorm), Some(is), Some(se)) => format!("{} / {} ± {}", num(sorm, 3), num(is, 3), num(se, 2)),
                (Some(sorm), _, _) => num(sorm, 3),
                (None, Some(is), Some(se)) => format!("- / {} ± {}", num(is, 3), num(se, 2)),
                (None, _, _) => s.rare_form.map_or("-".into(), |f| num(f, 3)),
            };
            vec![
                s.output.clone(),
                spec,
                num(s.outside_first_order, 3),
                opt(s.outside_second_order, 3),
                opt(s.ppm_second_order.or(Some(s.ppm_first_order)), 3),
                num(s.cpk_first_order, 3),
                opt(s.cpk_second_order, 3),
                mc,
                rare,
                s.met.map_or(String::new(), |m| if m { "met" } else { "not met" }.to_string()),
            ]
        })
        .collect();
    let mut text = String::from("\nspecs (normal Y for the predictions; MC with its 95 % Wilson interval; SORM / importance sampling where the rate is below 10/N):\n");
    text.push_str(&table(
        &[
            "output",
            "spec",
            "outside (1st)",
            "outside (2nd)",
            "ppm",
            "Cpk (1st)",
            "Cpk (2nd)",
            "outside (MC)",
            "SORM / IS",
            "",
        ],
        &rows,
    ));
    text
}
