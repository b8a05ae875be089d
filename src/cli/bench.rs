//! `spintol bench`: medians of repeated timings of the generated functions
//! and the runtime's hot paths, per model, measured in one run (so ratios
//! between rows are meaningful). Use a release build; the criterion benches
//! in benches/ are the careful version.

use super::common::{CliError, CliResult};
use super::table::{num, table};
use serde_json::json;
use spintol::model::ScalarResidual;
use spintol::sensitivity::{sensitivities, sensitivities_to};
use spintol::solve::{solve, Settings, WarmStart};
use spintol::stats::monte_carlo::{monte_carlo, McSettings, Sampler};
use spintol::stats::propagate::first_order_sigma;
use spintol::stats::{Tolerance, Tolerances};
use std::hint::black_box;
use std::time::Instant;

/// Median over `reps` batches of the time per call of `f`, in seconds.
pub fn median_time(mut f: impl FnMut(), per_batch: usize, reps: usize) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = Instant::now();
            for _ in 0..per_batch {
                f();
            }
            s.elapsed().as_secs_f64() / per_batch as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Timings of one model at a speed where its guess converges, with 1 %
/// normal tolerances on every parameter unless the model file gives some.
pub fn bench_model<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    omega: f64,
) -> Result<serde_json::Value, CliError> {
    let set = Settings::default();
    let eq = solve(&m, &M::INITIAL_GUESS, &M::NOMINAL, omega, &set)
        .map_err(|e| CliError::Run(format!("{}: {e}", M::NAME)))?;
    let mut tol = Tolerances::from_model(&m);
    if tol.active().is_empty() {
        for k in 0..NP {
            tol.entries[k] = Some(Tolerance::normal(0.01 * M::NOMINAL[k].abs()));
        }
    }
    let cov = tol.covariance();
    let active = tol.active();
    let sens = sensitivities(&m, &eq);
    let mut f = [0.0; NZ];
    let mut j = [[0.0; NZ]; NZ];
    let residual = median_time(|| m.residual(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut f), 2000, 21);
    let jacobian = median_time(|| m.jacobian(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut j), 2000, 21);
    let cold =
        median_time(|| drop(black_box(solve(&m, &M::INITIAL_GUESS, &M::NOMINAL, black_box(omega), &set))), 200, 21);
    let sigma = median_time(
        || _ = black_box(first_order_sigma(&sensitivities_to(&m, black_box(&eq), &active).dz_db, &cov)),
        500,
        21,
    );
    let warm = WarmStart::new(&m, &eq, &sens.dz_db, &set);
    let mut bk = eq.b;
    for k in tol.active() {
        bk[k] += 0.5 * tol.sigma(k);
    }
    let resolve = median_time(|| drop(black_box(warm.solve(black_box(&bk)))), 500, 21);
    // The floors the generated code sets: the evaluations each task needs
    // at least (Newton: F and J per iteration plus F and J at the returned
    // point; a chord re-solve: one F per step plus the final check).
    let chord_residuals = match warm.solve(&bk).map(|w| w.path) {
        Ok(spintol::solve::WarmPath::Chord(n)) => n + 1,
        _ => 0,
    };
    let rj = {
        let mut ff = [0.0; NZ];
        median_time(
            || m.residual_jacobian(black_box(&eq.z), black_box(&eq.b), black_box(omega), &mut ff, &mut j),
            2000,
            21,
        )
    };
    let cold_floor = (eq.iterations + 1) as f64 * rj;
    let resolve_floor = chord_residuals as f64 * residual;
    let mc = median_time(
        || drop(black_box(monte_carlo(&m, &eq, &sens, &tol, &McSettings::new(30_000, 1, Sampler::Plain), None))),
        1,
        5,
    );
    Ok(json!({
        "model": M::NAME, "omega_rad_s": omega,
        "seconds": {"residual": residual, "jacobian": jacobian, "cold_solve": cold, "sensitivities_and_sigma": sigma, "warm_resolve": resolve, "monte_carlo_30000": mc},
        "operations": {"residual": op(M::OPS, "residual"), "jacobian": op(M::OPS, "jacobian")},
        "cold_solve_iterations": eq.iterations,
        "floors_seconds": {"cold_solve": cold_floor, "warm_resolve": resolve_floor, "residual_jacobian": rj},
        "warm_resolve_residuals": chord_residuals,
    }))
}

fn op(ops: &[(&str, spintol::OpCount)], name: &str) -> u32 {
    ops.iter().find(|(n, _)| *n == name).map_or(0, |(_, c)| c.total())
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
                "MC 30 000 [ms]"
            ],
            &rows
        )
    );
    outln!("\nmedians of repeated batches in one run; MC on all cores; floor: the generated evaluations the task needs at least (Newton: F and J per iteration and at the returned point; re-solve: F per chord step)");
    Ok(())
}
