//! `spintol place`: the value of design parameters at which an output's
//! sensitivity to a toleranced parameter vanishes at the operating speed,
//! with the output and its σ before and after and a figure of σ against Ω
//! for both designs.

use crate::cli::args::{parse_range, PlaceArgs};
use crate::cli::common::{
    domain_warnings, emit, param, run_error, study, tolerance_list, with_tolerances, write_svg, CliError, CliResult,
};
use crate::cli::json::{tolerances_used, ToleranceUsedJson};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, plain, table};
use serde::Serialize;
use spintol::Study;
use spintol::SweepOptions;
use spintol::{ModelInfo, Response, ScalarResidual};

#[derive(Serialize)]
struct AdjustedJson {
    parameter: &'static str,
    before: f64,
    after: f64,
    relative_change: Option<f64>,
}

#[derive(Serialize, Clone)]
struct DesignJson {
    output_value: f64,
    sensitivity: f64,
    sigma_first_order: Option<f64>,
    sigma_second_order: Option<f64>,
}

#[derive(Serialize)]
struct PlaceJson {
    model: &'static str,
    output: String,
    unit: &'static str,
    parameter: &'static str,
    omega_rad_s: f64,
    adjusted: Vec<AdjustedJson>,
    least_relative_change: bool,
    already_zero: bool,
    other_solutions_in_range: Vec<f64>,
    iterations: usize,
    tolerances: Vec<ToleranceUsedJson>,
    before: DesignJson,
    after: DesignJson,
    figure: Option<String>,
    warnings: Vec<String>,
}

/// `LO:HI` of a parameter.
fn parse_span(s: &str, what: &str) -> Result<(f64, f64), CliError> {
    let bad = || CliError::Usage(format!("malformed {what} `{s}`, expected LO:HI with LO < HI, e.g. 0.1:0.2"));
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (a.trim().parse().map_err(|_| bad())?, b.trim().parse().map_err(|_| bad())?);
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(bad());
    }
    Ok((a, b))
}

/// Output value, sensitivity and σ of one design at the study's Ω.
fn design<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    r: Response,
    k: usize,
) -> Result<DesignJson, CliError> {
    let eq = st.equilibrium().map_err(|e| run_error("no equilibrium of the design", &e))?;
    let s = st.sensitivities().map_err(|e| run_error("no sensitivities of the design", &e))?;
    let (s1, s2) = if st.tolerances().active().is_empty() {
        (None, None)
    } else {
        let p = st.propagate().map_err(|e| run_error("tolerance propagation failed", &e))?;
        let x = p.stats(r).map_err(|e| run_error("no statistics of the output", &e))?;
        (Some(x.sigma_first_order), x.sigma_second_order)
    };
    let value = eq.response_value(r).map_err(|e| run_error("no value of the output", &e))?;
    Ok(DesignJson { output_value: value, sensitivity: s.gradient(r)[k], sigma_first_order: s1, sigma_second_order: s2 })
}

/// Runs `spintol place` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &PlaceArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.at)?, &a.tol)?;
    let r = M::INFO.response(&a.output).map_err(|e| CliError::Usage(e.to_string()))?;
    let k = param::<M, NZ, NP>(&a.param)?;
    for p in &a.adjust {
        param::<M, NZ, NP>(p)?;
    }
    let range = a.range.as_deref().map(|s| parse_span(s, "--range")).transpose()?;
    let (lo, hi) = match &a.sweep {
        Some(s) => {
            let (lo, hi, _) = parse_range(s, false)?;
            (lo, hi)
        }
        // From a quarter of the speed to twice it (on its side of zero).
        None if a.at > 0.0 => (0.25 * a.at, 2.0 * a.at),
        None if a.at < 0.0 => (2.0 * a.at, 0.25 * a.at),
        None => (0.0, 1.0),
    };
    let adjust: Vec<&str> = a.adjust.iter().map(String::as_str).collect();
    let placed = st
        .place(&a.output, &a.param, &adjust, range.map(|(lo, hi)| lo..=hi))
        .map_err(|e| run_error("placement failed", &e))?;
    let after = st
        .clone()
        .with_params(placed.params)
        .and_then(|s| s.with_guess_values(placed.z))
        .map_err(|e| run_error("the new design", &e))?;
    let before_d = design(&st, r, k)?;
    let after_d = design(&after, r, k)?;
    let mut warnings = domain_warnings(&st);
    warnings.extend(domain_warnings(&after).into_iter().map(|w| format!("new design: {w}")));
    let figure = sigma_figure::<M, NZ, NP>(&st, &after, a, (lo, hi), (r, k), &mut warnings)?;
    let view = PlaceView {
        adjusted: &placed.adjusted,
        least_change: placed.least_change,
        already_zero: placed.already_zero,
        other_solutions: &placed.other_solutions,
        iterations: placed.iterations,
        sensitivity_before: placed.sensitivity_before,
        tolerances: tolerance_list::<M, NZ, NP>(st.tolerances()),
        designs: (before_d, after_d),
    };
    let tolerances = tolerances_used::<M, NZ, NP>(st.tolerances(), st.params());
    report(&M::INFO, a, (r, k), view, tolerances, figure, warnings)
}

/// A placement with the sizes erased, for the report below (compiled once
/// for every model).
struct PlaceView<'a> {
    adjusted: &'a [spintol::Adjusted],
    least_change: bool,
    already_zero: bool,
    other_solutions: &'a [f64],
    iterations: usize,
    sensitivity_before: f64,
    /// The study's tolerances in one line.
    tolerances: String,
    /// Output, sensitivity and σ before and after.
    designs: (DesignJson, DesignJson),
}

/// The JSON and the text of a placement.
fn report(
    info: &ModelInfo,
    a: &PlaceArgs,
    (r, k): (Response, usize),
    placed: PlaceView,
    tolerances: Vec<ToleranceUsedJson>,
    figure: Option<String>,
    warnings: Vec<String>,
) -> CliResult {
    let (yname, bname, unit) = (info.response_name(r), info.parameters[k].name, info.response_unit(r));
    let doc = PlaceJson {
        model: info.name,
        output: yname.clone(),
        unit,
        parameter: bname,
        omega_rad_s: a.at,
        adjusted: placed
            .adjusted
            .iter()
            .map(|x| AdjustedJson {
                parameter: x.name(),
                before: x.before,
                after: x.after,
                relative_change: (x.before != 0.0).then(|| (x.after - x.before) / x.before.abs()),
            })
            .collect(),
        least_relative_change: placed.least_change,
        already_zero: placed.already_zero,
        other_solutions_in_range: placed.other_solutions.to_vec(),
        iterations: placed.iterations,
        tolerances,
        before: placed.designs.0.clone(),
        after: placed.designs.1.clone(),
        figure: figure.clone(),
        warnings: warnings.clone(),
    };
    let text = text_report(info, a, &placed, &doc, (r, k), &warnings);
    emit(a.model.json, &doc, text)
}

/// The figure of σ(Y) against Ω for both designs (sweeps over [lo, hi]
/// from the equilibrium at the operating speed), or the warning that says
/// why there is none.
fn sigma_figure<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    after: &Study<M, NZ, NP>,
    a: &PlaceArgs,
    (lo, hi): (f64, f64),
    (r, k): (Response, usize),
    warnings: &mut Vec<String>,
) -> Result<Option<String>, CliError> {
    let (yname, bname, unit) = (M::INFO.response_name(r), M::PARAMETERS[k].name, M::INFO.response_unit(r));
    let adjust: Vec<&str> = a.adjust.iter().map(String::as_str).collect();
    if st.tolerances().active().is_empty() {
        warnings.push("no toleranced parameter (give --tol): σ is not computed and no figure is written".into());
    } else if lo < hi {
        let opts = SweepOptions::grid((hi - lo) / 100.0).with_sigma();
        let curve = |s: &Study<M, NZ, NP>| -> Result<Vec<(f64, f64)>, String> {
            // Start the trace from the equilibrium at the operating speed.
            let start = s.clone().at(a.at).equilibrium().map(|e| e.z).unwrap_or(*s.guess_values());
            let s = s.clone().at(lo).with_guess_values(start).map_err(|e| e.to_string())?;
            let sw = s.sweep(hi, &opts).map_err(|e| e.to_string())?;
            let pts = sw.sigmas(&yname).map_err(|e| e.to_string())?;
            if pts.len() < 2 {
                return Err(format!("the trace gave {} point(s) ({})", pts.len(), sw.stop));
            }
            if pts.last().is_some_and(|p| p.0 < hi - 1e-9 * hi.abs()) {
                return Err(format!(
                    "the trace ended at {} rad/s before the range did ({})",
                    num(pts.last().map_or(lo, |p| p.0), 6),
                    sw.stop
                ));
            }
            Ok(pts)
        };
        match (curve(st), curve(after)) {
            (Ok(b), Ok(c)) => {
                let chart = Chart {
                    title: format!("{}: σ({yname}) before and after placing the zero of ∂{yname}/∂{bname}", M::NAME),
                    x_label: "Ω [rad/s]".into(),
                    y_label: format!("σ({yname}) [{unit}]"),
                    series: vec![
                        Series::new("before".to_string(), b, Style::Line),
                        Series::new(format!("after ({})", adjust.join(", ")), c, Style::Line),
                    ],
                    markers: vec![(a.at, format!("W = {}", plain(a.at)))],
                    categories: Vec::new(),
                };
                write_svg(&a.plot, &chart)?;
                return Ok(Some(a.plot.clone()));
            }
            (Err(e), _) | (_, Err(e)) => warnings.push(format!(
                "figure not written: the σ sweep over [{}, {}] rad/s failed: {e}",
                plain(lo),
                plain(hi)
            )),
        }
    } else {
        warnings.push(format!("figure not written: the sweep range [{}, {}] needs A < B", plain(lo), plain(hi)));
    }
    Ok(None)
}

/// The text report: the adjusted parameters before and after, the output,
/// its sensitivity and σ for both designs, other solutions in the range,
/// the figure and the warnings.
fn text_report(
    info: &ModelInfo,
    a: &PlaceArgs,
    placed: &PlaceView,
    doc: &PlaceJson,
    (r, k): (Response, usize),
    warnings: &[String],
) -> String {
    let (yname, bname, unit) = (info.response_name(r), info.parameters[k].name, info.response_unit(r));
    let adjust: Vec<&str> = a.adjust.iter().map(String::as_str).collect();
    let rows: Vec<Vec<String>> = placed
        .adjusted
        .iter()
        .map(|x| {
            let rel = if x.before != 0.0 {
                format!("{} %", num(100.0 * (x.after - x.before) / x.before.abs(), 4))
            } else {
                "-".into()
            };
            vec![x.name().to_string(), num(x.before, 8), num(x.after, 10), rel]
        })
        .collect();
    let mut text = if placed.already_zero {
        format!(
            "{}: ∂{yname}/∂{bname} already vanishes at Ω = {} rad/s (|∂{yname}/∂{bname}| = {}, below 1e-12 of its natural size): nothing to adjust\n",
            info.name,
            plain(a.at),
            num(placed.sensitivity_before.abs(), 2)
        )
    } else {
        String::new()
    };
    text += &format!(
        "{}{}\n\n{}",
        if placed.already_zero {
            String::new()
        } else {
            format!(
                "{}: ∂{yname}/∂{bname} = 0 at Ω = {} rad/s by adjusting {}",
                info.name,
                plain(a.at),
                adjust.join(", ")
            )
        },
        if placed.already_zero {
            ""
        } else if placed.least_change {
            " (the least relative change Σ (ΔP/P)²)"
        } else {
            ""
        },
        table(&["parameter", "before", "after", "change"], &rows)
    );
    let sig = |d: &DesignJson| match (d.sigma_first_order, d.sigma_second_order) {
        (Some(a), Some(b)) => format!("{} / {}", num(a, 4), num(b, 4)),
        (Some(a), None) => num(a, 4),
        _ => "-".into(),
    };
    let rows2 = vec![
        vec!["before".into(), num(doc.before.output_value, 8), num(doc.before.sensitivity, 4), sig(&doc.before)],
        vec!["after".into(), num(doc.after.output_value, 8), num(doc.after.sensitivity, 4), sig(&doc.after)],
    ];
    text.push_str(&format!(
        "\nat Ω = {} rad/s, tolerances: {}\n{}",
        plain(a.at),
        placed.tolerances,
        table(
            &[
                "design",
                &format!("{yname} [{unit}]"),
                &format!("∂{yname}/∂{bname}"),
                &format!("σ({yname}) 1st / 2nd order [{unit}]")
            ],
            &rows2
        )
    ));
    if !placed.other_solutions.is_empty() {
        text.push_str(&format!(
            "other values of {} in the range with ∂{yname}/∂{bname} = 0: {}\n",
            adjust[0],
            placed.other_solutions.iter().map(|v| num(*v, 8)).collect::<Vec<_>>().join(", ")
        ));
    }
    if let Some(f) = &doc.figure {
        text.push_str(&format!("figure: {f}\n"));
    }
    for w in warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    text
}
