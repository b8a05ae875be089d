//! The front door: one model at one spin rate, its parameter values, a
//! guess and tolerances, all set by name; then the equilibrium, its
//! sensitivities, the tolerance statistics, a Monte Carlo check, a sweep
//! over Ω, the critical speeds and the speeds where a sensitivity vanishes.
//!
//! Every generated model module has a `Study` alias with the model's sizes
//! and a constructor, so user code reads `Governor::study(4.0)`.
//!
//! Conventions, the same in every method: speeds in rad/s; parameters,
//! coordinates and multipliers by name; a search over a speed range takes
//! `lo..=hi` and follows the branch through the study's guess from `lo` (the
//! study's own Ω is not used); [`Study::sweep`] traces from the study's Ω
//! to a speed `to`, upwards or downwards; everything else is at the
//! study's Ω.

use crate::error::{Error, Result};
use crate::model::{DomainViolation, Model, ScalarResidual, ToleranceDistribution, ToleranceSpec};
use crate::sensitivity::{second_order, sensitivities, SecondOrder, Sensitivities};
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::monte_carlo::{monte_carlo, McResult, McSettings, Progress};
use crate::stats::propagate::{propagate, Propagation};
use crate::stats::{Tolerance, Tolerances};
use crate::sweep::critical::{find_critical_speeds, CriticalSearch};
use crate::sweep::follow::{sweep, Sweep, SweepOptions};
use crate::sweep::zero::{min_sigma_speed, zero_sensitivity_speeds, MinSigma, ZeroSearch};
use crate::sweep::ContinuationSettings;
use std::ops::RangeInclusive;

/// One operating point of one model with its tolerances.
///
/// ```
/// use spintol::models::governor::Governor;
///
/// // The governor at Ω = 4 rad/s with the spring stiffness k ± 0.3 %.
/// let study = Governor::study(4.0).tolerance_percent("k", 0.3)?;
/// let eq = study.equilibrium()?;
/// let d = eq.value("d")?; // collar position, m
/// assert!(d > 0.1 && d < 0.2);
/// let stats = study.propagate()?;
/// assert!(stats.response("d")?.sigma_first_order > 0.0);
/// # Ok::<(), spintol::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Study<M: Model<NZ, NP>, const NZ: usize, const NP: usize> {
    /// The model.
    model: M,
    /// Spin rate Ω, rad/s.
    omega: f64,
    /// Parameter values b, in the model's order ([`Study::set`] by name).
    params: [f64; NP],
    /// Initial guess of z = [q; λ] ([`Study::guess`] by name).
    guess: [f64; NZ],
    /// Tolerances on the parameters (none by default).
    tolerances: Tolerances<NP>,
    /// Newton settings used by every solve of the study.
    settings: Settings,
}

impl<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize> Study<M, NZ, NP> {
    /// Nominal parameters, the model's initial guess, and no tolerances (use
    /// [`Study::model_tolerances`] for the model file's defaults).
    pub fn new(model: M, omega: f64) -> Self {
        Study {
            model,
            omega,
            params: M::NOMINAL,
            guess: M::INITIAL_GUESS,
            tolerances: Tolerances::none(),
            settings: Settings::default(),
        }
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The spin rate Ω of the study, rad/s.
    pub fn omega(&self) -> f64 {
        self.omega
    }

    /// The parameter values b, in the model's order ([`Study::param`] by name).
    pub fn params(&self) -> &[f64; NP] {
        &self.params
    }

    /// The initial guess of z = [q; λ].
    pub fn guess_values(&self) -> &[f64; NZ] {
        &self.guess
    }

    /// The tolerances on the parameters.
    pub fn tolerances(&self) -> &Tolerances<NP> {
        &self.tolerances
    }

    /// The Newton settings of every solve of the study.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The tolerances stated in the model file, a percentage taken of the
    /// parameter's current value (so call it after [`Study::set`]).
    pub fn model_tolerances(mut self) -> Self {
        self.tolerances = Tolerances::from_model_at(&self.model, &self.params);
        self
    }

    /// The same study with no tolerance on any parameter.
    pub fn without_tolerances(mut self) -> Self {
        self.tolerances = Tolerances::none();
        self
    }

    /// The same study at another spin rate.
    pub fn at(mut self, omega: f64) -> Self {
        self.omega = omega;
        self
    }

    /// Replaces the Newton settings.
    pub fn with_settings(mut self, settings: Settings) -> Self {
        self.settings = settings;
        self
    }

    /// A parameter's current value by name.
    pub fn param(&self, name: &str) -> Result<f64> {
        Ok(self.params[M::INFO.param_index(name)?])
    }

    /// Sets a parameter value by name. The value must be finite and keep
    /// the parameters inside the model's domain (a mass positive, ...).
    pub fn set(mut self, name: &str, value: f64) -> Result<Self> {
        let k = M::INFO.param_index(name)?;
        if !value.is_finite() {
            return Err(Error::InvalidInput(format!("`{name}` = {value}: expected a finite value")));
        }
        self.params[k] = value;
        if let Some(v) = self.model.parameter_domain(&self.params) {
            return Err(Error::OutsideDomain { condition: v.condition, value: v.value });
        }
        Ok(self)
    }

    /// The same study with the whole initial guess z = [q; λ] replaced
    /// (every entry finite), for instance by a solved equilibrium's `z`.
    pub fn with_guess_values(mut self, z: [f64; NZ]) -> Result<Self> {
        if let Some(i) = z.iter().position(|x| !x.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "guess `{}` = {}: expected a finite value",
                M::INFO.z_names()[i],
                z[i]
            )));
        }
        self.guess = z;
        Ok(self)
    }

    /// The same study with every parameter value replaced (finite, inside
    /// the model's domain), for instance by a placement's new design.
    pub fn with_params(mut self, b: [f64; NP]) -> Result<Self> {
        if let Some(k) = b.iter().position(|x| !x.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "`{}` = {}: expected a finite value",
                M::PARAMETERS[k].name,
                b[k]
            )));
        }
        if let Some(v) = self.model.parameter_domain(&b) {
            return Err(Error::OutsideDomain { condition: v.condition, value: v.value });
        }
        self.params = b;
        Ok(self)
    }

    /// The same study with these tolerances (checked as
    /// [`Tolerances::validate`] checks them).
    pub fn with_tolerances(mut self, tolerances: Tolerances<NP>) -> Result<Self> {
        tolerances.validate(&M::INFO.param_names())?;
        self.tolerances = tolerances;
        Ok(self)
    }

    /// The equilibria at the speeds `omegas` in order, by natural
    /// continuation from the guess (each solve warm-started from the last
    /// with the tangent predictor): None where a solve failed.
    pub fn equilibria_at(&self, omegas: &[f64]) -> Vec<Option<Equilibrium<NZ, NP>>> {
        crate::sweep::natural::natural_sweep(&self.model, &self.guess, &self.params, omegas, &self.settings)
    }

    /// The equilibrium at `omega` on the branch that emerges from the
    /// branch point `at` (a [`crate::sweep::Bifurcation`] of this study's
    /// traces), on the side `side` (±1) of its null vector
    /// ([`crate::sweep::bifurcation::solve_on_emerging_branch`]).
    pub fn emerging_branch(
        &self,
        at: &crate::sweep::Bifurcation<NZ>,
        omega: f64,
        side: f64,
    ) -> Result<Equilibrium<NZ, NP>> {
        crate::sweep::bifurcation::solve_on_emerging_branch(&self.model, &self.params, at, omega, side, &self.settings)
    }

    /// First-order σ of every entry of z at the solved equilibrium `eq`
    /// under the study's tolerances: the fast path (one set of
    /// sensitivities, no second order).
    pub fn first_order_sigma_at(&self, eq: &Equilibrium<NZ, NP>) -> [f64; NZ] {
        crate::stats::propagate::first_order_sigma(&sensitivities(&self.model, eq).dz_db, &self.tolerances.covariance())
    }

    /// The vibration modes of the equilibrium (SPEC §9): frequencies,
    /// shapes, the complete stability verdict, the exact derivative of each
    /// frequency with respect to every parameter and Ω, and its first-order
    /// σ under the study's tolerances.
    ///
    /// ```
    /// use spintol::models::absorber::Absorber;
    /// // The absorber's pendulum swings at √(R/l) = 2 times the spin rate.
    /// let modal = Absorber::study(300.0).tolerance_percent("l", 1.0)?.modes()?;
    /// let mode = &modal.modes.modes[0];
    /// assert!((mode.order(300.0) - 2.0).abs() < 1e-12);
    /// // ∂ω/∂l = −ω/(2l).
    /// assert!((modal.d(0, "l")? + mode.frequency / (2.0 * 0.02)).abs() < 1e-9 * mode.frequency / 0.02);
    /// # Ok::<(), spintol::Error>(())
    /// ```
    pub fn modes(&self) -> Result<crate::vibration::ModalAnalysis> {
        self.modes_at(&self.equilibrium()?)
    }

    /// The Campbell diagram of the branch traced from the study's Ω and
    /// guess to the speed `to` (either way, as [`Study::sweep`]) with grid
    /// `step`: the frequencies at each grid speed and at the end, and every
    /// speed at which a frequency meets one of the excitation `orders`
    /// (ω = k|Ω|), located exactly, with its first-order σ under the
    /// study's tolerances. Modes keep their numbers along the diagram
    /// ([`crate::Campbell`]: tracks that end at a critical speed keep the others' numbers).
    pub fn campbell(&self, to: f64, step: f64, orders: &[f64]) -> Result<crate::vibration::Campbell> {
        let (lo, hi) = (self.omega.min(to), self.omega.max(to));
        if !(to.is_finite() && lo < hi && step > 0.0 && step.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "Campbell diagram from {} to {to} rad/s with step {step}: expected a finite end other than the start and a positive step",
                self.omega
            )));
        }
        if (hi - lo) / step > 100_000.0 {
            return Err(Error::InvalidInput(format!(
                "Campbell diagram from {} to {to} rad/s with step {step}: more than 100 000 grid speeds",
                self.omega
            )));
        }
        let branch = self.sweep(to, &SweepOptions::grid(step))?;
        crate::vibration::campbell(&self.model, &self.params, &branch, to, orders, &self.tolerances, &self.settings)
    }

    /// A Monte Carlo of recomputed frequencies under the study's
    /// tolerances: `n` seeded samples, each re-solved from the equilibrium
    /// and its modes recomputed (the check of [`Study::modes`]'s σ).
    pub fn modes_monte_carlo(&self, n: usize, seed: u64) -> Result<crate::vibration::FrequencyMonteCarlo> {
        let eq = self.equilibrium()?;
        crate::vibration::frequency_monte_carlo(&self.model, &eq, &self.tolerances, n, seed, &self.settings)
    }

    /// [`Study::modes`] at the solved equilibrium `eq` (no solve).
    pub fn modes_at(&self, eq: &Equilibrium<NZ, NP>) -> Result<crate::vibration::ModalAnalysis> {
        crate::vibration::analyse(&self.model, eq, &self.tolerances)
    }

    /// The complete stability verdict of the solved equilibrium `eq`: the
    /// stiffness's ([`Equilibrium::stability`]) where it decides, the
    /// vibration modes' where it cannot (an even number of negative
    /// directions, or a zero one beside a divergent one), so that it is
    /// never [`crate::solve::Stability::Undecided`] for a model with
    /// generated kinetic terms.
    pub fn stability_at(&self, eq: &Equilibrium<NZ, NP>) -> Result<crate::solve::Stability> {
        let verdict = eq.stability().verdict;
        if !matches!(verdict, crate::solve::Stability::Undecided { .. } | crate::solve::Stability::Critical)
            || !M::KINETIC
        {
            return Ok(verdict);
        }
        Ok(crate::vibration::modes(&self.model, eq)?.verdict)
    }

    /// [`Study::propagate`] at the solved equilibrium `eq` (no solve).
    pub fn propagate_at(&self, eq: &Equilibrium<NZ, NP>) -> Result<Propagation<NZ, NP>> {
        propagate(&self.model, eq, &self.tolerances)
    }

    /// [`Study::monte_carlo`] about the solved equilibrium `eq` (no solve).
    pub fn monte_carlo_at(&self, eq: &Equilibrium<NZ, NP>, mc: &McSettings) -> Result<McResult> {
        monte_carlo(&self.model, eq, &sensitivities(&self.model, eq), &self.tolerances, mc, None)
    }

    /// Sets the initial guess of a coordinate or multiplier by name.
    pub fn guess(mut self, name: &str, value: f64) -> Result<Self> {
        let i = M::INFO.z_index(name)?;
        if !value.is_finite() {
            return Err(Error::InvalidInput(format!("guess `{name}` = {value}: expected a finite value")));
        }
        self.guess[i] = value;
        Ok(self)
    }

    /// Sets (or replaces) the tolerance of a parameter by name, as an
    /// absolute half-width with its distribution.
    pub fn tolerance(mut self, name: &str, tol: Tolerance) -> Result<Self> {
        let k = M::INFO.param_index(name)?;
        tol.validate(name)?;
        if tol.distribution == ToleranceDistribution::Uniform {
            if let Some(j) = (0..NP).find(|&j| j != k && self.tolerances.correlation(k, j) != 0.0) {
                return Err(Error::InvalidInput(format!(
                    "a uniform tolerance on `{name}`, which is correlated with `{}`: expected correlations between normal tolerances only",
                    M::INFO.param_names()[j]
                )));
            }
        }
        self.tolerances.set(k, Some(tol));
        Ok(self)
    }

    /// ± `percent` % of the parameter's current value, normal with ±T
    /// covering 99.73 % of the parts (T = 3σ), as a model file's
    /// `tolerance: "0.3%"` is read.
    pub fn tolerance_percent(self, name: &str, percent: f64) -> Result<Self> {
        self.tolerance_spec(
            name,
            ToleranceSpec { amount: percent, percent: true, distribution: ToleranceDistribution::default() },
        )
    }

    /// A tolerance as a model file states it (absolute or percent, normal
    /// at a reliability or uniform), a percentage taken of the parameter's
    /// current value.
    pub fn tolerance_spec(self, name: &str, spec: ToleranceSpec) -> Result<Self> {
        if !(spec.amount >= 0.0 && spec.amount.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "tolerance of `{name}` is {}{}, expected a finite amount ≥ 0",
                spec.amount,
                if spec.percent { " %" } else { "" }
            )));
        }
        let value = self.param(name)?;
        if spec.percent && value == 0.0 && spec.amount > 0.0 {
            return Err(Error::InvalidInput(format!(
                "a tolerance of {}% on `{name}`, whose value is 0, is zero; expected an absolute half-width",
                spec.amount
            )));
        }
        self.tolerance(name, Tolerance::from_spec(&spec, value))
    }

    /// Correlates two toleranced parameters (−1 < ρ < 1).
    pub fn correlate(mut self, a: &str, b: &str, rho: f64) -> Result<Self> {
        let (i, j) = (M::INFO.param_index(a)?, M::INFO.param_index(b)?);
        for (k, name) in [(i, a), (j, b)] {
            if !self.tolerances.get(k).is_some_and(|t| t.half_width > 0.0) {
                return Err(Error::InvalidInput(format!(
                    "correlation of `{a}` and `{b}`: `{name}` has no tolerance, expected two toleranced parameters"
                )));
            }
        }
        if i == j || !(rho.abs() < 1.0) {
            return Err(Error::InvalidInput(format!(
                "correlation {rho} of `{a}` and `{b}`: expected two different parameters and −1 < ρ < 1"
            )));
        }
        let uniform =
            |k: usize| self.tolerances.get(k).is_some_and(|t| t.distribution == ToleranceDistribution::Uniform);
        if rho != 0.0 && (uniform(i) || uniform(j)) {
            return Err(Error::InvalidInput(format!(
                "correlation {rho} of `{a}` and `{b}`: one is uniform, expected correlations between normal tolerances only"
            )));
        }
        // What is left to fail: the correlations together are no longer
        // positive definite.
        self.tolerances.correlate(i, j, rho).map_err(|_| {
            Error::InvalidInput(format!(
                "correlation {rho} of `{a}` and `{b}`: with the study's other correlations it is not positive definite, expected a valid correlation matrix"
            ))
        })?;
        Ok(self)
    }

    /// The toleranced parameters whose interval b̄ ± T leaves the model's
    /// parameter domain (a sample there fails, and first-order statistics
    /// are not meaningful that far out): the parameter's index, the value
    /// at the end of the interval, and the condition violated there.
    pub fn tolerance_domain_violations(&self) -> Vec<(usize, f64, DomainViolation)> {
        let mut out = Vec::new();
        for k in self.tolerances.active() {
            let Some(t) = self.tolerances.get(k) else { continue };
            for sign in [-1.0, 1.0] {
                let mut b = self.params;
                b[k] += sign * t.half_width;
                if let Some(v) = self.model.parameter_domain(&b) {
                    out.push((k, b[k], v));
                    break;
                }
            }
        }
        out
    }

    /// The equilibrium near the guess, whatever its stability: read
    /// [`Equilibrium::stability`] (an unstable state is an answer, and the
    /// start of a branch, but not where the mechanism settles); for the
    /// state it settles in use [`Study::stable_equilibrium`].
    pub fn equilibrium(&self) -> Result<Equilibrium<NZ, NP>> {
        solve(&self.model, &self.guess, &self.params, self.omega, &self.settings)
    }

    /// The stable equilibrium the mechanism settles in from the guess: the
    /// equilibrium near the guess if it is stable, else the stable state
    /// reached by descending along its unstable modes
    /// ([`crate::solve::descend`]; the lowest V_eff of those found).
    /// [`Error::NoStableEquilibrium`] when there is none that way, and the
    /// solver's errors as [`Study::equilibrium`].
    ///
    /// ```
    /// use spintol::models::double_pendulum::DoublePendulum;
    /// use spintol::solve::Stability;
    /// // Above the first critical speed the hanging state is unstable ...
    /// let st = DoublePendulum::study(4.0).guess("theta1", 0.0)?.guess("theta2", 0.0)?;
    /// assert!(matches!(st.equilibrium()?.stability().verdict, Stability::Unstable { .. }));
    /// // ... and the pendulum settles on the swung-out branch.
    /// let settled = st.stable_equilibrium()?;
    /// assert_eq!(settled.stability().verdict, Stability::Stable);
    /// assert!(settled.value("theta1")?.abs() > 0.1);
    /// # Ok::<(), spintol::Error>(())
    /// ```
    pub fn stable_equilibrium(&self) -> Result<Equilibrium<NZ, NP>> {
        let eq = self.equilibrium()?;
        let verdict = self.stability_at(&eq).unwrap_or(eq.stability().verdict);
        if verdict.is_stable() {
            return Ok(eq);
        }
        let negative = verdict.negative();
        crate::solve::descend(&self.model, &eq, &self.settings)
            .into_iter()
            .next()
            .ok_or(Error::NoStableEquilibrium { omega: self.omega, negative })
    }

    /// First-order sensitivities of the equilibrium to every parameter and
    /// to Ω.
    pub fn sensitivities(&self) -> Result<Sensitivities<NZ, NP>> {
        Ok(sensitivities(&self.model, &self.equilibrium()?))
    }

    /// Exact second-order sensitivities for the named parameters (all pairs
    /// among them, with Ω).
    pub fn second_order(&self, params: &[&str]) -> Result<SecondOrder<NZ, NP>> {
        let idx = params.iter().map(|p| M::INFO.param_index(p)).collect::<Result<Vec<_>>>()?;
        let eq = self.equilibrium()?;
        let first = sensitivities(&self.model, &eq);
        Ok(second_order(&self.model, &eq, &first, &idx))
    }

    /// First- and second-order statistics of every coordinate and
    /// multiplier under the study's tolerances.
    pub fn propagate(&self) -> Result<Propagation<NZ, NP>> {
        propagate(&self.model, &self.equilibrium()?, &self.tolerances)
    }

    /// Monte Carlo of the equilibrium under the study's tolerances.
    pub fn monte_carlo(&self, mc: &McSettings) -> Result<McResult> {
        self.monte_carlo_with_progress(mc, None)
    }

    /// [`Study::monte_carlo`] with a callback `(done, total)`.
    pub fn monte_carlo_with_progress(&self, mc: &McSettings, progress: Option<Progress>) -> Result<McResult> {
        let eq = self.equilibrium()?;
        let s = sensitivities(&self.model, &eq);
        monte_carlo(&self.model, &eq, &s, &self.tolerances, mc, progress)
    }

    /// Sweeps from the study's Ω to `to` on the branch through the
    /// equilibrium near the guess: grid points, every event passed, with
    /// [`SweepOptions`] a branch switch, first-order σ along the branch
    /// under the study's tolerances and a Monte Carlo per grid point.
    pub fn sweep(&self, to: f64, options: &SweepOptions) -> Result<Sweep<NZ>> {
        self.sweep_with_progress(to, options, None)
    }

    /// [`Study::sweep`] with a callback `(grid points done, total)` for the
    /// Monte Carlo part.
    pub fn sweep_with_progress(
        &self,
        to: f64,
        options: &SweepOptions,
        progress: Option<Progress>,
    ) -> Result<Sweep<NZ>> {
        let (lo, hi) = (self.omega.min(to), self.omega.max(to));
        if let Some(mc) = &options.monte_carlo {
            mc.validate()?;
            if self.tolerances.active().is_empty() {
                return Err(Error::InvalidInput(
                    "a Monte Carlo along the sweep needs at least one toleranced parameter".into(),
                ));
            }
        }
        let mut cs = ContinuationSettings::new(lo, hi);
        // Without a step, 20 intervals of the range.
        cs.grid_step = Some(options.grid_step.unwrap_or((hi - lo) / 20.0));
        cs.newton = self.settings;
        if options.sigma || options.monte_carlo.is_some() {
            cs.tolerances = Some(self.tolerances.clone());
        }
        let mut result = sweep(&self.model, &self.guess, &self.params, (self.omega, to), cs, options.switch_branch)?;
        let tol = (options.sigma || options.monte_carlo.is_some()).then_some(&self.tolerances);
        crate::sweep::follow::fill_outputs(&self.model, &mut result, &self.params, tol, &self.settings);
        for p in &mut result.points {
            p.stability = crate::vibration::decide_at(&self.model, &p.z, &self.params, p.omega, p.stability);
        }
        if let Some(mc) = &options.monte_carlo {
            result.monte_carlo = self.monte_carlo_per_point(&result.points, mc, progress);
        }
        Ok(result)
    }

    /// A Monte Carlo at each grid point of a sweep, each from the point's
    /// equilibrium: the grid points in parallel (the settings' threads), each
    /// point's samples on one thread (no threads started per point), in grid
    /// order and independent of the thread count (every point's samples come
    /// from the settings' seed).
    fn monte_carlo_per_point(
        &self,
        points: &[crate::sweep::BranchPoint<NZ>],
        mc: &McSettings,
        progress: Option<Progress>,
    ) -> Vec<Result<McResult>> {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let threads = crate::stats::monte_carlo::thread_count(mc.threads);
        let one = McSettings { threads: 1, ..mc.clone() };
        let total = points.len();
        let slots: Vec<std::sync::Mutex<Option<Result<McResult>>>> =
            (0..total).map(|_| std::sync::Mutex::new(None)).collect();
        let (next, done) = (AtomicUsize::new(0), AtomicUsize::new(0));
        std::thread::scope(|scope| {
            for _ in 0..threads.clamp(1, total.max(1)) {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= total {
                        break;
                    }
                    let mut s = self.clone();
                    s.omega = points[i].omega;
                    s.guess = points[i].z;
                    let r = s.monte_carlo(&one);
                    *slots[i].lock().expect("one writer per slot") = Some(r);
                    let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if let Some(f) = progress {
                        f(d, total);
                    }
                });
            }
        });
        slots.into_iter().map(|m| m.into_inner().expect("no panics").expect("every point was run")).collect()
    }

    /// Every critical speed in `lo..=hi` on the branch through the guess
    /// at Ω = lo. When the guess is an equilibrium at every Ω (a state at
    /// rest, for instance a hanging arm with its collar at the spring's free
    /// position, or [`Study::with_rest_guess`]), the speeds are cross-checked
    /// against the linearized eigenproblem K φ = Ω² G φ about it.
    ///
    /// ```
    /// use spintol::models::double_pendulum::DoublePendulum;
    /// let found = DoublePendulum::study(0.0).with_rest_guess()?.critical_speeds(0.5..=9.0)?;
    /// assert_eq!(found.linearized.as_ref().map(Vec::len), Some(2));
    /// # Ok::<(), spintol::Error>(())
    /// ```
    pub fn critical_speeds(&self, range: RangeInclusive<f64>) -> Result<CriticalSearch<NZ>> {
        find_critical_speeds(&self.model, &self.guess, &self.params, range.into_inner(), &self.settings)
    }

    /// The critical speeds Ω > 0 of the linearized problem K φ = Ω² G φ
    /// about the guess, ascending, when the guess is an equilibrium at every
    /// Ω with a Jacobian of the form K − Ω² G and K positive definite on the
    /// constraints' null space ([`Error::NotARestState`] says which fails).
    pub fn linearized_critical_speeds(&self) -> Result<Vec<f64>> {
        crate::sweep::critical::critical_speeds(&self.model, &self.guess, &self.params)
    }

    /// The study with its guess at the state at rest: every coordinate q = 0
    /// and the multipliers λ that balance the loads there (least squares of
    /// Π(0, λ) = 0 at the study's Ω, exact when q = 0 is an equilibrium).
    /// An error ([`Error::NotARestState`]) if q = 0 does not close the
    /// constraints or is no equilibrium at the study's Ω.
    pub fn with_rest_guess(mut self) -> Result<Self> {
        self.guess = crate::sweep::critical::rest_state(&self.model, &self.params, self.omega)?;
        Ok(self)
    }

    /// Where `output` meets ±`half_width` at `reliability` along `sweep`
    /// (this study's [`Study::sweep`] with σ): the speed windows where its
    /// first-order σ is at most T/k (edges refined by bisection with solves,
    /// [`crate::design::speed_windows`]), the least σ on the traced branch
    /// (refined between the grid point of least σ and its neighbours), and
    /// the windows that include grid points where the branch is not
    /// stable.
    pub fn spec_windows(
        &self,
        sweep: &crate::sweep::follow::Sweep<NZ>,
        output: &str,
        half_width: f64,
        reliability: f64,
    ) -> Result<crate::design::SpecReport> {
        use crate::design::{LeastSigma, UnstableInWindow};
        let r = M::INFO.response(output)?;
        if !(half_width > 0.0 && half_width.is_finite() && (0.01..1.0).contains(&reliability)) {
            return Err(Error::InvalidInput(format!(
                "a spec ±{half_width} at {reliability}: expected a positive, finite half-width and a reliability in [0.01, 1)"
            )));
        }
        let allowed = half_width / crate::stats::sigmas_for(reliability);
        let grid = &sweep.points;
        let pts: Vec<(f64, [f64; NZ])> = grid.iter().map(|p| (p.omega, p.z)).collect();
        let windows = crate::design::speed_windows(
            &self.model,
            &pts,
            &self.params,
            &self.tolerances,
            r,
            allowed,
            &self.settings,
        )?;
        let sig: Vec<(usize, f64)> = match r {
            crate::model::Response::Z(i) => {
                grid.iter().enumerate().filter_map(|(j, p)| p.sigma.map(|s| (j, s[i]))).collect()
            }
            crate::model::Response::Output(k) => sweep
                .output_sigmas
                .iter()
                .enumerate()
                .filter_map(|(j, row)| row.get(k).copied().flatten().map(|s| (j, s)))
                .collect(),
        };
        let least_sigma = match sig.iter().copied().min_by(|x, y| x.1.total_cmp(&y.1)) {
            None => LeastSigma::Unknown,
            Some((_, 0.0)) => {
                let zeros = sig.iter().filter(|x| x.1 == 0.0).map(|x| grid[x.0].omega);
                let (from, to) = zeros.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), w| (a.min(w), b.max(w)));
                LeastSigma::ZeroOver { from, to }
            }
            Some((i, s0)) => {
                let (j0, j1) = (i.saturating_sub(1), (i + 1).min(grid.len() - 1));
                let (x0, x1) = (grid[j0].omega.min(grid[j1].omega), grid[j0].omega.max(grid[j1].omega));
                let start = if grid[j0].omega <= grid[j1].omega { j0 } else { j1 };
                let local = Study { omega: x0, guess: grid[start].z, ..self.clone() };
                match (x1 > x0).then(|| local.min_sigma_speed(output, x0..=x1, 20)) {
                    Some(Ok(m)) if !m.identically_zero && m.sigma <= s0 => {
                        LeastSigma::Refined { omega: m.omega, sigma: m.sigma }
                    }
                    _ => LeastSigma::AtGridPoint { omega: grid[i].omega, sigma: s0 },
                }
            }
        };
        let unstable = windows
            .windows
            .iter()
            .filter_map(|&w| {
                let bad: Vec<f64> = grid
                    .iter()
                    .filter(|p| {
                        p.omega >= w.0 && p.omega <= w.1 && !matches!(p.stability, crate::solve::Stability::Stable)
                    })
                    .map(|p| p.omega)
                    .collect();
                Some(UnstableInWindow { window: w, from: *bad.first()?, to: *bad.last()? })
            })
            .collect();
        Ok(crate::design::SpecReport { sigma_allowed: allowed, windows, least_sigma, unstable })
    }

    /// The scatter of the critical speeds of `found` (a
    /// [`Study::critical_speeds`] search, which records its range and start)
    /// under the study's tolerances: each speed's exact gradient in the
    /// parameters, its first-order σ and, with `samples`, the speed
    /// recomputed at parameter draws ([`crate::design::critical_scatter`]).
    pub fn critical_scatter(
        &self,
        found: &CriticalSearch<NZ>,
        samples: Option<crate::design::SpeedSamples>,
    ) -> Result<Vec<crate::design::SpeedScatter<NP>>> {
        crate::design::critical_scatter(&self.model, found, &self.params, &self.tolerances, samples, &self.settings)
    }

    /// The scatter of the zero-sensitivity speeds of `found` (this study's
    /// [`Study::zero_sensitivity_speeds`] of ∂`output`/∂`param`) under the
    /// study's tolerances ([`crate::design::zero_scatter`]).
    pub fn zero_scatter(
        &self,
        found: &ZeroSearch<NZ>,
        output: &str,
        param: &str,
        samples: Option<crate::design::SpeedSamples>,
    ) -> Result<Vec<crate::design::SpeedScatter<NP>>> {
        let (r, k) = (M::INFO.response(output)?, M::INFO.param_index(param)?);
        crate::design::zero_scatter(&self.model, found, &self.params, r, k, &self.tolerances, samples, &self.settings)
    }

    /// Every Ω in `lo..=hi` where ∂`output`/∂`param` = 0 on the branch
    /// through the guess at Ω = lo (a speed at which the tolerance of
    /// `param` does not act on `output` to first order). `samples` is the
    /// initial number of bracketing intervals (refined adaptively).
    pub fn zero_sensitivity_speeds(
        &self,
        output: &str,
        param: &str,
        range: RangeInclusive<f64>,
        samples: usize,
    ) -> Result<ZeroSearch<NZ>> {
        let (r, k) = (M::INFO.response(output)?, M::INFO.param_index(param)?);
        let range = range.into_inner();
        zero_sensitivity_speeds(&self.model, &self.guess, &self.params, range, r, k, samples, &self.settings)
    }

    /// The value of the parameters `adjust` at which ∂`output`/∂`param`
    /// vanishes at the study's Ω ([`crate::design::place`]; `range`, a
    /// range `lo..=hi` of the adjusted parameter's values, brackets a single
    /// adjusted parameter). The study with the new design is
    /// `study.clone()` with `params` set to the result's `params`.
    ///
    /// ```
    /// use spintol::models::governor::Governor;
    /// // The arm length L that makes the collar position insensitive to the ball mass at 10 rad/s.
    /// let p = Governor::study(10.0).place("d", "m_ball", &["L"], None)?;
    /// assert!((p.adjusted[0].after - 0.12533).abs() < 1e-4);
    /// # Ok::<(), spintol::Error>(())
    /// ```
    pub fn place(
        &self,
        output: &str,
        param: &str,
        adjust: &[&str],
        range: Option<RangeInclusive<f64>>,
    ) -> Result<crate::design::Placement<NZ, NP>> {
        let range = range.map(RangeInclusive::into_inner);
        let (r, k) = (M::INFO.response(output)?, M::INFO.param_index(param)?);
        let adj = adjust.iter().map(|p| M::INFO.param_index(p)).collect::<Result<Vec<_>>>()?;
        let options = crate::design::PlaceOptions { range, ..Default::default() };
        crate::design::place(&self.model, &self.guess, &self.params, self.omega, r, k, &adj, &options)
    }

    /// The loosest tolerances on `params` (by name; all the study's
    /// toleranced parameters if empty) that keep `output` within ±`spec` at
    /// `reliability` at the study's Ω, with `options`' costs, bounds and
    /// method, by name ([`crate::design::allocate`]): each parameter keeps
    /// its current tolerance's distribution (normal at 99.73 % if it has
    /// none); the study's tolerances on the other parameters are held and
    /// keep their share of the spec.
    pub fn allocate(
        &self,
        output: &str,
        spec: f64,
        reliability: f64,
        params: &[&str],
        options: &crate::design::AllocateOptions,
    ) -> Result<crate::design::Allocation<NP>> {
        let r = M::INFO.response(output)?;
        let params = if params.is_empty() {
            self.tolerances.active()
        } else {
            params.iter().map(|p| M::INFO.param_index(p)).collect::<Result<Vec<_>>>()?
        };
        if params.is_empty() {
            return Err(Error::InvalidInput(
                "allocation needs parameters: name them, or give the study tolerances".into(),
            ));
        }
        let mut settings = options.resolve::<NP>(&M::INFO, &params)?;
        for &k in &params {
            if let Some(t) = self.tolerances.get(k) {
                settings.distributions[k] = t.distribution;
            }
        }
        // The study's other tolerances keep their share of the spec.
        settings.held = self.tolerances.clone();
        crate::design::allocate(&self.model, &self.equilibrium()?, r, spec, reliability, &settings)
    }

    /// The speed in `lo..=hi` where the combined first-order σ of `output`
    /// under the study's tolerances is least, on the branch through the
    /// guess at Ω = lo.
    pub fn min_sigma_speed(&self, output: &str, range: RangeInclusive<f64>, samples: usize) -> Result<MinSigma> {
        let r = M::INFO.response(output)?;
        let range = range.into_inner();
        min_sigma_speed(&self.model, &self.guess, &self.params, range, r, &self.tolerances, samples, &self.settings)
    }

    /// The rate of defects `response` beyond one spec limit under the
    /// study's tolerances, by FORM and SORM at the design point (the most
    /// probable defect), and importance sampling about it with `samples`
    /// re-solves (0 for none): for rates far below what plain Monte Carlo
    /// resolves. See [`crate::stats::defects`].
    ///
    /// ```
    /// use spintol::{models::governor::Governor, Limit, Study};
    /// let st = Study::new(Governor, 10.0).model_tolerances();
    /// let d0 = st.equilibrium()?.value("r_ball")?;
    /// let rate = st.defect_rate("r_ball", Limit::Above(d0 + 0.002), 2000, 1)?;
    /// assert!(rate.design.beta > 4.0 && rate.form < 1e-4);
    /// let is = rate.importance.as_ref().unwrap();
    /// assert!((is.probability - rate.sorm.hohenbichler.unwrap()).abs() < 4.0 * is.standard_error + 0.05 * is.probability);
    /// # Ok::<(), spintol::Error>(())
    /// ```
    pub fn defect_rate(
        &self,
        response: &str,
        limit: crate::stats::defects::Limit,
        samples: usize,
        seed: u64,
    ) -> Result<crate::stats::defects::DefectRate> {
        let r = M::INFO.response(response)?;
        let eq = self.equilibrium()?;
        crate::stats::defects::defect_rate(&self.model, &eq, &self.tolerances, &self.settings, r, limit, samples, seed)
    }

    /// Both sides of a spec [lo, hi] on `response` ([`Study::defect_rate`]
    /// for each limit given; importance sampling with `samples` re-solves
    /// per side). A limit more than 37.5 σ away is listed in
    /// `beyond_reach` with its rate, 0 (or 1 where the nominal design is
    /// itself beyond it), not an error.
    pub fn spec_defects(
        &self,
        response: &str,
        lo: Option<f64>,
        hi: Option<f64>,
        samples: usize,
        seed: u64,
    ) -> Result<crate::stats::defects::SpecDefects> {
        use crate::stats::defects::Limit;
        if let (Some(l), Some(h)) = (lo, hi) {
            if !(l < h) {
                return Err(Error::InvalidInput(format!("spec [{l}, {h}] of `{response}`: expected LO < HI")));
            }
        }
        if lo.is_none() && hi.is_none() {
            return Err(Error::InvalidInput(format!("a spec of `{response}` needs a lower or an upper limit")));
        }
        let mut beyond_reach = Vec::new();
        let mut side = |l: Option<f64>, limit: fn(f64) -> Limit, seed: u64| -> Result<_> {
            let Some(v) = l else { return Ok(None) };
            match self.defect_rate(response, limit(v), samples, seed) {
                Err(Error::NoDesignPoint {
                    reason: crate::error::DesignPointFailure::BeyondReach { origin_defective, .. },
                    ..
                }) => {
                    beyond_reach.push((limit(v), if origin_defective { 1.0 } else { 0.0 }));
                    Ok(None)
                }
                r => r.map(Some),
            }
        };
        let lower = side(lo, Limit::Below, seed)?;
        let upper = side(hi, Limit::Above, seed.wrapping_add(1))?;
        Ok(crate::stats::defects::SpecDefects { lower, upper, beyond_reach })
    }

    /// [`Study::spec_defects`] for a spec ±`half_width` about the
    /// response's nominal value (a model file's `spec:`).
    pub fn spec_defects_within(
        &self,
        response: &str,
        half_width: f64,
        samples: usize,
        seed: u64,
    ) -> Result<crate::stats::defects::SpecDefects> {
        if !(half_width > 0.0 && half_width.is_finite()) {
            return Err(Error::InvalidInput(format!(
                "a spec ±{half_width} of `{response}`: expected a positive, finite half-width"
            )));
        }
        let y0 = self.equilibrium()?.value(response)?;
        self.spec_defects(response, Some(y0 - half_width), Some(y0 + half_width), samples, seed)
    }

    /// First-order and total Sobol indices of `response` under the study's
    /// (independent) tolerances: in closed form for the quadratic model of
    /// the exact derivatives, and sampled over `n` base points of a
    /// scrambled Sobol design (n(d + 2) re-solves, d the toleranced
    /// parameters) with bootstrap intervals, beside the first-order
    /// variance shares.
    pub fn sobol_indices(
        &self,
        response: &str,
        n: usize,
        seed: u64,
    ) -> Result<crate::stats::global::GlobalSensitivity> {
        let r = M::INFO.response(response)?;
        let eq = self.equilibrium()?;
        crate::stats::global::global_sensitivity(&self.model, &eq, &self.tolerances, &self.settings, r, n, seed)
    }
}
