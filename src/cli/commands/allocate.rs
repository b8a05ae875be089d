//! `spintol allocate`: the loosest (cheapest) tolerances that keep an
//! output within ±T_Y at a reliability, against the current tolerances,
//! checked by second-order σ and a Monte Carlo yield, with a bar chart of
//! the variance shares before and after.

use crate::cli::args::AllocateArgs;
use crate::cli::common::{
    domain_warnings, emit, mc_warnings, param, run_error, run_mc, study, tolerance_label, with_tolerances, write_svg,
    CliError, CliResult,
};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, plain, table};
use serde::Serialize;
use spintol::Study;
use spintol::{AllocateOptions, Cost};
use spintol::{McSettings, Sampler, SpecLimit};
use spintol::{ModelInfo, Response, ScalarResidual};
use spintol::{Tolerance, Tolerances};

#[derive(Serialize)]
struct AllocatedJson {
    parameter: &'static str,
    sensitivity: f64,
    current_half_width: Option<f64>,
    allocated_half_width: Option<f64>,
    current_share: Option<f64>,
    allocated_share: f64,
    at_bound: Option<&'static str>,
    no_first_order_effect: bool,
}

#[derive(Serialize)]
struct YieldJson {
    samples: usize,
    valid: usize,
    /// None when more than 1 % of the samples were excluded (outside the
    /// domain or unsolved): the others would not be the population.
    within_spec: Option<f64>,
    standard_error: Option<f64>,
    excluded_fraction: f64,
}

#[derive(Serialize)]
struct AllocateJson {
    model: &'static str,
    output: String,
    unit: &'static str,
    omega_rad_s: f64,
    nominal: f64,
    spec_half_width: f64,
    spec_reliability: f64,
    method: &'static str,
    parameters: Vec<AllocatedJson>,
    sigma_allowed: f64,
    sigma_first_order: f64,
    sigma_second_order: Option<f64>,
    second_order_rescalings: usize,
    spec_not_binding: bool,
    held: Vec<&'static str>,
    cost_allocated: f64,
    cost_current: Option<f64>,
    yield_allocated: Option<YieldJson>,
    yield_current: Option<YieldJson>,
    figure: String,
    warnings: Vec<String>,
}

/// `T_Y[:REL]`, REL as 0.95 or 95 %.
fn parse_spec(s: &str) -> Result<(f64, f64), CliError> {
    let bad = || {
        CliError::Usage(format!(
            "malformed spec `{s}`, expected T_Y[:RELIABILITY] with T_Y > 0 and 0.01 ≤ RELIABILITY < 1, e.g. 50e-6 or 50e-6:0.95"
        ))
    };
    crate::cli::args::parse_spec_width(s).ok_or_else(bad)
}

/// `NAME=T[%]` as an absolute half-width at the study's parameters.
fn parse_bound<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    s: &str,
    params: &[f64; NP],
    flag: &str,
) -> Result<(usize, f64), CliError> {
    let bad = || CliError::Usage(format!("malformed {flag} `{s}`, expected NAME=T[%] with T > 0, e.g. a=0.5% or k=2"));
    let (name, v) = s.split_once('=').ok_or_else(bad)?;
    let k = param::<M, NZ, NP>(name.trim())?;
    let v = v.trim();
    let t = match v.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().map_err(|_| bad())? / 100.0 * params[k].abs(),
        None => v.parse::<f64>().map_err(|_| bad())?,
    };
    if !(t > 0.0 && t.is_finite()) {
        return Err(bad());
    }
    Ok((k, t))
}

/// `NAME=A,B,K`.
fn parse_cost<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(s: &str) -> Result<(usize, Cost), CliError> {
    let bad =
        || CliError::Usage(format!("malformed --cost `{s}`, expected NAME=A,B,K for a cost A + B/T^K, e.g. k=0,2,1"));
    let (name, v) = s.split_once('=').ok_or_else(bad)?;
    let k = param::<M, NZ, NP>(name.trim())?;
    let parts: Vec<f64> = v.split(',').map(|x| x.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    let [a, b, e] = parts.as_slice() else { return Err(bad()) };
    Ok((k, Cost { a: *a, b: *b, k: *e }))
}

/// Largest --mc of `allocate` (it runs two Monte Carlo studies).
const MAX_ALLOCATE_SAMPLES: usize = 10_000_000;

/// The yield: fraction of Monte Carlo samples with Y within ±T of nominal;
/// None (with a warning) when the Monte Carlo fails.
fn yield_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    r: Response,
    nominal: f64,
    t: f64,
    n: usize,
    seed: u64,
    warnings: &mut Vec<String>,
    which: &str,
) -> Option<YieldJson> {
    let mc = McSettings::new(n, seed, Sampler::Plain).with_spec_limits(vec![SpecLimit {
        index: M::INFO.mc_index(r),
        lower: Some(nominal - t),
        upper: Some(nominal + t),
    }]);
    let res = match run_mc(st, &mc) {
        Ok(res) => res,
        Err(CliError::Usage(m) | CliError::Run(m)) => {
            warnings.push(format!("{which} tolerances: no Monte Carlo yield: {m}"));
            return None;
        }
        Err(CliError::Closed) => return None,
    };
    warnings.extend(mc_warnings(&res).into_iter().map(|w| format!("{which}: {w}")));
    let excluded = res.excluded_fraction();
    let y = 1.0 - res.outputs[M::INFO.mc_index(r)].outside_fraction.unwrap_or(0.0);
    let representative = excluded <= 0.01;
    if !representative {
        warnings.push(format!(
            "{which} tolerances: no yield given: {} % of the samples were excluded, so the others are not the population",
            num(100.0 * excluded, 3)
        ));
    }
    Some(YieldJson {
        samples: n,
        valid: res.valid,
        within_spec: representative.then_some(y),
        standard_error: representative.then(|| (y * (1.0 - y) / res.valid.max(1) as f64).sqrt()),
        excluded_fraction: excluded,
    })
}

/// Runs `spintol allocate` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &AllocateArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.omega)?, &a.tol)?;
    let r = M::INFO.response(&a.output).map_err(|e| CliError::Usage(e.to_string()))?;
    let (spec, reliability) = match (&a.spec, r) {
        (Some(s), _) => parse_spec(s)?,
        (None, Response::Output(k)) if M::OUTPUTS[k].spec.is_some() => {
            let s = M::OUTPUTS[k].spec.expect("checked");
            (s.half_width, s.reliability)
        }
        (None, _) => {
            return Err(CliError::Usage(format!(
                "`{}` has no spec in the model file, expected --spec T_Y[:RELIABILITY]",
                a.output
            )))
        }
    };
    let params = params_of::<M, NZ, NP>(a, st.tolerances())?;
    if a.mc > MAX_ALLOCATE_SAMPLES {
        return Err(CliError::Usage(format!(
            "--mc {}: allocate runs two Monte Carlo studies, expected at most {MAX_ALLOCATE_SAMPLES} samples",
            a.mc
        )));
    }
    let options = options_of::<M, NZ, NP>(a, st.params(), &params)?;
    let names: Vec<&str> = params.iter().map(|&k| M::PARAMETERS[k].name).collect();
    let alloc =
        st.allocate(&a.output, spec, reliability, &names, &options).map_err(|e| run_error("allocation failed", &e))?;
    let eq = st.equilibrium().map_err(|e| run_error("no equilibrium", &e))?;
    let nominal = eq.response_value(r).map_err(|e| run_error("no value", &e))?;
    // The current tolerances (all of the study's: the allocated ones and
    // the held ones), their shares, and the allocated parameters' cost.
    let current: Tolerances<NP> = st.tolerances().clone();
    let mut warnings = domain_warnings(&st);
    let st_alloc =
        st.clone().with_tolerances(alloc.tolerances.clone()).map_err(|e| run_error("allocated tolerances", &e))?;
    warnings.extend(domain_warnings(&st_alloc).into_iter().map(|w| format!("allocated: {w}")));
    let (y_alloc, y_cur) = if a.mc > 0 && !alloc.tolerances.active().is_empty() {
        let ya = yield_of(&st_alloc, r, nominal, spec, a.mc, a.seed, &mut warnings, "allocated");
        let yc = if current.active().is_empty() {
            None
        } else {
            yield_of(&st, r, nominal, spec, a.mc, a.seed, &mut warnings, "current")
        };
        (ya, yc)
    } else {
        (None, None)
    };
    if let Some(YieldJson { within_spec: Some(p), standard_error: Some(se), .. }) = &y_alloc {
        if !a.worst_case && p + 3.0 * se < reliability {
            warnings.push(format!(
                "the Monte Carlo yield {} ± {} is below the {} asked for: the distribution of {} is not normal at these tolerances",
                num(*p, 5),
                num(*se, 2),
                plain(reliability),
                M::INFO.response_name(r)
            ));
        }
    }
    let view = AllocView {
        allocated: &alloc.allocated,
        held: &alloc.held,
        cost: alloc.cost,
        sigma_first_order: alloc.sigma_first_order,
        sigma_second_order: alloc.sigma_second_order,
        sigma_allowed: alloc.sigma_allowed,
        second_order_iterations: alloc.second_order_iterations,
        slack: alloc.slack,
        current: &alloc.current,
        current_tolerances: (0..NP).map(|k| current.get(k)).collect(),
        params: st.params().to_vec(),
    };
    report(&M::INFO, a, r, &view, &names, (nominal, spec, reliability), (y_alloc, y_cur), warnings)
}

/// An allocation with the parameter count erased, for the report below
/// (compiled once for every model).
struct AllocView<'a> {
    allocated: &'a [spintol::Allocated],
    held: &'a [&'static str],
    cost: f64,
    sigma_first_order: f64,
    sigma_second_order: Option<f64>,
    sigma_allowed: f64,
    second_order_iterations: usize,
    slack: bool,
    current: &'a spintol::CurrentTolerances,
    /// The study's current tolerance of every parameter.
    current_tolerances: Vec<Option<Tolerance>>,
    /// The study's parameter values.
    params: Vec<f64>,
}

/// The figure, the JSON and the text of an allocation.
#[allow(clippy::too_many_arguments)]
fn report(
    info: &ModelInfo,
    a: &AllocateArgs,
    r: Response,
    alloc: &AllocView,
    names: &[&str],
    (nominal, spec, reliability): (f64, f64, f64),
    (y_alloc, y_cur): (Option<YieldJson>, Option<YieldJson>),
    warnings: Vec<String>,
) -> CliResult {
    let cost_current = alloc.current.cost;
    let params = names;
    let unit = info.response_unit(r);
    let yname = info.response_name(r);
    // Current shares in the allocation's own measure: of σ² (statistical)
    // or of Σ |g| T (worst case).
    let shares_cur = &alloc.current.shares;
    // The figure: shares before and after, parameters by allocated share.
    let mut order: Vec<usize> = (0..params.len()).collect();
    order.sort_by(|&i, &j| alloc.allocated[j].share.total_cmp(&alloc.allocated[i].share));
    write_svg(&a.plot, &shares_chart(info.name, a, &yname, alloc, &order, names))?;
    let doc = AllocateJson {
        model: info.name,
        output: yname.clone(),
        unit,
        omega_rad_s: a.omega,
        nominal,
        spec_half_width: spec,
        spec_reliability: reliability,
        method: if a.worst_case { "worst case" } else { "statistical (RSS), first order" },
        parameters: alloc
            .allocated
            .iter()
            .zip(shares_cur)
            .map(|(x, sc)| AllocatedJson {
                parameter: x.name(),
                sensitivity: x.gradient,
                current_half_width: alloc.current_tolerances[x.index].map(|t| t.half_width),
                allocated_half_width: x.half_width.is_finite().then_some(x.half_width),
                current_share: *sc,
                allocated_share: x.share,
                at_bound: x.at_bound.map(|lo| match (lo, x.bound_from_domain) {
                    (true, _) => "min",
                    (false, true) => "domain",
                    (false, false) => "max",
                }),
                no_first_order_effect: x.free,
            })
            .collect(),
        sigma_allowed: alloc.sigma_allowed,
        sigma_first_order: alloc.sigma_first_order,
        sigma_second_order: alloc.sigma_second_order,
        second_order_rescalings: alloc.second_order_iterations,
        spec_not_binding: alloc.slack,
        held: alloc.held.to_vec(),
        cost_allocated: alloc.cost,
        cost_current,
        yield_allocated: y_alloc,
        yield_current: y_cur,
        figure: a.plot.clone(),
        warnings: warnings.clone(),
    };
    let text = text_report(info.name, a, &doc, alloc, &order, (nominal, spec, reliability), &warnings);
    emit(a.model.json, &doc, text)
}

/// The parameters to allocate: `--params` (each once), else the toleranced
/// ones.
fn params_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    a: &AllocateArgs,
    tolerances: &Tolerances<NP>,
) -> Result<Vec<usize>, CliError> {
    let mut params: Vec<usize> = Vec::new();
    for p in &a.params {
        let k = param::<M, NZ, NP>(p.trim())?;
        if params.contains(&k) {
            return Err(CliError::Usage(format!("`{p}` is listed twice in --params, expected each once")));
        }
        params.push(k);
    }
    if params.is_empty() {
        params = tolerances.active();
    }
    if params.is_empty() {
        return Err(CliError::Usage(format!(
            "no parameters to allocate: give --params or --tol (parameters of `{}`: {})",
            M::NAME,
            M::INFO.param_names().join(", ")
        )));
    }
    Ok(params)
}

/// The allocation options of `--worst-case`, `--cost`, `--min` and `--max`,
/// each for an allocated parameter and once.
fn options_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    a: &AllocateArgs,
    values: &[f64; NP],
    params: &[usize],
) -> Result<AllocateOptions, CliError> {
    let mut options = AllocateOptions::new().worst_case(a.worst_case);
    let allocated_only = |k: usize, flag: &str, item: &str| -> Result<(), CliError> {
        if params.contains(&k) {
            Ok(())
        } else {
            Err(CliError::Usage(format!(
                "{flag} {item}: `{}` is not allocated, expected one of {}",
                M::PARAMETERS[k].name,
                params.iter().map(|&j| M::PARAMETERS[j].name).collect::<Vec<_>>().join(", ")
            )))
        }
    };
    let mut seen = std::collections::HashSet::new();
    let mut once = |flag: &'static str, k: usize| -> Result<(), CliError> {
        if seen.insert((flag, k)) {
            Ok(())
        } else {
            Err(CliError::Usage(format!("{flag} for `{}` twice, expected each once", M::PARAMETERS[k].name)))
        }
    };
    for c in &a.cost {
        let (k, cost) = parse_cost::<M, NZ, NP>(c)?;
        allocated_only(k, "--cost", c)?;
        once("--cost", k)?;
        options = options.cost(M::PARAMETERS[k].name, cost.a, cost.b, cost.k);
    }
    for b in &a.min {
        let (k, t) = parse_bound::<M, NZ, NP>(b, values, "--min")?;
        allocated_only(k, "--min", b)?;
        once("--min", k)?;
        options = options.min(M::PARAMETERS[k].name, t);
    }
    for b in &a.max {
        let (k, t) = parse_bound::<M, NZ, NP>(b, values, "--max")?;
        allocated_only(k, "--max", b)?;
        once("--max", k)?;
        options = options.max(M::PARAMETERS[k].name, t);
    }
    Ok(options)
}

/// The figure: each parameter's share before and after, by allocated share.
fn shares_chart(
    model: &str,
    a: &AllocateArgs,
    yname: &str,
    alloc: &AllocView,
    order: &[usize],
    names: &[&str],
) -> Chart {
    let pct = |x: f64| 100.0 * x;
    let shares_cur = &alloc.current.shares;
    Chart {
        title: format!(
            "{model}: shares of {} of {yname} at Ω = {} rad/s",
            if a.worst_case { "the worst case" } else { "σ²" },
            plain(a.omega)
        ),
        x_label: "parameter".into(),
        y_label: "share [%]".into(),
        series: vec![
            Series::new(
                "current tolerances",
                order
                    .iter()
                    .enumerate()
                    .filter_map(|(x, &i)| shares_cur[i].map(|s| (x as f64 - 0.2, pct(s))))
                    .collect(),
                Style::Bars,
            )
            .bar_width(0.38),
            Series::new(
                "allocated",
                order.iter().enumerate().map(|(x, &i)| (x as f64 + 0.2, pct(alloc.allocated[i].share))).collect(),
                Style::Bars,
            )
            .bar_width(0.38),
        ],
        markers: Vec::new(),
        categories: order.iter().enumerate().map(|(x, &i)| (x as f64, names[i].to_string())).collect(),
    }
}

/// The text report: the table of allocated tolerances and shares, σ or the
/// worst case against the spec, rescalings, slack, cost, the held
/// parameters, yields and warnings.
fn text_report(
    model: &str,
    a: &AllocateArgs,
    doc: &AllocateJson,
    alloc: &AllocView,
    order: &[usize],
    (nominal, spec, reliability): (f64, f64, f64),
    warnings: &[String],
) -> String {
    let shares_cur = &alloc.current.shares;
    let cost_current = alloc.current.cost;
    let pct = |x: f64| 100.0 * x;
    let ks = spintol::sigmas_for(reliability);
    let (yname, unit) = (doc.output.clone(), doc.unit);
    let label = |t: Option<Tolerance>| t.map_or("-".to_string(), |t| tolerance_label(&t));
    let rows: Vec<Vec<String>> = order
        .iter()
        .map(|&i| {
            let x = &alloc.allocated[i];
            let k = x.index;
            let alloc_t = if x.half_width.is_finite() {
                let mut s = format!("±{}", num(x.half_width, 4));
                if alloc.params[k] != 0.0 {
                    s.push_str(&format!(" ({} %)", num(100.0 * x.half_width / alloc.params[k].abs(), 3)));
                }
                s
            } else {
                "any (no first-order effect)".into()
            };
            vec![
                x.name().to_string(),
                num(x.gradient, 4),
                label(alloc.current_tolerances[k]),
                alloc_t,
                shares_cur[i].map_or("-".into(), |s| format!("{} %", num(pct(s), 3))),
                format!("{} %", num(pct(x.share), 3)),
                match (x.at_bound, x.bound_from_domain) {
                    (Some(true), _) => "min".into(),
                    (Some(false), true) => "domain".into(),
                    (Some(false), false) => "max".into(),
                    (None, _) => String::new(),
                },
            ]
        })
        .collect();
    let mut text = format!(
        "{model}: tolerances keeping {yname} = {} {unit} within ±{} {unit}{} ({}) at Ω = {} rad/s\n\n{}",
        num(nominal, 8),
        num(spec, 4),
        if a.worst_case { String::new() } else { format!(" at {}", plain(reliability)) },
        doc.method,
        plain(a.omega),
        table(
            &["parameter", &format!("∂{yname}/∂b"), "current", "allocated", "share now", "share allocated", "bound"],
            &rows
        )
    );
    if a.worst_case {
        text.push_str(&format!(
            "\nworst case Σ |∂Y/∂b| T = {} {unit} (allowed {})\n",
            num(alloc.sigma_first_order, 5),
            num(spec, 5)
        ));
    } else {
        text.push_str(&format!(
            "\nσ({yname}) allowed {} {unit} (T_Y / {}); allocated: first order {}, second order {}\n",
            num(alloc.sigma_allowed, 5),
            num(ks, 4),
            num(alloc.sigma_first_order, 5),
            alloc.sigma_second_order.map_or("-".into(), |s| num(s, 5))
        ));
    }
    if alloc.second_order_iterations > 0 {
        text.push_str(&format!(
            "the first-order allocation missed the spec on the second-order σ: rescaled {} time(s) on the second-order σ\n",
            alloc.second_order_iterations
        ));
    }
    if alloc.slack {
        text.push_str("the spec is not binding: every tolerance is at its upper bound\n");
    }
    text.push_str(&format!(
        "cost Σ (A + B/T^k): allocated {}, current {}\n",
        num(alloc.cost, 5),
        cost_current
            .map_or("- (a parameter has no current tolerance, or the cost is not finite)".into(), |c| num(c, 5))
    ));
    if !alloc.held.is_empty() {
        text.push_str(&format!(
            "held at their current tolerances (they keep their share of the spec): {}\n",
            alloc.held.join(", ")
        ));
    }
    for (which, y) in [("allocated", &doc.yield_allocated), ("current", &doc.yield_current)] {
        if let Some(YieldJson { samples, within_spec: Some(p), standard_error: Some(se), .. }) = y {
            text.push_str(&format!(
                "Monte Carlo yield ({which} tolerances, {samples} samples): {} ± {} within ±{} {unit}\n",
                num(*p, 5),
                num(*se, 2),
                num(spec, 4)
            ));
        }
    }
    text.push_str(&format!("figure: {}\n", a.plot));
    for w in warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    text
}
