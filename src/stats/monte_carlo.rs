//! Monte Carlo over the tolerances: draw b, re-solve the equilibrium for each
//! sample (warm-started from the nominal one, [`crate::solve::resolve`]),
//! and take sample statistics.
//!
//! Reproducible from the seed and independent of the number of threads: all
//! inputs are drawn up front in sample order, each sample's solve depends on
//! its inputs only, and results are reduced in sample order.
//!
//! Samplers:
//! - `Plain`: independent draws.
//! - `LatinHypercube`: each parameter's N draws stratified into N equal-probability cells.
//! - `Sobol`: 8 independently scrambled Sobol nets of N/8 points (N a power of
//!   two); σ is estimated from all points, its standard error from the spread
//!   of the 8 replicates.
//! - `ControlVariate`: plain draws, with the linear model X = g·(b − b̄) from the
//!   exact sensitivities as control variate, whose variance gᵀCg and mean 0 are
//!   known exactly: σ̂² = gᵀCg + (s²_Y − s²_X).
//!
//! Branch test: a sample that converged by the chord iteration with the
//! nominal factorization is on the nominal branch (see `resolve`). A sample
//! that needed full Newton counts as having jumped branch if the sign of
//! det J at its solution differs from the nominal one (a fold or bifurcation
//! lies between them), or if its coordinates lie farther from the first-order
//! predictor than the predictor lies from the nominal point, plus 10⁻³ in
//! units of (|q_i| + 1) (a distinct, e.g. mirror-image, solution). Failed and
//! jumped samples are counted and reported, and left out of the statistics.

use super::propagate::first_order_sigma;
use super::sobol;
use super::streaming::{Quantiles, Sums};
use super::tolerances::{probit, Tolerances};
use crate::error::{Error, NonFiniteAt, Result};
use crate::model::Model;
use crate::sensitivity::{second_order, Sensitivities};
use crate::solve::{Equilibrium, Settings, WarmPath, WarmStart};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::sync::{Condvar, Mutex};
use std::time::Instant;

/// How the parameter samples are drawn (see the module docs for the
/// estimators each one uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sampler {
    /// Independent draws.
    Plain,
    /// Latin hypercube: each parameter's N draws stratified into N
    /// equal-probability cells.
    LatinHypercube,
    /// 8 independently scrambled Sobol nets of N/8 points; N must be a
    /// power of two, at least 64.
    Sobol,
    /// Plain draws with the first-order model X = g·(b − b̄) as control
    /// variate.
    ControlVariate,
}

impl Sampler {
    /// The sampler's name on the command line: `plain`, `lhs`, `sobol`,
    /// `control-variate`.
    pub fn name(&self) -> &'static str {
        match self {
            Sampler::Plain => "plain",
            Sampler::LatinHypercube => "lhs",
            Sampler::Sobol => "sobol",
            Sampler::ControlVariate => "control-variate",
        }
    }
}

/// Spec limits on one entry of z: the fraction of samples outside is reported.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpecLimit {
    /// Index of the response: an entry of z = [q; λ], or NZ + k for the
    /// model's output k.
    pub index: usize,
    /// A sample below this (in the entry's unit) is outside.
    pub lower: Option<f64>,
    /// A sample above this (in the entry's unit) is outside.
    pub upper: Option<f64>,
}

/// Settings of a Monte Carlo run.
#[derive(Debug, Clone, PartialEq)]
pub struct McSettings {
    /// Number of samples N, from [`MIN_SAMPLES`] to [`MAX_SAMPLES`].
    pub(crate) samples: usize,
    /// Seed of the random draws: the same seed gives the same numbers,
    /// whatever the number of threads.
    pub(crate) seed: u64,
    /// How the samples are drawn.
    pub(crate) sampler: Sampler,
    /// Worker threads; 0 means all cores.
    pub(crate) threads: usize,
    /// Limits whose exceedance fraction is reported (none by default).
    pub(crate) spec_limits: Vec<SpecLimit>,
    /// Newton settings of the samples' re-solves.
    pub(crate) newton: Settings,
    /// Accuracy of each sample's solution as a fraction of the output's
    /// first-order σ (default 1e-6: a bias at most 1e-6 σ per sample, far
    /// below the sampling error of any feasible N). 0 solves every sample to
    /// the Newton residual tolerance instead.
    pub(crate) sample_accuracy: f64,
}

impl McSettings {
    /// Fewest samples a Monte Carlo accepts ([`MIN_SAMPLES`]).
    pub const MIN_SAMPLES: usize = MIN_SAMPLES;
    /// Most samples a Monte Carlo accepts ([`MAX_SAMPLES`]).
    pub const MAX_SAMPLES: usize = MAX_SAMPLES;
    /// Most inputs the Latin hypercube and Sobol designs draw up front
    /// ([`MAX_DESIGNED_DRAWS`]).
    pub const MAX_DESIGNED_DRAWS: usize = MAX_DESIGNED_DRAWS;
}

impl McSettings {
    /// `samples` draws with `sampler` from `seed`, on all cores, with the
    /// default Newton settings, no spec limits and a sample accuracy of
    /// 10⁻⁶ σ.
    pub fn new(samples: usize, seed: u64, sampler: Sampler) -> McSettings {
        McSettings {
            samples,
            seed,
            sampler,
            threads: 0,
            spec_limits: Vec::new(),
            newton: Settings::default(),
            sample_accuracy: 1e-6,
        }
    }
}

/// Quantile levels reported: ±3σ, ±2σ (95 %) and the median of a normal.
pub const QUANTILES: [f64; 5] = [0.00135, 0.025, 0.5, 0.975, 0.99865];

/// The Monte Carlo statistics of one entry Y of z = [q; λ], in its unit.
#[derive(Debug, Clone, PartialEq)]
pub struct McOutput {
    /// The entry's name: a coordinate, or `lambda_c` for the multiplier of
    /// constraint `c`.
    pub name: String,
    /// Sample mean of Y; with the control variate, mean(Y) − mean(X)
    /// (X has mean 0 exactly).
    pub mean: f64,
    /// Standard deviation of Y: the sample standard deviation (N − 1 in
    /// the denominator); with the control variate
    /// σ̂² = gᵀCg + s²_Y − s²_X.
    pub sigma: f64,
    /// Standard error of `sigma` (see the module doc for each sampler).
    pub sigma_standard_error: f64,
    /// (level, value) at [`QUANTILES`]; None where a histogram estimate
    /// (past the exact budget) cannot place it inside its range.
    pub quantiles: Vec<(f64, Option<f64>)>,
    /// Resolution of the quantiles: 0 when they are exact order statistics,
    /// else the histogram's bin width (a streaming histogram).
    pub quantile_resolution: f64,
    /// Fraction of the valid samples outside the spec limits, if any were given.
    pub outside_fraction: Option<f64>,
    /// Accuracy of each sample's solution in this output: a σ below about
    /// this is solver noise, not spread.
    pub resolution: f64,
}

/// What a Monte Carlo run found.
#[derive(Debug, Clone, PartialEq)]
pub struct McResult {
    /// The sampler used.
    pub sampler: Sampler,
    /// Samples drawn (valid, failed and jumped together).
    pub samples: usize,
    /// Samples that converged on the nominal branch (used in the statistics).
    pub valid: usize,
    /// Samples whose solve failed.
    pub failed: usize,
    /// Samples that converged on another branch.
    pub branch_jumps: usize,
    /// Samples that needed full Newton (the chord iteration did not contract).
    pub newton_fallbacks: usize,
    /// The first few failures, in sample order: each sample's index and
    /// its error.
    pub failures: Vec<(usize, Error)>,
    /// The statistics of every entry of z, in z order, then of every output
    /// of the model.
    pub outputs: Vec<McOutput>,
    /// Wall time of the run, s.
    pub seconds: f64,
}

impl McResult {
    /// The Monte Carlo statistics of one coordinate, multiplier or output
    /// by name.
    pub fn output(&self, name: &str) -> Result<&McOutput> {
        self.outputs
            .iter()
            .find(|o| o.name == name)
            .or_else(|| self.outputs.iter().find(|o| o.name == format!("lambda_{name}")))
            .ok_or_else(|| Error::UnknownName {
                model: "Monte Carlo result",
                kind: "output",
                name: name.to_string(),
                expected: self.outputs.iter().map(|o| o.name.as_str()).collect::<Vec<_>>().join(", "),
            })
    }

    /// Samples left out of the statistics (failed or on another branch).
    pub fn excluded(&self) -> usize {
        self.failed + self.branch_jumps
    }

    /// The fraction of samples left out of the statistics; above 1 % its
    /// statistics describe the survivors, not the whole population.
    pub fn excluded_fraction(&self) -> f64 {
        self.excluded() as f64 / self.samples.max(1) as f64
    }
}

/// Samples per block of work (and per plain-sampling seed).
const BLOCK: usize = 256;

/// The seed of one block of plain draws (SplitMix64 of the run's seed and
/// the block index).
fn block_seed(seed: u64, block: usize) -> u64 {
    let mut z = seed ^ (block as u64).wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Fewest samples (and valid samples) a run accepts: below this the
/// sample kurtosis, and with it the standard error of σ, is meaningless
/// (two samples have kurtosis 1 exactly and a standard error of 0).
pub const MIN_SAMPLES: usize = 20;

/// Most samples a run accepts. Statistics stream (moments and a histogram),
/// so memory does not grow with N; time does.
pub const MAX_SAMPLES: usize = 10_000_000_000;

/// Most inputs the designed samplers (LHS, Sobol) draw up front (N × the
/// number of toleranced parameters; 128 MB).
pub const MAX_DESIGNED_DRAWS: usize = 1 << 24;

/// Independent scramblings in a Sobol run (for its standard error).
const SOBOL_REPLICATES: usize = 8;

impl McSettings {
    /// The same settings on `threads` worker threads (0: all cores); an
    /// error above 1 024.
    pub fn with_threads(mut self, threads: usize) -> Result<Self> {
        if threads > 1024 {
            return Err(Error::InvalidInput(format!("{threads} threads: expected 0 (all cores) to 1024")));
        }
        self.threads = threads;
        Ok(self)
    }

    /// The same settings reporting the exceedance fraction of these limits.
    pub fn with_spec_limits(mut self, limits: Vec<SpecLimit>) -> Self {
        self.spec_limits = limits;
        self
    }

    /// The same settings with these Newton settings for the samples' re-solves.
    pub fn with_newton(mut self, newton: Settings) -> Self {
        self.newton = newton;
        self
    }

    /// The same settings with this per-sample accuracy (a fraction of the
    /// output's first-order σ; 0 solves every sample to the Newton
    /// tolerance); an error unless finite and ≥ 0.
    pub fn with_sample_accuracy(mut self, accuracy: f64) -> Result<Self> {
        if !(accuracy >= 0.0 && accuracy.is_finite()) {
            return Err(Error::InvalidInput(format!("sample accuracy {accuracy} must be finite and ≥ 0")));
        }
        self.sample_accuracy = accuracy;
        Ok(self)
    }

    /// Number of samples N.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Seed of the draws.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// How the samples are drawn.
    pub fn sampler(&self) -> Sampler {
        self.sampler
    }

    /// Worker threads (0: all cores).
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The spec limits reported.
    pub fn spec_limits(&self) -> &[SpecLimit] {
        &self.spec_limits
    }

    /// Checks what does not depend on the tolerances: the sample count
    /// (MIN_SAMPLES to MAX_SAMPLES; Sobol a power of two, at least 64),
    /// the thread count (0 = all cores, up to 1024), the sample accuracy.
    pub fn validate(&self) -> Result<()> {
        let n = self.samples;
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&n) {
            return Err(Error::InvalidInput(format!(
                "Monte Carlo needs {MIN_SAMPLES} to {MAX_SAMPLES:e} samples (fewer cannot estimate their own standard error), got {n}"
            )));
        }
        if self.threads > 1024 {
            return Err(Error::InvalidInput(format!("{} threads: expected 0 (all cores) to 1024", self.threads)));
        }
        if !(self.sample_accuracy >= 0.0 && self.sample_accuracy.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "sample accuracy {} must be finite and ≥ 0",
                self.sample_accuracy
            )));
        }
        if self.sampler == Sampler::Sobol && (!n.is_power_of_two() || n < 8 * SOBOL_REPLICATES) {
            return Err(Error::InvalidInput(format!(
                "Sobol sampling needs N a power of two and at least {}, got {n}",
                8 * SOBOL_REPLICATES
            )));
        }
        Ok(())
    }
}

/// Progress callback: (samples done, samples in all).
pub type Progress<'a> = &'a (dyn Fn(usize, usize) + Sync);

/// Runs the Monte Carlo study around a solved nominal equilibrium.
pub fn monte_carlo<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    nominal: &Equilibrium<NZ, NP>,
    sens: &Sensitivities<NZ, NP>,
    tol: &Tolerances<NP>,
    settings: &McSettings,
    progress: Option<Progress>,
) -> Result<McResult> {
    let start = Instant::now();
    let names = M::INFO.param_names();
    check_request(tol, settings, &names, NZ + M::OUTPUTS.len())?;
    let n = settings.samples;
    let active = tol.active();
    let d = active.len();

    // Standardized inputs: ξ ~ N(0, R) for normal parameters, u ~ U(−1, 1) for uniform ones.
    let map = super::tolerances::Standardized::new(tol)?;
    let uniform_dims = &map.uniform;
    // Stratified and quasi-random designs are drawn up front (they are
    // global); plain draws are made per block inside the workers, each block
    // from its own seed, so that the numbers do not depend on the threads.
    let designed = match settings.sampler {
        Sampler::LatinHypercube | Sampler::Sobol => Some(standard_inputs(settings, n, uniform_dims)),
        Sampler::Plain | Sampler::ControlVariate => None,
    };
    // Parameters of one sample from its standardized draws.
    let params_of = |xi: &[f64]| -> [f64; NP] { map.params(&nominal.b, xi) };

    // Per-sample accuracy: the step tolerance (a fraction of each output's
    // first-order σ), never finer than the Newton residual tolerance allows.
    let cov = tol.covariance();
    let sig_lin = first_order_sigma(&sens.dz_db, &cov);
    let step_tol: [f64; NZ] =
        std::array::from_fn(|i| (settings.sample_accuracy * sig_lin[i]).max(1e-14 * (nominal.z[i].abs() + 1.0)));
    let (zscale, _) = crate::solve::scales::<M, NZ, NP>(&nominal.z);
    let resolution: [f64; NZ] = std::array::from_fn(|i| step_tol[i].max(settings.newton.residual_tolerance() * zscale));

    // The second-order predictor for the toleranced parameters (exact
    // second-order sensitivities, computed once).
    let second = second_order(model, nominal, sens, &active);

    // Solve in parallel, block by block; merge the blocks' statistics in
    // block order, so the numbers do not depend on the threads. Workers run
    // at most WINDOW blocks ahead of the merge: memory stays bounded.
    let threads = thread_count(settings.threads);
    let det0 = nominal.lu.determinant_sign();
    let mut warm =
        WarmStart::new(model, nominal, &sens.dz_db, &settings.newton).with_second_order(&active, &second.d2z_db2);
    if settings.sample_accuracy > 0.0 {
        warm = warm.with_step_tolerance(step_tol);
    }
    let sobol = settings.sampler == Sampler::Sobol;
    let per_rep = if sobol { n / SOBOL_REPLICATES } else { n };
    let ny = M::OUTPUTS.len();
    let nr = NZ + ny;
    let Responses { center, sigma: sig_r, resolution: resolution_r, predicted } =
        responses(model, nominal, sens, &active, &cov, &sig_lin, &resolution);
    let run_block = |k: usize| -> BlockResult {
        let mut r = BlockResult::new(k, nr);
        let mut y = vec![0.0; nr];
        let mut lin = vec![0.0; nr];
        let mut rng = StdRng::seed_from_u64(block_seed(settings.seed, k));
        let mut xi = vec![0.0; d];
        for s in k * BLOCK..((k + 1) * BLOCK).min(n) {
            match &designed {
                Some(u) => xi.copy_from_slice(&u[s * d..(s + 1) * d]),
                None => map.draw(&mut rng, &mut xi),
            }
            let b = params_of(&xi);
            if let Some(v) = model.parameter_domain(&b).or_else(|| model.speed_domain(&b, nominal.omega)) {
                r.failed += 1;
                r.note(s, Error::OutsideDomain { condition: v.condition, value: v.value });
                continue;
            }
            // The first-order change serves three times: predictor, control
            // variate and branch test.
            let linear = warm.linear(&b);
            match warm.solve_from(&b, warm.predict_from_linear(&b, &linear)) {
                Ok(w) => {
                    let fallback = matches!(w.path, WarmPath::Newton(_));
                    r.fallbacks += usize::from(fallback);
                    if fallback && jumped::<M, NZ, NP>(nominal, &linear, &w.z, w.det_sign, det0) {
                        r.jumped += 1;
                        continue;
                    }
                    y[..NZ].copy_from_slice(&w.z);
                    lin[..NZ].copy_from_slice(&linear);
                    if ny > 0 {
                        model.outputs(&w.z, &b, nominal.omega, &mut y[NZ..]);
                        for k in (0..ny).filter(|&k| predicted[k]) {
                            lin[NZ + k] = active.iter().map(|&l| sens.dy_db[k][l] * (b[l] - nominal.b[l])).sum();
                        }
                    }
                    r.add(sobol.then_some(s / per_rep), &y, &lin, &center, &settings.spec_limits);
                }
                Err(e) => {
                    r.failed += 1;
                    r.note(s, e);
                }
            }
        }
        r
    };
    let mut total = run_blocks(n, nr, threads, &run_block, progress);
    let nv = total.valid;

    if nv < MIN_SAMPLES {
        let first_failure = total.messages.first().map(|(s, e)| (*s, Box::new(e.clone())));
        return Err(Error::MonteCarloFailed {
            valid: nv,
            failed: total.failed,
            branch_jumps: total.jumped,
            first_failure,
        });
    }
    let names = M::INFO.response_names();
    let mut outputs = Vec::with_capacity(nr);
    for r in 0..nr {
        let m = total.sums[r].moments().expect("at least two valid samples");
        if !m.is_finite() {
            return Err(Error::NonFinite {
                what: "Monte Carlo statistics (sample values overflow, or an output undefined at a sample)",
                at: if r < NZ { NonFiniteAt::Entry(r) } else { NonFiniteAt::Output(M::OUTPUTS[r - NZ].name) },
                omega: nominal.omega,
            });
        }
        outputs.push(output_statistics(
            r,
            &m,
            &mut total,
            center[r],
            settings,
            sig_r[r],
            resolution_r[r],
            names[r].clone(),
        ));
    }
    Ok(McResult {
        sampler: settings.sampler,
        samples: n,
        valid: nv,
        failed: total.failed,
        branch_jumps: total.jumped,
        newton_fallbacks: total.fallbacks,
        failures: total.messages,
        outputs,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Values kept per response for exact quantiles (2²³ in all, about 64 MB);
/// past that, quantiles come from a histogram (see [`Quantiles`]).
fn quantile_cap(nr: usize) -> usize {
    (1usize << 23) / nr.max(1)
}

/// The settings' thread count, 0 for the machine's parallelism.
pub(crate) fn thread_count(threads: usize) -> usize {
    if threads == 0 { std::thread::available_parallelism().map_or(1, |t| t.get()) } else { threads }.max(1)
}

/// Monte Carlo's responses (z, then the model's outputs): their centres,
/// first-order σ, resolutions, and which have a first-order prediction
/// dY/db · Δb (an output without a derivative at the nominal state, a
/// radius on the axis, has none: its samples are taken as they are, with no
/// control variate, and the other responses are unaffected).
struct Responses {
    center: Vec<f64>,
    sigma: Vec<f64>,
    resolution: Vec<f64>,
    predicted: Vec<bool>,
}

fn responses<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    nominal: &Equilibrium<NZ, NP>,
    sens: &Sensitivities<NZ, NP>,
    active: &[usize],
    cov: &[[f64; NP]; NP],
    sig_lin: &[f64; NZ],
    resolution: &[f64; NZ],
) -> Responses {
    let ny = M::OUTPUTS.len();
    let mut center = nominal.z.to_vec();
    center.extend_from_slice(&nominal.outputs);
    let mut yz = vec![[0.0; NZ]; ny];
    model.outputs_z(&nominal.z, &nominal.b, nominal.omega, &mut yz);
    let predicted: Vec<bool> = (0..ny).map(|k| active.iter().all(|&l| sens.dy_db[k][l].is_finite())).collect();
    let mut sigma = sig_lin.to_vec();
    let mut res = resolution.to_vec();
    for k in 0..ny {
        sigma.push(if predicted[k] { first_order_sigma::<1, NP>(&[sens.dy_db[k]], cov)[0] } else { 0.0 });
        let from_z: f64 = (0..NZ).map(|j| yz[k][j].abs() * resolution[j]).sum();
        res.push(from_z + 1e-14 * (nominal.outputs[k].abs() + 1.0));
    }
    Responses { center, sigma, resolution: res, predicted }
}

/// What one block of samples contributes, for `nr` responses (z, then
/// the model's outputs).
struct BlockResult {
    index: usize,
    nr: usize,
    /// The valid samples' responses, in sample order, `nr` each (for the
    /// quantiles).
    values: Vec<f64>,
    sums: Vec<Sums>,
    /// Sums per Sobol replicate touched by the block.
    reps: Vec<(usize, Vec<Sums>)>,
    outside: Vec<u64>,
    failed: usize,
    jumped: usize,
    fallbacks: usize,
    messages: Vec<(usize, Error)>,
}

impl BlockResult {
    fn new(index: usize, nr: usize) -> Self {
        BlockResult {
            index,
            nr,
            values: Vec::new(),
            sums: vec![Sums::default(); nr],
            reps: Vec::new(),
            outside: vec![0; nr],
            failed: 0,
            jumped: 0,
            fallbacks: 0,
            messages: Vec::new(),
        }
    }

    fn note(&mut self, sample: usize, error: Error) {
        if self.messages.len() < MESSAGES {
            self.messages.push((sample, error));
        }
    }

    /// A valid sample: its responses y, their first-order prediction, in
    /// Sobol replicate `rep` (None for the other samplers).
    fn add(&mut self, rep: Option<usize>, y: &[f64], linear: &[f64], center: &[f64], limits: &[SpecLimit]) {
        self.values.extend_from_slice(y);
        for i in 0..self.nr {
            self.sums[i].push(y[i] - center[i], linear[i]);
        }
        if let Some(rep) = rep {
            if self.reps.last().is_none_or(|(r, _)| *r != rep) {
                self.reps.push((rep, vec![Sums::default(); self.nr]));
            }
            let rs = &mut self.reps.last_mut().expect("just pushed").1;
            for i in 0..self.nr {
                rs[i].push(y[i] - center[i], 0.0);
            }
        }
        for l in limits {
            let v = y[l.index];
            if l.lower.is_some_and(|lo| v < lo) || l.upper.is_some_and(|hi| v > hi) {
                self.outside[l.index] += 1;
            }
        }
    }
}

/// Failure messages kept (the first ones, in sample order).
const MESSAGES: usize = 5;

/// The run's statistics so far.
struct Totals {
    nr: usize,
    valid: usize,
    failed: usize,
    jumped: usize,
    fallbacks: usize,
    sums: Vec<Sums>,
    reps: Vec<Vec<Sums>>,
    outside: Vec<u64>,
    quantiles: Vec<Quantiles>,
    messages: Vec<(usize, Error)>,
}

impl Totals {
    fn new(nr: usize, cap: usize, expected: usize) -> Self {
        Totals {
            nr,
            valid: 0,
            failed: 0,
            jumped: 0,
            fallbacks: 0,
            sums: vec![Sums::default(); nr],
            reps: vec![vec![Sums::default(); SOBOL_REPLICATES]; nr],
            outside: vec![0; nr],
            quantiles: (0..nr).map(|_| Quantiles::with_expected(cap, expected)).collect(),
            messages: Vec::new(),
        }
    }

    fn merge(&mut self, b: BlockResult) {
        let nr = self.nr;
        self.valid += b.values.len() / nr.max(1);
        self.failed += b.failed;
        self.jumped += b.jumped;
        self.fallbacks += b.fallbacks;
        for i in 0..nr {
            self.sums[i].merge(&b.sums[i]);
            self.outside[i] += b.outside[i];
        }
        for (rep, s) in &b.reps {
            for i in 0..nr {
                self.reps[i][(*rep).min(SOBOL_REPLICATES - 1)].merge(&s[i]);
            }
        }
        for y in b.values.chunks(nr.max(1)) {
            for i in 0..nr {
                self.quantiles[i].push(y[i]);
            }
        }
        for m in b.messages {
            if self.messages.len() < MESSAGES {
                self.messages.push(m);
            }
        }
    }
}

/// Standardized draws of the designed samplers (LHS, Sobol) for every sample
/// and dimension, row-major: N(0, 1) for normal parameters, U(−1, 1) for
/// uniform ones, from uniforms in (0, 1) mapped through the inverse normal
/// CDF. (Plain draws are made per block in the workers.)
fn standard_inputs(settings: &McSettings, n: usize, uniform_dims: &[bool]) -> Vec<f64> {
    let d = uniform_dims.len();
    let mut rng = StdRng::seed_from_u64(settings.seed);
    let map = |u: Vec<f64>| -> Vec<f64> {
        u.iter().enumerate().map(|(i, &u)| if uniform_dims[i % d] { 2.0 * u - 1.0 } else { probit(u) }).collect()
    };
    if settings.sampler == Sampler::Sobol {
        let per = n / SOBOL_REPLICATES;
        let mut u = Vec::with_capacity(n * d);
        for _ in 0..SOBOL_REPLICATES {
            u.extend(sobol::scrambled_points(per, d, &mut rng));
        }
        return map(u);
    }
    // Latin hypercube: each parameter's N draws in N equal-probability cells.
    let mut u = vec![0.0; n * d];
    for a in 0..d {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = rng.gen_range(0..=i);
            perm.swap(i, j);
        }
        for s in 0..n {
            u[s * d + a] = (perm[s] as f64 + rng.gen::<f64>().clamp(1e-12, 1.0 - 1e-12)) / n as f64;
        }
    }
    map(u)
}

/// Whether a re-solve `z` left the branch of `nominal`: another sign of
/// det J than `det0`, or a coordinate farther from the first-order
/// prediction than the prediction's own change (plus 10⁻³ of its size).
pub(crate) fn jumped<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    nominal: &Equilibrium<NZ, NP>,
    linear: &[f64; NZ],
    z: &[f64; NZ],
    det_sign: Option<f64>,
    det0: f64,
) -> bool {
    if det_sign.is_some_and(|s| s != det0) {
        return true;
    }
    (0..M::NQ).any(|i| {
        let pred = nominal.z[i] + linear[i];
        (z[i] - pred).abs() > linear[i].abs() + 1e-3 * (nominal.z[i].abs() + 1.0)
    })
}

/// The checks of a Monte Carlo request: the tolerances, the settings, at
/// least one toleranced parameter, and the designed samplers' limits.
fn check_request<const NP: usize>(
    tol: &Tolerances<NP>,
    settings: &McSettings,
    names: &[&'static str],
    responses: usize,
) -> Result<()> {
    tol.validate(names)?;
    settings.validate()?;
    if let Some(l) = settings.spec_limits.iter().find(|l| l.index >= responses) {
        return Err(Error::InvalidInput(format!(
            "spec limit on response {}, expected an index below {responses} (the model's coordinates, multipliers and outputs)",
            l.index
        )));
    }
    if tol.active().is_empty() {
        return Err(Error::InvalidInput(
            "Monte Carlo needs at least one toleranced parameter (with no tolerance every sample is the nominal)"
                .into(),
        ));
    }
    let n = settings.samples;
    let active = tol.active();
    let d = active.len();
    let designed_sampler = matches!(settings.sampler, Sampler::LatinHypercube | Sampler::Sobol);
    if designed_sampler && n.saturating_mul(d.max(1)) > MAX_DESIGNED_DRAWS {
        return Err(Error::InvalidInput(format!(
            "{} sampling draws all N × {d} inputs up front: at most {MAX_DESIGNED_DRAWS} draws, got N = {n}; use fewer samples or the plain or control-variate sampler, which stream",
            settings.sampler.name()
        )));
    }
    if settings.sampler == Sampler::Sobol && d > sobol::MAX_DIMENSION {
        return Err(Error::InvalidInput(format!(
            "Sobol sampling supports at most {} toleranced parameters, got {d}",
            sobol::MAX_DIMENSION
        )));
    }
    Ok(())
}

/// Runs the `n` samples' blocks with `run_block` on `threads` threads and
/// merges the blocks' statistics in block order, so the numbers do not
/// depend on the threads. Workers run at most a window of blocks ahead of
/// the merge: memory stays bounded.
fn run_blocks(
    n: usize,
    nr: usize,
    threads: usize,
    run_block: &(dyn Fn(usize) -> BlockResult + Sync),
    progress: Option<Progress>,
) -> Totals {
    let blocks = n.div_ceil(BLOCK);
    let window = 4 * threads + 4;
    let mut total = Totals::new(nr, quantile_cap(nr), n);
    let state = Mutex::new((0usize, 0usize)); // (next block to hand out, blocks merged)
    let turn = Condvar::new();
    if threads == 1 {
        // One thread: the blocks in order on this one, no thread to start
        // (a sweep runs a Monte Carlo per grid point, each on one thread).
        for k in 0..blocks {
            total.merge(run_block(k));
            if let Some(p) = progress {
                p(((k + 1) * BLOCK).min(n), n);
            }
        }
    } else {
        std::thread::scope(|scope| {
            let (tx, rx) = std::sync::mpsc::channel::<BlockResult>();
            for _ in 0..threads {
                let tx = tx.clone();
                let (state, turn) = (&state, &turn);
                scope.spawn(move || loop {
                    let next = {
                        let mut g = state.lock().expect("scheduler lock");
                        loop {
                            if g.0 >= blocks {
                                break None;
                            }
                            if g.0 < g.1 + window {
                                g.0 += 1;
                                break Some(g.0 - 1);
                            }
                            g = turn.wait(g).expect("scheduler lock");
                        }
                    };
                    let Some(k) = next else { break };
                    if tx.send(run_block(k)).is_err() {
                        break;
                    }
                });
            }
            drop(tx);
            let mut pending: BTreeMap<usize, BlockResult> = BTreeMap::new();
            let mut merged = 0usize;
            for r in rx {
                pending.insert(r.index, r);
                while let Some(r) = pending.remove(&merged) {
                    total.merge(r);
                    merged += 1;
                    state.lock().expect("scheduler lock").1 = merged;
                    turn.notify_all();
                    if let Some(p) = progress {
                        p((merged * BLOCK).min(n), n);
                    }
                }
            }
        });
    }
    total
}

/// The statistics of output `r` from its moments `m` over the valid
/// samples: mean, σ and its standard error as the sampler estimates them
/// (replicates for Sobol, the first-order control variate), quantiles and
/// the fraction outside its spec limits.
#[allow(clippy::too_many_arguments)]
fn output_statistics(
    r: usize,
    m: &crate::stats::streaming::Moments,
    total: &mut Totals,
    center: f64,
    settings: &McSettings,
    sig_lin: f64,
    resolution: f64,
    name: String,
) -> McOutput {
    let nv = total.valid;
    let nvf = nv as f64;
    let (sd, iid_se) = m.sigma_and_error(nvf);
    let var = sd * sd;
    // (Moments are finite here, so the clamps above cannot hide a NaN.)
    let mean_y = center + m.mean_y;
    let (mean, sigma, se) = match settings.sampler {
        Sampler::Plain | Sampler::LatinHypercube => (mean_y, var.sqrt(), iid_se),
        Sampler::Sobol => {
            let reps: Vec<f64> =
                total.reps[r].iter().filter_map(|s| s.moments().map(|m| (m.m2_y * s.n / (s.n - 1.0)).sqrt())).collect();
            // With fewer than two replicates left there is no spread to
            // judge by: the i.i.d. formula stands in, stated as such below.
            let se = if reps.len() >= 2 {
                let k = reps.len() as f64;
                let mr = reps.iter().sum::<f64>() / k;
                let rv = reps.iter().map(|v| (v - mr).powi(2)).sum::<f64>() / (k - 1.0);
                (rv / k).sqrt()
            } else {
                iid_se
            };
            (mean_y, var.sqrt(), se)
        }
        Sampler::ControlVariate => {
            let var_x = m.m2_x * nvf / (nvf - 1.0);
            let var_cv = (sig_lin.powi(2) + var - var_x).max(0.0);
            // Var of dev = u² − v² (u, v deviations from the sample means).
            let e_dev = m.m2_y - m.m2_x;
            let e_dev2 = m.m4_y - 2.0 * m.m22 + m.m4_x;
            let dvar = ((e_dev2 - e_dev * e_dev) * nvf / (nvf - 1.0)).max(0.0);
            let se_var = (dvar / nvf).sqrt();
            let sigma = var_cv.sqrt();
            (mean_y - m.mean_x, sigma, if sigma > 0.0 { se_var / (2.0 * sigma) } else { 0.0 })
        }
    };
    let (quantiles, quantile_resolution) = total.quantiles[r].at(&QUANTILES);
    let has_limits = settings.spec_limits.iter().any(|l| l.index == r);
    McOutput {
        name,
        mean,
        sigma,
        sigma_standard_error: se,
        quantiles,
        quantile_resolution,
        outside_fraction: has_limits.then(|| total.outside[r] as f64 / nvf),
        resolution,
    }
}
