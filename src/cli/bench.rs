//! `spintol bench`: medians of repeated timings of the generated functions
//! and the runtime's hot paths, per model, measured in one run (so ratios
//! between rows are meaningful). Use a release build; the criterion benches
//! in benches/ are the careful version.

use super::common::{run_error, CliError, CliResult};
use super::table::{num, table};
use serde_json::json;
use spintol::ScalarResidual;

/// Timings of one model at a speed where its guess converges
/// ([`spintol::bench::model_timings`]), as the JSON the command prints.
pub fn bench_model<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    omega: f64,
) -> Result<serde_json::Value, CliError> {
    let t = spintol::bench::model_timings(m, omega).map_err(|e| run_error(M::NAME, &e))?;
    Ok(json!({
        "model": t.model, "omega_rad_s": t.omega,
        "seconds": {"residual": t.residual, "jacobian": t.jacobian, "cold_solve": t.cold_solve, "sensitivities_and_sigma": t.sensitivities_and_sigma, "warm_resolve": t.warm_resolve, "monte_carlo_30000": t.monte_carlo_30000, "modes": t.modes, "sweep_1000": t.sweep_1000, "campbell_1000": t.campbell_1000},
        "operations": {"residual": t.residual_operations, "jacobian": t.jacobian_operations},
        "cold_solve_iterations": t.cold_solve_iterations,
        "floors_seconds": {"cold_solve": t.cold_solve_floor, "warm_resolve": t.warm_resolve_floor, "residual_jacobian": t.residual_jacobian},
        "warm_resolve_residuals": t.warm_resolve_residuals,
    }))
}

pub fn print(results: &[serde_json::Value], as_json: bool) -> CliResult {
    if as_json {
        outln!(
            "{}",
            serde_json::to_string_pretty(
                &json!({"profile": if cfg!(debug_assertions) { "debug" } else { "release" }, "results": results})
            )
            .expect("plain data")
        );
        return Ok(());
    }
    if cfg!(debug_assertions) {
        outln!("note: a debug build; run `cargo run --release -- bench` for meaningful numbers\n");
    }
    let rows: Vec<Vec<String>> = results
        .iter()
        .map(|r| {
            let s = &r["seconds"];
            let ns = |k: &str| num(s[k].as_f64().unwrap_or(f64::NAN) * 1e9, 4);
            vec![
                r["model"].as_str().unwrap_or("").to_string(),
                format!("{} ({} ops)", ns("residual"), r["operations"]["residual"]),
                format!("{} ({} ops)", ns("jacobian"), r["operations"]["jacobian"]),
                format!(
                    "{} ({} it, floor {})",
                    ns("cold_solve"),
                    r["cold_solve_iterations"],
                    num(r["floors_seconds"]["cold_solve"].as_f64().unwrap_or(f64::NAN) * 1e9, 3)
                ),
                ns("sensitivities_and_sigma"),
                format!(
                    "{} ({} F, floor {})",
                    ns("warm_resolve"),
                    r["warm_resolve_residuals"],
                    num(r["floors_seconds"]["warm_resolve"].as_f64().unwrap_or(f64::NAN) * 1e9, 3)
                ),
                num(s["monte_carlo_30000"].as_f64().unwrap_or(f64::NAN) * 1e3, 4),
                s["modes"].as_f64().map_or("–".into(), |x| num(x * 1e6, 4)),
                num(s["sweep_1000"].as_f64().unwrap_or(f64::NAN) * 1e3, 4),
                s["campbell_1000"].as_f64().map_or("–".into(), |x| num(x * 1e3, 4)),
            ]
        })
        .collect();
    out!(
        "{}",
        table(
            &[
                "model",
                "residual [ns]",
                "Jacobian [ns]",
                "cold solve [ns]",
                "sens. + σ [ns]",
                "warm re-solve [ns]",
                "MC 30 000 [ms]",
                "modes [µs]",
                "sweep 1 000 [ms]",
                "Campbell 1 000 [ms]"
            ],
            &rows
        )
    );
    outln!("\nmedians of repeated batches in one run; MC on all cores; floor: the generated evaluations the task needs at least (Newton: F and J per iteration and at the returned point; re-solve: F per chord step); modes: a modal analysis with every frequency's derivatives and σ; sweep and Campbell over [Ω/2, Ω] on a 1 000-point grid (Campbell: the sweep, the modes at every grid point, the crossings with orders 1 and 2 located)");
    Ok(())
}
