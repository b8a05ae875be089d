//! `spintol zero`: the speeds at which an output's sensitivity to a
//! parameter vanishes.

use crate::cli::args::{parse_range, ZeroArgs};
use crate::cli::commands::scatter::{self, Tolerated};
use crate::cli::common::{emit, param, run_error, study, with_tolerances, CliError, CliResult};
use crate::cli::json::{ZeroJson, ZeroSpeedJson};
use crate::cli::table::{num, plain, table};
use spintol::StopReason;
use spintol::{ModelInfo, Response, ScalarResidual};

/// Runs `spintol zero` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ZeroArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    let r = M::INFO.response(&a.output).map_err(|e| CliError::Usage(e.to_string()))?;
    let k = param::<M, NZ, NP>(&a.param)?;
    let found = st
        .zero_sensitivity_speeds(&a.output, &a.param, lo..=hi, a.samples)
        .map_err(|e| run_error("zero-sensitivity search failed", &e))?;
    let with_tol = !a.scatter.tol.tol.is_empty();
    let tst = if with_tol { Some(with_tolerances(st.clone(), &a.scatter.tol)?) } else { None };
    let tol = match &tst {
        Some(t) => {
            let found_scatter = t
                .zero_scatter(&found, &a.output, &a.param, scatter::samples(&a.scatter)?)
                .map_err(|e| run_error("scatter of the zero speeds", &e))?;
            let title = format!(
                "{}: zero speed of ∂{}/∂{} under the tolerances",
                M::NAME,
                M::INFO.response_name(r),
                M::PARAMETERS[k].name
            );
            Some(Tolerated::of(t, &found_scatter, a.scatter.plot.as_deref(), &title)?)
        }
        None => None,
    };
    let speeds: Vec<(f64, f64, f64, usize)> =
        found.speeds.iter().map(|z| (z.omega, z.value, z.slope, z.newton_iterations)).collect();
    let view = Found { speeds, identically_zero: found.identically_zero, stop: &found.stop, poles: &found.poles };
    report(&M::INFO, a, (r, k), (lo, hi), &view, tol)
}

/// What the search found, with the sizes erased (the report below is
/// compiled once for every model).
struct Found<'a> {
    /// (Ω, Y there, ∂²Y/∂b∂Ω, Newton iterations) of each zero speed.
    speeds: Vec<(f64, f64, f64, usize)>,
    identically_zero: bool,
    stop: &'a StopReason,
    poles: &'a [(f64, f64)],
}

fn report(
    info: &ModelInfo,
    a: &ZeroArgs,
    (r, k): (Response, usize),
    (lo, hi): (f64, f64),
    found: &Found,
    tol: Option<Tolerated>,
) -> CliResult {
    let zs = &found.speeds;
    let (yname, bname) = (&info.response_name(r), info.parameters[k].name);
    let complete = matches!(found.stop, StopReason::LeftRange { .. });
    let (rows_json, list, used, active) = Tolerated::parts(tol);
    let doc = ZeroJson {
        model: info.name,
        output: yname.clone(),
        parameter: bname,
        omega_range_rad_s: [lo, hi],
        speeds: zs
            .iter()
            .map(|&(omega_rad_s, value, slope, newton_iterations)| ZeroSpeedJson {
                omega_rad_s,
                value,
                d2_output_dparam_domega: slope,
                newton_iterations,
            })
            .collect(),
        identically_zero: found.identically_zero,
        trace_stop: found.stop.to_string(),
        whole_range_searched: complete,
        sign_changes_without_zero: found.poles.iter().map(|&(a, c)| [a, c]).collect(),
        scatter: rows_json.clone(),
        tolerances: used,
    };
    let rows: Vec<Vec<String>> = zs.iter().map(|z| vec![num(z.0, 10), num(z.1, 7), num(z.2, 4)]).collect();
    let mut text = if found.identically_zero {
        format!("∂{yname}/∂{bname} vanishes all along the branch for Ω in [{}, {}] rad/s: `{bname}` does not act on `{yname}` there\n", plain(lo), plain(hi))
    } else if zs.is_empty() {
        format!("∂{yname}/∂{bname} does not vanish on the branch for Ω in [{}, {}] rad/s\n", plain(lo), plain(hi))
    } else {
        format!(
            "speeds where ∂{yname}/∂{bname} = 0 ({}):\n\n{}",
            info.name,
            table(&["Ω [rad/s]", &format!("{yname} [{}]", info.response_unit(r)), "∂²/∂b∂Ω"], &rows)
        )
    };
    if let (Some(list), Some(rows_json)) = (&list, &rows_json) {
        if !zs.is_empty() {
            text.push_str(&format!("tolerances: {list}"));
            text.push_str(&scatter::text(info, "Ω₀", rows_json, &active));
        }
    }
    if !complete {
        text.push_str(&format!("warning: only part of the range was searched: {}\n", found.stop));
    }
    for (a, c) in found.poles {
        text.push_str(&format!(
            "note: ∂{yname}/∂{bname} changes sign between {} and {} rad/s without vanishing (a critical point), not a zero speed\n",
            num(*a, 8),
            num(*c, 8)
        ));
    }
    emit(a.model.json, &doc, text)
}
