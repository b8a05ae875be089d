//! The scatter of derived speeds (critical and zero-σ speeds) under the
//! tolerances, shared by `spintol critical --tol` and `spintol zero --tol`:
//! each speed's exact first-order gradient in the parameters, its σ, and a
//! Monte Carlo that recomputes the speed per sample, with a histogram.

use crate::cli::args::ScatterArgs;
use crate::cli::common::{tolerance_list, write_svg, CliError};
use crate::cli::json::{tolerances_used, ToleranceUsedJson};
use crate::cli::svg::{Chart, Series, Style};
use crate::cli::table::{num, plain, table};
use serde::Serialize;
use spintol::{Error, Histogram, ModelInfo, Recomputed, ScalarResidual, SpeedKind, SpeedSamples, SpeedScatter, Study};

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

/// One speed's scatter with the parameter count erased, for the formatting
/// below (compiled once for every model).
struct ScatterView<'a> {
    omega: f64,
    kind: &'a SpeedKind,
    gradient: Result<&'a [f64], &'a Error>,
    sigma: &'a Option<Result<f64, Error>>,
    recomputed: Option<&'a Recomputed>,
}

/// The views of the library's scatters.
fn views<const NP: usize>(scatter: &[SpeedScatter<NP>]) -> Vec<ScatterView<'_>> {
    scatter
        .iter()
        .map(|s| ScatterView {
            omega: s.omega,
            kind: &s.kind,
            gradient: s.gradient.as_ref().map(|g| &g[..]),
            sigma: &s.sigma,
            recomputed: s.recomputed.as_ref(),
        })
        .collect()
}

/// The JSON (and table row) of one speed's scatter from the library's.
fn json_of(info: &ModelInfo, s: &ScatterView) -> SpeedScatterJson {
    let (method, gradient, sigma) = match &s.gradient {
        Ok(g) => {
            let grad = g
                .iter()
                .enumerate()
                .map(|(k, &d)| GradientJson { parameter: info.parameters[k].name, domega_dparam: d })
                .collect();
            match s.sigma {
                Some(Ok(x)) => (s.kind.method(), grad, Some(*x)),
                Some(Err(e)) => (format!("{}; σ not available: {e}", s.kind.method()), grad, None),
                None => (s.kind.method(), grad, None),
            }
        }
        Err(e) => (format!("not available: {e}"), Vec::new(), None),
    };
    let monte_carlo = s.recomputed.map(|r| {
        let (mean, sd, se) = match r.moments(s.omega) {
            Some(m) => (m.mean, m.sigma, m.sigma_standard_error),
            None => (r.values.first().copied().unwrap_or(s.omega), 0.0, f64::INFINITY),
        };
        McSpeedJson {
            samples: r.samples,
            valid: r.values.len(),
            mean_rad_s: mean,
            sigma_rad_s: sd,
            sigma_standard_error_rad_s: se,
            failed: r.failed,
            first_failure: r.first_failure.as_ref().map(|e| e.to_string()),
        }
    });
    SpeedScatterJson {
        omega_rad_s: s.omega,
        method,
        gradient,
        sigma_first_order_rad_s: sigma,
        monte_carlo,
        histogram: None,
    }
}

/// The rows of a scatter, with each speed's histogram written to
/// `plot` (numbered for several) where it has recomputed speeds.
fn rows(
    info: &ModelInfo,
    scatter: &[ScatterView],
    plot: Option<&str>,
    title: &str,
) -> Result<Vec<SpeedScatterJson>, CliError> {
    let mut out = Vec::with_capacity(scatter.len());
    for (i, s) in scatter.iter().enumerate() {
        let mut row = json_of(info, s);
        if let (Some(path), Some(h)) = (plot, s.recomputed.and_then(|r| r.histogram())) {
            let file = numbered(path, i, scatter.len());
            histogram(&file, title, &h, s.omega, row.sigma_first_order_rad_s)?;
            row.histogram = Some(file);
        }
        out.push(row);
    }
    Ok(out)
}

/// Writes the histogram of a speed's Monte Carlo with the normal of the
/// analytic σ on top (same area).
fn histogram(path: &str, title: &str, h: &Histogram, omega: f64, sigma: Option<f64>) -> Result<(), CliError> {
    let bars = h.density();
    let (lo, hi) = (h.lo, h.lo + h.width * h.counts.len() as f64);
    let mut series = vec![Series::new("Monte Carlo (recomputed speeds)", bars, Style::Bars).bar_width(h.width)];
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

/// With --tol: the scatter rows, the tolerances in one line and as JSON,
/// and the toleranced parameters.
pub struct Tolerated {
    scatter: Vec<SpeedScatterJson>,
    list: String,
    used: Vec<ToleranceUsedJson>,
    active: Vec<usize>,
}

/// [`Tolerated`] in parts: the rows, the one-line list and the JSON list
/// (each None without --tol), and the toleranced parameters.
type TolParts = (Option<Vec<SpeedScatterJson>>, Option<String>, Option<Vec<ToleranceUsedJson>>, Vec<usize>);

impl Tolerated {
    /// The rows of `scatter` (histograms written to `plot`) and the study's
    /// tolerances.
    pub fn of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
        t: &Study<M, NZ, NP>,
        scatter: &[SpeedScatter<NP>],
        plot: Option<&str>,
        title: &str,
    ) -> Result<Tolerated, CliError> {
        Ok(Tolerated {
            scatter: rows(&M::INFO, &views(scatter), plot, title)?,
            list: tolerance_list::<M, NZ, NP>(t.tolerances()),
            used: tolerances_used::<M, NZ, NP>(t.tolerances(), t.params()),
            active: t.tolerances().active(),
        })
    }

    /// The parts of an optional scatter.
    pub fn parts(t: Option<Tolerated>) -> TolParts {
        match t {
            Some(t) => (Some(t.scatter), Some(t.list), Some(t.used), t.active),
            None => (None, None, None, Vec::new()),
        }
    }
}

/// The samples of a scatter from `--mc` and `--seed`.
pub fn samples(a: &ScatterArgs) -> Result<Option<SpeedSamples>, CliError> {
    match a.mc {
        Some(n) if n > spintol::MAX_SPEED_SAMPLES => Err(CliError::Usage(format!(
            "--mc {n}: a speed scatter re-solves the speed per sample, expected at most {} samples",
            spintol::MAX_SPEED_SAMPLES
        ))),
        mc => Ok(mc.map(|samples| SpeedSamples { samples, seed: a.seed })),
    }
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
pub fn text(info: &ModelInfo, what: &str, rows: &[SpeedScatterJson], active: &[usize]) -> String {
    let mut headers: Vec<String> = vec![format!("{what} [rad/s]"), "σ(Ω) [rad/s]".into()];
    headers.extend(active.iter().map(|&k| format!("∂Ω/∂{}", info.parameters[k].name)));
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
