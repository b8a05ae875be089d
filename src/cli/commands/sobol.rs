//! `spintol sobol`: first-order and total Sobol indices beside the
//! first-order variance shares ([`spintol::Study::sobol_indices`]).

use crate::cli::args::SobolArgs;
use crate::cli::common::{
    domain_warnings, emit, study, tolerance_list, with_tolerances, write_svg, CliError, CliResult,
};
use crate::cli::json::{tolerances_used, SobolIndexJson, SobolJson, SobolResponseJson, ToleranceUsedJson};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, table};
use spintol::{GlobalSensitivity, ModelInfo, ScalarResidual};

/// Runs `spintol sobol` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SobolArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.omega)?, &a.tol)?;
    if st.tolerances().active().is_empty() {
        return Err(CliError::Usage(format!(
            "no toleranced parameter: give --tol NAME=T[%] (parameters of `{}`: {})",
            M::NAME,
            M::INFO.param_names().join(", ")
        )));
    }
    let names: Vec<String> = if a.output.is_empty() { M::INFO.response_names() } else { a.output.clone() };
    for n in &names {
        M::INFO.response(n).map_err(|e| CliError::Usage(e.to_string()))?;
    }
    let mut warnings = domain_warnings(&st);
    let mut found = Vec::new();
    for n in &names {
        match st.sobol_indices(n, a.samples, a.seed) {
            Ok(g) => found.push(g),
            // One response without indices (a constant one, say) leaves the others standing.
            Err(e) => warnings.push(format!("no Sobol indices of `{n}`: {e}")),
        }
    }
    if found.is_empty() {
        return Err(CliError::Run(format!("no Sobol indices: {}", warnings.join("; "))));
    }
    let tolerances =
        (tolerance_list::<M, NZ, NP>(st.tolerances()), tolerances_used::<M, NZ, NP>(st.tolerances(), st.params()));
    report(&M::INFO, a, &found, tolerances, warnings)
}

fn pair(x: Option<(f64, f64)>) -> Option<[f64; 2]> {
    x.map(|(a, b)| [a, b])
}

fn response_json(g: &GlobalSensitivity) -> SobolResponseJson {
    SobolResponseJson {
        response: g.response.clone(),
        variance_sampled: g.sampled.variance,
        variance_quadratic: g.quadratic.variance,
        failed_rows: g.sampled.failed,
        indices: (0..g.parameters.len())
            .map(|i| {
                let (q, s) = (g.quadratic.indices[i], g.sampled.indices[i]);
                SobolIndexJson {
                    parameter: g.parameters[i],
                    first_order_share: g.shares[i],
                    first_quadratic: q.first,
                    total_quadratic: q.total,
                    first: s.first,
                    first_interval_95: pair(s.first_interval),
                    total: s.total,
                    total_interval_95: pair(s.total_interval),
                }
            })
            .collect(),
        disagreements: g.disagreements(),
    }
}

/// One response's table.
fn response_text(g: &GlobalSensitivity) -> String {
    let ci = |v: f64, x: Option<(f64, f64)>| match x {
        Some((lo, hi)) => format!("{} [{}, {}]", num(v, 3), num(lo, 2), num(hi, 2)),
        None => num(v, 3),
    };
    let rows: Vec<Vec<String>> = (0..g.parameters.len())
        .map(|i| {
            let (q, s) = (g.quadratic.indices[i], g.sampled.indices[i]);
            vec![
                g.parameters[i].to_string(),
                format!("{:.1} %", 100.0 * g.shares[i]),
                num(q.first, 3),
                num(q.total, 3),
                ci(s.first, s.first_interval),
                ci(s.total, s.total_interval),
            ]
        })
        .collect();
    let mut text = format!("\n{}:\n", g.response);
    text.push_str(&table(
        &["parameter", "1st-order share", "S (quadratic)", "S_T (quadratic)", "S (sampled)", "S_T (sampled)"],
        &rows,
    ));
    let off = g.disagreements();
    if !off.is_empty() {
        text.push_str(&format!(
            "warning: the first-order shares mislead for {}: the second order carries variance the linear shares do not see\n",
            off.join(", ")
        ));
    }
    if g.sampled.failed > 0 {
        text.push_str(&format!(
            "warning: {} rows of the design could not be solved and were left out\n",
            g.sampled.failed
        ));
    }
    text
}

/// The JSON and the text (compiled once for every model).
fn report(
    info: &ModelInfo,
    a: &SobolArgs,
    found: &[GlobalSensitivity],
    (list, used): (String, Vec<ToleranceUsedJson>),
    warnings: Vec<String>,
) -> CliResult {
    let mut text = format!(
        "{}: Sobol indices at Ω = {} rad/s ({} base samples, {} re-solves per response; 95 % bootstrap intervals)\ntolerances: {list}\n",
        info.name,
        num(a.omega, 6),
        a.samples,
        a.samples * (used.len() + 2)
    );
    for g in found {
        text.push_str(&response_text(g));
    }
    text.push_str("\nS: first-order index (the variance a parameter alone explains), S_T: total (with its interactions); the quadratic columns are exact for the second-order model of the exact derivatives\n");
    if let Some(path) = &a.plot {
        write_svg(path, &chart(info.name, a.omega, &found[0]))?;
        text.push_str(&format!("figure: {path}\n"));
    }
    for w in &warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    let doc = SobolJson {
        model: info.name,
        omega_rad_s: a.omega,
        tolerances: used,
        samples: a.samples,
        seed: a.seed,
        responses: found.iter().map(response_json).collect(),
        warnings,
    };
    emit(a.model.json, &doc, text)
}

/// The figure: per parameter, its first-order share beside the sampled
/// first-order and total Sobol indices, in percent.
fn chart(model: &str, omega: f64, g: &GlobalSensitivity) -> Chart {
    let bars = |label: &str, dx: f64, value: &dyn Fn(usize) -> f64| {
        Series::new(label, (0..g.parameters.len()).map(|i| (i as f64 + dx, 100.0 * value(i))).collect(), Style::Bars)
            .bar_width(0.26)
    };
    Chart {
        title: format!("{model}: variance of {} at Ω = {} rad/s by parameter", g.response, num(omega, 6)),
        x_label: "parameter".into(),
        y_label: "share of the variance [%]".into(),
        series: vec![
            bars("first-order share", -0.28, &|i| g.shares[i]),
            bars("Sobol S (sampled)", 0.0, &|i| g.sampled.indices[i].first),
            bars("Sobol S_T (sampled)", 0.28, &|i| g.sampled.indices[i].total),
        ],
        markers: Vec::new(),
        categories: g.parameters.iter().enumerate().map(|(i, p)| (i as f64, p.to_string())).collect(),
    }
}
