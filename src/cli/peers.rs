//! `spintol bench --peers`: the reference mechanisms' tasks of the peer
//! implementations (CasADi, SymPy + SciPy, in ../shared/peers/) timed here
//! and there in one run on one machine, with the ratios. The peers are
//! Python; when Python or the peers are missing, spintol's numbers are
//! printed alone, with the reason.

use super::common::{run_error, CliError, CliResult};
use super::table::{num, table};
use spintol::bench::{peer_tasks, Tasks};

/// The JSON of spintol's times of the peers' tasks.
fn tasks_json(t: &Tasks) -> serde_json::Value {
    serde_json::json!({
        "nominal_solve": t.nominal_solve,
        "solve_sens_sigma": t.solve_sens_sigma,
        "sweep_1000_natural": t.sweep_1000_natural,
        "sweep_1000_arclength": t.sweep_1000_arclength,
        "mc_30000": t.mc_30000,
        "mc_30000_one_core": t.mc_30000_one_core,
    })
}

/// Runs `python3 DIR/bench_peers.py`; its summary (seconds per mechanism and
/// task), or why it could not run.
pub fn run_peers(dir: &str) -> Result<serde_json::Value, String> {
    let script = std::path::Path::new(dir).join("bench_peers.py");
    if !script.is_file() {
        return Err(format!("{} not found", script.display()));
    }
    let out =
        std::process::Command::new("python3").arg(&script).output().map_err(|e| format!("cannot run python3 ({e})"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or("no message");
        return Err(format!(
            "{} failed: {last} (needs `pip install casadi sympy scipy numpy` and gcc)",
            script.display()
        ));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("unreadable output of {}: {e}", script.display()))
}

/// Runs both sides and prints the comparison (or spintol alone).
pub fn compare(dir: &str, as_json: bool) -> CliResult {
    use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
    // The peers' tasks: the pendulum with L1 ± 0.3 % swept over 2.7..8 rad/s,
    // the governor with k ± 0.3 % over 0..14 rad/s, both at Ω = 4 rad/s.
    fn fail(name: &'static str) -> impl Fn(spintol::Error) -> CliError {
        move |e| run_error(name, &e)
    }
    let ours = [
        ("pendulum", peer_tasks(DoublePendulum, "L1", (2.7, 8.0)).map_err(fail("double_pendulum"))?),
        ("governor", peer_tasks(Governor, "k", (0.0, 14.0)).map_err(fail("governor"))?),
    ];
    let peers = run_peers(dir);
    if as_json {
        let doc = serde_json::json!({
            "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
            "spintol_seconds": ours.iter().map(|(n, t)| (n.to_string(), tasks_json(t))).collect::<serde_json::Map<_, _>>(),
            "peers_seconds": peers.as_ref().ok(),
            "peers_error": peers.as_ref().err(),
        });
        let text = serde_json::to_string_pretty(&doc).map_err(|e| CliError::Run(format!("cannot write JSON: {e}")))?;
        outln!("{text}");
        return Ok(());
    }
    if cfg!(debug_assertions) {
        outln!("note: a debug build; run `cargo run --release -- bench --peers` for meaningful numbers\n");
    }
    let peer = |ex: &str, key: &str| -> Option<f64> { peers.as_ref().ok()?.get(ex)?.get(key)?.as_f64() };
    let mut rows = Vec::new();
    for (ex, t) in &ours {
        let casadi_c = |task: &str| peer(ex, &format!("peer_casadi:{task}_fast_newton_codegen_gccO2"));
        let casadi = |task: &str| peer(ex, &format!("peer_casadi:{task}_fast_newton"));
        let sympy = |task: &str| peer(ex, &format!("peer_sympy_scipy:{task}"));
        let line = |label: &str, ours: f64, c: Option<f64>, x: Option<f64>, s: Option<f64>| {
            let time = |v: Option<f64>| v.map_or("-".to_string(), seconds);
            vec![
                format!("{ex}: {label}"),
                seconds(ours),
                time(c),
                c.map_or("-".into(), |c| format!("{}×", num(c / ours, 3))),
                time(x),
                time(s),
            ]
        };
        rows.push(line(
            "cold solve",
            t.nominal_solve,
            casadi_c("nominal_solve"),
            casadi("nominal_solve"),
            sympy("nominal_solve"),
        ));
        rows.push(line(
            "solve + sensitivity + σ",
            t.solve_sens_sigma,
            casadi_c("solve_sens_sigma"),
            casadi("solve_sens_sigma"),
            sympy("solve_sens_sigma"),
        ));
        rows.push(line(
            "1 000-point sweep, natural",
            t.sweep_1000_natural,
            casadi_c("sweep_1000"),
            casadi("sweep_1000"),
            sympy("sweep_1000"),
        ));
        rows.push(line(
            "1 000-point sweep, arclength",
            t.sweep_1000_arclength,
            casadi_c("sweep_1000"),
            casadi("sweep_1000"),
            sympy("sweep_1000"),
        ));
        let mc_c = peer(ex, "peer_casadi:mc_30000_map_fast_newton_codegen_gccO2");
        let mc_x = peer(ex, "peer_casadi:mc_30000_map_fast_newton");
        let mc_s = peer(ex, "peer_sympy_scipy:mc_30000_vectorized_numpy_newton");
        rows.push(line("Monte Carlo 30 000, all cores", t.mc_30000, mc_c, mc_x, mc_s));
        rows.push(line("Monte Carlo 30 000, one core", t.mc_30000_one_core, mc_c, mc_x, mc_s));
    }
    out!(
        "{}",
        table(
            &[
                "task (Ω = 4 rad/s; 0.3 % tolerance)",
                "spintol",
                "CasADi C (gcc -O2)",
                "ratio",
                "CasADi SX",
                "SymPy/SciPy"
            ],
            &rows
        )
    );
    match &peers {
        Ok(_) => outln!("\nmedians, one run on this machine; ratio = CasADi C time / spintol time (peers: python3 {dir}/bench_peers.py)"),
        Err(e) => outln!("\npeers not run: {e}; spintol's numbers alone"),
    }
    Ok(())
}

/// A time with its unit.
fn seconds(s: f64) -> String {
    if s < 1e-6 {
        format!("{} ns", num(s * 1e9, 4))
    } else if s < 1e-3 {
        format!("{} µs", num(s * 1e6, 4))
    } else {
        format!("{} ms", num(s * 1e3, 4))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Missing peers are a reason, not a failure: the caller prints
    /// spintol's numbers alone with it.
    #[test]
    fn missing_peers_give_a_reason() {
        let e = run_peers("/nonexistent/peers").unwrap_err();
        assert!(e.contains("bench_peers.py not found"), "{e}");
    }

    #[test]
    fn times_carry_their_unit() {
        assert_eq!(seconds(3.5e-7), "350.0 ns");
        assert!(seconds(2.5e-3).ends_with(" ms"));
    }
}
