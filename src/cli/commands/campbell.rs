//! `spintol campbell`: the frequencies of a branch against Ω with the
//! excitation orders, and the crossing speeds located exactly with their σ
//! under tolerances.

use crate::cli::args::{parse_range, CampbellArgs};
use crate::cli::common::{emit, run_error, study, tolerance_list, with_tolerances, CliError, CliResult};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, table};
use spintol::{Campbell, ScalarResidual};

/// Runs `spintol campbell` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &CampbellArgs) -> CliResult {
    let (lo, hi, step) = parse_range(&a.omega, true)?;
    let step = step.ok_or_else(|| CliError::Usage("--omega A:B:STEP needs a step".into()))?;
    let orders = parse_orders(&a.orders)?;
    let st = with_tolerances(study(m, &a.model, lo)?, &a.tol)?;
    let c = st.campbell(hi, step, &orders).map_err(|e| run_error("Campbell diagram failed", &e))?;
    let tolerances = tolerance_list::<M, NZ, NP>(st.tolerances());
    report(&c, &tolerances, a)
}

/// `1,2,2.5`: positive orders.
fn parse_orders(s: &str) -> Result<Vec<f64>, CliError> {
    s.split(',')
        .map(|t| match t.trim().parse::<f64>() {
            Ok(k) if k.is_finite() && k > 0.0 => Ok(k),
            _ => Err(CliError::Usage(format!(
                "--orders {s}: `{t}` is not a positive number, expected a list such as 1,2"
            ))),
        })
        .collect()
}

/// The report, sizes erased.
fn report(c: &Campbell, tolerances: &str, a: &CampbellArgs) -> CliResult {
    let name = c.info.name;
    let nmodes = c.points.iter().flat_map(|p| p.tracks.iter().copied()).max().unwrap_or(0);
    let doc = serde_json::json!({
        "model": name,
        "orders": c.orders,
        "tolerances": tolerances,
        "points": c.points.iter().map(|p| serde_json::json!({
            "omega_rad_s": p.omega, "frequencies_rad_s": p.frequencies, "modes": p.tracks, "sigmas_rad_s": p.sigma, "verdict": p.verdict.label(),
            "error": p.error.as_ref().map(ToString::to_string),
        })).collect::<Vec<_>>(),
        "crossings": c.crossings.iter().map(|x| serde_json::json!({
            "mode": x.mode, "order": x.order, "omega_rad_s": x.omega, "frequency_rad_s": x.frequency,
            "slope": x.slope, "sigma_rad_s": x.sigma,
            "d_omega_d_params": c.info.param_names().iter().zip(&x.d_db).map(|(p, v)| (p.to_string(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
        })).collect::<Vec<_>>(),
        "mode_count_changes": c.mode_count_changes().iter().map(|(a, b, n0, n1)| serde_json::json!({"between_rad_s": [a, b], "before": n0, "after": n1})).collect::<Vec<_>>(),
        "tuned": c.tuned.iter().map(|(i, k)| serde_json::json!({"mode": i, "order": k})).collect::<Vec<_>>(),
        "skipped_grid": c.skipped.iter().map(|(w, why)| serde_json::json!({"omega_rad_s": w, "reason": why.to_string()})).collect::<Vec<_>>(),
        "stop": c.stop.to_string(),
        "least_sigma": c.least_sigma.iter().map(|l| serde_json::json!({"mode": l.mode, "omega_rad_s": l.omega, "frequency_rad_s": l.frequency, "sigma_rad_s": l.sigma, "interior": l.interior})).collect::<Vec<_>>(),
        "unlocated": c.unlocated.iter().map(|u| serde_json::json!({
            "mode": u.mode, "order": u.order, "between_rad_s": [u.between.0, u.between.1], "error": u.error.to_string(),
        })).collect::<Vec<_>>(),
    });
    let mut text = format!("{name}: Campbell diagram, {} speeds, orders {:?}\n\n", c.points.len(), c.orders);
    let rows: Vec<Vec<String>> = c
        .crossings
        .iter()
        .map(|x| {
            vec![
                x.mode.to_string(),
                num(x.order, 4),
                num(x.omega, 8),
                num(x.frequency, 6),
                num(x.frequency / std::f64::consts::TAU, 6),
                num(x.slope, 4),
                num(x.sigma, 3),
            ]
        })
        .collect();
    for &(i, k) in &c.tuned {
        text +=
            &format!("mode {} runs on order {} at every speed (tuned: ω = {}·|Ω| to 1e-9)\n", i, num(k, 4), num(k, 4));
    }
    if rows.is_empty() {
        text += "no frequency crosses an order in the range\n";
    } else {
        text += &table(&["mode", "order", "Ω* rad/s", "ω rad/s", "f Hz", "dω/dΩ − k", "σ(Ω*) rad/s"], &rows);
    }
    for u in &c.unlocated {
        text += &format!(
            "warning: mode {} meets order {} between {} and {} rad/s but was not located: {}\n",
            u.mode,
            num(u.order, 4),
            num(u.between.0, 6),
            num(u.between.1, 6),
            u.error
        );
    }
    for (a, b, n0, n1) in c.mode_count_changes() {
        text += &format!(
            "note: the oscillating modes go from {n0} to {n1} between {} and {} rad/s (a critical speed: {})\n",
            num(a, 6),
            num(b, 6),
            if n1 < n0 {
                "the lowest tracks end there, the others keep their numbers"
            } else {
                "new tracks start there, below the others"
            }
        );
    }
    for (w, why) in &c.skipped {
        text += &format!(
            "warning: no equilibrium on the branch at the grid speed {} rad/s ({why}): no modes there\n",
            num(*w, 6)
        );
    }
    text += &format!("trace: {}\n", c.stop);
    for p in c.points.iter().filter(|p| p.error.is_some()) {
        text += &format!(
            "warning: no modes at {} rad/s: {}\n",
            num(p.omega, 6),
            p.error.as_ref().map_or(String::new(), ToString::to_string)
        );
    }
    if !c.least_sigma.is_empty() {
        text += "\nleast σ of each frequency in the range:\n";
        let rows: Vec<Vec<String>> = c
            .least_sigma
            .iter()
            .map(|l| {
                vec![
                    l.mode.to_string(),
                    num(l.omega, 8),
                    num(l.frequency, 6),
                    num(l.sigma, 4),
                    if l.interior { "inside the range".into() } else { "at an end of the mode's stretch".into() },
                ]
            })
            .collect();
        text += &table(&["mode", "Ω rad/s", "ω rad/s", "least σ(ω) rad/s", ""], &rows);
    }
    if !tolerances.is_empty() && (!rows.is_empty() || !c.least_sigma.is_empty()) {
        text += &format!("σ under: {tolerances}\n");
    }
    if let Some(path) = &a.plot {
        let mut series: Vec<Series> = (1..=nmodes)
            .map(|t| {
                let pts = c.points.iter().filter_map(|p| p.track(t).map(|i| (p.omega, p.frequencies[i]))).collect();
                Series::new(format!("mode {t}"), pts, Style::Line).color(t - 1)
            })
            .collect();
        let (w0, w1) = (c.points.first().map_or(0.0, |p| p.omega), c.points.last().map_or(0.0, |p| p.omega));
        for (j, &k) in c.orders.iter().enumerate() {
            series.push(
                Series::new(format!("order {}", num(k, 3)), vec![(w0, k * w0), (w1, k * w1)], Style::Dashed)
                    .color(nmodes + j),
            );
        }
        series.push(
            Series::new("crossings", c.crossings.iter().map(|x| (x.omega, x.frequency)).collect(), Style::Markers)
                .color(7),
        );
        let chart = Chart {
            title: format!("{name}: Campbell diagram (frequencies in the rotating frame)"),
            x_label: "Ω [rad/s]".into(),
            y_label: "ω [rad/s]".into(),
            series,
            markers: Vec::new(),
            categories: Vec::new(),
        };
        crate::cli::common::write_svg(path, &chart)?;
        text += &format!("figure: {path}\n");
    }
    emit(a.model.json, &doc, text)
}
