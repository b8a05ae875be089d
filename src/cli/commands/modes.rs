//! `spintol modes`: the vibration modes about one equilibrium (SPEC §9),
//! the complete stability verdict, and what the tolerances do to the
//! frequencies.

use crate::cli::args::ModesArgs;
use crate::cli::common::{emit, run_error, solve_error, study, tolerance_list, with_tolerances, CliResult};
use crate::cli::table::{num, table};
use spintol::{FrequencyMonteCarlo, ModalAnalysis, ModeKind, ModelInfo, ScalarResidual, Whirl};

/// Runs `spintol modes` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &ModesArgs) -> CliResult {
    let st = with_tolerances(study(m, &a.model, a.omega)?, &a.tol)?;
    let eq = st.equilibrium().map_err(|e| solve_error(M::NAME, a.omega, &e))?;
    let modal = st.modes_at(&eq).map_err(|e| run_error("modal analysis failed", &e))?;
    let tolerances = tolerance_list::<M, NZ, NP>(st.tolerances());
    let mc = match a.mc {
        Some(n) => {
            Some(st.modes_monte_carlo(n, a.seed).map_err(|e| run_error("Monte Carlo of the frequencies failed", &e))?)
        }
        None => None,
    };
    report(&M::INFO, a.omega, &modal, &tolerances, mc.as_ref(), a.model.json)
}

fn kind(k: ModeKind) -> &'static str {
    match k {
        ModeKind::Oscillation => "oscillation",
        ModeKind::Divergence => "divergence",
        ModeKind::Flutter => "flutter",
        ModeKind::Neutral => "neutral",
    }
}

/// The report, sizes erased (compiled once for every model).
fn report(
    info: &ModelInfo,
    omega: f64,
    modal: &ModalAnalysis,
    tolerances: &str,
    mc: Option<&FrequencyMonteCarlo>,
    json: bool,
) -> CliResult {
    let md = &modal.modes;
    // The Monte Carlo's σ of each mode: its oscillating modes by rank.
    let mut mc_sigma: Vec<Option<f64>> = vec![None; md.modes.len()];
    for (rank, &i) in md.oscillating().iter().enumerate() {
        mc_sigma[i] = mc.and_then(|r| r.sigma.get(rank).copied());
    }
    let names: Vec<String> = info.z_names().into_iter().take(info.nq()).collect();
    let doc = json_doc(info, omega, modal, tolerances, mc, &mc_sigma, &names);
    let mut text = format!("{} at Ω = {} rad/s: vibration modes about the equilibrium\n\n", info.name, num(omega, 6));
    text += &mode_table(omega, modal, &mc_sigma);
    text += &shape_table(md, &names);
    text += &derivative_table(modal, &info.param_names());
    text += &remarks(modal, tolerances, mc);
    emit(json, &doc, text)
}

/// The JSON document.
fn json_doc(
    info: &ModelInfo,
    omega: f64,
    modal: &ModalAnalysis,
    tolerances: &str,
    mc: Option<&FrequencyMonteCarlo>,
    mc_sigma: &[Option<f64>],
    names: &[String],
) -> serde_json::Value {
    let md = &modal.modes;
    let params = info.param_names();
    let modes_json: Vec<serde_json::Value> = md
        .modes
        .iter()
        .enumerate()
        .map(|(i, mode)| {
            let d = modal.derivatives[i].as_ref();
            serde_json::json!({
                "kind": kind(mode.kind),
                "frequency_rad_s": mode.frequency,
                "frequency_hz": mode.hz(),
                "order": (omega != 0.0).then(|| mode.order(omega)),
                "growth_1_s": mode.growth,
                "repeated": mode.repeated,
                "whirl": mode.whirl.map(|w| if w == Whirl::Forward { "forward" } else { "backward" }),
                "whirl_ratio": mode.whirl_ratio,
                "inertial_frequency_rad_s": mode.inertial_frequency(omega),
                "shape": names.iter().zip(&mode.shape).map(|(n, c)| serde_json::json!({"name": n, "re": c.re, "im": c.im})).collect::<Vec<_>>(),
                "d_frequency_d_params": d.ok().map(|d| params.iter().zip(&d.d_db).map(|(p, v)| (p.to_string(), serde_json::json!(v))).collect::<serde_json::Map<String, serde_json::Value>>()),
                "d_frequency_d_omega": d.ok().map(|d| d.d_domega),
                "derivative_error": d.err().map(ToString::to_string),
                "derivatives_of": if mode.kind == ModeKind::Divergence { "growth rate" } else { "frequency" },
                "sigma_rad_s": modal.sigma[i],
                "monte_carlo_sigma_rad_s": mc_sigma[i],
                "sigma_order": modal.sigma[i].filter(|_| omega != 0.0).map(|s| s / omega.abs()),
            })
        })
        .collect();
    serde_json::json!({
        "model": info.name,
        "omega_rad_s": omega,
        "verdict": md.verdict.label(),
        "gyroscopic": md.gyroscopic,
        "condensed_massless_directions": md.condensed,
        "tolerances": tolerances,
        "monte_carlo": mc.map(|r| serde_json::json!({"samples": r.samples, "excluded": r.excluded, "mean_rad_s": r.mean, "sigma_rad_s": r.sigma})),
        "modes": modes_json,
    })
}

/// One row per mode: kind, frequency, order, growth, dω/dΩ, σ, whirl.
fn mode_table(omega: f64, modal: &ModalAnalysis, mc_sigma: &[Option<f64>]) -> String {
    let md = &modal.modes;
    let rows: Vec<Vec<String>> = md
        .modes
        .iter()
        .enumerate()
        .map(|(i, mode)| {
            let d = modal.derivatives[i].as_ref().ok();
            vec![
                (i + 1).to_string(),
                kind(mode.kind).to_string(),
                num(mode.frequency, 6),
                num(mode.hz(), 6),
                if omega == 0.0 { "–".into() } else { num(mode.order(omega), 6) },
                num(mode.growth, 4),
                d.map_or("–".into(), |d| num(d.d_domega, 4)),
                modal.sigma[i].map_or("–".into(), |s| num(s, 3)),
                match modal.sigma[i] {
                    Some(s) if omega != 0.0 => num(s / omega.abs(), 3),
                    _ => "–".into(),
                },
                mc_sigma[i].map_or("–".into(), |s| num(s, 3)),
                match mode.whirl {
                    Some(Whirl::Forward) => "forward".into(),
                    Some(Whirl::Backward) => "backward".into(),
                    None => "–".into(),
                },
                mode.inertial_frequency(omega).map_or("–".into(), |f| num(f, 6)),
                if mode.repeated { "repeated".into() } else { String::new() },
            ]
        })
        .collect();
    table(
        &[
            "mode",
            "kind",
            "ω rad/s",
            "f Hz",
            "ω/Ω",
            "growth 1/s",
            "dω/dΩ",
            "σ(ω) rad/s",
            "σ(ω/Ω)",
            "MC σ(ω)",
            "whirl",
            "ω inertial",
            "",
        ],
        &rows,
    )
}

/// The mode shapes by coordinate.
fn shape_table(md: &spintol::Modes, names: &[String]) -> String {
    let mut text = String::new();
    text += "\nshapes (amplitude, phase in degrees; largest component 1):\n";
    let mut header: Vec<String> = vec!["coordinate".into()];
    header.extend((1..=md.modes.len()).map(|i| format!("mode {i}")));
    let shape_rows: Vec<Vec<String>> = (0..names.len())
        .map(|r| {
            let mut row = vec![names[r].clone()];
            row.extend(md.modes.iter().map(|mode| {
                let c = mode.shape[r];
                // −180° and 180° are the same phase: one of them.
                let deg = c.arg().to_degrees();
                format!("{} ∠{}", num(c.norm(), 4), num(if deg <= -179.9999999 { 180.0 } else { deg }, 3))
            }));
            row
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    text += &table(&h, &shape_rows);
    text
}

/// dω/db of every mode, for a model with parameters and a mode with derivatives.
fn derivative_table(modal: &ModalAnalysis, params: &[&str]) -> String {
    let mut text = String::new();
    // (A neutral or repeated mode has no derivatives.)
    if modal.derivatives.iter().any(|d| d.is_ok()) && !params.is_empty() {
        text += "\ndω/db (rad/s per unit of the parameter):\n";
        let mut header: Vec<String> = vec!["parameter".into()];
        header.extend((1..=modal.modes.modes.len()).map(|i| format!("mode {i}")));
        let rows: Vec<Vec<String>> = params
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let mut row = vec![p.to_string()];
                row.extend(modal.derivatives.iter().map(|d| d.as_ref().map_or("–".into(), |d| num(d.d_db[k], 4))));
                row
            })
            .collect();
        let h: Vec<&str> = header.iter().map(String::as_str).collect();
        text += &table(&h, &rows);
    }
    text
}

/// The verdict, warnings and what the numbers are under.
fn remarks(modal: &ModalAnalysis, tolerances: &str, mc: Option<&FrequencyMonteCarlo>) -> String {
    let md = &modal.modes;
    let mut text = format!("\nstability: {}\n", md.verdict.label());
    for (i, mode) in md.modes.iter().enumerate() {
        let size = mode.frequency.max(mode.growth.abs());
        if let Some(s) = modal.sigma[i].filter(|&s| s > 0.1 * size) {
            text += &format!(
                "warning: σ of mode {} is {} % of its value: the first-order σ is not meaningful (near a critical speed, or under tolerances this large, the frequency is not linear in the parameters)\n",
                i + 1,
                num(100.0 * s / size, 3)
            );
        }
        if let Err(e) = &modal.derivatives[i] {
            text += &format!("mode {}: no derivatives or σ: {e}\n", i + 1);
        } else if modal.sigma[i].is_none() && !tolerances.is_empty() {
            text += &format!("mode {}: σ overflows f64 under these tolerances\n", i + 1);
        }
    }
    if md.modes.iter().any(|m| m.kind == ModeKind::Divergence) {
        text += "for a divergent mode (frequency 0) the derivative columns and σ are those of its growth rate\n";
    }
    if let Some(r) = mc.filter(|r| r.excluded * 100 > r.samples) {
        text += &format!(
            "warning: the Monte Carlo left out {} of {} samples ({} %): its σ describes the survivors, not the population\n",
            r.excluded,
            r.samples,
            num(100.0 * r.excluded as f64 / r.samples as f64, 3)
        );
    }
    if md.gyroscopic {
        text += "gyroscopic coupling: yes (frequencies in the rotating frame; a whirl about the spin axis, forward or backward, also seen from the inertial frame)\n";
    }
    if md.condensed > 0 {
        text += &format!("massless directions condensed statically: {}\n", md.condensed);
    }
    if !tolerances.is_empty() {
        text += &format!("σ under: {tolerances}\n");
    }
    if let Some(r) = mc {
        text += &format!(
            "Monte Carlo: {} samples re-solved and their modes recomputed, {} left out (failed, or another number of oscillating modes); its σ has a standard error of about σ/√(2N)\n",
            r.samples, r.excluded
        );
    }
    text
}
