//! `spintol sweep`: the equilibrium branch over a range of Ω with
//! stability, σ, events, an optional branch switch and Monte Carlo per
//! grid point (all computed by `Study::sweep`), as a table, CSV or SVG.

use crate::cli::args::SweepArgs;
use crate::cli::common::{
    domain_warnings, emit, mc_warnings, progress_bar, run_error, study, tolerance_list, with_tolerances, CliError,
    CliResult,
};
use crate::cli::json::{by_name, EventJson, SkippedJson, SpecWindowsJson, SweepJson, SweepPointJson};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{located, num, plain, table};
use spintol::LeastSigma;
use spintol::Response;
use spintol::ScalarResidual;
use spintol::SweepOptions;
use spintol::{McSettings, Sampler};

/// Runs `spintol sweep` on model `m`.
pub fn run<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M, a: &SweepArgs) -> CliResult {
    let (w0, w1, step) = crate::cli::args::parse_range(&a.omega, true)?;
    let step = step.ok_or_else(|| CliError::Usage(format!("Ω range `{}` needs a step, A:B:STEP", a.omega)))?;
    let with_tol = !a.tol.tol.is_empty() || a.mc.is_some() || a.spec.is_some();
    let spec = a.spec.as_deref().map(parse_spec::<M, NZ, NP>).transpose()?;
    let mut st = study(m, &a.model, w0)?;
    if with_tol {
        st = with_tolerances(st, &a.tol)?;
    }
    let mut options = SweepOptions::grid(step);
    options.switch_branch = a.switch;
    options.sigma = with_tol;
    options.monte_carlo = a.mc.map(|n| McSettings::new(n, a.seed, Sampler::Plain));
    let pb = a.mc.and_then(|_| progress_bar(0, "sweep Monte Carlo"));
    let cb = |done: usize, total: usize| {
        if let Some(p) = &pb {
            p.set_length(total as u64);
            p.set_position(done as u64);
        }
    };
    let branch = st
        .sweep_with_progress(w1, &options, Some(&cb))
        .map_err(|e| run_error(&format!("sweep of `{}` from Ω = {} rad/s failed", M::NAME, plain(w0)), &e))?;
    if let Some(p) = pb {
        p.finish_and_clear();
    }
    let mut warnings: Vec<String> = if with_tol { domain_warnings(&st) } else { Vec::new() };
    let spec = match spec {
        Some((r, t, rel)) => Some((
            st.spec_windows(&branch, &M::INFO.response_name(r), t, rel).map_err(|e| run_error("speed windows", &e))?,
            (r, t, rel),
        )),
        None => None,
    };
    let tolerances = if with_tol { Some(tolerance_list::<M, NZ, NP>(st.tolerances())) } else { None };
    report(&M::INFO, &SweepView::of(&branch), spec, tolerances, (w0, w1), &mut warnings, a)
}

/// A sweep with the sizes erased, for the formatting below (compiled once
/// for every model).
struct SweepView<'a> {
    points: Vec<PointView>,
    bifurcations: Vec<EventView>,
    switched_at: Option<EventView>,
    stop: String,
    skipped_grid: &'a [(f64, spintol::GridSkip)],
    monte_carlo: &'a [Result<spintol::McResult, spintol::Error>],
}

struct PointView {
    omega: f64,
    z: Vec<f64>,
    sigma: Option<Vec<f64>>,
    /// The outputs (None where not finite) and their σ (None where they
    /// have none), when computed.
    y: Vec<Option<f64>>,
    y_sigma: Option<Vec<Option<f64>>>,
    stability: spintol::Stability,
}

impl PointView {
    /// σ of a response here, if computed and defined.
    fn sigma_of(&self, r: Response) -> Option<f64> {
        match r {
            Response::Z(i) => self.sigma.as_ref().map(|s| s[i]),
            Response::Output(k) => self.y_sigma.as_ref().and_then(|s| s[k]),
        }
    }
}

struct EventView {
    omega: f64,
    omega_error: f64,
    kind: spintol::BifurcationKind,
    z: Vec<f64>,
}

impl<'a> SweepView<'a> {
    fn of<const NZ: usize>(b: &'a spintol::Sweep<NZ>) -> Self {
        let event = |e: &spintol::Bifurcation<NZ>| EventView {
            omega: e.omega,
            omega_error: e.omega_error,
            kind: e.kind,
            z: e.z.to_vec(),
        };
        SweepView {
            points: b
                .points
                .iter()
                .enumerate()
                .map(|(i, p)| PointView {
                    omega: p.omega,
                    z: p.z.to_vec(),
                    sigma: p.sigma.map(|s| s.to_vec()),
                    y: b.outputs.get(i).cloned().unwrap_or_default(),
                    y_sigma: b.output_sigmas.get(i).cloned(),
                    stability: p.stability,
                })
                .collect(),
            bifurcations: b.bifurcations.iter().map(event).collect(),
            switched_at: b.switched_at.as_ref().map(event),
            stop: b.stop.to_string(),
            skipped_grid: &b.skipped_grid,
            monte_carlo: &b.monte_carlo,
        }
    }
}

/// The report of a sweep: Monte Carlo warnings, the spec section, JSON,
/// CSV, figure and text.
fn report(
    info: &spintol::ModelInfo,
    branch: &SweepView,
    spec: Option<(spintol::SpecReport, (Response, f64, f64))>,
    tolerances: Option<String>,
    (w0, w1): (f64, f64),
    warnings: &mut Vec<String>,
    a: &SweepArgs,
) -> CliResult {
    let with_tol = tolerances.is_some();
    let names = info.z_names();
    let all_names = info.response_names();
    let y_names: Vec<String> = info.outputs.iter().map(|o| o.name.to_string()).collect();
    let grid = &branch.points;
    let mut mc_sigma: Vec<Option<Vec<f64>>> = vec![None; grid.len()];
    for (i, (p, r)) in grid.iter().zip(branch.monte_carlo).enumerate() {
        match r {
            Ok(r) => {
                warnings.extend(mc_warnings(r).into_iter().map(|w| format!("at Ω = {} rad/s: {w}", num(p.omega, 6))));
                mc_sigma[i] = Some(r.outputs.iter().map(|o| o.sigma).collect());
            }
            Err(e) => warnings.push(format!("at Ω = {} rad/s: Monte Carlo failed: {e}", num(p.omega, 6))),
        }
    }
    // --spec: the windows where σ(Y) keeps Y within ±T_Y, and the least σ.
    let spec_doc = match spec {
        Some((report, spec)) => Some(spec_section(info, branch, &report, spec, a, (w0, w1), warnings)?),
        None => None,
    };
    let doc = SweepJson {
        model: info.name,
        points: grid
            .iter()
            .zip(&mc_sigma)
            .map(|(p, mc)| SweepPointJson {
                omega_rad_s: p.omega,
                values: by_name(&names, &p.z),
                stability: p.stability.label(),
                sigma_first_order: p.sigma.as_ref().map(|s| by_name(&names, s)),
                sigma_monte_carlo: mc.as_ref().map(|s| by_name(&all_names, s)),
                outputs: y_names.iter().cloned().zip(p.y.iter().copied()).collect(),
                sigma_outputs: p.y_sigma.as_ref().map(|s| y_names.iter().cloned().zip(s.iter().copied()).collect()),
            })
            .collect(),
        bifurcations: branch
            .bifurcations
            .iter()
            .map(|b| EventJson {
                omega_rad_s: b.omega,
                omega_error_rad_s: b.omega_error,
                kind: b.kind.label(),
                values: by_name(&names, &b.z),
            })
            .collect(),
        stop: branch.stop.clone(),
        warnings: warnings.clone(),
        switched_at_rad_s: branch.switched_at.as_ref().map(|b| b.omega),
        skipped_grid_points: branch
            .skipped_grid
            .iter()
            .map(|(w, why)| SkippedJson { omega_rad_s: *w, reason: why.to_string() })
            .collect(),
        spec: spec_doc,
    };
    if let Some(path) = &a.csv {
        write_csv(path, info, grid, &mc_sigma, with_tol, a)?;
    }
    if let Some(path) = &a.plot {
        write_plot(info, path, branch)?;
    }
    let text = text_report(info, branch, &doc, &mc_sigma, tolerances.as_deref(), (w0, w1), warnings, a);
    emit(a.model.json, &doc, text)
}

/// `Y=T_Y[:RELIABILITY]`.
fn parse_spec<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    s: &str,
) -> Result<(Response, f64, f64), CliError> {
    let bad = || {
        CliError::Usage(format!(
            "malformed --spec `{s}`, expected Y=T_Y[:RELIABILITY] with T_Y > 0 and 0.01 ≤ RELIABILITY < 1, e.g. d=50e-6 or theta1=0.01:0.95"
        ))
    };
    let (y, rest) = s.split_once('=').unwrap_or((s, ""));
    let r = M::INFO.response(y.trim()).map_err(|e| CliError::Usage(e.to_string()))?;
    if !s.contains('=') {
        // `--spec Y`: the output's spec from the model file.
        return match r {
            Response::Output(k) => M::OUTPUTS[k].spec.map(|x| (r, x.half_width, x.reliability)),
            Response::Z(_) => None,
        }
        .ok_or_else(|| {
            CliError::Usage(format!(
                "`{}` has no spec in the model file, expected --spec {}=T_Y[:RELIABILITY]",
                y.trim(),
                y.trim()
            ))
        });
    }
    let (t, rel) = crate::cli::args::parse_spec_width(rest).ok_or_else(bad)?;
    Ok((r, t, rel))
}

/// `--spec Y=T_Y[:REL]`: the speed windows where σ(Y) keeps Y within ±T_Y
/// and the least σ (from `Study::spec_windows`), the σ figure if asked for,
/// a warning for each window on an unstable part of the branch.
fn spec_section(
    info: &spintol::ModelInfo,
    branch: &SweepView,
    report: &spintol::SpecReport,
    (r, t, rel): (Response, f64, f64),
    a: &SweepArgs,
    (w0, w1): (f64, f64),
    warnings: &mut Vec<String>,
) -> Result<SpecWindowsJson, CliError> {
    let (name, unit) = (info.response_name(r), info.response_unit(r));
    let grid = &branch.points;
    let (allowed, wins) = (report.sigma_allowed, &report.windows);
    let (lo, hi) = (w0.min(w1), w0.max(w1));
    let (lw, ls, note) = match report.least_sigma {
        LeastSigma::Unknown => (None, None, Some("no σ along the branch".to_string())),
        LeastSigma::ZeroOver { from, to } => (
            None,
            Some(0.0),
            Some(format!(
                "σ({}) is zero at the grid points from {} to {} rad/s: the tolerances do not act on it there, no speed is preferred",
                name,
                num(from, 6),
                num(to, 6)
            )),
        ),
        LeastSigma::Refined { omega, sigma } => (Some(omega), Some(sigma), None),
        LeastSigma::AtGridPoint { omega, sigma } => {
            (Some(omega), Some(sigma), Some("the least σ is at a grid point (not refined)".to_string()))
        }
    };
    // A window on an unstable part of the branch is not where the
    // machine runs: say so.
    for u in &report.unstable {
        warnings.push(format!(
            "the spec window [{}, {}] rad/s includes grid points from {} to {} rad/s where the branch is not stable",
            num(u.window.0, 6),
            num(u.window.1, 6),
            num(u.from, 6),
            num(u.to, 6)
        ));
    }
    if let Some(path) = &a.sigma_plot {
        let sig: Vec<(f64, f64)> = grid.iter().filter_map(|p| p.sigma_of(r).map(|s| (p.omega, s))).collect();
        let mut markers: Vec<(f64, String)> =
            wins.crossings.iter().map(|w| (*w, format!("edge {}", num(*w, 5)))).collect();
        if let Some(w) = lw {
            markers.push((w, format!("least σ {}", num(w, 5))));
        }
        let chart = Chart {
            title: format!("{}: σ({}) and its spec ±{} at {}", info.name, name, num(t, 3), plain(rel)),
            x_label: "Ω [rad/s]".into(),
            y_label: format!("σ({name}) [{unit}]"),
            series: vec![
                Series::new(format!("σ({name}), first order"), sig, Style::Line),
                Series::new("allowed σ = T_Y / k", vec![(lo, allowed), (hi, allowed)], Style::Dashed),
            ],
            markers,
            categories: Vec::new(),
        };
        crate::cli::common::write_svg(path, &chart)?;
    }
    Ok(SpecWindowsJson {
        output: name.clone(),
        half_width: t,
        reliability: rel,
        sigma_allowed: allowed,
        windows_rad_s: wins.windows.iter().map(|w| [w.0, w.1]).collect(),
        crossings_rad_s: wins.crossings.clone(),
        unresolved_rad_s: wins.unresolved.iter().map(|w| [w.0, w.1]).collect(),
        least_sigma_omega_rad_s: lw,
        least_sigma: ls,
        least_sigma_note: note,
    })
}

/// `--csv FILE`: Ω, z, the outputs and the stability per grid point, with
/// σ (z, then the outputs) and the Monte Carlo σ (the same order) when
/// computed; an empty cell where a value does not exist.
fn write_csv(
    path: &str,
    info: &spintol::ModelInfo,
    grid: &[PointView],
    mc_sigma: &[Option<Vec<f64>>],
    with_tol: bool,
    a: &SweepArgs,
) -> CliResult {
    let names = info.response_names();
    let cell = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    let mut csv = format!("omega_rad_s,{},stability", names.join(","));
    if with_tol {
        csv.push_str(&names.iter().map(|n| format!(",sigma_{n}")).collect::<String>());
    }
    if a.mc.is_some() {
        csv.push_str(&names.iter().map(|n| format!(",sigma_mc_{n}")).collect::<String>());
    }
    csv.push('\n');
    for (p, mc) in grid.iter().zip(mc_sigma) {
        let values: Vec<String> = p.z.iter().map(|v| v.to_string()).chain(p.y.iter().map(|v| cell(*v))).collect();
        csv.push_str(&format!(
            "{},{},{}",
            p.omega,
            values.join(","),
            p.stability.label().split(' ').next().unwrap_or("")
        ));
        if with_tol {
            let sz = p.sigma.iter().flatten().map(|v| Some(*v));
            let sy = p.y_sigma.iter().flatten().copied();
            let cells: Vec<String> = sz.chain(sy).map(cell).collect();
            csv.push_str(&format!(",{}", cells.join(",")));
        }
        if a.mc.is_some() {
            match mc {
                Some(s) => csv.push_str(&s.iter().map(|v| format!(",{v}")).collect::<String>()),
                None => csv.push_str(&",".repeat(names.len())),
            }
        }
        csv.push('\n');
    }
    crate::cli::common::write_file(path, csv.as_bytes())
}

/// `--plot FILE.svg`: the coordinates against Ω with the events marked.
fn write_plot(info: &spintol::ModelInfo, path: &str, branch: &SweepView) -> CliResult {
    let names = info.z_names();
    let grid = &branch.points;
    let chart = Chart {
        title: format!("{}: equilibrium against spin rate", info.name),
        x_label: "Ω [rad/s]".into(),
        y_label: "coordinates [rad or m]".into(),
        series: (0..info.nq())
            .map(|r| {
                Series::new(
                    format!("{} [{}]", names[r], info.z_unit(r)),
                    grid.iter().map(|p| (p.omega, p.z[r])).collect(),
                    Style::Line,
                )
            })
            .collect(),
        markers: branch.bifurcations.iter().map(|b| (b.omega, format!("{} {:.4}", b.kind.label(), b.omega))).collect(),
        categories: Vec::new(),
    };
    crate::cli::common::write_svg(path, &chart)
}

/// The text report: the table of grid points, the events, the skipped
/// grid values, how the trace ended, the spec windows and the warnings.
#[allow(clippy::too_many_arguments)]
fn text_report(
    info: &spintol::ModelInfo,
    branch: &SweepView,
    doc: &SweepJson,
    mc_sigma: &[Option<Vec<f64>>],
    tolerances: Option<&str>,
    (w0, w1): (f64, f64),
    warnings: &[String],
    a: &SweepArgs,
) -> String {
    let grid = &branch.points;
    // The free coordinates, then the outputs (multipliers are in the JSON
    // and the CSV).
    let shown: Vec<Response> =
        (0..info.nq()).map(Response::Z).chain((0..info.outputs.len()).map(Response::Output)).collect();
    let mut headers: Vec<String> = vec!["Ω [rad/s]".into()];
    headers.extend(shown.iter().map(|&r| format!("{} [{}]", info.response_name(r), info.response_unit(r))));
    if tolerances.is_some() {
        headers.extend(shown.iter().map(|&r| format!("σ {}", info.response_name(r))));
    }
    if a.mc.is_some() {
        headers.extend(shown.iter().map(|&r| format!("σ MC {}", info.response_name(r))));
    }
    headers.push("stability".into());
    let dash = || "-".to_string();
    let rows: Vec<Vec<String>> = grid
        .iter()
        .zip(mc_sigma)
        .map(|(p, mc)| {
            let mut row = vec![num(p.omega, 6)];
            row.extend(shown.iter().map(|&r| match r {
                Response::Z(i) => num(p.z[i], 7),
                Response::Output(k) => p.y.get(k).copied().flatten().map_or_else(dash, |v| num(v, 7)),
            }));
            if tolerances.is_some() {
                row.extend(shown.iter().map(|&r| p.sigma_of(r).map_or_else(dash, |s| num(s, 4))));
            }
            if a.mc.is_some() {
                let at = |r: Response| mc.as_ref().and_then(|s| s.get(info.mc_index(r)).copied());
                row.extend(shown.iter().map(|&r| at(r).map_or_else(dash, |s| num(s, 4))));
            }
            row.push(p.stability.label().split(' ').next().unwrap_or("").to_string());
            row
        })
        .collect();
    let hdr: Vec<&str> = headers.iter().map(String::as_str).collect();
    let mut text = format!("{}: branch from Ω = {} to {} rad/s\n", info.name, plain(w0), plain(w1));
    if let Some(t) = tolerances {
        text.push_str(&format!("tolerances: {t}\n"));
    }
    text.push('\n');
    text.push_str(&table(&hdr, &rows));
    for b in &branch.bifurcations {
        text.push_str(&format!("{} at Ω = {} rad/s\n", b.kind.label(), located(b.omega, b.omega_error)));
    }
    if let Some(b) = &branch.switched_at {
        text.push_str(&format!(
            "switched to the other branch at the {} at Ω = {} rad/s\n",
            b.kind.label(),
            num(b.omega, 10)
        ));
    }
    for (w, why) in branch.skipped_grid {
        text.push_str(&format!("grid point Ω = {} rad/s skipped: {why}\n", num(*w, 6)));
    }
    text.push_str(&format!("trace: {}\n", branch.stop));
    if let Some(s) = &doc.spec {
        text.push_str(&format!(
            "\nspec: {} within ±{} {} at {} (first-order σ ≤ {}, normal distribution assumed):\n",
            s.output,
            num(s.half_width, 4),
            info.response(&s.output).map_or("", |r| info.response_unit(r)),
            plain(s.reliability),
            num(s.sigma_allowed, 4)
        ));
        if s.windows_rad_s.is_empty() {
            text.push_str("  no speed in the swept range meets it\n");
        }
        for w in &s.windows_rad_s {
            text.push_str(&format!("  met for Ω in [{}, {}] rad/s\n", num(w[0], 8), num(w[1], 8)));
        }
        for w in &s.unresolved_rad_s {
            text.push_str(&format!(
                "  not judged between {} and {} rad/s (the trace turns or switches branches there, or a solve failed)\n",
                num(w[0], 6),
                num(w[1], 6)
            ));
        }
        if let (Some(w), Some(sg)) = (s.least_sigma_omega_rad_s, s.least_sigma) {
            text.push_str(&format!("  least σ({}) = {} at Ω = {} rad/s\n", s.output, num(sg, 4), num(w, 8)));
        }
        if let Some(n) = &s.least_sigma_note {
            text.push_str(&format!("  note: {n}\n"));
        }
        if let Some(p) = &a.sigma_plot {
            text.push_str(&format!("  figure: {p}\n"));
        }
    }
    for w in warnings {
        text.push_str(&format!("warning: {w}\n"));
    }
    text
}
