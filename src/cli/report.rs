//! The default run: the reference studies of SPEC §4–5 (double pendulum A;
//! governor B1, B2, B3) as tables on standard output and SVG figures in the
//! output directory. Every number comes from `Study` calls; this file
//! chooses the studies and lays out their tables and figures.

use super::common::{run_error, CliError, CliResult};
use super::svg::{Chart, Series, Style};
use super::table::{num, table};
use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::Equilibrium;
use spintol::Study;
use spintol::Tolerance;
use spintol::{McResult, McSettings, Sampler};
use spintol::{Model, ScalarResidual};
use std::path::Path;
use std::time::Instant;

const SEED: u64 = 20261214;

fn run(e: spintol::Error, what: &str) -> CliError {
    run_error(what, &e)
}

/// Writes one figure into `dir` and records its path.
fn write(dir: &Path, name: &str, chart: &Chart, written: &mut Vec<String>) -> CliResult {
    let path = dir.join(name);
    std::fs::write(&path, chart.to_svg())
        .map_err(|e| CliError::Run(format!("cannot write {}: {e}", path.display())))?;
    written.push(path.display().to_string());
    Ok(())
}

/// A figure of series against Ω with optional markers.
fn chart(title: &str, y_label: &str, series: Vec<Series>, markers: Vec<(f64, String)>) -> Chart {
    Chart {
        title: title.into(),
        x_label: "Ω [rad/s]".into(),
        y_label: y_label.into(),
        series,
        markers,
        categories: Vec::new(),
    }
}

/// Plain Monte Carlo of the study about `eq` with N samples, seed SEED + N
/// (runs of different sizes draw independent samples).
fn mc<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    eq: &Equilibrium<NZ, NP>,
    n: usize,
) -> Result<McResult, CliError> {
    st.monte_carlo_at(eq, &McSettings::new(n, SEED + n as u64, Sampler::Plain)).map_err(|e| run(e, "Monte Carlo"))
}

/// First-order σ of every entry of z at `eq`, with the time it took.
fn analytic<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    eq: &Equilibrium<NZ, NP>,
) -> ([f64; NZ], f64) {
    let t = Instant::now();
    let reps = 1000;
    let mut s = [0.0; NZ];
    for _ in 0..reps {
        s = st.first_order_sigma_at(std::hint::black_box(eq));
    }
    (s, t.elapsed().as_secs_f64() / reps as f64)
}

/// Monte Carlo error and time against the analytic σ, for several N.
fn mc_table<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: &Study<M, NZ, NP>,
    eq: &Equilibrium<NZ, NP>,
    outputs: &[usize],
    ns: &[usize],
) -> Result<String, CliError> {
    let (sig, t_an) = analytic(st, eq);
    let names = M::INFO.z_names();
    let mut rows = vec![{
        let mut r = vec!["analytic".to_string()];
        for &o in outputs {
            r.extend([num(sig[o], 5), "-".into(), "-".into()]);
        }
        r.extend([num(t_an * 1e3, 3), "1".into()]);
        r
    }];
    for &n in ns {
        let r = mc(st, eq, n)?;
        let mut row = vec![format!("MC N = {n}")];
        for &o in outputs {
            let x = &r.outputs[o];
            row.extend([
                num(x.sigma, 5),
                format!("{:+.2}%", 100.0 * (x.sigma / sig[o] - 1.0)),
                format!("{:.2}%", 100.0 * x.sigma_standard_error / x.sigma),
            ]);
        }
        row.extend([num(r.seconds * 1e3, 3), format!("{:.0}", r.seconds / t_an)]);
        rows.push(row);
    }
    let mut headers: Vec<String> = vec!["method".into()];
    for &o in outputs {
        headers.extend([format!("σ({})", names[o]), "error".into(), "std. error".into()]);
    }
    headers.extend(["time [ms]".into(), "time / analytic".into()]);
    let h: Vec<&str> = headers.iter().map(String::as_str).collect();
    Ok(table(&h, &rows))
}

/// The default run into `out`, Monte Carlo with up to `n_max` samples.
pub fn default_run(out: &str, n_max: usize) -> CliResult {
    let start = Instant::now();
    let dir = Path::new(out);
    std::fs::create_dir_all(dir).map_err(|e| CliError::Run(format!("cannot create {out}: {e}")))?;
    let mut written = Vec::new();
    let ns = [1_000, 5_000, n_max];
    outln!("spintol: reference studies of SPEC §4–5 (Monte Carlo: plain sampling on all cores, seed {SEED} + N)\n");
    study_a(dir, &ns, &mut written)?;
    study_b(dir, &ns, &mut written)?;
    outln!("figures written:");
    for w in &written {
        outln!("  {w}");
    }
    outln!("\ndone in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// A: the double pendulum's critical speeds, its nontrivial branch with
/// σ(θ1), σ(θ2) for L1 ± 0.3 %, Monte Carlo against analytic, figures.
fn study_a(dir: &Path, ns: &[usize], written: &mut Vec<String>) -> CliResult {
    outln!("A. Spatially rotating double pendulum (models/double_pendulum.yaml)\n");
    let hanging = DoublePendulum::study(0.5)
        .guess("theta1", 0.0)
        .and_then(|s| s.guess("theta2", 0.0))
        .map_err(|e| run(e, "hanging state"))?;
    let found = hanging.critical_speeds(0.5..=9.0).map_err(|e| run(e, "critical speeds"))?;
    let linear = found.linearized.clone().unwrap_or_default();
    let rows: Vec<Vec<String>> = linear
        .iter()
        .zip(found.on_branch.iter().map(Some).chain(std::iter::repeat(None)))
        .map(|(w, b)| {
            vec![
                num(*w, 10),
                b.map_or("-".into(), |b| num(b.omega, 10)),
                b.map_or("-".into(), |b| b.kind.label().to_string()),
            ]
        })
        .collect();
    outln!(
        "critical speeds of the hanging equilibrium:\n{}",
        table(&["linearized (K φ = Ω² G φ) [rad/s]", "detected on the branch [rad/s]", "kind"], &rows)
    );
    let bif = found.on_branch.first().ok_or_else(|| CliError::Run("no bifurcation on the hanging branch".into()))?;
    // The nontrivial branch, from the first critical speed to 8 rad/s, for L1 ± 0.3 %.
    let l1 = DoublePendulum::PARAMETERS[0].name;
    let st = hanging
        .tolerance(l1, Tolerance::normal(0.003 * DoublePendulum::NOMINAL[0]))
        .map_err(|e| run(e, "tolerance"))?;
    // Dense near the critical speed, where the branch rises like √(Ω − Ω_c).
    let mut omegas: Vec<f64> =
        [1e-5, 1e-4, 5e-4, 2e-3, 5e-3, 1e-2, 2e-2, 4e-2].iter().map(|d| bif.omega * (1.0 + d)).collect();
    omegas.extend((0..=52).map(|i| 2.8 + 0.1 * i as f64));
    let first = st.emerging_branch(bif, omegas[0], 1.0).map_err(|e| run(e, "emerging branch"))?;
    let on_branch = st.clone().with_guess_values(first.z).map_err(|e| run(e, "emerging branch"))?;
    let branch: Vec<Equilibrium<2, 5>> = on_branch.equilibria_at(&omegas).into_iter().flatten().collect();
    let rows: Vec<Vec<String>> = branch
        .iter()
        .filter(|e| [3.0, 4.0, 5.0, 6.0, 7.0, 8.0].iter().any(|w| (e.omega - w).abs() < 1e-9))
        .map(|e| {
            let s = st.first_order_sigma_at(e);
            vec![
                num(e.omega, 3),
                num(e.z[0], 7),
                num(e.z[1], 7),
                num(s[0], 4),
                num(s[1], 4),
                e.stability().verdict.label().to_string(),
            ]
        })
        .collect();
    outln!(
        "equilibria on the nontrivial branch (L1 ± 0.3 %, normal 3σ):\n{}",
        table(&["Ω [rad/s]", "θ1 [rad]", "θ2 [rad]", "σ(θ1) [rad]", "σ(θ2) [rad]", "stability"], &rows)
    );
    let at4 = branch
        .iter()
        .find(|e| (e.omega - 4.0).abs() < 1e-9)
        .ok_or_else(|| CliError::Run("no equilibrium at 4 rad/s".into()))?;
    outln!("Monte Carlo against analytic at Ω = 4.00 rad/s:\n{}", mc_table(&st, at4, &[0, 1], ns)?);
    figures_a(&st, &branch, bif.omega, &linear, dir, ns, written)
}

/// A's figures: the equilibrium angles, σ analytic against Monte Carlo,
/// and the Monte Carlo convergence of σ(θ1).
fn figures_a(
    st: &Study<DoublePendulum, 2, 5>,
    branch: &[Equilibrium<2, 5>],
    omega_c: f64,
    linear: &[f64],
    dir: &Path,
    ns: &[usize],
    written: &mut Vec<String>,
) -> CliResult {
    // σ against Ω with Monte Carlo at every 0.5 rad/s. Closer to Ω_c than
    // 2.8 rad/s the 0.3 % tolerance moves Ω_c itself by more than the
    // distance to it, and σ (∝ (Ω − Ω_c)^(−1/2)) leaves the plot.
    let mut sig_an: Vec<(f64, [f64; 2])> = Vec::new();
    let mut sig_mc: Vec<Vec<(f64, [f64; 2])>> = vec![Vec::new(); ns.len()];
    for e in branch.iter().filter(|e| e.omega >= 2.8 - 1e-9) {
        sig_an.push((e.omega, st.first_order_sigma_at(e)));
        if ((e.omega * 2.0).round() - e.omega * 2.0).abs() < 1e-9 {
            for (k, &n) in ns.iter().enumerate() {
                let r = mc(st, e, n)?;
                sig_mc[k].push((e.omega, [r.outputs[0].sigma, r.outputs[1].sigma]));
            }
        }
    }
    let crit: Vec<(f64, String)> = linear.iter().map(|w| (*w, format!("Ω_c = {w:.4}"))).collect();
    let from_bif = |i: usize| {
        std::iter::once((omega_c, 0.0)).chain(branch.iter().map(move |e| (e.omega, e.z[i]))).collect::<Vec<_>>()
    };
    let eq_series = vec![
        Series::new("θ1, nontrivial branch", from_bif(0), Style::Line),
        Series::new("θ2, nontrivial branch", from_bif(1), Style::Line),
        Series::new("hanging (unstable above Ω_c)", vec![(0.5, 0.0), (9.0, 0.0)], Style::Dashed),
    ];
    let title = "Double pendulum: equilibrium angles against spin rate";
    let c = chart(title, "angle from the downward vertical [rad]", eq_series, crit.clone());
    write(dir, "double_pendulum_equilibrium.svg", &c, written)?;
    let last = ns.len() - 1;
    let of = |pts: &[(f64, [f64; 2])], i: usize| pts.iter().map(|(w, s)| (*w, s[i])).collect::<Vec<_>>();
    let sigma_series = vec![
        Series::new("σ(θ1) analytic", of(&sig_an, 0), Style::Line),
        Series::new("σ(θ2) analytic", of(&sig_an, 1), Style::Line),
        Series::new(format!("σ(θ1) Monte Carlo N = {}", ns[last]), of(&sig_mc[last], 0), Style::Markers).color(0),
        Series::new(format!("σ(θ2) Monte Carlo N = {}", ns[last]), of(&sig_mc[last], 1), Style::Markers).color(1),
    ];
    let c = chart("Double pendulum, L1 ± 0.3 %: σ of the angles", "σ [rad]", sigma_series, crit);
    write(dir, "double_pendulum_sigma.svg", &c, written)?;
    let mut conv = vec![Series::new("σ(θ1) analytic", of(&sig_an, 0), Style::Line)];
    for (k, &n) in ns.iter().enumerate() {
        conv.push(Series::new(format!("Monte Carlo N = {n}"), of(&sig_mc[k], 0), Style::Markers));
    }
    let c = chart("Double pendulum: Monte Carlo convergence of σ(θ1)", "σ(θ1) [rad]", conv, vec![]);
    write(dir, "double_pendulum_mc_convergence.svg", &c, written)
}

/// B: the governor's equilibria and figures, then B1, B2 and B3.
fn study_b(dir: &Path, ns: &[usize], written: &mut Vec<String>) -> CliResult {
    outln!("\nB. Mechanical speed governor (models/governor.yaml), output: collar position d\n");
    let st = Governor::study(0.5);
    let omegas: Vec<f64> = (0..=54).map(|i| 0.5 + 0.25 * i as f64).collect();
    let branch: Vec<Equilibrium<5, 8>> = st.equilibria_at(&omegas).into_iter().flatten().collect();
    let rows: Vec<Vec<String>> = branch
        .iter()
        .filter(|e| [1.0, 4.0, 8.0, 12.0].iter().any(|w| (e.omega - w).abs() < 1e-9))
        .map(|e| {
            vec![
                num(e.omega, 3),
                num(e.z[0], 7),
                num(e.z[1], 7),
                num(e.z[3], 6),
                e.stability().verdict.label().to_string(),
            ]
        })
        .collect();
    outln!("equilibria:\n{}", table(&["Ω [rad/s]", "d [m]", "θ2 = θ3 [rad]", "link force λ [N]", "stability"], &rows));
    let along = |i: usize| branch.iter().map(|e| (e.omega, e.z[i])).collect::<Vec<_>>();
    let c = chart(
        "Governor: collar position against spin rate",
        "d [m]",
        vec![Series::new("d (collar position below O1)", along(0), Style::Line)],
        vec![],
    );
    write(dir, "governor_equilibrium.svg", &c, written)?;
    let c = chart(
        "Governor: pendulum angle against spin rate",
        "θ2 = θ3 [rad]",
        vec![Series::new("θ2 = θ3 (from the downward vertical)", along(1), Style::Line)],
        vec![],
    );
    write(dir, "governor_pendulum_angle.svg", &c, written)?;
    study_b1(&st, &branch, dir, ns, written)?;
    let ball_zero = study_b2(&st, &branch, dir, ns[ns.len() - 1], written)?;
    study_b3(&st, &ball_zero, ns[ns.len() - 1])?;
    study_b4(&st, dir, written)
}

/// B4: what a designer specs, the model file's outputs: the ball's running
/// radius against its spec (±0.5 mm at 0.9973) and the load on the arm's
/// pivot, under the model's tolerances, with the speeds where the spec holds
/// and σ(r_ball) beside σ(d) against Ω.
fn study_b4(st: &Study<Governor, 5, 8>, dir: &Path, written: &mut Vec<String>) -> CliResult {
    let k = Governor::OUTPUTS.iter().position(|o| o.name == "r_ball").expect("the governor's ball radius");
    let spec = Governor::OUTPUTS[k].spec.expect("a spec in models/governor.yaml");
    let tst = st.clone().model_tolerances();
    outln!(
        "\nB4. outputs under the model's tolerances (a ± 3 %, k ± 0.3 %, m_ball ± 3 %): ball radius r_ball against its spec ±{} m at {}, pivot load\n",
        num(spec.half_width, 3),
        spec.reliability
    );
    let mut rows = Vec::new();
    for w in [4.0, 8.0, 10.0, 12.0] {
        let at = tst.clone().at(w);
        let p = at.propagate().map_err(|e| run(e, "B4 propagation"))?;
        let (r, d, f) = (
            p.response("r_ball").map_err(|e| run(e, "B4"))?,
            p.response("d").map_err(|e| run(e, "B4"))?,
            p.response("pivot_along").map_err(|e| run(e, "B4"))?,
        );
        let out = r.outside(spec.half_width).map_err(|e| run(e, "B4 spec"))?;
        rows.push(vec![
            num(w, 3),
            num(r.nominal, 6),
            num(r.sigma_first_order, 3),
            num(out.second_order.unwrap_or(out.first_order), 3),
            num(d.sigma_first_order, 3),
            num(f.nominal, 5),
            num(f.sigma_first_order, 3),
        ]);
    }
    outln!(
        "{}",
        table(
            &["Ω [rad/s]", "r_ball [m]", "σ(r_ball)", "outside spec", "σ(d) [m]", "pivot_along [N]", "σ(pivot)"],
            &rows
        )
    );
    let sweep = tst.sweep(14.0, &spintol::SweepOptions::grid(0.25).with_sigma()).map_err(|e| run(e, "B4 sweep"))?;
    let report =
        tst.spec_windows(&sweep, "r_ball", spec.half_width, spec.reliability).map_err(|e| run(e, "B4 spec windows"))?;
    for w in &report.windows.windows {
        outln!("the spec on r_ball holds for Ω in [{}, {}] rad/s", num(w.0, 6), num(w.1, 6));
    }
    if report.windows.windows.is_empty() {
        outln!("the spec on r_ball holds at no speed in [0.5, 14] rad/s");
    }
    let (sr, sd) = (sweep.sigmas("r_ball").map_err(|e| run(e, "B4"))?, sweep.sigmas("d").map_err(|e| run(e, "B4"))?);
    let allowed = report.sigma_allowed;
    let c = chart(
        "Governor B4: σ of the ball radius and of the collar position (model tolerances)",
        "σ [m]",
        vec![
            Series::new("σ(r_ball), first order", sr, Style::Line).color(0),
            Series::new("σ(d), first order", sd, Style::Line).color(1),
            Series::new("allowed σ(r_ball) = T / 3", vec![(0.5, allowed), (14.0, allowed)], Style::Dashed).color(2),
        ],
        report.windows.crossings.iter().map(|w| (*w, format!("spec edge {}", num(*w, 4)))).collect(),
    );
    write(dir, "governor_outputs_b4.svg", &c, written)
}

/// The governor study with one parameter toleranced by `pct` % (normal).
fn with_one(st: &Study<Governor, 5, 8>, k: usize, pct: f64) -> Result<Study<Governor, 5, 8>, CliError> {
    st.clone()
        .tolerance(Governor::PARAMETERS[k].name, Tolerance::normal(pct / 100.0 * Governor::NOMINAL[k]))
        .map_err(|e| run(e, "tolerance"))
}

const K: usize = 3;
const M_BALL: usize = 5;
const A: usize = 1;

/// B1: k ± 0.3 % and ± 1 %: Monte Carlo against analytic at 4 rad/s,
/// σ(d) against Ω, and the Monte Carlo convergence.
fn study_b1(
    st: &Study<Governor, 5, 8>,
    branch: &[Equilibrium<5, 8>],
    dir: &Path,
    ns: &[usize],
    written: &mut Vec<String>,
) -> CliResult {
    outln!("B1. spring stiffness k\n");
    let at4 = branch
        .iter()
        .find(|e| (e.omega - 4.0).abs() < 1e-9)
        .ok_or_else(|| CliError::Run("no governor equilibrium at 4 rad/s".into()))?;
    let last = ns.len() - 1;
    let (mut series, mut mcs, mut conv) = (Vec::new(), Vec::new(), Vec::new());
    for (ci, pct) in [0.3, 1.0].into_iter().enumerate() {
        let sk = with_one(st, K, pct)?;
        outln!("k ± {pct} %: Monte Carlo against analytic at Ω = 4.00 rad/s:\n{}", mc_table(&sk, at4, &[0], ns)?);
        let curve: Vec<(f64, f64)> = branch.iter().map(|e| (e.omega, sk.first_order_sigma_at(e)[0])).collect();
        let mut pts = Vec::new();
        let mut conv_pts = vec![Vec::new(); ns.len()];
        for e in branch.iter().filter(|e| (e.omega - e.omega.round()).abs() < 1e-9) {
            for (k, &n) in ns.iter().enumerate() {
                if pct == 0.3 || k == last {
                    let s = mc(&sk, e, n)?.outputs[0].sigma;
                    if k == last {
                        pts.push((e.omega, s));
                    }
                    conv_pts[k].push((e.omega, s));
                }
            }
        }
        mcs.push(Series::new(format!("Monte Carlo N = {}, k ± {pct} %", ns[last]), pts, Style::Markers).color(ci));
        if pct == 0.3 {
            conv.push(Series::new("analytic, k ± 0.3 %", curve.clone(), Style::Line));
            for (k, &n) in ns.iter().enumerate() {
                conv.push(Series::new(format!("Monte Carlo N = {n}"), conv_pts[k].clone(), Style::Markers));
            }
        }
        series.push(Series::new(format!("analytic, k ± {pct} %"), curve, Style::Line));
    }
    series.extend(mcs);
    let c = chart("Governor B1: σ(d) for spring stiffness tolerances", "σ(d) [m]", series, vec![]);
    write(dir, "governor_sigma_b1.svg", &c, written)?;
    let c = chart("Governor B1 (k ± 0.3 %): Monte Carlo convergence of σ(d)", "σ(d) [m]", conv, vec![]);
    write(dir, "governor_mc_convergence.svg", &c, written)
}

/// B2: 3 % on k, the ball mass and the attachment distance, one at a time:
/// the speeds where σ(d) vanishes, and σ(d) against Ω. The ball mass's
/// first zero speed, for B3.
fn study_b2(
    st: &Study<Governor, 5, 8>,
    branch: &[Equilibrium<5, 8>],
    dir: &Path,
    n_max: usize,
    written: &mut Vec<String>,
) -> Result<spintol::ZeroSpeed<5>, CliError> {
    outln!("B2. 3 % tolerances, one parameter at a time: speeds where σ(d) vanishes\n");
    let (mut series, mut mcs, mut markers, mut rows) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut ball_zero = None;
    for (k, label) in [(K, "spring stiffness k"), (M_BALL, "ball mass"), (A, "attachment distance a")] {
        let sk = with_one(st, k, 3.0)?;
        let name = Governor::PARAMETERS[k].name;
        let zs = st.zero_sensitivity_speeds("d", name, 0.5..=14.0, 200).map_err(|e| run(e, "zero search"))?.speeds;
        // The curve with its exact zeros, which the Ω grid would miss.
        let mut pts: Vec<(f64, f64)> = branch.iter().map(|e| (e.omega, sk.first_order_sigma_at(e)[0])).collect();
        pts.extend(zs.iter().map(|z| (z.omega, 0.0)));
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ci = series.len();
        series.push(Series::new(format!("{label} ± 3 %"), pts, Style::Line).color(ci));
        let mut mc_pts = Vec::new();
        for e in branch.iter().filter(|e| (e.omega - e.omega.round()).abs() < 1e-9) {
            mc_pts.push((e.omega, mc(&sk, e, n_max)?.outputs[0].sigma));
        }
        mcs.push(Series::new(format!("MC N = {n_max}, {name}"), mc_pts, Style::Markers).color(ci));
        for z in &zs {
            markers.push((z.omega, format!("{name} {:.3}", z.omega)));
            rows.push(vec![label.to_string(), num(z.omega, 10), num(z.z[0], 7), num(z.slope, 4)]);
            if k == M_BALL && ball_zero.is_none() {
                ball_zero = Some(z.clone());
            }
        }
    }
    outln!("{}", table(&["parameter", "Ω where ∂d/∂b = 0 [rad/s]", "d there [m]", "∂²d/∂b∂Ω"], &rows));
    series.extend(mcs);
    let c = chart("Governor B2: σ(d) for 3 % tolerances, one at a time", "σ(d) [m]", series, markers);
    write(dir, "governor_sigma_b2.svg", &c, written)?;
    ball_zero.ok_or_else(|| CliError::Run("no zero-σ speed for the ball mass".into()))
}

/// B3: large ball-mass tolerances at its zero-σ speed and 0.15 rad/s
/// above: first and second order against Monte Carlo.
fn study_b3(st: &Study<Governor, 5, 8>, z0: &spintol::ZeroSpeed<5>, n_max: usize) -> CliResult {
    outln!("B3. ball-mass tolerance at its zero-σ speed Ω0 = {} rad/s and at Ω0 + 0.15\n", num(z0.omega, 8));
    let mut rows = Vec::new();
    for w in [z0.omega, z0.omega + 0.15] {
        let at = st.clone().at(w).with_guess_values(z0.z).map_err(|e| run(e, "B3 solve"))?;
        let eq = at.equilibrium().map_err(|e| run(e, "B3 solve"))?;
        for pct in [0.3, 10.0, 20.0, 30.0] {
            let sm = with_one(&at, M_BALL, pct)?;
            let p = sm.propagate_at(&eq).map_err(|e| run(e, "propagation"))?;
            let r = mc(&sm, &eq, n_max)?;
            let (x, o) = (&p.responses[0], &r.outputs[0]);
            // Below the samples' own accuracy a σ is solver noise.
            let (mc_sigma, mc_se) = if o.sigma < 10.0 * o.resolution {
                (format!("< {} (resolution)", num(10.0 * o.resolution, 1)), "-".to_string())
            } else {
                (num(o.sigma, 4), num(o.sigma_standard_error, 2))
            };
            // Likewise an analytic σ below the resolution of d itself.
            let spread =
                |v: f64| if v > 0.0 && v < x.resolution { format!("< {}", num(x.resolution, 1)) } else { num(v, 4) };
            rows.push(vec![
                num(w, 6),
                format!("{pct} %"),
                spread(x.sigma_first_order),
                x.sigma_second_order.map_or("-".into(), spread),
                mc_sigma,
                mc_se,
                format!("{}/{}", r.failed + r.branch_jumps, r.samples),
            ]);
        }
    }
    let mc_header = format!("σ(d) MC N = {n_max} [m]");
    let headers = [
        "Ω [rad/s]",
        "tolerance",
        "σ(d) 1st order [m]",
        "σ(d) 2nd order [m]",
        mc_header.as_str(),
        "± SE",
        "failed/jumped",
    ];
    outln!("{}", table(&headers, &rows));
    Ok(())
}
