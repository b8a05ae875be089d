//! `spintol defects`: rare defect rates beyond output specs by FORM, SORM
//! and importance sampling ([`spintol::Study::spec_defects`]).

use crate::cli::args::{parse_spec, DefectsArgs, SpecArg};
use crate::cli::common::{
    domain_warnings, emit, run_error, study, tolerance_list, with_tolerances, CliError, CliResult,
};
use crate::cli::json::{tolerances_used, DefectSideJson, DefectsJson, SpecDefectsJson, ToleranceUsedJson};
use crate::cli::table::{num, table};
use spintol::{DefectRate, Limit, ModelInfo, ScalarResidual, SpecDefects};

/// Runs `spintol defects` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &DefectsArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.omega)?, &a.tol)?;
    let specs = specs_of(&M::INFO, &a.spec)?;
    let mut found = Vec::new();
    for (name, spec) in &specs {
        let d = match *spec {
            SpecArg::Within(t) => st.spec_defects_within(name, t, a.samples, a.seed),
            SpecArg::Range(lo, hi) => st.spec_defects(name, lo, hi, a.samples, a.seed),
        }
        .map_err(|e| run_error(&format!("defect rate of `{name}`"), &e))?;
        found.push((name.clone(), d));
    }
    let warnings = domain_warnings(&st);
    let tolerances =
        (tolerance_list::<M, NZ, NP>(st.tolerances()), tolerances_used::<M, NZ, NP>(st.tolerances(), st.params()));
    report(&M::INFO, a, &found, tolerances, warnings)
}

/// The specs of the command line, or the model file's output specs.
fn specs_of(info: &ModelInfo, given: &[String]) -> Result<Vec<(String, SpecArg)>, CliError> {
    if !given.is_empty() {
        return given.iter().map(|s| parse_spec(s).map_err(CliError::Usage)).collect();
    }
    let specs: Vec<(String, SpecArg)> =
        info.outputs.iter().filter_map(|o| Some((o.name.to_string(), SpecArg::Within(o.spec?.half_width)))).collect();
    if specs.is_empty() {
        return Err(CliError::Usage(format!(
            "model `{}` has no output spec: give --spec NAME=LO:HI or NAME=±T (responses: {})",
            info.name,
            info.response_names().join(", ")
        )));
    }
    Ok(specs)
}

fn side_json(d: &DefectRate) -> DefectSideJson {
    let is = d.importance.as_ref();
    DefectSideJson {
        limit: d.limit.value(),
        side: if matches!(d.limit, Limit::Above(_)) { "above" } else { "below" },
        nominal: d.nominal,
        beta: d.design.beta,
        first_order_normal: d.first_order,
        form: d.form,
        sorm_breitung: d.sorm.breitung,
        sorm_hohenbichler_rackwitz: d.sorm.hohenbichler,
        curvatures: d.sorm.curvatures.clone(),
        importance_sampling: is.map(|i| i.probability),
        importance_sampling_standard_error: is.map(|i| i.standard_error),
        importance_samples: is.map_or(0, |i| i.samples),
        importance_failed_solves: is.map_or(0, |i| i.failed),
        design_point: d.parameters.iter().map(|p| (p.name.to_string(), p.value)).collect(),
        design_point_u: d.parameters.iter().map(|p| (p.name.to_string(), p.u)).collect(),
        solves: d.solves,
    }
}

/// A probability in the tables: scientific with 3 digits, and in ppm.
fn rate(p: f64) -> String {
    format!("{} ({} ppm)", num(p, 3), num(p * 1e6, 3))
}

/// The rate table, design points and warnings of one spec.
fn spec_text(name: &str, unit: &str, d: &SpecDefects) -> String {
    let sides: Vec<&DefectRate> = d.lower.iter().chain(d.upper.iter()).collect();
    let nominal = match sides.first() {
        Some(s) => format!("nominal {} {unit}", num(s.nominal, 8)),
        None => "every limit beyond reach".to_string(),
    };
    let mark = |l: &Limit| if matches!(l, Limit::Above(_)) { ">" } else { "<" };
    let mut rows = Vec::new();
    for s in &sides {
        let is = s.importance.as_ref();
        rows.push(vec![
            format!("{} {} {unit}", mark(&s.limit), num(s.limit.value(), 6)),
            num(s.design.beta, 4),
            rate(s.first_order),
            rate(s.form),
            s.sorm.hohenbichler.map_or("n/a".into(), rate),
            is.map_or("-".into(), |i| match i.defects {
                0 => format!("no defect in {}", i.samples),
                _ => format!("{} ± {}", num(i.probability, 3), num(i.standard_error, 2)),
            }),
        ]);
    }
    for (l, p) in &d.beyond_reach {
        let what = if *p > 0.5 { "1 (nominal beyond it)" } else { "< 5e-308" };
        let limit = format!("{} {} {unit}", mark(l), num(l.value(), 6));
        rows.push(vec![limit, "> 37.5".into(), String::new(), what.into(), what.into(), String::new()]);
    }
    if rows.len() >= 2 {
        let is = d.importance().map_or("-".into(), |(p, se)| format!("{} ± {}", num(p, 3), num(se, 2)));
        let sorm = d.sorm().map_or("n/a".into(), rate);
        rows.push(vec!["outside".into(), String::new(), rate(d.first_order()), rate(d.form()), sorm, is]);
    }
    let mut text = format!("\n{name}, {nominal}:\n");
    text.push_str(&table(&["limit", "β", "1st-order normal", "FORM", "SORM (HR)", "importance sampling"], &rows));
    let prow: Vec<Vec<String>> = sides
        .iter()
        .map(|s| {
            let side = if matches!(s.limit, Limit::Above(_)) { "above" } else { "below" };
            let params: Vec<String> = s
                .parameters
                .iter()
                .map(|p| format!("{} = {} (u = {})", p.name, num(p.value, 6), num(p.u, 3)))
                .collect();
            vec![side.to_string(), params.join(", ")]
        })
        .collect();
    if !prow.is_empty() {
        text.push_str("most probable defect (parameter values, and u in standard-normal units):\n");
        text.push_str(&table(&["limit", "design point"], &prow));
    }
    for s in &sides {
        if let Some(i) = s.importance.as_ref().filter(|i| i.failed > 0) {
            text.push_str(&format!(
                "warning: {} of {} importance samples could not be solved (their weight, at most {} more, is not counted)\n",
                i.failed,
                i.samples,
                num(i.unevaluated_weight, 2)
            ));
        }
        if s.sorm.hohenbichler.is_none() && s.design.beta > 0.0 {
            text.push_str("warning: SORM does not apply (a curvature κ with 1 + βκ ≤ 0): trust importance sampling\n");
        }
    }
    text
}

/// The JSON of one spec.
fn spec_json(name: &str, unit: &'static str, d: &SpecDefects) -> SpecDefectsJson {
    SpecDefectsJson {
        response: name.to_string(),
        unit,
        sides: d.lower.iter().chain(d.upper.iter()).map(side_json).collect(),
        outside_first_order_normal: d.first_order(),
        outside_form: d.form(),
        outside_sorm: d.sorm(),
        outside_importance_sampling: d.importance().map(|x| x.0),
        outside_importance_sampling_standard_error: d.importance().map(|x| x.1),
        beyond_reach: d.beyond_reach.iter().map(|(l, p)| (l.value(), *p)).collect(),
    }
}

/// The JSON and the text (compiled once for every model).
fn report(
    info: &ModelInfo,
    a: &DefectsArgs,
    found: &[(String, SpecDefects)],
    (list, used): (String, Vec<ToleranceUsedJson>),
    warnings: Vec<String>,
) -> CliResult {
    let mut text = format!(
        "{}: rare defect rates at Ω = {} rad/s (FORM and SORM at the most probable defect, importance sampling about it: {} re-solves per limit)\ntolerances: {list}\n",
        info.name,
        num(a.omega, 6),
        a.samples
    );
    let mut specs = Vec::new();
    for (name, d) in found {
        let unit = info.response(name).map(|r| info.response_unit(r)).unwrap_or("");
        text.push_str(&spec_text(name, unit, d));
        specs.push(spec_json(name, unit, d));
    }
    text.push_str("\nβ: distance of the most probable defect from the nominal design in standard-normal space (P ≈ Φ(−β)); 1st-order normal: Y normal with the first-order σ, what linear propagation predicts\n");
    for w in &warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    let doc = DefectsJson {
        model: info.name,
        omega_rad_s: a.omega,
        tolerances: used,
        importance_samples: a.samples,
        seed: a.seed,
        specs,
        warnings,
    };
    emit(a.model.json, &doc, text)
}
