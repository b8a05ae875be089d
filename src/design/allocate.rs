//! Allocating tolerances: the loosest that keep an output within its spec
//! at a reliability, minimising a cost model (closed-form Lagrange
//! allocation for given multiplier, statistical or worst case, bounds per
//! parameter, rescaled on the second-order σ when the first order misses).

use crate::error::{Error, Infeasibility, NonFiniteAt, Result, SpreadMeasure};
use crate::model::{Response, ScalarResidual};
use crate::sensitivity::sensitivities;
use crate::solve::Equilibrium;
use crate::stats::propagate::propagate;
use crate::stats::{sigmas_for, Tolerance, Tolerances};

/// Cost of one tolerance: A + B / T^k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cost {
    /// Fixed cost A.
    pub a: f64,
    /// Coefficient B of the reciprocal term (> 0).
    pub b: f64,
    /// Exponent k (> 0).
    pub k: f64,
}

impl Default for Cost {
    /// A = 0, B = 1, k = 1.
    fn default() -> Self {
        Cost { a: 0.0, b: 1.0, k: 1.0 }
    }
}

impl Cost {
    /// A + B / T^k.
    pub fn of(&self, t: f64) -> f64 {
        self.a + self.b / t.powf(self.k)
    }
}

/// What [`allocate`] allocates, and to what, by parameter index (what
/// [`crate::Study::allocate`] resolves an [`AllocateOptions`] to).
#[derive(Debug, Clone, PartialEq)]
pub struct AllocateSettings<const NP: usize> {
    /// The parameters whose tolerances are allocated.
    pub params: Vec<usize>,
    /// Cost model per parameter.
    pub costs: [Cost; NP],
    /// Lower bound on each half-width (None: no bound).
    pub min: [Option<f64>; NP],
    /// Upper bound on each half-width (None: no bound).
    pub max: [Option<f64>; NP],
    /// Distribution of each allocated tolerance (normal at 99.73 % unless
    /// set; a parameter's current tolerance's distribution is kept by
    /// [`crate::Study::allocate`]).
    pub distributions: [crate::model::ToleranceDistribution; NP],
    /// Worst case (Σ |∂Y/∂b_i| T_i ≤ T_Y) instead of statistical (RSS).
    pub worst_case: bool,
    /// Iterate on the second-order σ when the first-order allocation misses
    /// the spec (statistical only; default true).
    pub second_order: bool,
    /// Tolerances of parameters that are not allocated but vary: they keep
    /// their share of the spec (`Study::allocate` holds the study's other
    /// tolerances). Entries of allocated parameters are ignored.
    pub held: Tolerances<NP>,
}

impl<const NP: usize> AllocateSettings<NP> {
    /// Statistical allocation of `params` with the default costs, no bounds,
    /// normal tolerances at 99.73 %.
    pub fn new(params: Vec<usize>) -> Self {
        AllocateSettings {
            params,
            costs: [Cost::default(); NP],
            min: [None; NP],
            max: [None; NP],
            distributions: [crate::model::ToleranceDistribution::default(); NP],
            worst_case: false,
            second_order: true,
            held: Tolerances::none(),
        }
    }
}

/// How [`crate::Study::allocate`] allocates, by parameter name: cost
/// models, bounds, statistical or worst case. The names are resolved, and
/// each must name an allocated parameter once, when the study allocates.
///
/// ```
/// use spintol::{models::governor::Governor, AllocateOptions};
/// let options = AllocateOptions::new().cost("k", 0.0, 2.0, 1.0).max("a", 8e-4);
/// let al = Governor::study(4.0).allocate("d", 1e-3, 0.9973, &["a", "k"], &options)?;
/// assert_eq!(al.allocated[0].name(), "a");
/// assert!(al.allocated[0].half_width <= 8e-4);
/// # Ok::<(), spintol::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct AllocateOptions {
    costs: Vec<(String, Cost)>,
    min: Vec<(String, f64)>,
    max: Vec<(String, f64)>,
    worst_case: bool,
    second_order: bool,
}

impl Default for AllocateOptions {
    /// Statistical, the default cost 0 + 1/T for every parameter, no
    /// bounds, rescaled on the second-order σ when the first order misses.
    fn default() -> Self {
        AllocateOptions { costs: Vec::new(), min: Vec::new(), max: Vec::new(), worst_case: false, second_order: true }
    }
}

impl AllocateOptions {
    /// The defaults ([`AllocateOptions::default`]).
    pub fn new() -> Self {
        AllocateOptions::default()
    }

    /// The cost A + B/T^k of parameter `name`'s tolerance (A finite, B > 0,
    /// 0 < k ≤ 100; checked when the study allocates).
    pub fn cost(mut self, name: &str, a: f64, b: f64, k: f64) -> Self {
        self.costs.push((name.to_string(), Cost { a, b, k }));
        self
    }

    /// A lower bound on parameter `name`'s half-width, in its unit.
    pub fn min(mut self, name: &str, half_width: f64) -> Self {
        self.min.push((name.to_string(), half_width));
        self
    }

    /// An upper bound on parameter `name`'s half-width, in its unit.
    pub fn max(mut self, name: &str, half_width: f64) -> Self {
        self.max.push((name.to_string(), half_width));
        self
    }

    /// Worst case (Σ |∂Y/∂b_i| T_i ≤ T_Y) instead of statistical (RSS).
    pub fn worst_case(mut self, on: bool) -> Self {
        self.worst_case = on;
        self
    }

    /// Rescale on the second-order σ when the first-order allocation misses
    /// the spec (statistical only; default true).
    pub fn second_order(mut self, on: bool) -> Self {
        self.second_order = on;
        self
    }

    /// The settings by index for allocating `params` of the model `info`:
    /// an error for a name that is not a parameter, not allocated, or given
    /// twice for the same option.
    pub(crate) fn resolve<const NP: usize>(
        &self,
        info: &crate::model::ModelInfo,
        params: &[usize],
    ) -> Result<AllocateSettings<NP>> {
        let mut s = AllocateSettings::new(params.to_vec());
        s.worst_case = self.worst_case;
        s.second_order = self.second_order;
        let names = info.param_names();
        let index = |what: &str, name: &str, seen: &mut Vec<usize>| -> Result<usize> {
            let k = info.param_index(name)?;
            if !params.contains(&k) {
                return Err(Error::InvalidInput(format!(
                    "the {what} of `{name}`: it is not allocated, expected one of {}",
                    params.iter().map(|&j| names[j]).collect::<Vec<_>>().join(", ")
                )));
            }
            if seen.contains(&k) {
                return Err(Error::InvalidInput(format!("the {what} of `{name}` twice, expected each once")));
            }
            seen.push(k);
            Ok(k)
        };
        let mut seen = Vec::new();
        for (name, c) in &self.costs {
            s.costs[index("cost", name, &mut seen)?] = *c;
        }
        let mut seen = Vec::new();
        for (name, t) in &self.min {
            s.min[index("lower bound", name, &mut seen)?] = Some(*t);
        }
        let mut seen = Vec::new();
        for (name, t) in &self.max {
            s.max[index("upper bound", name, &mut seen)?] = Some(*t);
        }
        Ok(s)
    }
}

/// One allocated tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated {
    /// Parameter index.
    pub index: usize,
    /// Parameter name.
    name: &'static str,
    /// ∂Y/∂b_i at the operating point.
    pub gradient: f64,
    /// Allocated half-width T_i.
    pub half_width: f64,
    /// Share of σ_Y² (statistical: g_i² σ_i² / σ_Y², first order) or of T_Y
    /// (worst case: |g_i| T_i / Σ).
    pub share: f64,
    /// At a bound (`Some(true)` lower, `Some(false)` upper).
    pub at_bound: Option<bool>,
    /// The upper bound it sits at is the model's parameter domain (b ± T
    /// would leave it), not one given.
    pub bound_from_domain: bool,
    /// Y does not depend on it to first order (its tolerance is then only
    /// limited by its bounds; without an upper bound it is left at
    /// `f64::INFINITY`).
    pub free: bool,
}

/// The result of [`allocate`].
#[derive(Debug, Clone, PartialEq)]
pub struct Allocation<const NP: usize> {
    /// Allocated tolerances, in `AllocateOptions::params` order.
    pub allocated: Vec<Allocated>,
    /// The allocated tolerances with the held ones: the set whose σ meets
    /// the spec.
    pub tolerances: Tolerances<NP>,
    /// The held (toleranced, not allocated) parameters, by name.
    pub held: Vec<&'static str>,
    /// Σ (A_i + B_i / T_i^k_i) over the allocated parameters (free ones
    /// without bound excluded).
    pub cost: f64,
    /// First-order σ_Y at the allocated and held tolerances (statistical),
    /// or the worst-case Σ |g_i| T_i over both.
    pub sigma_first_order: f64,
    /// Second-order σ_Y at the allocated tolerances (statistical only).
    pub sigma_second_order: Option<f64>,
    /// The σ_Y the spec allows: T_Y / k_Y with k_Y = Φ⁻¹((1 + r)/2).
    pub sigma_allowed: f64,
    /// The allocation was rescaled on the second-order σ because the first
    /// order missed the spec (with the number of rescalings).
    pub second_order_iterations: usize,
    /// The spec is not binding: every parameter at its upper bound meets it.
    pub slack: bool,
    /// The same measures at the current tolerances (`options.held`, the
    /// allocated parameters' included), for comparison.
    pub current: CurrentTolerances,
}

impl Allocated {
    /// The parameter's name.
    pub fn name(&self) -> &'static str {
        self.name
    }
}

/// What the tolerances before the allocation give.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentTolerances {
    /// First-order σ_Y, √Σ (g_k σ_k)² over the toleranced parameters.
    pub sigma_first_order: f64,
    /// Worst case Σ |g_k| T_k.
    pub worst_case: f64,
    /// Each allocated parameter's share in the allocation's measure (of
    /// σ_Y², or of the worst case), None where it had no tolerance.
    pub shares: Vec<Option<f64>>,
    /// Σ (A_i + B_i / T_i^k_i) over the allocated parameters at their
    /// current tolerances (None if one has none, or it is not finite).
    pub cost: Option<f64>,
}

/// The loosest tolerances on `options.params` that keep the response
/// `output` (an entry of z or an output of the model) within
/// ±`spec` at `reliability` (statistical) or always (worst case) at the
/// equilibrium `eq`, minimising Σ (A_i + B_i / T_i^k_i).
///
/// Statistical, first order: σ_Y² = Σ g_i² T_i² / c_i² ≤ (T_Y / k_Y)² with
/// c_i = T_i/σ_i of each parameter's distribution; the Lagrange conditions
/// give T_i = (k_i B_i c_i² / (2 μ g_i²))^(1/(k_i+2)) for the multiplier μ,
/// found by bisection so that the constraint holds (with bounds, each T_i
/// clamped). Worst case: Σ |g_i| T_i ≤ T_Y, T_i = (k_i B_i/(μ |g_i|))^(1/(k_i+1)).
/// When the second-order σ at the result exceeds the allowed σ by more than
/// 0.1 %, the first-order target is lowered by their ratio and the
/// allocation repeated (at most 30 times), reported in
/// `second_order_iterations`. Errors: a spec that cannot be met even at
/// every lower bound ([`Error::InfeasibleAllocation`]).
///
/// ```
/// use spintol::design::{allocate, AllocateSettings};
/// use spintol::models::governor::Governor;
/// use spintol::Response;
/// let eq = Governor::study(4.0).equilibrium()?;
/// // d within ±50 µm at 99.73 % by the tolerances of a and k.
/// let a = allocate(&Governor, &eq, Response::Z(0), 50e-6, 0.9973, &AllocateSettings::new(vec![1, 3]))?;
/// // Small tolerances: the first order meets the spec exactly, and the second
/// // order confirms it without rescaling.
/// assert_eq!(a.second_order_iterations, 0);
/// assert!((a.sigma_first_order - 50e-6 / 3.0).abs() < 1e-15);
/// assert!(a.sigma_second_order.unwrap() <= 1.001 * 50e-6 / 3.0);
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn allocate<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    eq: &Equilibrium<NZ, NP>,
    output: Response,
    spec: f64,
    reliability: f64,
    options: &AllocateSettings<NP>,
) -> Result<Allocation<NP>> {
    let names = M::INFO.param_names();
    let value = check_request(&names, eq, output, spec, reliability, options)?;
    let s = sensitivities(m, eq);
    let gradient = *s.gradient(output);
    let sigma_allowed = spec / sigmas_for(reliability);
    let p = &options.params;
    let held = held_tolerances(&names, options)?;
    let g: Vec<f64> = p.iter().map(|&k| gradient[k]).collect();
    if let Some(i) = g.iter().position(|x| !x.is_finite()) {
        return Err(Error::NonFinite { what: "sensitivity ∂Y/∂b", at: NonFiniteAt::Entry(p[i]), omega: eq.omega });
    }
    // Y's natural size over each parameter's: a sensitivity below 1e-12 of
    // it is no first-order effect.
    let unit_y = match output {
        Response::Z(i) => M::INFO.natural_size(i, value),
        Response::Output(k) => {
            let mut size = vec![0.0; M::OUTPUTS.len()];
            m.output_magnitudes(&eq.z, &eq.b, eq.omega, &mut size);
            if size[k].is_finite() && size[k] > 0.0 {
                size[k]
            } else {
                value.abs()
            }
        }
    };
    let free: Vec<bool> = (0..p.len())
        .map(|i| {
            let bk = if eq.b[p[i]] != 0.0 { eq.b[p[i]].abs() } else { 1.0 };
            g[i] == 0.0 || g[i].abs() <= 1e-12 * unit_y / bk
        })
        .collect();
    // Upper bounds: the user's, and the largest half-width that keeps
    // b ± T inside the model's parameter conditions.
    let domain_max: Vec<Option<f64>> = p.iter().map(|&k| domain_half_width(m, &eq.b, k)).collect();
    for (i, &k) in p.iter().enumerate() {
        if let (Some(lo), Some(d)) = (options.min[k], domain_max[i]) {
            if lo > d {
                return Err(Error::InfeasibleAllocation {
                    reason: Infeasibility::LowerBoundOutsideDomain { parameter: names[k], lower: lo, largest: d },
                });
            }
        }
    }
    let problem = Lagrange {
        names: &names,
        options,
        // c_i = T_i / σ_i.
        c: p.iter()
            .map(|&k| 1.0 / Tolerance { half_width: 1.0, distribution: options.distributions[k] }.sigma())
            .collect(),
        held_measure: held_measure(&held, &gradient, options.worst_case),
        held,
        g,
        free,
        domain_max,
    };
    let allowed = if options.worst_case { spec } else { sigma_allowed };
    let (t, slack) = problem.solve_for(allowed)?;
    let (t, slack, sigma2, iterations) = if options.worst_case {
        (t, slack, None, 0)
    } else {
        problem.on_second_order(m, eq, output, allowed, t, slack)?
    };
    // Tolerances so wide that the expansion no longer describes the output
    // (a spec of kilometres on a 0.1 m part) are no allocation: the linear
    // model that sized them does not hold there.
    let final_tol = problem.tolerances_of(&t);
    if !final_tol.active().is_empty() {
        let pr = propagate(m, eq, &final_tol)?;
        let r = pr.stats(output)?;
        if r.nonlinearity > 0.5 {
            return Err(Error::InfeasibleAllocation {
                reason: Infeasibility::BeyondExpansion { spec, nonlinearity: r.nonlinearity },
            });
        }
    }
    let m1 = problem.measure(&t);
    let total1 = if options.worst_case { m1 + problem.held_measure } else { m1.hypot(problem.held_measure) };
    let allocated = problem.allocated(&t, total1);
    let cost: f64 =
        allocated.iter().filter(|a| a.half_width.is_finite()).map(|a| options.costs[a.index].of(a.half_width)).sum();
    if !cost.is_finite() {
        return Err(Error::Overflow {
            quantity: "the cost model Σ (A + B/T^k) at the allocated tolerances",
            parameter: None,
        });
    }
    let current = current_tolerances(&options.held, &gradient, p, options);
    Ok(Allocation {
        current,
        tolerances: final_tol,
        allocated,
        cost,
        sigma_first_order: total1,
        sigma_second_order: sigma2,
        sigma_allowed,
        second_order_iterations: iterations,
        slack,
        held: problem.held.active().iter().map(|&k| names[k]).collect(),
    })
}

/// The checks of an allocation request: output, spec, reliability, the
/// parameters (distinct), their costs, bounds and distributions; the
/// output's value.
fn check_request<const NZ: usize, const NP: usize>(
    names: &[&'static str],
    eq: &Equilibrium<NZ, NP>,
    output: Response,
    spec: f64,
    reliability: f64,
    options: &AllocateSettings<NP>,
) -> Result<f64> {
    let in_range = match output {
        Response::Z(i) => i < NZ,
        Response::Output(k) => k < eq.outputs.len(),
    };
    if !in_range {
        return Err(Error::InvalidInput(format!("response {output:?} out of range")));
    }
    let value = eq.response_value(output)?;
    if !(spec > 0.0 && spec.is_finite()) {
        return Err(Error::InvalidInput(format!("the spec half-width must be positive and finite, got {spec}")));
    }
    if !(0.01..1.0).contains(&reliability) {
        return Err(Error::InvalidInput(format!("the spec reliability must be in [0.01, 1), got {reliability}")));
    }
    // A spread below what f64 resolves at the output's value is round-off.
    let resolution = 64.0 * f64::EPSILON * value.abs();
    if spec <= resolution {
        return Err(Error::InfeasibleAllocation { reason: Infeasibility::BelowResolution { spec, resolution } });
    }
    if options.params.is_empty() || options.params.iter().any(|&k| k >= NP) {
        return Err(Error::InvalidInput("allocation needs at least one parameter, expected parameter names".into()));
    }
    if (1..options.params.len()).any(|i| options.params[..i].contains(&options.params[i])) {
        return Err(Error::InvalidInput("each allocated parameter once, expected distinct names".into()));
    }
    for &k in &options.params {
        let c = options.costs[k];
        if !(c.b > 0.0 && c.b.is_finite() && c.k > 0.0 && c.k <= 100.0 && c.a.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "the cost of `{}` needs finite A, B > 0 and 0 < k ≤ 100, got A = {:?}, B = {:?}, k = {:?}",
                names[k], c.a, c.b, c.k
            )));
        }
        let (lo, hi) = (options.min[k], options.max[k]);
        if lo.is_some_and(|v| !(v > 0.0 && v.is_finite())) || hi.is_some_and(|v| !(v > 0.0 && v.is_finite())) {
            return Err(Error::InvalidInput(format!("the bounds of `{}` must be positive and finite", names[k])));
        }
        if let (Some(lo), Some(hi)) = (lo, hi) {
            if lo > hi {
                return Err(Error::InvalidInput(format!(
                    "the bounds of `{}` are crossed: min {lo:?} > max {hi:?}",
                    names[k]
                )));
            }
        }
        if let crate::model::ToleranceDistribution::Normal { reliability } = options.distributions[k] {
            if !(0.01..1.0).contains(&reliability) {
                return Err(Error::InvalidInput(format!(
                    "the reliability of `{}` must be in [0.01, 1), got {reliability}",
                    names[k]
                )));
            }
        }
    }
    Ok(value)
}

/// The held tolerances: every toleranced parameter not allocated keeps its
/// tolerance and its share of the spec. An error for correlations that
/// involve an allocated parameter (the closed form assumes independence).
fn held_tolerances<const NP: usize>(names: &[&'static str], options: &AllocateSettings<NP>) -> Result<Tolerances<NP>> {
    let p = &options.params;
    let mut held = options.held.clone();
    for &k in p {
        held.set(k, None);
    }
    held.validate(names)?;
    for &k in p {
        for j in held.active() {
            if options.held.correlation(k, j) != 0.0 {
                return Err(Error::InvalidInput(format!(
                    "`{}` is allocated but correlated with the held `{}`, expected correlations only among held parameters",
                    names[k], names[j]
                )));
            }
        }
    }
    for (a, &k) in p.iter().enumerate() {
        for &j in &p[a + 1..] {
            if options.held.correlation(k, j) != 0.0 {
                return Err(Error::InvalidInput(format!(
                    "`{}` and `{}` are both allocated and correlated: the closed-form allocation assumes independent tolerances, expected to allocate one of them or drop the correlation",
                    names[k], names[j]
                )));
            }
        }
    }
    Ok(held)
}

/// What the held tolerances give of the output's spread: Σ |g_j| T_j
/// (worst case) or √(gᵀ C g).
fn held_measure<const NP: usize>(held: &Tolerances<NP>, g: &[f64; NP], worst_case: bool) -> f64 {
    let active = held.active();
    if worst_case {
        return active.iter().map(|&j| (g[j] * held.get(j).map_or(0.0, |t| t.half_width)).abs()).sum();
    }
    let cov = held.covariance();
    let mut v = 0.0;
    for &i in &active {
        for &j in &active {
            v += g[i] * cov[i][j] * g[j];
        }
    }
    v.max(0.0).sqrt()
}

/// The Lagrange problem of an allocation: the allocated parameters'
/// gradients g_i, ratios c_i = T_i/σ_i, costs and bounds, and the held
/// tolerances' share of the spread.
struct Lagrange<'a, const NP: usize> {
    names: &'a [&'static str],
    options: &'a AllocateSettings<NP>,
    g: Vec<f64>,
    c: Vec<f64>,
    /// Y does not depend on the parameter to first order.
    free: Vec<bool>,
    /// The largest half-width inside the model's parameter domain.
    domain_max: Vec<Option<f64>>,
    held: Tolerances<NP>,
    held_measure: f64,
}

impl<const NP: usize> Lagrange<'_, NP> {
    /// The upper bound of allocated parameter `i`, and whether it is the
    /// model's domain (rather than a bound given).
    fn upper_of(&self, i: usize) -> (f64, bool) {
        let user = self.options.max[self.options.params[i]].unwrap_or(f64::INFINITY);
        match self.domain_max[i] {
            Some(d) if d < user => (d, true),
            _ => (user, false),
        }
    }

    /// T_i as a function of the log multiplier λ = ln μ, in logarithms so
    /// that no exponent overflows whatever the cost exponents, clamped to
    /// the bounds: T_i = exp((ln K_i − λ)/(k_i + 2)) (RSS) or
    /// exp((ln K_i − λ)/(k_i + 1)) (worst case).
    fn t_of(&self, lambda: f64) -> Vec<f64> {
        let (o, g, c) = (self.options, &self.g, &self.c);
        (0..o.params.len())
            .map(|i| {
                let k = o.params[i];
                let cost = o.costs[k];
                let raw = if self.free[i] {
                    f64::INFINITY
                } else if o.worst_case {
                    (((cost.k * cost.b / g[i].abs()).ln() - lambda) / (cost.k + 1.0)).exp()
                } else {
                    (((cost.k * cost.b * c[i] * c[i] / (2.0 * g[i] * g[i])).ln() - lambda) / (cost.k + 2.0)).exp()
                };
                let lo = o.min[k].unwrap_or(0.0);
                raw.clamp(lo, self.upper_of(i).0.max(lo))
            })
            .collect()
    }

    /// The allocated parameters' spread at half-widths `t`: Σ |g_i| T_i
    /// (worst case) or √Σ (g_i T_i / c_i)².
    fn measure(&self, t: &[f64]) -> f64 {
        let (g, c) = (&self.g, &self.c);
        let terms = (0..t.len()).filter(|&i| !self.free[i]);
        if self.options.worst_case {
            terms.map(|i| g[i].abs() * t[i]).sum()
        } else {
            terms.map(|i| (g[i] * t[i] / c[i]).powi(2)).sum::<f64>().sqrt()
        }
    }

    /// The half-widths whose spread, with the held ones', meets `target`
    /// (by bisection on λ), and whether the spec is not binding (every
    /// parameter at its upper bound meets it).
    fn solve_for(&self, target: f64) -> Result<(Vec<f64>, bool)> {
        let spread = if self.options.worst_case { SpreadMeasure::WorstCase } else { SpreadMeasure::Sigma };
        let held = self.held_measure;
        if held >= target {
            return Err(Error::InfeasibleAllocation {
                reason: Infeasibility::HeldExceed {
                    held: self.held.active().iter().map(|&j| self.names[j]).collect(),
                    measure: spread,
                    value: held,
                    allowed: target,
                },
            });
        }
        // What the allocated parameters may use once the held ones have
        // taken theirs.
        let target =
            if self.options.worst_case { target - held } else { (target * target - held * held).max(0.0).sqrt() };
        let upper: Vec<f64> = self.t_of(f64::NEG_INFINITY);
        if upper.iter().zip(&self.free).all(|(t, f)| t.is_finite() || *f) && self.measure(&upper) <= target {
            return Ok((upper, true));
        }
        let lower: Vec<f64> = self.t_of(f64::INFINITY);
        if self.measure(&lower) > target * (1.0 + 1e-12) {
            return Err(Error::InfeasibleAllocation {
                reason: Infeasibility::LowerBoundsExceed {
                    measure: spread,
                    value: self.measure(&lower),
                    allowed: target,
                },
            });
        }
        // Bisection on λ = ln μ (the measure decreases with λ), from a
        // bracket widened until it holds.
        let (mut lo, mut hi) = (-50.0_f64, 50.0_f64);
        for _ in 0..60 {
            if self.measure(&self.t_of(lo)) > target {
                break;
            }
            lo *= 2.0;
        }
        for _ in 0..60 {
            if self.measure(&self.t_of(hi)) <= target {
                break;
            }
            hi *= 2.0;
        }
        for _ in 0..400 {
            let mid = 0.5 * (lo + hi);
            if self.measure(&self.t_of(mid)) > target {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-13 * hi.abs().max(1.0) {
                break;
            }
        }
        let t = self.t_of(hi);
        if let Some(i) = (0..t.len()).find(|&i| !self.free[i] && !t[i].is_finite()) {
            return Err(Error::Overflow {
                quantity: "the tolerance",
                parameter: Some(self.names[self.options.params[i]]),
            });
        }
        if !(self.measure(&t) <= target * (1.0 + 1e-9)) {
            return Err(Error::InfeasibleAllocation {
                reason: Infeasibility::MultiplierSearchFailed { reached: self.measure(&t), target },
            });
        }
        Ok((t, false))
    }

    /// The held tolerances with the allocated half-widths `t`.
    fn tolerances_of(&self, t: &[f64]) -> Tolerances<NP> {
        let mut tol = self.held.clone();
        for (i, &k) in self.options.params.iter().enumerate() {
            if t[i].is_finite() {
                tol.set(k, Some(Tolerance { half_width: t[i], distribution: self.options.distributions[k] }));
            }
        }
        tol
    }

    /// The second-order σ of the output at half-widths `t` (None without
    /// tolerances).
    fn second_order_sigma<M: ScalarResidual<NZ, NP>, const NZ: usize>(
        &self,
        m: &M,
        eq: &Equilibrium<NZ, NP>,
        output: Response,
        t: &[f64],
    ) -> Result<Option<f64>> {
        let tol = self.tolerances_of(t);
        if tol.active().is_empty() {
            return Ok(None);
        }
        let pr = propagate(m, eq, &tol)?;
        let r = pr.stats(output)?;
        Ok(Some(r.sigma_second_order.unwrap_or(r.sigma_first_order)))
    }

    /// The statistical allocation `t` checked on the second-order σ and,
    /// when it misses the spec by more than 0.1 %, rescaled: the first-order
    /// target lowered until the second-order σ meets `allowed` (a few
    /// fixed-point steps, then bisection in log). The half-widths, slack,
    /// second-order σ and the rescalings taken.
    fn on_second_order<M: ScalarResidual<NZ, NP>, const NZ: usize>(
        &self,
        m: &M,
        eq: &Equilibrium<NZ, NP>,
        output: Response,
        allowed: f64,
        mut t: Vec<f64>,
        mut slack: bool,
    ) -> Result<(Vec<f64>, bool, Option<f64>, usize)> {
        let mut sigma2 = self.second_order_sigma(m, eq, output, &t)?;
        let mut iterations = 0;
        if !(self.options.second_order && !slack && sigma2.is_some_and(|s2| s2 > allowed * 1.001)) {
            return Ok((t, slack, sigma2, iterations));
        }
        let mut target = allowed;
        while iterations < 8 {
            let s2 = sigma2.unwrap_or(allowed);
            target *= allowed / s2;
            iterations += 1;
            (t, slack) = self.solve_for(target)?;
            sigma2 = self.second_order_sigma(m, eq, output, &t)?;
            if sigma2.is_some_and(|s2| s2 <= allowed * 1.001 && s2 >= allowed * 0.99) {
                return Ok((t, slack, sigma2, iterations));
            }
        }
        let (mut lo, mut hi) = ((allowed * 1e-9).ln(), allowed.ln());
        let (t_lo, _) = self.solve_for(lo.exp())?;
        if self.second_order_sigma(m, eq, output, &t_lo)?.is_some_and(|s2| s2 > allowed * 1.001) {
            return Err(Error::InfeasibleAllocation { reason: Infeasibility::SecondOrderAbove { allowed } });
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            let (tm, _) = self.solve_for(mid.exp())?;
            if self.second_order_sigma(m, eq, output, &tm)?.is_some_and(|s2| s2 > allowed) {
                hi = mid;
            } else {
                lo = mid;
            }
            iterations += 1;
            if hi - lo < 1e-9 {
                break;
            }
        }
        (t, slack) = self.solve_for(lo.exp())?;
        sigma2 = self.second_order_sigma(m, eq, output, &t)?;
        Ok((t, slack, sigma2, iterations))
    }

    /// The allocated tolerances at half-widths `t`, with their shares of
    /// the total spread `total`.
    fn allocated(&self, t: &[f64], total: f64) -> Vec<Allocated> {
        let (o, g, c) = (self.options, &self.g, &self.c);
        (0..o.params.len())
            .map(|i| {
                let k = o.params[i];
                let share = if self.free[i] || total == 0.0 {
                    0.0
                } else if o.worst_case {
                    g[i].abs() * t[i] / total
                } else {
                    (g[i] * t[i] / c[i]).powi(2) / (total * total)
                };
                let (hi, from_domain) = self.upper_of(i);
                let at_bound = if o.min[k] == Some(t[i]) {
                    Some(true)
                } else if hi == t[i] && hi.is_finite() {
                    Some(false)
                } else {
                    None
                };
                Allocated {
                    index: k,
                    name: self.names[k],
                    gradient: g[i],
                    half_width: t[i],
                    share,
                    at_bound,
                    bound_from_domain: at_bound == Some(false) && from_domain,
                    free: self.free[i],
                }
            })
            .collect()
    }
}

/// σ, worst case, shares and cost at the tolerances `current` (gradient `g`
/// of the output) for the allocated parameters `p`.
fn current_tolerances<const NP: usize>(
    current: &Tolerances<NP>,
    g: &[f64; NP],
    p: &[usize],
    options: &AllocateSettings<NP>,
) -> CurrentTolerances {
    let act = current.active();
    let term = |k: usize, worst: bool| {
        current.get(k).map(|t| if worst { (g[k] * t.half_width).abs() } else { (g[k] * t.sigma()).powi(2) })
    };
    let sigma_first_order = act.iter().filter_map(|&k| term(k, false)).sum::<f64>().sqrt();
    let worst_case: f64 = act.iter().filter_map(|&k| term(k, true)).sum();
    let shares = p
        .iter()
        .map(|&k| {
            current.get(k).map(|t| match (options.worst_case, sigma_first_order > 0.0, worst_case > 0.0) {
                (true, _, true) => (g[k] * t.half_width).abs() / worst_case,
                (false, true, _) => (g[k] * t.sigma() / sigma_first_order).powi(2),
                _ => 0.0,
            })
        })
        .collect();
    let cost = p
        .iter()
        .map(|&k| current.get(k).filter(|t| t.half_width > 0.0).map(|t| options.costs[k].of(t.half_width)))
        .sum::<Option<f64>>()
        .filter(|c| c.is_finite());
    CurrentTolerances { sigma_first_order, worst_case, shares, cost }
}

/// The largest half-width T with b_k ± T inside the model's parameter
/// conditions, or None if none binds (searched up to 2⁴⁰ times |b_k|).
fn domain_half_width<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    k: usize,
) -> Option<f64> {
    let ok = |t: f64| {
        let (mut lo, mut hi) = (*b, *b);
        lo[k] -= t;
        hi[k] += t;
        m.parameter_domain(&lo).is_none() && m.parameter_domain(&hi).is_none()
    };
    let base = if b[k] != 0.0 { b[k].abs() } else { 1.0 };
    if !ok(0.0) {
        return None;
    }
    let mut good = 0.0;
    let mut t = 0.5 * base;
    let mut bad = None;
    for _ in 0..42 {
        if ok(t) {
            good = t;
            t *= 2.0;
        } else {
            bad = Some(t);
            break;
        }
    }
    let mut bad = bad?;
    for _ in 0..60 {
        let mid = 0.5 * (good + bad);
        if ok(mid) {
            good = mid;
        } else {
            bad = mid;
        }
    }
    Some(good)
}
