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

use super::common::{run_error, CliError, CliResult};
use super::svg::{Chart, Series, Style};
use super::table::{num, table};
use spintol::bench::{speed_against_error, Row};

/// One study's rows ([`spintol::bench::speed_against_error`]).
fn study<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    output: &str,
    param: &str,
    percent: f64,
    seeds: u64,
) -> Result<spintol::bench::SpeedAgainstError, CliError> {
    speed_against_error(m, output, param, percent, seeds)
        .map_err(|e| run_error(&format!("{} {param} ± {percent} %", M::NAME), &e))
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
        ("A: double pendulum, σ(θ1), L1 ± 0.3 %", study(DoublePendulum, "theta1", "L1", 0.3, seeds)),
        ("A: double pendulum, σ(θ1), L1 ± 10 %", study(DoublePendulum, "theta1", "L1", 10.0, seeds)),
        ("B1: governor, σ(d), k ± 0.3 %", study(Governor, "d", "k", 0.3, seeds)),
        ("B1: governor, σ(d), k ± 10 %", study(Governor, "d", "k", 10.0, seeds)),
    ] {
        let r = res?;
        let (sigma_ref, se, rows) = (r.sigma_ref, r.sigma_ref_se, r.rows);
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
