//! The scatter of derived speeds (critical and zero-σ speeds) under the
//! tolerances, shared by `spintol critical --tol` and `spintol zero --tol`:
//! each speed's exact first-order gradient in the parameters, its σ, and a
//! Monte Carlo that recomputes the speed per sample, with a histogram.

use crate::cli::args::ScatterArgs;
use crate::cli::common::{write_svg, CliError};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, plain, table};
use serde::Serialize;
use spintol::model::ScalarResidual;
use spintol::stats::Tolerances;

/// A speed's Monte Carlo: the recomputed speeds, how many samples found
/// none, the first failure's message, and the number of samples.
pub type Recomputed = (Vec<f64>, usize, Option<String>, usize);

/// Largest --mc of a speed scatter (each sample re-solves the speed).
pub const MAX_SCATTER_SAMPLES: usize = 100_000;

#[derive(Serialize, Clone)]
pub struct McSpeedJson {
    pub samples: usize,
    pub valid: usize,
    pub mean_rad_s: f64,
    pub sigma_rad_s: f64,
    pub sigma_standard_error_rad_s: f64,
    pub failed: usize,
    pub first_failure: Option<String>,
}

#[derive(Serialize, Clone)]
pub struct GradientJson {
    pub parameter: &'static str,
    pub domega_dparam: f64,
}

#[derive(Serialize, Clone)]
pub struct SpeedScatterJson {
    pub omega_rad_s: f64,
    /// How the gradient was obtained, or why it is not available.
    pub method: String,
    pub gradient: Vec<GradientJson>,
    pub sigma_first_order_rad_s: Option<f64>,
    pub monte_carlo: Option<McSpeedJson>,
    pub histogram: Option<String>,
}

/// One derived speed's scatter: from its gradient (or the error that
/// explains why there is none) and, with samples, the recomputed speeds.
pub fn scatter_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    omega: f64,
    gradient: spintol::Result<[f64; NP]>,
    method: &str,
    tol: &Tolerances<NP>,
    samples: Option<Recomputed>,
) -> SpeedScatterJson {
    let (method, gradient, sigma) = match gradient {
        Ok(g) => {
            let grad =
                (0..NP).map(|k| GradientJson { parameter: M::PARAMETERS[k].name, domega_dparam: g[k] }).collect();
            match spintol::design::speed_sigma(&g, tol) {
                Ok(s) => (method.to_string(), grad, Some(s)),
                Err(e) => (format!("{method}; σ not available: {e}"), grad, None),
            }
        }
        Err(e) => (format!("not available: {e}"), Vec::new(), None),
    };
    let monte_carlo = samples.map(|(xs, failed, first, n)| {
        // The Monte Carlo's own streaming statistics, about the nominal speed.
        let mut sums = spintol::stats::streaming::Sums::default();
        for &x in &xs {
            sums.push(x - omega, 0.0);
        }
        let (mean, sd, se) = match sums.moments() {
            Some(m) => {
                let (sd, se) = m.sigma_and_error(xs.len() as f64);
                (omega + m.mean_y, sd, se)
            }
            None => (xs.first().copied().unwrap_or(omega), 0.0, f64::INFINITY),
        };
        McSpeedJson {
            samples: n,
            valid: xs.len(),
            mean_rad_s: mean,
            sigma_rad_s: sd,
            sigma_standard_error_rad_s: se,
            failed,
            first_failure: first,
        }
    });
    SpeedScatterJson {
        omega_rad_s: omega,
        method,
        gradient,
        sigma_first_order_rad_s: sigma,
        monte_carlo,
        histogram: None,
    }
}

/// Recomputes a speed at `n` parameter draws: the values, the number that
/// failed and the first failure's message.
pub fn recompute<const NP: usize>(
    tol: &Tolerances<NP>,
    b: &[f64; NP],
    a: &ScatterArgs,
    f: impl Fn(&[f64; NP]) -> spintol::Result<f64>,
) -> Result<Option<Recomputed>, CliError> {
    let Some(n) = a.mc else { return Ok(None) };
    if n > MAX_SCATTER_SAMPLES {
        return Err(CliError::Usage(format!(
            "--mc {n}: a speed scatter re-solves the speed per sample, expected at most {MAX_SCATTER_SAMPLES} samples"
        )));
    }
    let draws = spintol::design::draw_parameters(tol, b, n, a.seed).map_err(|e| CliError::Usage(e.to_string()))?;
    let mut xs = Vec::with_capacity(n);
    let (mut failed, mut first) = (0, None);
    for p in &draws {
        match f(p) {
            Ok(w) if w.is_finite() => xs.push(w),
            Ok(w) => {
                failed += 1;
                first.get_or_insert_with(|| format!("a non-finite speed {w}"));
            }
            Err(e) => {
                failed += 1;
                first.get_or_insert_with(|| e.to_string());
            }
        }
    }
    Ok(Some((xs, failed, first, n)))
}

/// Writes the histogram of a speed's Monte Carlo with the normal of the
/// analytic σ on top (same area).
pub fn histogram(path: &str, title: &str, xs: &[f64], omega: f64, sigma: Option<f64>) -> Result<(), CliError> {
    if xs.len() < 2 {
        return Ok(());
    }
    let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    let bins = ((xs.len() as f64).sqrt().round() as usize).clamp(10, 60);
    let width = if hi > lo { (hi - lo) / bins as f64 } else { 1e-12_f64.max(lo.abs() * 1e-12) };
    let mut counts = vec![0usize; bins];
    for &x in xs {
        let i = (((x - lo) / width) as usize).min(bins - 1);
        counts[i] += 1;
    }
    let n = xs.len() as f64;
    // Probability density.
    let bars: Vec<(f64, f64)> =
        counts.iter().enumerate().map(|(i, &c)| (lo + (i as f64 + 0.5) * width, c as f64 / (n * width))).collect();
    let mut series = vec![Series::new("Monte Carlo (recomputed speeds)", bars, Style::Bars).bar_width(width)];
    if let Some(s) = sigma.filter(|s| *s > 0.0) {
        let curve: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let x = lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * i as f64 / 200.0;
                let u = (x - omega) / s;
                (x, (-0.5 * u * u).exp() / (s * (2.0 * std::f64::consts::PI).sqrt()))
            })
            .collect();
        series.push(Series::new(format!("normal, analytic σ = {}", num(s, 3)), curve, Style::Line));
    }
    let chart = Chart {
        title: title.to_string(),
        x_label: "Ω [rad/s]".into(),
        y_label: "probability density [s/rad]".into(),
        series,
        markers: vec![(omega, format!("nominal {}", num(omega, 6)))],
        categories: Vec::new(),
    };
    write_svg(path, &chart)
}

/// The file of speed `i` of `n`: FILE.svg itself for one, FILE-1.svg, ... for several.
pub fn numbered(path: &str, i: usize, n: usize) -> String {
    if n <= 1 {
        return path.to_string();
    }
    match path.rsplit_once('.') {
        Some((stem, ext)) => format!("{stem}-{}.{ext}", i + 1),
        None => format!("{path}-{}", i + 1),
    }
}

/// The scatter table: one row per speed, σ and the gradient in the
/// toleranced parameters, then Monte Carlo.
pub fn text<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    what: &str,
    rows: &[SpeedScatterJson],
    tol: &Tolerances<NP>,
) -> String {
    let active = tol.active();
    let mut headers: Vec<String> = vec![format!("{what} [rad/s]"), "σ(Ω) [rad/s]".into()];
    headers.extend(active.iter().map(|&k| format!("∂Ω/∂{}", M::PARAMETERS[k].name)));
    headers.extend(["MC σ(Ω)".to_string(), "MC mean".to_string()]);
    let body: Vec<Vec<String>> = rows
        .iter()
        .map(|s| {
            let mut r = vec![num(s.omega_rad_s, 10), s.sigma_first_order_rad_s.map_or("-".into(), |x| num(x, 4))];
            r.extend(active.iter().map(|&k| s.gradient.get(k).map_or("-".into(), |g| num(g.domega_dparam, 4))));
            match &s.monte_carlo {
                Some(m) if m.valid > 1 => {
                    r.push(format!("{} ± {}", num(m.sigma_rad_s, 4), num(m.sigma_standard_error_rad_s, 2)));
                    r.push(num(m.mean_rad_s, 8));
                }
                _ => r.extend(["-".to_string(), "-".to_string()]),
            }
            r
        })
        .collect();
    let hdr: Vec<&str> = headers.iter().map(String::as_str).collect();
    let mut out = format!("\nscatter under the tolerances (first order, exact derivatives):\n{}", table(&hdr, &body));
    for s in rows {
        if s.gradient.is_empty() || s.sigma_first_order_rad_s.is_none() {
            out.push_str(&format!("Ω = {} rad/s: {}\n", plain(s.omega_rad_s), s.method));
        }
        if let Some(m) = &s.monte_carlo {
            if m.failed > 0 {
                out.push_str(&format!(
                    "Ω = {} rad/s: {} of {} Monte Carlo samples found no speed{}\n",
                    plain(s.omega_rad_s),
                    m.failed,
                    m.samples,
                    m.first_failure.as_ref().map_or(String::new(), |f| format!(" (first: {f})"))
                ));
            }
        }
        if let Some(h) = &s.histogram {
            out.push_str(&format!("histogram of Ω = {} rad/s: {h}\n", num(s.omega_rad_s, 8)));
        }
    }
    out
}
