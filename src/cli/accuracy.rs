//! `spintol bench --accuracy`: speed against error of every way spintol
//! offers to get σ of one output under one tolerance — analytic first and
//! second order, Monte Carlo with four samplers at four sample counts (20
//! seeds each: the spread of the error, not one draw), first-order σ from
//! dual numbers (Newton's iteration in dual arithmetic through the generic
//! residual) and from finite differences of re-solves at several steps —
//! for the double
//! pendulum (θ1, L1) and the governor (d, k) at Ω = 4 rad/s (every method
//! timed from the solved nominal equilibrium, as Monte Carlo is), at a small
//! (0.3 %) and a large (10 %) tolerance. The reference is a control-variate
//! Monte Carlo with 2²⁰ samples (its standard error is printed: it is far
//! below every compared error at 0.3 %, and below the first-order error at
//! 10 %). A table and an SVG (log₁₀ |error| against log₁₀ time).

use super::bench::median_time;
use super::common::{CliError, CliResult};
use super::svg::{Chart, Series, Style};
use super::table::{num, table};
use spintol::model::ScalarResidual;
use spintol::solve::{solve, Settings};
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::Study;
use std::hint::black_box;

/// One method's row: time and the spread of |σ − σ_ref| / σ_ref.
struct Row {
    method: String,
    seconds: f64,
    /// Median over seeds (the error itself for deterministic methods).
    median_error: f64,
    /// Largest over seeds.
    max_error: f64,
}

/// The rows of one study.
fn study_rows<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    output: &str,
    param: &str,
    percent: f64,
    seeds: u64,
) -> Result<(f64, f64, Vec<Row>), CliError> {
    let fail = |e: spintol::Error| CliError::Run(format!("{} {param} ± {percent} %: {e}", M::NAME));
    let st = Study::new(m, 4.0).tolerance_percent(param, percent).map_err(fail)?;
    let r = M::INFO.z_index(output).map_err(fail)?;
    let k = M::INFO.param_index(param).map_err(fail)?;
    let mut reference = McSettings::new(1 << 20, 7, Sampler::ControlVariate);
    reference.threads = 0;
    let refr = st.monte_carlo(&reference).map_err(fail)?;
    let (sigma_ref, sigma_ref_se) = (refr.outputs[r].sigma, refr.outputs[r].sigma_standard_error);
    let err = |s: f64| ((s - sigma_ref) / sigma_ref).abs();
    let mut rows = Vec::new();
    let p = st.propagate().map_err(fail)?;
    let first = p.responses[r].sigma_first_order;
    let second = p.responses[r].sigma_second_order.unwrap_or(f64::NAN);
    // Every method is timed from the solved nominal equilibrium, as Monte
    // Carlo is (its `seconds` exclude the nominal solve).
    let eq = st.equilibrium().map_err(fail)?;
    let cov = st.tolerances.covariance();
    let t_first = median_time(
        || {
            let s = spintol::sensitivity::sensitivities_to(&st.model, black_box(&eq), &[k]);
            black_box(spintol::stats::propagate::first_order_sigma(&s.dz_db, &cov));
        },
        200,
        11,
    );
    let t_second = median_time(
        || drop(black_box(spintol::stats::propagate::propagate(&st.model, black_box(&eq), &st.tolerances))),
        50,
        11,
    );
    rows.push(Row {
        method: "analytic, first order".into(),
        seconds: t_first,
        median_error: err(first),
        max_error: err(first),
    });
    rows.push(Row {
        method: "analytic, second order".into(),
        seconds: t_second,
        median_error: err(second),
        max_error: err(second),
    });
    // First order from dual numbers: Newton's iteration in dual numbers
    // from the equilibrium (every parameter and Ω seeded at once), no
    // generated derivative function.
    let dual = || {
        spintol::sensitivity::by_dual_numbers(&st.model, black_box(&eq))
            .map(|s| spintol::stats::propagate::first_order_sigma(&s.dz_db, &cov)[r])
    };
    // (A row only where the dual-number iteration settles.)
    if let Ok(sd) = dual() {
        rows.push(Row {
            method: format!("dual numbers, first order ({NP} parameters + Ω)"),
            seconds: median_time(|| _ = black_box(dual()), 50, 11),
            median_error: err(sd),
            max_error: err(sd),
        });
    }
    // First-order σ from central differences of re-solves, relative step h.
    let sigma_k = st.tolerances.sigma(k);
    for h in [1e-2, 1e-4, 1e-6, 1e-8] {
        let fd = || -> Option<f64> {
            let e = &eq;
            let dh = h * st.params[k].abs();
            let at = |d: f64| {
                let mut b = st.params;
                b[k] += d;
                solve(&st.model, &e.z, &b, st.omega, &Settings::default()).ok().map(|x| x.z[r])
            };
            Some(((at(dh)? - at(-dh)?) / (2.0 * dh)).abs() * sigma_k)
        };
        let Some(s) = fd() else { continue };
        let t = median_time(|| _ = black_box(fd()), 20, 11);
        rows.push(Row {
            method: format!("finite differences, h = {h:e}"),
            seconds: t,
            median_error: err(s),
            max_error: err(s),
        });
    }
    for (sampler, sizes) in [
        (Sampler::Plain, [1000, 5000, 30_000, 100_000]),
        (Sampler::LatinHypercube, [1000, 5000, 30_000, 100_000]),
        (Sampler::Sobol, [1024, 4096, 32_768, 131_072]),
        (Sampler::ControlVariate, [1000, 5000, 30_000, 100_000]),
    ] {
        for n in sizes {
            let mut errs = Vec::new();
            let mut times = Vec::new();
            for seed in 0..seeds {
                let res = st.monte_carlo(&McSettings::new(n, 1000 + seed, sampler)).map_err(fail)?;
                errs.push(err(res.outputs[r].sigma));
                times.push(res.seconds);
            }
            errs.sort_by(f64::total_cmp);
            times.sort_by(f64::total_cmp);
            rows.push(Row {
                method: format!("Monte Carlo {}, N = {n}", sampler.name()),
                seconds: times[times.len() / 2],
                median_error: errs[errs.len() / 2],
                max_error: *errs.last().unwrap_or(&f64::NAN),
            });
        }
    }
    Ok((sigma_ref, sigma_ref_se, rows))
}

/// Runs the four studies, prints the tables and writes `out/speed_error.svg`
/// (or the given file).
pub fn run(svg: &str, seeds: u64) -> CliResult {
    use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
    if cfg!(debug_assertions) {
        outln!("note: a debug build; run `cargo run --release -- bench --accuracy` for meaningful times\n");
    }
    let mut series = Vec::new();
    for (label, res) in [
        ("A: double pendulum, σ(θ1), L1 ± 0.3 %", study_rows(DoublePendulum, "theta1", "L1", 0.3, seeds)),
        ("A: double pendulum, σ(θ1), L1 ± 10 %", study_rows(DoublePendulum, "theta1", "L1", 10.0, seeds)),
        ("B1: governor, σ(d), k ± 0.3 %", study_rows(Governor, "d", "k", 0.3, seeds)),
        ("B1: governor, σ(d), k ± 10 %", study_rows(Governor, "d", "k", 10.0, seeds)),
    ] {
        let (sigma_ref, se, rows) = res?;
        let base = rows[0].seconds;
        outln!(
            "{label} at Ω = 4 rad/s: reference σ = {} (control-variate Monte Carlo, 2^20 samples, SE {} = {} %)",
            num(sigma_ref, 6),
            num(se, 2),
            num(100.0 * se / sigma_ref, 2)
        );
        let body: Vec<Vec<String>> = rows
            .iter()
            .map(|r| {
                vec![
                    r.method.clone(),
                    format!("{} µs", num(r.seconds * 1e6, 4)),
                    format!("{}×", num(r.seconds / base, 3)),
                    num(r.median_error, 2),
                    num(r.max_error, 2),
                ]
            })
            .collect();
        out!("{}", table(&["method", "time", "vs first order", "|error| median", "|error| max (20 seeds)"], &body));
        outln!("");
        let pts = |f: &dyn Fn(&Row) -> bool| -> Vec<(f64, f64)> {
            rows.iter()
                .filter(|r| f(r) && r.median_error > 0.0)
                .map(|r| (r.seconds.log10(), r.median_error.log10()))
                .collect()
        };
        if label.contains("0.3 %") {
            let short = label.split(':').next().unwrap_or(label);
            let c = series.len() / 4;
            series.push(
                Series::new(
                    format!("{short} analytic, dual numbers"),
                    pts(&|r| r.method.starts_with("analytic") || r.method.starts_with("dual")),
                    Style::Markers,
                )
                .color(c),
            );
            series.push(
                Series::new(format!("{short} Monte Carlo"), pts(&|r| r.method.starts_with("Monte")), Style::Markers)
                    .color(c + 2),
            );
            series.push(
                Series::new(
                    format!("{short} finite differences"),
                    pts(&|r| r.method.starts_with("finite")),
                    Style::Markers,
                )
                .color(c + 4),
            );
            series.push(
                Series::new(format!("{short} control variate"), pts(&|r| r.method.contains("control")), Style::Line)
                    .color(c + 6),
            );
        }
    }
    let chart = Chart {
        title: "speed against error of σ at 0.3 % (median of 20 seeds for Monte Carlo)".into(),
        x_label: "log₁₀ time [s]".into(),
        y_label: "log₁₀ |σ − σ_ref| / σ_ref".into(),
        series,
        markers: Vec::new(),
        categories: Vec::new(),
    };
    crate::cli::common::write_svg(svg, &chart)?;
    outln!("figure: {svg}");
    Ok(())
}
