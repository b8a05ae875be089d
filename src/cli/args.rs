//! Command-line arguments (clap) and the parsers of their small languages:
//! Ω ranges `A:B[:STEP]`, tolerances `NAME=T[%][:normal|:uniform]` and
//! assignments `NAME=VALUE`. Every parser error says which forms it accepts.

use clap::{Args, Parser, Subcommand, ValueEnum};

#[derive(Parser, Debug)]
#[command(
    name = "spintol",
    version,
    args_conflicts_with_subcommands = true,
    about = "Dynamic equilibria of spinning mechanisms and what manufacturing tolerances do to them.",
    long_about = "Dynamic equilibria of spinning mechanisms and what manufacturing tolerances do to them.\n\nWithout a subcommand, runs the reference studies of the specification (double pendulum A; governor B1, B2, B3), prints their tables and writes figures into out/.\n\nAngles are in rad, lengths in m, speeds in rad/s, forces in N; --json prints one JSON document in SI units."
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Directory for the default run's figures.
    #[arg(long, default_value = "out")]
    pub out: String,
    /// Monte Carlo samples of the default run's largest study (also 1 000 and 5 000 are run).
    #[arg(long, default_value_t = 30_000, value_parser = parse_samples, allow_hyphen_values = true)]
    pub samples: usize,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// List the compiled-in models: coordinates, multipliers, parameters with nominal values and default tolerances.
    Models(JsonFlag),
    /// Solve one dynamic equilibrium: coordinates, multipliers, residual, iterations, stability.
    Solve(SolveArgs),
    /// Tolerance statistics of every coordinate and multiplier (first and second order, contributions, worst case, RSS), optionally against Monte Carlo.
    Tolerance(ToleranceArgs),
    /// Follow the equilibrium branch over a range of Ω (pseudo-arclength continuation), with stability, σ and bifurcations.
    Sweep(SweepArgs),
    /// Speeds at which an output's sensitivity to a parameter vanishes (that tolerance has no first-order effect).
    Zero(ZeroArgs),
    /// Critical (bifurcation) speeds in a range of Ω.
    Critical(CriticalArgs),
    /// The speed in a range of Ω at which an output's combined first-order σ under the tolerances is least.
    LeastSigma(LeastSigmaArgs),
    /// Robust design: the value of design parameters at which an output's sensitivity to a tolerance vanishes at the operating speed.
    Place(PlaceArgs),
    /// Allocate tolerances: the loosest (cheapest) tolerances that keep an output within its spec at a reliability.
    Allocate(AllocateArgs),
    /// Vibration modes about one equilibrium: frequencies, shapes, the complete stability verdict, and the frequencies' derivatives and σ under tolerances.
    Modes(ModesArgs),
    /// Rare defect rates: the fraction of parts beyond an output's spec by FORM, SORM and importance sampling about the most probable defect (rates far below what Monte Carlo resolves).
    Defects(DefectsArgs),
    /// Global sensitivity: first-order and total Sobol indices of outputs under the tolerances (sampled, and in closed form for the quadratic model) beside the first-order variance shares.
    Sobol(SobolArgs),
    /// Campbell diagram: the frequencies of the branch against Ω, with excitation orders and their crossing speeds located exactly (σ under tolerances).
    Campbell(CampbellArgs),
    /// Check every generated function of a model (or of all) against finite differences and symmetries; golden values with --golden.
    Verify(VerifyArgs),
    /// Time the generated functions and the runtime on every model (release build recommended).
    Bench(BenchArgs),
}

#[derive(Args, Debug)]
pub struct JsonFlag {
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug, Clone)]
pub struct ModelArgs {
    /// Model name (see `spintol models`).
    pub model: String,
    /// Set a parameter: NAME=VALUE (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// Initial guess of a coordinate: NAME=VALUE (repeatable; default from the model file).
    #[arg(long = "guess", value_name = "NAME=VALUE")]
    pub guess: Vec<String>,
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct SolveArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
}

#[derive(Args, Debug)]
pub struct CampbellArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Ω range A:B:STEP in rad/s (the branch through the guess at A).
    #[arg(long, value_name = "A:B:STEP", allow_hyphen_values = true)]
    pub omega: String,
    /// Excitation orders k (frequency k·Ω), comma-separated.
    #[arg(long, value_name = "K,K,...", default_value = "1,2")]
    pub orders: String,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Write the diagram as an SVG figure (data embedded).
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<String>,
}

#[derive(Args, Debug)]
pub struct ModesArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Monte Carlo of recomputed frequencies as a check of σ(ω) (20 to 1e6 samples; none by default).
    #[arg(long, value_name = "N", value_parser = parse_samples, allow_hyphen_values = true)]
    pub mc: Option<usize>,
    /// Random seed for --mc.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
}

#[derive(Args, Debug)]
pub struct DefectsArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
    /// Spec: NAME=LO:HI, NAME=LO: or NAME=:HI (limits in the output's unit), or NAME=±T (or NAME=+-T) about the nominal value. Repeatable; default: the model file's output specs.
    #[arg(long, value_name = "NAME=LO:HI|NAME=±T", allow_hyphen_values = true)]
    pub spec: Vec<String>,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Importance-sampling re-solves per spec limit (0 for FORM and SORM only; 20 to 1e7).
    #[arg(long = "is", value_name = "N", default_value_t = 4000, value_parser = parse_importance_samples, allow_hyphen_values = true)]
    pub samples: usize,
    /// Random seed of the importance sampling.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
}

#[derive(Args, Debug)]
pub struct SobolArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
    /// A coordinate, multiplier or output (repeatable; default: every one with statistics).
    #[arg(long)]
    pub output: Vec<String>,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Base samples N of the Sobol design (N(d + 2) re-solves, d the toleranced parameters; 16 to 1 048 576).
    #[arg(long = "samples", value_name = "N", default_value_t = 4096, value_parser = parse_sobol_samples, allow_hyphen_values = true)]
    pub samples: usize,
    /// Random seed of the scrambling and the bootstrap.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// SVG bar chart of the first response: first-order shares beside the sampled first-order and total indices.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<String>,
}

/// A spec given on the command line (`spintol defects --spec`).
#[derive(Debug, Clone, PartialEq)]
pub enum SpecArg {
    /// Limits LO and/or HI.
    Range(Option<f64>, Option<f64>),
    /// ±T about the nominal value.
    Within(f64),
}

/// Parses `NAME=LO:HI`, `NAME=LO:`, `NAME=:HI`, `NAME=±T` or `NAME=+-T`.
pub fn parse_spec(s: &str) -> Result<(String, SpecArg), String> {
    let forms = "expected NAME=LO:HI, NAME=LO:, NAME=:HI or NAME=±T";
    let (name, rest) = s.split_once('=').ok_or_else(|| format!("spec `{s}`: {forms}"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(format!("spec `{s}`: no name, {forms}"));
    }
    let number = |t: &str| -> Result<f64, String> {
        let v: f64 = t.trim().parse().map_err(|_| format!("spec `{s}`: `{t}` is not a number, {forms}"))?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(format!("spec `{s}`: `{t}` is not finite, {forms}"))
        }
    };
    let rest = rest.trim();
    if let Some(t) = rest.strip_prefix('±').or_else(|| rest.strip_prefix("+-")) {
        let t = number(t)?;
        if !(t > 0.0) {
            return Err(format!("spec `{s}`: the half-width must be positive, {forms}"));
        }
        return Ok((name.to_string(), SpecArg::Within(t)));
    }
    let (lo, hi) = rest.split_once(':').ok_or_else(|| format!("spec `{s}`: {forms}"))?;
    let side = |t: &str| if t.trim().is_empty() { Ok(None) } else { number(t).map(Some) };
    let (lo, hi) = (side(lo)?, side(hi)?);
    match (lo, hi) {
        (None, None) => Err(format!("spec `{s}`: no limit, {forms}")),
        (Some(l), Some(h)) if !(l < h) => Err(format!("spec `{s}`: LO must be below HI, {forms}")),
        _ => Ok((name.to_string(), SpecArg::Range(lo, hi))),
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SamplerArg {
    Plain,
    Lhs,
    Sobol,
    ControlVariate,
}

#[derive(Args, Debug, Clone)]
pub struct TolArgs {
    /// Tolerance: NAME=T[%][:normal|:uniform], T a half-width, absolute or in percent of nominal; normal means ±T at 99.73 % (T = 3σ). Repeatable; replaces the model file's defaults.
    #[arg(long = "tol", value_name = "NAME=T[%][:DIST]")]
    pub tol: Vec<String>,
    /// Correlation of two toleranced parameters: A,B=RHO (repeatable).
    #[arg(long = "corr", value_name = "A,B=RHO")]
    pub corr: Vec<String>,
}

#[derive(Args, Debug)]
pub struct ToleranceArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Monte Carlo samples for a comparison (none by default; 20 to 1e10, e.g. 30000 or 1e6).
    #[arg(long, value_name = "N", value_parser = parse_samples, allow_hyphen_values = true)]
    pub mc: Option<usize>,
    /// Monte Carlo sampler (sobol needs a power of two).
    #[arg(long, value_enum, default_value_t = SamplerArg::Plain)]
    pub sampler: SamplerArg,
    /// Random seed: the same seed gives the same numbers on any number of threads.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Spec of a coordinate, multiplier or output: NAME=LO:HI, NAME=LO:, NAME=:HI, or NAME=±T about nominal (repeatable; replaces the model file's spec of that output): fraction outside, yield, ppm, Cp/Cpk, and FORM/SORM where the rate is below what the Monte Carlo resolves.
    #[arg(long, value_name = "NAME=LO:HI|NAME=±T", allow_hyphen_values = true)]
    pub spec: Vec<String>,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Ω range A:B:STEP in rad/s (B < A sweeps downwards).
    #[arg(long, value_name = "A:B:STEP", allow_hyphen_values = true)]
    pub omega: String,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Monte Carlo samples at every grid point (none by default; 20 to 1e10).
    #[arg(long, value_name = "N", value_parser = parse_samples, allow_hyphen_values = true)]
    pub mc: Option<usize>,
    /// Random seed for --mc.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Write the grid points as CSV.
    #[arg(long, value_name = "FILE")]
    pub csv: Option<String>,
    /// Write an SVG plot of the coordinates against Ω.
    #[arg(long, value_name = "FILE.svg")]
    pub plot: Option<String>,
    /// At the first pitchfork or transcritical point, leave the traced branch for the one that emerges there (on the side of positive null-vector amplitude).
    #[arg(long)]
    pub switch: bool,
    /// A spec Y=T_Y[:RELIABILITY]: report the Ω windows where σ(Y) keeps Y within ±T_Y at the reliability (default 0.9973), and the speed of least σ(Y). `--spec Y` alone takes the output's spec from the model file.
    #[arg(long, value_name = "Y[=T_Y[:REL]]", allow_hyphen_values = true)]
    pub spec: Option<String>,
    /// With --spec, an SVG of σ(Y) against Ω with the allowed σ, the windows and the least-σ speed.
    #[arg(long, value_name = "FILE.svg", requires = "spec")]
    pub sigma_plot: Option<String>,
}

#[derive(Args, Debug)]
pub struct ZeroArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Output: a coordinate, multiplier or output of the model.
    #[arg(long)]
    pub output: String,
    /// Parameter.
    #[arg(long)]
    pub param: String,
    /// Ω range A:B in rad/s.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub omega: String,
    /// Least number of intervals of the bracketing trace (it refines itself; 1 to 1 000 000).
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = parse_intervals, allow_hyphen_values = true)]
    pub samples: usize,
    #[command(flatten)]
    pub scatter: ScatterArgs,
}

/// The scatter of derived speeds under tolerances (`zero`, `critical`).
#[derive(Args, Debug, Clone)]
pub struct ScatterArgs {
    #[command(flatten)]
    pub tol: TolArgs,
    /// Monte Carlo samples recomputing each speed (needs --tol; 20 to 100 000).
    #[arg(long, value_name = "N", value_parser = parse_samples, allow_hyphen_values = true, requires = "tol")]
    pub mc: Option<usize>,
    /// Random seed for --mc.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// With --mc, write a histogram of each speed's samples with the normal of the analytic σ (FILE.svg; one file per speed, numbered when there are several).
    #[arg(long, value_name = "FILE.svg", requires = "mc")]
    pub plot: Option<String>,
}

#[derive(Args, Debug)]
pub struct CriticalArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Ω range A:B in rad/s.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub omega: String,
    #[command(flatten)]
    pub scatter: ScatterArgs,
}

#[derive(Args, Debug)]
pub struct PlaceArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Output Y: a coordinate, multiplier or output of the model.
    #[arg(long)]
    pub output: String,
    /// The toleranced parameter B whose effect on Y is to vanish.
    #[arg(long)]
    pub param: String,
    /// The operating speed W in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub at: f64,
    /// A design parameter P to adjust (repeatable: several give the least relative change).
    #[arg(long = "adjust", value_name = "P", required = true)]
    pub adjust: Vec<String>,
    /// Search range LO:HI of the adjusted parameter (one --adjust only): every solution in it is bracketed, the closest to the current value returned.
    #[arg(long, value_name = "LO:HI", allow_hyphen_values = true)]
    pub range: Option<String>,
    /// Tolerances for σ(Y) before and after (default: the model file's).
    #[command(flatten)]
    pub tol: TolArgs,
    /// Ω range A:B of the σ(Y) figure (default 0.25·W to 2·W).
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub sweep: Option<String>,
    /// SVG of σ(Y) against Ω before and after.
    #[arg(long, value_name = "FILE.svg", default_value = "out/place.svg")]
    pub plot: String,
}

#[derive(Args, Debug)]
pub struct AllocateArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Spin rate Ω in rad/s.
    #[arg(long, value_name = "RAD_S", value_parser = parse_speed, allow_hyphen_values = true)]
    pub omega: f64,
    /// Output Y: a coordinate, multiplier or output of the model.
    #[arg(long)]
    pub output: String,
    /// The spec: Y within ±T_Y of its nominal, T_Y in Y's unit, at a reliability (default 0.9973): T_Y[:RELIABILITY]. Default: the output's spec in the model file.
    #[arg(long, value_name = "T_Y[:REL]", allow_hyphen_values = true)]
    pub spec: Option<String>,
    /// Parameters whose tolerances are allocated, comma-separated (default: the toleranced ones).
    #[arg(long, value_name = "A,B,...", value_delimiter = ',')]
    pub params: Vec<String>,
    /// Cost of a tolerance: NAME=A,B,k for A + B/T^k (default A = 0, B = 1, k = 1; repeatable).
    #[arg(long = "cost", value_name = "NAME=A,B,K")]
    pub cost: Vec<String>,
    /// Lower bound of a tolerance: NAME=T[%] (repeatable).
    #[arg(long = "min", value_name = "NAME=T[%]")]
    pub min: Vec<String>,
    /// Upper bound of a tolerance: NAME=T[%] (repeatable).
    #[arg(long = "max", value_name = "NAME=T[%]")]
    pub max: Vec<String>,
    /// Worst-case allocation (Σ |∂Y/∂b| T ≤ T_Y) instead of statistical (RSS).
    #[arg(long)]
    pub worst_case: bool,
    /// The current tolerances, compared with the allocation (default: the model file's).
    #[command(flatten)]
    pub tol: TolArgs,
    /// Monte Carlo samples checking the yield at the allocated tolerances (0 for none).
    #[arg(long, value_name = "N", default_value_t = 30_000, value_parser = parse_samples_or_zero, allow_hyphen_values = true)]
    pub mc: usize,
    /// Random seed for --mc.
    #[arg(long, value_name = "SEED", default_value_t = 1, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// SVG bar chart of the variance shares before and after.
    #[arg(long, value_name = "FILE.svg", default_value = "out/allocate.svg")]
    pub plot: String,
}

#[derive(Args, Debug)]
pub struct LeastSigmaArgs {
    #[command(flatten)]
    pub model: ModelArgs,
    /// Output: a coordinate, multiplier or output of the model.
    #[arg(long)]
    pub output: String,
    /// Ω range A:B in rad/s.
    #[arg(long, value_name = "A:B", allow_hyphen_values = true)]
    pub omega: String,
    #[command(flatten)]
    pub tol: TolArgs,
    /// Least number of intervals of the bracketing trace (it refines itself; 1 to 1 000 000).
    #[arg(long, value_name = "N", default_value_t = 200, value_parser = parse_intervals, allow_hyphen_values = true)]
    pub samples: usize,
}

#[derive(Args, Debug)]
pub struct VerifyArgs {
    /// Only this model (default: every compiled-in model).
    pub model: Option<String>,
    /// Compare every generated function's values at fixed points with FILE, to 1e-13 (needs MODEL).
    #[arg(long, value_name = "FILE", requires = "model")]
    pub golden: Option<String>,
    /// With --golden, write FILE instead of comparing.
    #[arg(long, requires = "golden")]
    pub bless: bool,
    /// Seed of the random points.
    #[arg(long, value_name = "SEED", default_value_t = 20261214, value_parser = parse_seed, allow_hyphen_values = true)]
    pub seed: u64,
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Only this model.
    pub model: Option<String>,
    /// Also time the reference mechanisms' tasks against the CasADi and SymPy peers in DIR (default ../shared/peers; needs python3 with casadi, sympy, scipy, numpy and gcc), in one run.
    #[arg(long, value_name = "DIR", num_args = 0..=1, default_missing_value = "../shared/peers", conflicts_with = "model")]
    pub peers: Option<String>,
    /// The speed-against-error table of every way to get σ (analytic, dual numbers, Monte Carlo with four samplers and 20 seeds, finite differences) for studies A and B1 at 0.3 % and 10 %, and its figure FILE.svg (default speed_error.svg); with --peers both run in one go (about 30 s). Text and SVG only: --json applies to --peers.
    #[arg(long, value_name = "FILE.svg", num_args = 0..=1, default_missing_value = "speed_error.svg", conflicts_with = "model")]
    pub accuracy: Option<String>,
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
}

use spintol::McSettings;
const MIN_SAMPLES: usize = McSettings::MIN_SAMPLES;
const MAX_SAMPLES: usize = McSettings::MAX_SAMPLES;

/// A whole number written plainly or in exponent form (`30000`, `3e4`).
fn parse_whole(s: &str) -> Option<u64> {
    let t = s.trim().replace('_', "");
    if let Ok(v) = t.parse::<u64>() {
        return Some(v);
    }
    let v: f64 = t.parse().ok()?;
    (v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < 1.8e19).then_some(v as u64)
}

/// `--mc`, `--samples` of the default run: [`MIN_SAMPLES`] to [`MAX_SAMPLES`].
/// `--samples` of `sobol`: the library's bounds, 16 to 2^20 base samples.
pub fn parse_sobol_samples(s: &str) -> Result<usize, String> {
    match parse_whole(s) {
        Some(n) if (16..=spintol::MAX_SOBOL_SAMPLES as u64).contains(&n) => Ok(n as usize),
        _ => {
            Err(format!("expected a whole number of base samples from 16 to {}, not `{s}`", spintol::MAX_SOBOL_SAMPLES))
        }
    }
}

/// `--is` of `defects`: 0 (none) or 20 to the library's bound of 10⁷.
pub fn parse_importance_samples(s: &str) -> Result<usize, String> {
    match parse_whole(s) {
        Some(0) => Ok(0),
        Some(n) if (MIN_SAMPLES as u64..=spintol::MAX_IMPORTANCE_SAMPLES as u64).contains(&n) => Ok(n as usize),
        _ => Err(format!(
            "expected 0 or a whole number of importance samples from {MIN_SAMPLES} to {:e}, not `{s}`",
            spintol::MAX_IMPORTANCE_SAMPLES as f64
        )),
    }
}

pub fn parse_samples(s: &str) -> Result<usize, String> {
    match parse_whole(s) {
        Some(n) if (MIN_SAMPLES as u64..=MAX_SAMPLES as u64).contains(&n) => Ok(n as usize),
        _ => Err(format!(
            "expected a whole number of samples from {MIN_SAMPLES} to {:e}, e.g. 30000 or 1e6, not `{s}`",
            MAX_SAMPLES as f64
        )),
    }
}

/// [`parse_samples`], or 0 for none.
pub fn parse_samples_or_zero(s: &str) -> Result<usize, String> {
    if s.trim() == "0" {
        return Ok(0);
    }
    parse_samples(s)
}

/// `--samples` of `zero`: 1 to 1 000 000 intervals.
pub fn parse_intervals(s: &str) -> Result<usize, String> {
    match parse_whole(s) {
        Some(n) if (1..=1_000_000).contains(&n) => Ok(n as usize),
        _ => Err(format!("expected a whole number of intervals from 1 to 1000000, not `{s}`")),
    }
}

/// A spin rate in rad/s: a finite number.
pub fn parse_speed(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v + 0.0), // -0 is 0
        _ => Err(format!("expected a finite spin rate in rad/s, e.g. 4 or 4.5, not `{s}`")),
    }
}

/// `--seed`: any whole number from 0 to 2^64 − 1.
pub fn parse_seed(s: &str) -> Result<u64, String> {
    s.trim().parse::<u64>().map_err(|_| format!("expected a whole number from 0 to 18446744073709551615, not `{s}`"))
}

/// clap's error as one line: its message, its tip if it gives one, and
/// where to find help.
pub fn one_line_error(e: &clap::Error) -> String {
    let text = strip_ansi(&e.render().to_string());
    let lines: Vec<&str> = text.lines().collect();
    let mut first = lines.first().map_or("error: invalid arguments", |l| l.trim()).to_string();
    if !first.starts_with("error:") {
        first = format!("error: {first}");
    }
    // A message that ends in a colon lists its items on the indented lines below.
    if first.ends_with(':') {
        let items: Vec<&str> = lines[1..].iter().take_while(|l| !l.trim().is_empty()).map(|l| l.trim()).collect();
        first = format!("{} {}", first, items.join(", "));
    }
    let tip = lines.iter().find_map(|l| l.trim().strip_prefix("tip: ")).map(str::to_string);
    // "Usage: spintol solve [OPTIONS] ..." names the subcommand.
    let command = lines
        .iter()
        .find_map(|l| l.trim().strip_prefix("Usage: "))
        .map(|u| u.split_whitespace().take_while(|w| !w.starts_with(['[', '<', '-'])).collect::<Vec<_>>().join(" "))
        .filter(|c| !c.is_empty())
        .or_else(|| {
            // Value errors print no usage line: the subcommand is the first
            // argument that names one.
            let names = [
                "models",
                "solve",
                "tolerance",
                "sweep",
                "zero",
                "critical",
                "least-sigma",
                "place",
                "allocate",
                "verify",
                "bench",
            ];
            std::env::args().skip(1).find(|a| names.contains(&a.as_str())).map(|c| format!("spintol {c}"))
        })
        .unwrap_or_else(|| "spintol".to_string());
    let mut out = first;
    if let Some(t) = tip {
        out.push_str(&format!(" ({t})"));
    }
    out.push_str(&format!("; see `{command} --help`"));
    out
}

fn strip_ansi(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// A usage error: bad syntax or an unknown name, with the accepted forms.
#[derive(Debug)]
pub struct UsageError(pub String);

/// `A:B` or `A:B:STEP`.
pub fn parse_range(s: &str, need_step: bool) -> Result<(f64, f64, Option<f64>), UsageError> {
    let form = if need_step { "A:B:STEP (rad/s), e.g. 0.5:8:0.1" } else { "A:B (rad/s), e.g. 0.5:30" };
    let bad = || UsageError(format!("malformed Ω range `{s}`, expected {form}"));
    let parts: Vec<&str> = s.split(':').collect();
    let nums: Vec<f64> = parts.iter().map(|p| p.trim().parse::<f64>()).collect::<Result<_, _>>().map_err(|_| bad())?;
    if nums.iter().any(|x| !x.is_finite()) {
        return Err(bad());
    }
    match (nums.as_slice(), need_step) {
        ([a, b, step], true) if *step > 0.0 && a != b => Ok((*a, *b, Some(*step))),
        ([a, b, _], true) if a == b => Err(UsageError(format!("Ω range `{s}` has equal ends, expected {form}"))),
        ([_, _, _], true) => {
            Err(UsageError(format!("Ω range `{s}` has a step ≤ 0, expected a positive STEP in {form}")))
        }
        ([a, b], false) if a < b => Ok((*a, *b, None)),
        ([_, _], false) => Err(UsageError(format!("Ω range `{s}` needs A < B, expected {form}"))),
        _ => Err(bad()),
    }
}

/// `NAME=VALUE`.
pub fn parse_assignment(s: &str) -> Result<(String, f64), UsageError> {
    let bad = || UsageError(format!("malformed assignment `{s}`, expected NAME=VALUE, e.g. k=950"));
    let (name, value) = s.split_once('=').ok_or_else(bad)?;
    let v: f64 = value.trim().parse().map_err(|_| bad())?;
    if name.trim().is_empty() {
        return Err(bad());
    }
    if !v.is_finite() {
        return Err(UsageError(format!(
            "`{s}`: the value is not a finite number, expected NAME=VALUE with a finite VALUE"
        )));
    }
    Ok((name.trim().to_string(), v))
}

/// A parsed tolerance: name, half-width (absolute or percent), distribution.
pub struct TolSpec {
    pub name: String,
    pub amount: f64,
    pub percent: bool,
    pub distribution: spintol::ToleranceDistribution,
}

/// `NAME=T[%][:normal[@R]|:uniform]`, R a reliability such as 0.95 or 95%.
pub fn parse_tolerance(s: &str) -> Result<TolSpec, UsageError> {
    let bad = || {
        UsageError(format!("malformed tolerance `{s}`, expected NAME=T[%][:normal[@R]|:uniform] with T ≥ 0 and 0.01 ≤ R < 1, e.g. k=0.3%, k=0.3%:normal@0.95 or a=0.0005:uniform"))
    };
    let (name, rest) = s.split_once('=').ok_or_else(bad)?;
    let (amount, dist) = match rest.split_once(':') {
        Some((a, d)) => (a, d.trim()),
        None => (rest, "normal"),
    };
    let distribution = match dist.split_once('@') {
        None if dist == "normal" => spintol::ToleranceDistribution::Normal { reliability: 0.9973 },
        None if dist == "uniform" => spintol::ToleranceDistribution::Uniform,
        Some(("normal", r)) => {
            spintol::ToleranceDistribution::Normal { reliability: parse_reliability(r).ok_or_else(bad)? }
        }
        _ => return Err(bad()),
    };
    let amount = amount.trim();
    let (num, percent) = match amount.strip_suffix('%') {
        Some(n) => (n, true),
        None => (amount, false),
    };
    let v: f64 = num.trim().parse().map_err(|_| bad())?;
    if !(v >= 0.0 && v.is_finite()) || name.trim().is_empty() {
        return Err(bad());
    }
    Ok(TolSpec { name: name.trim().to_string(), amount: v, percent, distribution })
}

/// A reliability, `0.95` or `95%`, in [0.01, 1).
pub fn parse_reliability(s: &str) -> Option<f64> {
    let s = s.trim();
    let r = match s.strip_suffix('%') {
        Some(p) => p.trim().parse::<f64>().ok()? / 100.0,
        None => s.parse::<f64>().ok()?,
    };
    (0.01..1.0).contains(&r).then_some(r)
}

/// A spec `T_Y[:RELIABILITY]`: a positive finite half-width and a
/// reliability (default 0.9973); None if malformed.
pub fn parse_spec_width(s: &str) -> Option<(f64, f64)> {
    let (t, r) = match s.split_once(':') {
        Some((t, r)) => (t, parse_reliability(r)?),
        None => (s, 0.9973),
    };
    let t: f64 = t.trim().parse().ok()?;
    (t > 0.0 && t.is_finite()).then_some((t, r))
}

/// `A,B=RHO`.
pub fn parse_correlation(s: &str) -> Result<(String, String, f64), UsageError> {
    let bad =
        || UsageError(format!("malformed correlation `{s}`, expected A,B=RHO with −1 < RHO < 1, e.g. k,m_ball=0.8"));
    let (pair, rho) = s.split_once('=').ok_or_else(bad)?;
    let (a, b) = pair.split_once(',').ok_or_else(bad)?;
    let r: f64 = rho.trim().parse().map_err(|_| bad())?;
    if !(r.abs() < 1.0) {
        return Err(bad());
    }
    Ok((a.trim().to_string(), b.trim().to_string(), r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_accept_and_reject() {
        assert_eq!(parse_range("0.5:8:0.1", true).unwrap(), (0.5, 8.0, Some(0.1)));
        assert_eq!(parse_range("8:2:0.5", true).unwrap(), (8.0, 2.0, Some(0.5)));
        assert!(parse_range("4-8", true).is_err());
        assert!(parse_range("8:4", false).is_err());
        assert!(parse_range("1:2:0", true).is_err());
        let t = parse_tolerance("k=0.3%").unwrap();
        assert!(t.percent && t.amount == 0.3);
        assert_eq!(t.distribution, spintol::ToleranceDistribution::Normal { reliability: 0.9973 });
        let t = parse_tolerance("k=0.3%:normal@95%").unwrap();
        assert_eq!(t.distribution, spintol::ToleranceDistribution::Normal { reliability: 0.95 });
        assert!(parse_tolerance("k=1:normal@1.5").is_err());
        assert_eq!(parse_tolerance("a=0.001:uniform").unwrap().distribution, spintol::ToleranceDistribution::Uniform);
        assert!(parse_tolerance("a=-1").is_err());
        assert!(parse_tolerance("a=1:beta").is_err());
        assert!(parse_assignment("k=9e2").unwrap().1 == 900.0);
        assert!(parse_correlation("k,m=1.5").is_err());
    }
}
