//! The JSON documents the subcommands print with `--json`: typed structs
//! serialized with serde (the library itself is serde-free). Units are SI;
//! field names carry the unit where it is not the output's own.

use serde::Serialize;
use spintol::Tolerance;
use spintol::{ScalarResidual, ToleranceDistribution};
use std::collections::BTreeMap;

/// A tolerance as used: half-width, σ, distribution and reliability.
#[derive(Serialize)]
pub struct ToleranceJson {
    pub half_width: f64,
    pub sigma: f64,
    pub distribution: &'static str,
    pub reliability: Option<f64>,
}

impl From<&Tolerance> for ToleranceJson {
    fn from(t: &Tolerance) -> Self {
        let (distribution, reliability) = match t.distribution {
            ToleranceDistribution::Normal { reliability } => ("normal", Some(reliability)),
            ToleranceDistribution::Uniform => ("uniform", None),
        };
        ToleranceJson { half_width: t.half_width, sigma: t.sigma(), distribution, reliability }
    }
}

/// A name with a unit.
#[derive(Serialize)]
pub struct Named {
    pub name: String,
    pub unit: &'static str,
}

/// A coordinate of `spintol models`.
#[derive(Serialize)]
pub struct CoordinateJson {
    pub name: &'static str,
    pub unit: &'static str,
    pub initial_guess: f64,
}

/// A parameter of `spintol models`.
#[derive(Serialize)]
pub struct ParameterJson {
    pub name: &'static str,
    pub nominal: f64,
    pub unit: &'static str,
    pub description: &'static str,
    pub default_tolerance: Option<ToleranceJson>,
}

/// Operation count of one generated function.
#[derive(Serialize)]
pub struct OpsJson {
    pub function: &'static str,
    pub total: u32,
    pub add: u32,
    pub mul: u32,
    pub div: u32,
    pub sqrt: u32,
    pub trig: u32,
}

/// One model of `spintol models --json`.
#[derive(Serialize)]
pub struct ModelJson {
    pub name: &'static str,
    pub file: &'static str,
    pub description: &'static str,
    pub coordinates: Vec<CoordinateJson>,
    pub multipliers: Vec<Named>,
    pub parameters: Vec<ParameterJson>,
    /// The model file's outputs (empty if none).
    pub outputs: Vec<ModelOutputJson>,
    pub operation_counts: Vec<OpsJson>,
}

/// An output of a model in `spintol models --json`.
#[derive(Serialize)]
pub struct ModelOutputJson {
    pub name: &'static str,
    pub unit: &'static str,
    pub description: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec_half_width: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec_reliability: Option<f64>,
}

/// `spintol models --json`.
#[derive(Serialize)]
pub struct ModelsJson {
    pub models: Vec<ModelJson>,
}

/// A value with its name and unit.
#[derive(Serialize)]
pub struct ValueJson {
    pub name: String,
    pub value: f64,
    pub unit: &'static str,
}

/// An output's value, or why it has none at this equilibrium.
#[derive(Serialize)]
pub struct OutputJson {
    pub name: &'static str,
    pub value: Option<f64>,
    pub unit: &'static str,
    pub description: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The stability verdict with the constrained Hessian's eigenvalues.
#[derive(Serialize)]
pub struct StabilityJson {
    pub verdict: &'static str,
    pub constrained_hessian_eigenvalues: Vec<f64>,
}

/// `spintol solve --json`.
#[derive(Serialize)]
pub struct SolveJson {
    pub model: &'static str,
    pub omega_rad_s: f64,
    pub parameters: BTreeMap<String, f64>,
    pub coordinates: Vec<ValueJson>,
    pub multipliers: Vec<ValueJson>,
    /// The model's outputs (none for a model without `outputs:`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub outputs: Vec<OutputJson>,
    pub iterations: usize,
    pub scaled_residual: f64,
    pub max_abs_residual: f64,
    pub condition_number: f64,
    pub stability: StabilityJson,
    /// For an unstable state: the stable equilibrium reached by descending
    /// along its unstable modes (coordinates and multipliers), or why there
    /// is none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub settles_at: Option<SettlesJson>,
}

/// Where an unstable equilibrium's mechanism settles.
#[derive(Serialize)]
pub struct SettlesJson {
    pub values: Vec<ValueJson>,
    pub error: Option<String>,
}

/// A toleranced parameter as used.
#[derive(Serialize)]
pub struct ToleranceUsedJson {
    pub parameter: &'static str,
    pub nominal: f64,
    pub tolerance: ToleranceJson,
}

/// A correlation as used.
#[derive(Serialize)]
pub struct CorrelationJson {
    pub a: &'static str,
    pub b: &'static str,
    pub rho: f64,
}

/// One term's share of a first-order variance.
#[derive(Serialize)]
pub struct ContributionJson {
    pub term: String,
    pub share: f64,
}

/// A quantile level and its value (null where the estimator cannot tell).
#[derive(Serialize)]
pub struct QuantileJson {
    pub p: f64,
    pub value: Option<f64>,
}

/// Monte Carlo statistics of one output.
#[derive(Serialize)]
pub struct McOutputJson {
    pub mean: f64,
    pub sigma: f64,
    pub sigma_standard_error: f64,
    pub resolution: f64,
    pub quantile_resolution: f64,
    pub quantiles: Vec<QuantileJson>,
}

/// The statistics of one output of `spintol tolerance`.
#[derive(Serialize)]
pub struct ResponseJson {
    pub name: String,
    pub unit: &'static str,
    pub nominal: f64,
    pub mean_first_order: f64,
    pub mean_second_order: Option<f64>,
    pub sigma_first_order: f64,
    pub sigma_second_order: Option<f64>,
    pub worst_case: f64,
    pub rss: f64,
    pub resolution: f64,
    pub nonlinearity: f64,
    pub contributions: Vec<ContributionJson>,
    pub gradient: BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub monte_carlo: Option<McOutputJson>,
}

/// The Monte Carlo run of `spintol tolerance`.
#[derive(Serialize)]
pub struct McRunJson {
    pub sampler: &'static str,
    pub samples: usize,
    pub seed: u64,
    pub valid: usize,
    pub failed: usize,
    pub branch_jumps: usize,
    pub newton_fallbacks: usize,
    pub failure_messages: Vec<String>,
    pub seconds: f64,
}

/// `spintol tolerance --json`.
#[derive(Serialize)]
pub struct ToleranceReportJson {
    pub model: &'static str,
    pub omega_rad_s: f64,
    pub tolerances: Vec<ToleranceUsedJson>,
    pub correlations: Vec<CorrelationJson>,
    pub responses: Vec<ResponseJson>,
    pub analytic_seconds: f64,
    pub monte_carlo: Option<McRunJson>,
    /// The model's output specs, with the predicted and sampled fraction
    /// outside (empty if no output has a spec).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub specs: Vec<SpecJson>,
    pub warnings: Vec<String>,
}

/// An output spec in `spintol tolerance`: ±T at a reliability, the fraction
/// of parts outside predicted to first and second order (normal Y) and
/// sampled by the Monte Carlo.
#[derive(Serialize)]
pub struct SpecJson {
    pub output: String,
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// ±T about nominal, for a spec given so (the model file's).
    pub half_width: Option<f64>,
    /// The model file's reliability of the spec, if it is the model's.
    pub reliability: Option<f64>,
    pub outside_first_order: f64,
    pub outside_second_order: Option<f64>,
    pub yield_first_order: f64,
    pub yield_second_order: Option<f64>,
    pub ppm_first_order: f64,
    pub ppm_second_order: Option<f64>,
    pub cp_first_order: Option<f64>,
    pub cpk_first_order: f64,
    pub cpk_second_order: Option<f64>,
    pub outside_monte_carlo: Option<f64>,
    pub outside_monte_carlo_standard_error: Option<f64>,
    /// The Wilson score interval of the sampled fraction, 95 %.
    pub outside_monte_carlo_interval_95: Option<[f64; 2]>,
    /// FORM, SORM and importance sampling where the predicted rate is
    /// below 10/N (N the Monte Carlo's samples, or 30 000 without one).
    pub rare_form: Option<f64>,
    pub rare_sorm: Option<f64>,
    pub rare_importance_sampling: Option<f64>,
    pub rare_importance_sampling_standard_error: Option<f64>,
    /// Whether the predicted fraction outside (second order where computed)
    /// is at most 1 − reliability (model-file specs only).
    pub met: Option<bool>,
}

/// A grid point of `spintol sweep`.
#[derive(Serialize)]
pub struct SweepPointJson {
    pub omega_rad_s: f64,
    pub values: BTreeMap<String, f64>,
    pub stability: &'static str,
    pub sigma_first_order: Option<BTreeMap<String, f64>>,
    pub sigma_monte_carlo: Option<BTreeMap<String, f64>>,
    /// The model's outputs (null where not finite).
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub outputs: BTreeMap<String, Option<f64>>,
    /// Their first-order σ (null where an output has no derivative).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_outputs: Option<BTreeMap<String, Option<f64>>>,
}

/// A critical point passed by a sweep.
#[derive(Serialize)]
pub struct EventJson {
    pub omega_rad_s: f64,
    pub omega_error_rad_s: f64,
    pub kind: &'static str,
    pub values: BTreeMap<String, f64>,
}

/// A grid value a sweep could not solve.
#[derive(Serialize)]
pub struct SkippedJson {
    pub omega_rad_s: f64,
    pub reason: String,
}

/// `spintol sweep --json`.
#[derive(Serialize)]
pub struct SweepJson {
    pub model: &'static str,
    pub points: Vec<SweepPointJson>,
    pub bifurcations: Vec<EventJson>,
    pub stop: String,
    pub warnings: Vec<String>,
    pub switched_at_rad_s: Option<f64>,
    pub skipped_grid_points: Vec<SkippedJson>,
    /// With --spec: where the output stays within it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spec: Option<SpecWindowsJson>,
}

/// `spintol sweep --spec`: the speed windows of one output.
#[derive(Serialize)]
pub struct SpecWindowsJson {
    pub output: String,
    pub half_width: f64,
    pub reliability: f64,
    pub sigma_allowed: f64,
    pub windows_rad_s: Vec<[f64; 2]>,
    pub crossings_rad_s: Vec<f64>,
    pub unresolved_rad_s: Vec<[f64; 2]>,
    pub least_sigma_omega_rad_s: Option<f64>,
    pub least_sigma: Option<f64>,
    pub least_sigma_note: Option<String>,
}

/// A zero-sensitivity speed.
#[derive(Serialize)]
pub struct ZeroSpeedJson {
    pub omega_rad_s: f64,
    pub value: f64,
    pub d2_output_dparam_domega: f64,
    pub newton_iterations: usize,
}

/// `spintol zero --json`.
#[derive(Serialize)]
pub struct ZeroJson {
    pub model: &'static str,
    pub output: String,
    pub parameter: &'static str,
    pub omega_range_rad_s: [f64; 2],
    pub speeds: Vec<ZeroSpeedJson>,
    pub identically_zero: bool,
    pub trace_stop: String,
    pub whole_range_searched: bool,
    pub sign_changes_without_zero: Vec<[f64; 2]>,
    /// With --tol: each zero speed's gradient, σ and Monte Carlo.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scatter: Option<Vec<crate::cli::commands::scatter::SpeedScatterJson>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerances: Option<Vec<ToleranceUsedJson>>,
}

/// A critical point on the traced branch.
#[derive(Serialize)]
pub struct CriticalPointJson {
    pub omega_rad_s: f64,
    pub omega_error_rad_s: f64,
    pub kind: &'static str,
    pub fold_indicator: f64,
}

/// A speed only one method found.
#[derive(Serialize)]
pub struct DisagreementJson {
    pub omega_rad_s: f64,
    pub found_only_by: &'static str,
}

/// `spintol critical --json`.
#[derive(Serialize)]
pub struct CriticalJson {
    pub model: &'static str,
    pub omega_range_rad_s: [f64; 2],
    pub from_linearized_problem: Option<Vec<f64>>,
    pub on_traced_branch: Vec<CriticalPointJson>,
    pub branch_start: &'static str,
    pub trace_stop: String,
    pub disagreements: Vec<DisagreementJson>,
    /// With --tol: each critical speed's gradient, σ and Monte Carlo.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scatter: Option<Vec<crate::cli::commands::scatter::SpeedScatterJson>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tolerances: Option<Vec<ToleranceUsedJson>>,
}

/// `spintol least-sigma --json`.
#[derive(Serialize)]
pub struct LeastSigmaJson {
    pub model: &'static str,
    pub output: String,
    pub omega_range_rad_s: [f64; 2],
    pub tolerances: Vec<ToleranceUsedJson>,
    pub omega_rad_s: f64,
    pub sigma_first_order: f64,
    pub unit: &'static str,
    pub trace_stop: String,
    pub whole_range_searched: bool,
    pub identically_zero: bool,
    pub warnings: Vec<String>,
}

/// One function's verdict in `spintol verify --json`.
#[derive(Serialize)]
pub struct FunctionCheckJson {
    pub function: &'static str,
    pub worst_error: f64,
    pub tolerance: f64,
    pub comparisons: usize,
    pub passed: bool,
    pub at: Option<String>,
    pub non_finite: Vec<String>,
}

/// One model's report in `spintol verify --json`.
#[derive(Serialize)]
pub struct VerifyJson {
    pub model: &'static str,
    pub passed: bool,
    pub points: usize,
    pub functions: Vec<FunctionCheckJson>,
    pub notes: Vec<String>,
    pub golden: Option<GoldenJson>,
}

/// The golden-value part of `spintol verify --golden FILE --json`.
#[derive(Serialize)]
pub struct GoldenJson {
    pub file: String,
    pub outcome: &'static str,
    pub values: usize,
    pub mismatches: Vec<String>,
}

/// The toleranced parameters of a study as used.
pub fn tolerances_used<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    t: &spintol::Tolerances<NP>,
    params: &[f64; NP],
) -> Vec<ToleranceUsedJson> {
    t.active()
        .iter()
        .filter_map(|&k| {
            t.get(k).as_ref().map(|e| ToleranceUsedJson {
                parameter: M::PARAMETERS[k].name,
                nominal: params[k],
                tolerance: e.into(),
            })
        })
        .collect()
}

/// `names[i] → values[i]`.
pub fn by_name(names: &[String], values: &[f64]) -> BTreeMap<String, f64> {
    names.iter().cloned().zip(values.iter().copied()).collect()
}

/// `spintol defects --json`: one spec limit.
#[derive(Serialize)]
pub struct DefectSideJson {
    pub limit: f64,
    /// `above` or `below`: which side is a defect.
    pub side: &'static str,
    pub nominal: f64,
    pub beta: f64,
    pub first_order_normal: f64,
    pub form: f64,
    pub sorm_breitung: Option<f64>,
    pub sorm_hohenbichler_rackwitz: Option<f64>,
    pub curvatures: Vec<f64>,
    pub importance_sampling: Option<f64>,
    pub importance_sampling_standard_error: Option<f64>,
    pub importance_samples: usize,
    pub importance_failed_solves: usize,
    /// The parameters at the most probable defect.
    pub design_point: BTreeMap<String, f64>,
    /// The same in standard-normal coordinates.
    pub design_point_u: BTreeMap<String, f64>,
    pub solves: usize,
}

/// `spintol defects --json`: one spec (one or two limits).
#[derive(Serialize)]
pub struct SpecDefectsJson {
    pub response: String,
    pub unit: &'static str,
    pub sides: Vec<DefectSideJson>,
    pub outside_first_order_normal: f64,
    pub outside_form: f64,
    pub outside_sorm: Option<f64>,
    pub outside_importance_sampling: Option<f64>,
    pub outside_importance_sampling_standard_error: Option<f64>,
    /// (limit, rate 0 or 1) of the limits farther than 37.5 σ.
    pub beyond_reach: Vec<(f64, f64)>,
}

/// `spintol defects --json`.
#[derive(Serialize)]
pub struct DefectsJson {
    pub model: &'static str,
    pub omega_rad_s: f64,
    pub tolerances: Vec<ToleranceUsedJson>,
    pub importance_samples: usize,
    pub seed: u64,
    pub specs: Vec<SpecDefectsJson>,
    pub warnings: Vec<String>,
}

/// `spintol sobol --json`: one parameter of one response.
#[derive(Serialize)]
pub struct SobolIndexJson {
    pub parameter: &'static str,
    pub first_order_share: f64,
    pub first_quadratic: f64,
    pub total_quadratic: f64,
    pub first: f64,
    pub first_interval_95: Option<[f64; 2]>,
    pub total: f64,
    pub total_interval_95: Option<[f64; 2]>,
}

/// `spintol sobol --json`: one response.
#[derive(Serialize)]
pub struct SobolResponseJson {
    pub response: String,
    pub variance_sampled: f64,
    pub variance_quadratic: f64,
    pub failed_rows: usize,
    pub indices: Vec<SobolIndexJson>,
    /// Parameters whose first-order share misleads (differs from a sampled index by > 0.05, outside its interval).
    pub disagreements: Vec<&'static str>,
}

/// `spintol sobol --json`.
#[derive(Serialize)]
pub struct SobolJson {
    pub model: &'static str,
    pub omega_rad_s: f64,
    pub tolerances: Vec<ToleranceUsedJson>,
    pub samples: usize,
    pub seed: u64,
    pub responses: Vec<SobolResponseJson>,
    pub warnings: Vec<String>,
}
