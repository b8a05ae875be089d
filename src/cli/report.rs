//! The default run: the reference studies of SPEC §4–5 (double pendulum A;
//! governor B1, B2, B3) as tables on standard output and SVG figures in the
//! output directory.

use super::common::{CliError, CliResult};
use super::svg::{Chart, Series, Style};
use super::table::{num, table};
use spintol::model::{Model, ScalarResidual};
use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::sensitivity::sensitivities;
use spintol::solve::{Equilibrium, Settings};
use spintol::stats::monte_carlo::{monte_carlo, McResult, McSettings, Sampler};
use spintol::stats::propagate::{first_order_sigma, propagate};
use spintol::stats::{Tolerance, Tolerances};
use spintol::sweep::bifurcation::solve_on_emerging_branch;
use spintol::sweep::continuation::continuation;
use spintol::sweep::critical::critical_speeds;
use spintol::sweep::zero::{natural_sweep, zero_sensitivity_speeds};
use spintol::sweep::ContinuationSettings;
use std::path::Path;
use std::time::Instant;

const SEED: u64 = 20261214;

fn run(e: spintol::Error, what: &str) -> CliError {
    CliError::Run(format!("{what}: {e}"))
}

fn write(dir: &Path, name: &str, chart: &Chart, written: &mut Vec<String>) -> CliResult {
    let path = dir.join(name);
    std::fs::write(&path, chart.to_svg())
        .map_err(|e| CliError::Run(format!("cannot write {}: {e}", path.display())))?;
    written.push(path.display().to_string());
    Ok(())
}

fn mc<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
    n: usize,
) -> Result<McResult, CliError> {
    let s = sensitivities(m, eq);
    // Seed SEED + N: runs of different sizes draw independent samples.
    monte_carlo(m, eq, &s, tol, &McSettings::new(n, SEED + n as u64, Sampler::Plain), None)
        .map_err(|e| run(e, "Monte Carlo"))
}

/// First-order σ of every entry of z, with the time it took.
fn analytic<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
) -> ([f64; NZ], f64) {
    let t = Instant::now();
    let reps = 1000;
    let mut s = [0.0; NZ];
    for _ in 0..reps {
        s = first_order_sigma(&sensitivities(m, std::hint::black_box(eq)).dz_db, &tol.covariance());
    }
    (s, t.elapsed().as_secs_f64() / reps as f64)
}

/// Monte Carlo error and time against the analytic σ, for several N.
fn mc_table<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    eq: &Equilibrium<NZ, NP>,
    tol: &Tolerances<NP>,
    outputs: &[usize],
    ns: &[usize],
) -> Result<String, CliError> {
    let (sig, t_an) = analytic(m, eq, tol);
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
        let r = mc(m, eq, tol, n)?;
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

pub fn default_run(out: &str, n_max: usize) -> CliResult {
    let start = Instant::now();
    let dir = Path::new(out);
    std::fs::create_dir_all(dir).map_err(|e| CliError::Run(format!("cannot create {out}: {e}")))?;
    let mut written = Vec::new();
    let ns = [1_000, 5_000, n_max];
    outln!("spintol: reference studies of SPEC §4–5 (Monte Carlo: plain sampling on all cores, seed {SEED} + N)\n");

    // ---------------------------------------------------------------- A
    let dp = DoublePendulum;
    let bdp = DoublePendulum::NOMINAL;
    outln!("A. Spatially rotating double pendulum (models/double_pendulum.yaml)\n");
    let linear = critical_speeds(&dp, &[0.0, 0.0], &bdp).map_err(|e| run(e, "critical speeds"))?;
    let trivial = continuation(&dp, &[0.0, 0.0], &bdp, 0.5, &ContinuationSettings::new(0.5, 9.0))
        .map_err(|e| run(e, "hanging branch"))?;
    let rows: Vec<Vec<String>> = linear
        .iter()
        .zip(trivial.bifurcations.iter().map(Some).chain(std::iter::repeat(None)))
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
    let bif =
        trivial.bifurcations.first().ok_or_else(|| CliError::Run("no bifurcation on the hanging branch".into()))?;
    // The nontrivial branch, from the first critical speed to 8 rad/s.
    let tol_a = Tolerances::single(0, Tolerance::normal(0.003 * bdp[0]));
    // Dense near the critical speed, where the branch rises like √(Ω − Ω_c).
    let mut omegas_a: Vec<f64> =
        [1e-5, 1e-4, 5e-4, 2e-3, 5e-3, 1e-2, 2e-2, 4e-2].iter().map(|d| bif.omega * (1.0 + d)).collect();
    omegas_a.extend((0..=52).map(|i| 2.8 + 0.1 * i as f64));
    let first = solve_on_emerging_branch(&dp, &bdp, bif, omegas_a[0], 1.0, &Settings::default())
        .map_err(|e| run(e, "emerging branch"))?;
    let branch_a: Vec<Equilibrium<2, 5>> =
        natural_sweep(&dp, &first.z, &bdp, &omegas_a, &Settings::default()).into_iter().flatten().collect();
    let rows: Vec<Vec<String>> = branch_a
        .iter()
        .filter(|e| [3.0, 4.0, 5.0, 6.0, 7.0, 8.0].iter().any(|w| (e.omega - w).abs() < 1e-9))
        .map(|e| {
            let s = first_order_sigma(&sensitivities(&dp, e).dz_db, &tol_a.covariance());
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
    let at4 = branch_a
        .iter()
        .find(|e| (e.omega - 4.0).abs() < 1e-9)
        .ok_or_else(|| CliError::Run("no equilibrium at 4 rad/s".into()))?;
    outln!("Monte Carlo against analytic at Ω = 4.00 rad/s:\n{}", mc_table(&dp, at4, &tol_a, &[0, 1], &ns)?);
    // σ against Ω with Monte Carlo at every 0.5 rad/s.
    let mut sig_an: Vec<(f64, [f64; 2])> = Vec::new();
    let mut sig_mc: Vec<Vec<(f64, [f64; 2])>> = vec![Vec::new(); ns.len()];
    // Closer to Ω_c than 2.8 rad/s the 0.3 % tolerance moves Ω_c itself by
    // more than the distance to it, and σ (∝ (Ω − Ω_c)^(−1/2)) leaves the plot.
    for e in branch_a.iter().filter(|e| e.omega >= 2.8 - 1e-9) {
        sig_an.push((e.omega, first_order_sigma(&sensitivities(&dp, e).dz_db, &tol_a.covariance())));
        if ((e.omega * 2.0).round() - e.omega * 2.0).abs() < 1e-9 {
            for (k, &n) in ns.iter().enumerate() {
                let r = mc(&dp, e, &tol_a, n)?;
                sig_mc[k].push((e.omega, [r.outputs[0].sigma, r.outputs[1].sigma]));
            }
        }
    }
    let crit: Vec<(f64, String)> = linear.iter().map(|w| (*w, format!("Ω_c = {w:.4}"))).collect();
    let from_bif = |i: usize| {
        std::iter::once((bif.omega, 0.0)).chain(branch_a.iter().map(move |e| (e.omega, e.z[i]))).collect::<Vec<_>>()
    };
    let mut eq_series = vec![
        Series::new("θ1, nontrivial branch", from_bif(0), Style::Line),
        Series::new("θ2, nontrivial branch", from_bif(1), Style::Line),
    ];
    eq_series.push(Series::new("hanging (unstable above Ω_c)", vec![(0.5, 0.0), (9.0, 0.0)], Style::Dashed));
    write(
        dir,
        "double_pendulum_equilibrium.svg",
        &Chart {
            title: "Double pendulum: equilibrium angles against spin rate".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "angle from the downward vertical [rad]".into(),
            series: eq_series,
            markers: crit.clone(),
            categories: Vec::new(),
        },
        &mut written,
    )?;
    let last = ns.len() - 1;
    let sigma_series = vec![
        Series::new("σ(θ1) analytic", sig_an.iter().map(|(w, s)| (*w, s[0])).collect(), Style::Line),
        Series::new("σ(θ2) analytic", sig_an.iter().map(|(w, s)| (*w, s[1])).collect(), Style::Line),
        Series::new(
            format!("σ(θ1) Monte Carlo N = {}", ns[last]),
            sig_mc[last].iter().map(|(w, s)| (*w, s[0])).collect(),
            Style::Markers,
        )
        .color(0),
        Series::new(
            format!("σ(θ2) Monte Carlo N = {}", ns[last]),
            sig_mc[last].iter().map(|(w, s)| (*w, s[1])).collect(),
            Style::Markers,
        )
        .color(1),
    ];
    write(
        dir,
        "double_pendulum_sigma.svg",
        &Chart {
            title: "Double pendulum, L1 ± 0.3 %: σ of the angles".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "σ [rad]".into(),
            series: sigma_series,
            markers: crit.clone(),
            categories: Vec::new(),
        },
        &mut written,
    )?;
    let mut conv = vec![Series::new("σ(θ1) analytic", sig_an.iter().map(|(w, s)| (*w, s[0])).collect(), Style::Line)];
    for (k, &n) in ns.iter().enumerate() {
        conv.push(Series::new(
            format!("Monte Carlo N = {n}"),
            sig_mc[k].iter().map(|(w, s)| (*w, s[0])).collect(),
            Style::Markers,
        ));
    }
    write(
        dir,
        "double_pendulum_mc_convergence.svg",
        &Chart {
            title: "Double pendulum: Monte Carlo convergence of σ(θ1)".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "σ(θ1) [rad]".into(),
            series: conv,
            markers: vec![],
            categories: Vec::new(),
        },
        &mut written,
    )?;

    // ---------------------------------------------------------------- B
    let gv = Governor;
    let bg = Governor::NOMINAL;
    let k_idx = 3;
    let m_idx = 5;
    let a_idx = 1;
    outln!("\nB. Mechanical speed governor (models/governor.yaml), output: collar position d\n");
    let omegas_b: Vec<f64> = (0..=54).map(|i| 0.5 + 0.25 * i as f64).collect();
    let branch_b: Vec<Equilibrium<5, 8>> =
        natural_sweep(&gv, &Governor::INITIAL_GUESS, &bg, &omegas_b, &Settings::default())
            .into_iter()
            .flatten()
            .collect();
    let rows: Vec<Vec<String>> = branch_b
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
    write(
        dir,
        "governor_equilibrium.svg",
        &Chart {
            title: "Governor: collar position against spin rate".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "d [m]".into(),
            series: vec![Series::new(
                "d (collar position below O1)",
                branch_b.iter().map(|e| (e.omega, e.z[0])).collect(),
                Style::Line,
            )],
            markers: vec![],
            categories: Vec::new(),
        },
        &mut written,
    )?;
    write(
        dir,
        "governor_pendulum_angle.svg",
        &Chart {
            title: "Governor: pendulum angle against spin rate".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "θ2 = θ3 [rad]".into(),
            series: vec![Series::new(
                "θ2 = θ3 (from the downward vertical)",
                branch_b.iter().map(|e| (e.omega, e.z[1])).collect(),
                Style::Line,
            )],
            markers: vec![],
            categories: Vec::new(),
        },
        &mut written,
    )?;

    // B1: k ± 0.3 % and ± 1 %.
    outln!("B1. spring stiffness k\n");
    let at4b = branch_b
        .iter()
        .find(|e| (e.omega - 4.0).abs() < 1e-9)
        .ok_or_else(|| CliError::Run("no governor equilibrium at 4 rad/s".into()))?;
    let mut b1_series = Vec::new();
    let mut b1_mc = Vec::new();
    let mut conv_b = Vec::new();
    for (ci, pct) in [0.3, 1.0].into_iter().enumerate() {
        let tol = Tolerances::single(k_idx, Tolerance::normal(pct / 100.0 * bg[k_idx]));
        outln!(
            "k ± {pct} %: Monte Carlo against analytic at Ω = 4.00 rad/s:\n{}",
            mc_table(&gv, at4b, &tol, &[0], &ns)?
        );
        b1_series.push(Series::new(
            format!("analytic, k ± {pct} %"),
            branch_b
                .iter()
                .map(|e| (e.omega, first_order_sigma(&sensitivities(&gv, e).dz_db, &tol.covariance())[0]))
                .collect(),
            Style::Line,
        ));
        let mut pts = Vec::new();
        let mut conv_pts = vec![Vec::new(); ns.len()];
        for e in branch_b.iter().filter(|e| (e.omega - e.omega.round()).abs() < 1e-9) {
            for (k, &n) in ns.iter().enumerate() {
                if pct == 0.3 || k == last {
                    let s = mc(&gv, e, &tol, n)?.outputs[0].sigma;
                    if k == last {
                        pts.push((e.omega, s));
                    }
                    conv_pts[k].push((e.omega, s));
                }
            }
        }
        b1_mc.push(Series::new(format!("Monte Carlo N = {}, k ± {pct} %", ns[last]), pts, Style::Markers).color(ci));
        if pct == 0.3 {
            conv_b.push(Series::new("analytic, k ± 0.3 %", b1_series[0].points.clone(), Style::Line));
            for (k, &n) in ns.iter().enumerate() {
                conv_b.push(Series::new(format!("Monte Carlo N = {n}"), conv_pts[k].clone(), Style::Markers));
            }
        }
    }
    b1_series.extend(b1_mc);
    write(
        dir,
        "governor_sigma_b1.svg",
        &Chart {
            title: "Governor B1: σ(d) for spring stiffness tolerances".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "σ(d) [m]".into(),
            series: b1_series,
            markers: vec![],
            categories: Vec::new(),
        },
        &mut written,
    )?;
    write(
        dir,
        "governor_mc_convergence.svg",
        &Chart {
            title: "Governor B1 (k ± 0.3 %): Monte Carlo convergence of σ(d)".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "σ(d) [m]".into(),
            series: conv_b,
            markers: vec![],
            categories: Vec::new(),
        },
        &mut written,
    )?;

    // B2: 3 % on k, ball mass, attachment distance; zero-σ speeds.
    outln!("B2. 3 % tolerances, one parameter at a time: speeds where σ(d) vanishes\n");
    let mut b2_series = Vec::new();
    let mut b2_mc = Vec::new();
    let mut zero_markers = Vec::new();
    let mut rows = Vec::new();
    let mut ball_zero = None;
    for (k, label) in [(k_idx, "spring stiffness k"), (m_idx, "ball mass"), (a_idx, "attachment distance a")] {
        let tol = Tolerances::single(k, Tolerance::normal(0.03 * bg[k]));
        let zs =
            zero_sensitivity_speeds(&gv, &Governor::INITIAL_GUESS, &bg, (0.5, 14.0), 0, k, 200, &Settings::default())
                .map_err(|e| run(e, "zero search"))?
                .speeds;
        // The curve with its exact zeros, which the Ω grid would miss.
        let mut pts: Vec<(f64, f64)> = branch_b
            .iter()
            .map(|e| (e.omega, first_order_sigma(&sensitivities(&gv, e).dz_db, &tol.covariance())[0]))
            .collect();
        pts.extend(zs.iter().map(|z| (z.omega, 0.0)));
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let ci = b2_series.len();
        b2_series.push(Series::new(format!("{label} ± 3 %"), pts, Style::Line).color(ci));
        let mut mc_pts = Vec::new();
        for e in branch_b.iter().filter(|e| (e.omega - e.omega.round()).abs() < 1e-9) {
            mc_pts.push((e.omega, mc(&gv, e, &tol, n_max)?.outputs[0].sigma));
        }
        b2_mc.push(
            Series::new(format!("MC N = {n_max}, {}", Governor::PARAMETERS[k].name), mc_pts, Style::Markers).color(ci),
        );
        for z in &zs {
            zero_markers.push((z.omega, format!("{} {:.3}", Governor::PARAMETERS[k].name, z.omega)));
            rows.push(vec![label.to_string(), num(z.omega, 10), num(z.z[0], 7), num(z.slope, 4)]);
            if k == m_idx && ball_zero.is_none() {
                ball_zero = Some(z.clone());
            }
        }
    }
    outln!("{}", table(&["parameter", "Ω where ∂d/∂b = 0 [rad/s]", "d there [m]", "∂²d/∂b∂Ω"], &rows));
    b2_series.extend(b2_mc);
    write(
        dir,
        "governor_sigma_b2.svg",
        &Chart {
            title: "Governor B2: σ(d) for 3 % tolerances, one at a time".into(),
            x_label: "Ω [rad/s]".into(),
            y_label: "σ(d) [m]".into(),
            series: b2_series,
            markers: zero_markers,
            categories: Vec::new(),
        },
        &mut written,
    )?;

    // B3: large ball-mass tolerances at the zero-σ speed and 0.15 rad/s above.
    let z0 = ball_zero.ok_or_else(|| CliError::Run("no zero-σ speed for the ball mass".into()))?;
    outln!("B3. ball-mass tolerance at its zero-σ speed Ω0 = {} rad/s and at Ω0 + 0.15\n", num(z0.omega, 8));
    let mut rows = Vec::new();
    for w in [z0.omega, z0.omega + 0.15] {
        let eq = spintol::solve::solve(&gv, &z0.z, &bg, w, &Settings::default()).map_err(|e| run(e, "B3 solve"))?;
        for pct in [0.3, 10.0, 20.0, 30.0] {
            let tol = Tolerances::single(m_idx, Tolerance::normal(pct / 100.0 * bg[m_idx]));
            let p = propagate(&gv, &eq, &tol).map_err(|e| run(e, "propagation"))?;
            let r = mc(&gv, &eq, &tol, n_max)?;
            let x = &p.responses[0];
            let o = &r.outputs[0];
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
    outln!(
        "{}",
        table(
            &[
                "Ω [rad/s]",
                "tolerance",
                "σ(d) 1st order [m]",
                "σ(d) 2nd order [m]",
                &format!("σ(d) MC N = {n_max} [m]"),
                "± SE",
                "failed/jumped"
            ],
            &rows
        )
    );
    outln!("figures written:");
    for w in &written {
        outln!("  {w}");
    }
    outln!("\ndone in {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}
