//! `spintol zero`: the speeds at which an output's sensitivity to a
//! parameter vanishes.

use crate::cli::args::{parse_range, ZeroArgs};
use crate::cli::commands::scatter;
use crate::cli::common::{emit, output, param, run_error, study, tolerance_list, unit_of, with_tolerances, CliResult};
use crate::cli::json::{tolerances_used, ZeroJson, ZeroSpeedJson};
use crate::cli::table::{num, plain, table};
use spintol::ScalarResidual;
use spintol::StopReason;

/// Runs `spintol zero` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ZeroArgs) -> CliResult {
    let (lo, hi, _) = parse_range(&a.omega, false)?;
    let st = study(m, &a.model, lo)?;
    let r = output::<M, NZ, NP>(&a.output)?;
    let k = param::<M, NZ, NP>(&a.param)?;
    let found = st
        .zero_sensitivity_speeds(&a.output, &a.param, lo..=hi, a.samples)
        .map_err(|e| run_error("zero-sensitivity search failed", &e))?;
    let zs = &found.speeds;
    let names = M::INFO.z_names();
    let (yname, bname) = (&names[r], M::PARAMETERS[k].name);
    let complete = matches!(found.stop, StopReason::LeftRange { .. });
    // With tolerances: how each zero speed moves with the parameters.
    let with_tol = !a.scatter.tol.tol.is_empty();
    let tst = if with_tol { Some(with_tolerances(st.clone(), &a.scatter.tol)?) } else { None };
    let scat = match &tst {
        Some(t) => {
            let found_scatter = t
                .zero_scatter(&found, &a.output, &a.param, scatter::samples(&a.scatter)?)
                .map_err(|e| run_error("scatter of the zero speeds", &e))?;
            let title =
                format!("{}: zero speed of ∂{}/∂{} under the tolerances", M::NAME, names[r], M::PARAMETERS[k].name);
            scatter::rows::<M, NZ, NP>(&found_scatter, a.scatter.plot.as_deref(), &title)?
        }
        None => Vec::new(),
    };
    let doc = ZeroJson {
        model: M::NAME,
        output: yname.clone(),
        parameter: bname,
        omega_range_rad_s: [lo, hi],
        speeds: zs
            .iter()
            .map(|z| ZeroSpeedJson {
                omega_rad_s: z.omega,
                value: z.z[r],
                d2_output_dparam_domega: z.slope,
                newton_iterations: z.newton_iterations,
            })
            .collect(),
        identically_zero: found.identically_zero,
        trace_stop: found.stop.to_string(),
        whole_range_searched: complete,
        sign_changes_without_zero: found.poles.iter().map(|&(a, c)| [a, c]).collect(),
        scatter: tst.as_ref().map(|_| scat.clone()),
        tolerances: tst.as_ref().map(|t| tolerances_used::<M, NZ, NP>(t.tolerances(), t.params())),
    };
    let rows: Vec<Vec<String>> = zs.iter().map(|z| vec![num(z.omega, 10), num(z.z[r], 7), num(z.slope, 4)]).collect();
    let mut text = if found.identically_zero {
        format!("∂{yname}/∂{bname} vanishes all along the branch for Ω in [{}, {}] rad/s: `{bname}` does not act on `{yname}` there\n", plain(lo), plain(hi))
    } else if zs.is_empty() {
        format!("∂{yname}/∂{bname} does not vanish on the branch for Ω in [{}, {}] rad/s\n", plain(lo), plain(hi))
    } else {
        format!(
            "speeds where ∂{yname}/∂{bname} = 0 ({}):\n\n{}",
            M::NAME,
            table(&["Ω [rad/s]", &format!("{yname} [{}]", unit_of::<M, NZ, NP>(r)), "∂²/∂b∂Ω"], &rows)
        )
    };
    if let Some(t) = &tst {
        if !zs.is_empty() {
            text.push_str(&format!("tolerances: {}", tolerance_list::<M, NZ, NP>(t.tolerances())));
            text.push_str(&scatter::text::<M, NZ, NP>("Ω₀", &scat, t.tolerances()));
        }
    }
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
    emit(a.model.json, &doc, text)
}
