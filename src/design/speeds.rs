//! Derived speeds under the tolerances: how zero-sensitivity, critical and
//! fold speeds move with every parameter (implicit function theorem, the
//! crossing of a simple zero eigenvalue, the fold condition), their σ, and
//! the windows of speed in which an output meets its spec.

use crate::error::{Error, NoDerivativeReason, NonFiniteAt, NotRestReason, Result, ZeroSpeedFailure};
use crate::model::{Response, ScalarResidual};
use crate::solve::{solve, Settings};
use crate::stats::Tolerances;

/// dΩ₀/db_k for every parameter at a zero-sensitivity speed Ω₀ of
/// ∂Y/∂b_param of the response `output` (an entry of z or an output), by
/// the implicit function theorem on
/// h(Ω, b) = ∂Y/∂B = 0: dΩ₀/db_k = −(∂²Y/∂B∂b_k) / (∂²Y/∂B∂Ω), all exact
/// second-order sensitivities at (z0 near Ω₀, b).
///
/// ```
/// use spintol::design::zero_speed_gradient;
/// use spintol::models::governor::Governor;
/// use spintol::solve::Settings;
/// use spintol::Model;
/// // The ball-mass zero of the collar position d (index 0; m_ball is parameter 5).
/// let zs = Governor::study(1.0).zero_sensitivity_speeds("d", "m_ball", 1.0..=14.0, 20)?;
/// let w0 = zs.speeds[0].omega;
/// let d = spintol::Response::Z(0);
/// let g = zero_speed_gradient(&Governor, &zs.speeds[0].z, &Governor::NOMINAL, w0, d, 5, &Settings::default())?;
/// // Ω₀ = √(g / (L cos θ₀)) with θ₀ independent of L: dΩ₀/dL = −Ω₀/(2L).
/// assert!((g[0] + w0 / (2.0 * 0.16)).abs() < 1e-8 * w0);
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn zero_speed_gradient<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    output: Response,
    param: usize,
    settings: &Settings,
) -> Result<[f64; NP]> {
    let all: Vec<usize> = (0..NP).collect();
    let (_, _, so) = crate::sweep::zero::sens_at(m, b, z0, omega0, &all, settings)?;
    let slope = so.cross_omega(output)[param];
    let row = so.hessian(output)[param];
    let gmax = row.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    if !(slope.abs() > 1e-12 * gmax) || !slope.is_finite() || row.iter().any(|x| !x.is_finite()) {
        return Err(Error::NoDerivative { reason: NoDerivativeReason::DoubleZero { slope, omega: omega0 } });
    }
    Ok(std::array::from_fn(|k| -row[k] / slope))
}

/// The zero-sensitivity speed of ∂z_output/∂b_param nearest `omega0` at
/// parameters `b` (Newton in Ω on the exact ∂²Y/∂B∂Ω from the equilibrium
/// near `z0`; steps limited to 10 % of Ω): what a Monte Carlo of the speed
/// recomputes per sample.
pub fn zero_speed_near<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    output: Response,
    param: usize,
    settings: &Settings,
) -> Result<f64> {
    let mut w = omega0;
    let mut z = *z0;
    for _ in 0..40 {
        let (e, s, so) = crate::sweep::zero::sens_at(m, b, &z, w, &[param], settings)?;
        z = e.z;
        let (g, dg) = (s.gradient(output)[param], so.cross_omega(output)[param]);
        if !(dg != 0.0 && dg.is_finite() && g.is_finite()) {
            return Err(Error::NoZeroSpeedNear {
                omega: omega0,
                reason: ZeroSpeedFailure::NoStep { slope: dg, omega: w },
            });
        }
        let step = (g / dg).clamp(-0.1 * w.abs().max(0.1), 0.1 * w.abs().max(0.1));
        w -= step;
        if step.abs() <= 1e-13 * w.abs().max(1e-3) {
            return Ok(w);
        }
    }
    Err(Error::NoZeroSpeedNear { omega: omega0, reason: ZeroSpeedFailure::Unsettled { iterations: 40, last: w } })
}

/// dΩ_c/db_k for every parameter at a critical speed Ω_c of the rest state
/// `z_rest` (an equilibrium at every Ω, as for [`crate::sweep::critical`]).
///
/// At Ω_c the symmetric KKT matrix J has a simple zero eigenvalue with unit
/// eigenvector v; along the rest state it stays singular where
/// vᵀ (dJ/db_k) v + vᵀ (∂J/∂Ω) v dΩ_c = 0, with dJ/db_k = ∂J/∂b_k +
/// ∂J/∂z [dz_rest/db_k] (the rest state's own dependence on b, from the
/// solve at Ω = 0). So dΩ_c/db_k = −vᵀ(dJ/db_k)v / vᵀ(∂J/∂Ω)v, from the
/// generated second derivatives. Errors: a repeated (or not isolated) zero
/// eigenvalue ([`Error::NoDerivative`]).
///
/// ```
/// use spintol::design::critical_speed_gradient;
/// use spintol::models::bead_on_hoop::BeadOnHoop;
/// use spintol::Model;
/// let b = BeadOnHoop::NOMINAL; // R, m, g
/// let wc = (b[2] / b[0]).sqrt();
/// let d = critical_speed_gradient(&BeadOnHoop, &[0.0], &b, wc)?;
/// assert!((d[0] + wc / (2.0 * b[0])).abs() < 1e-12 * wc); // dΩ_c/dR = −Ω_c/(2R)
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn critical_speed_gradient<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z_rest: &[f64; NZ],
    b: &[f64; NP],
    omega_c: f64,
) -> Result<[f64; NP]> {
    // The rest state's dependence on b: J(0) dz/db = −F_b at Ω = 0, where J
    // is regular (the rest state is stable at rest).
    let mut j0 = [[0.0; NZ]; NZ];
    m.jacobian(z_rest, b, 0.0, &mut j0);
    let scale = crate::linalg::max_abs(0.0, j0.as_flattened()).max(1e-300);
    let mut f = [0.0; NZ];
    for w in [0.0, omega_c] {
        m.residual(z_rest, b, w, &mut f);
        if let Some(i) = f.iter().position(|x| !(x.abs() <= 1e-9 * scale)) {
            return Err(Error::NotARestState {
                reason: NotRestReason::NotAnEquilibrium { omega: w, residual: f[i], equation: i },
            });
        }
    }
    let lu0 =
        crate::linalg::Lu::factor(&j0).map_err(|_| Error::NotARestState { reason: NotRestReason::SingularAtRest })?;
    let mut fb = [[0.0; NP]; NZ];
    m.d_params(z_rest, b, 0.0, &mut fb);
    let dz_db: Vec<[f64; NZ]> = (0..NP).map(|k| lu0.solve(&std::array::from_fn(|i| -fb[i][k]))).collect();
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z_rest, b, omega_c, &mut j);
    let v = simple_null_vector(&j, &magnitude(m, z_rest, b, omega_c), omega_c)?;
    let dot = |a: &[f64; NZ], c: &[f64; NZ]| -> f64 { (0..NZ).map(|i| a[i] * c[i]).sum() };
    let mut jw_v = [0.0; NZ];
    m.d2_zw(z_rest, b, omega_c, &v, &mut jw_v);
    let denom = dot(&v, &jw_v);
    let size = jw_v.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    if !(denom.abs() > 1e-10 * size) || !denom.is_finite() {
        return Err(Error::NoDerivative { reason: NoDerivativeReason::NoCrossing { slope: denom, omega: omega_c } });
    }
    let mut jb_v = [[0.0; NP]; NZ];
    m.d2_zp(z_rest, b, omega_c, &v, &mut jb_v);
    let mut jz = [0.0; NZ];
    Ok(std::array::from_fn(|k| {
        m.d2_zz(z_rest, b, omega_c, &dz_db[k], &v, &mut jz);
        let num: f64 = (0..NZ).map(|i| v[i] * (jb_v[i][k] + jz[i])).sum();
        -num / denom
    }))
}

/// σ of a derived quantity with gradient `grad` under `tol`, first order:
/// √(gradᵀ C grad), computed in units of the largest term g_i σ_i so that
/// huge tolerances do not overflow; an error if σ is not finite even so.
pub fn speed_sigma<const NP: usize>(grad: &[f64; NP], tol: &Tolerances<NP>) -> Result<f64> {
    let s: [f64; NP] = std::array::from_fn(|k| if tol.sigma(k) > 0.0 { grad[k] * tol.sigma(k) } else { 0.0 });
    let m = s.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
    if m == 0.0 {
        return Ok(0.0);
    }
    let mut v = 0.0;
    for i in 0..NP {
        for j in 0..NP {
            if s[i] != 0.0 && s[j] != 0.0 {
                v += (s[i] / m) * tol.correlation(i, j) * (s[j] / m);
            }
        }
    }
    let sigma = m * v.max(0.0).sqrt();
    if !sigma.is_finite() {
        return Err(Error::Overflow {
            quantity: "the σ of the speed (its gradient times the tolerances' σ)",
            parameter: None,
        });
    }
    Ok(sigma)
}

/// `n` plain random parameter vectors under `tol` around `b`, from `seed`,
/// drawn as the Monte Carlo draws them (standardized inputs — N(0, 1), or
/// U(−1, 1) for a uniform tolerance — mixed by the Cholesky factor of the
/// correlation matrix, then scaled by σ or the half-width): for Monte Carlo
/// of derived quantities such as critical and zero speeds.
pub fn draw_parameters<const NP: usize>(
    tol: &Tolerances<NP>,
    b: &[f64; NP],
    n: usize,
    seed: u64,
) -> Result<Vec<[f64; NP]>> {
    use rand::SeedableRng;
    if n > 10_000_000 {
        return Err(Error::InvalidInput(format!("at most 10 000 000 parameter draws, got {n}")));
    }
    if tol.active().is_empty() {
        return Err(Error::InvalidInput("drawing parameters needs at least one toleranced parameter".into()));
    }
    let map = crate::stats::Standardized::new(tol)?;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut xi = vec![0.0; map.active.len()];
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        map.draw(&mut rng, &mut xi);
        out.push(map.params(b, &xi));
    }
    Ok(out)
}

/// dΩ_f/db_k for every parameter at a fold (turning point) of a branch at
/// (z, Ω): there J has a simple zero eigenvalue with unit eigenvector v
/// (J is symmetric, so v is also the left null vector), and differentiating
/// F(z, b, Ω) = 0 along the fold gives vᵀ F_b db + vᵀ F_Ω dΩ = 0, so
/// dΩ_f/db_k = −vᵀ ∂F/∂b_k / vᵀ ∂F/∂Ω. Errors where vᵀ ∂F/∂Ω vanishes (a
/// pitchfork or transcritical point, whose speed the formula does not
/// give) or the zero eigenvalue is not simple.
pub fn fold_speed_gradient<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> Result<[f64; NP]> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, omega, &mut j);
    let v = simple_null_vector(&j, &magnitude(m, z, b, omega), omega)?;
    let mut fw = [0.0; NZ];
    m.d_omega(z, b, omega, &mut fw);
    let mut fb = [[0.0; NP]; NZ];
    m.d_params(z, b, omega, &mut fb);
    let denom: f64 = (0..NZ).map(|i| v[i] * fw[i]).sum();
    let size = (0..NZ).fold(0.0_f64, |a, i| a.max(fw[i].abs()));
    if !(denom.abs() > 1e-8 * size) {
        return Err(Error::NoDerivative { reason: NoDerivativeReason::NotAFold { omega } });
    }
    Ok(std::array::from_fn(|k| -(0..NZ).map(|i| v[i] * fb[i][k]).sum::<f64>() / denom))
}

/// The unit null vector of the symmetric J with a simple zero eigenvalue:
/// zero relative to the largest eigenvalue and to the magnitudes `mag` of
/// the terms summed into J (a 1 × 1 J that vanishes is singular, although
/// it is its own largest eigenvalue).
fn simple_null_vector<const NZ: usize>(j: &[[f64; NZ]; NZ], mag: &[[f64; NZ]; NZ], omega: f64) -> Result<[f64; NZ]> {
    let jm = nalgebra::DMatrix::from_fn(NZ, NZ, |r, c| 0.5 * (j[r][c] + j[c][r]));
    let eig = nalgebra::SymmetricEigen::new(jm);
    let order = crate::linalg::order_by(&eig.eigenvalues.iter().map(|e| e.abs()).collect::<Vec<_>>());
    let terms = crate::linalg::max_abs(0.0, mag.as_flattened());
    let scale = eig.eigenvalues.amax().max(terms).max(1e-300);
    let smallest = eig.eigenvalues[order[0]].abs();
    let second = if NZ > 1 { eig.eigenvalues[order[1]].abs() } else { scale };
    if smallest > 1e-6 * scale {
        return Err(Error::NoDerivative { reason: NoDerivativeReason::NotSingular { omega, smallest, scale } });
    }
    if second <= 1e-6 * scale {
        return Err(Error::NoDerivative { reason: NoDerivativeReason::RepeatedZero { omega } });
    }
    Ok(std::array::from_fn(|i| eig.eigenvectors[(i, order[0])]))
}

/// Where an output stays within its spec along a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedWindows {
    /// The Ω intervals, ascending, in which the first-order σ of the output
    /// is at most the allowed σ (T_Y / k_Y): ±T_Y holds at the reliability.
    pub windows: Vec<(f64, f64)>,
    /// The speeds where σ crosses the allowed σ (each refined by bisection
    /// to 1e-10 relative).
    pub crossings: Vec<f64>,
    /// Intervals of the branch that could not be judged (it turned back
    /// between two points, or a refining solve failed).
    pub unresolved: Vec<(f64, f64)>,
}

/// The speed windows of output `output` along the traced branch `points`
/// (Ω and z in trace order, as [`crate::sweep::Sweep::points`] holds them):
/// σ under `tol` at every point, each change of the sign of σ − σ_allowed
/// between neighbours refined by bisection with equilibrium solves from the
/// nearer point.
///
/// ```
/// use spintol::design::speed_windows;
/// use spintol::models::governor::Governor;
/// use spintol::stats::Tolerances;
/// use spintol::sweep::SweepOptions;
/// use spintol::Response;
/// let st = Governor::study(1.0).model_tolerances();
/// let sweep = st.sweep(14.0, &SweepOptions::grid(0.5))?;
/// let pts: Vec<_> = sweep.points.iter().map(|p| (p.omega, p.z)).collect();
/// // d within ±0.2 mm at 99.73 %: σ(d) ≤ 0.2 mm / 3.
/// let w = speed_windows(&Governor, &pts, st.params(), st.tolerances(), Response::Z(0), 0.2e-3 / 3.0, st.settings())?;
/// assert_eq!(w.windows.len(), 1); // around the least-σ speed near 8 rad/s
/// assert!(w.windows[0].0 < 8.0 && w.windows[0].1 > 8.0);
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn speed_windows<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    points: &[(f64, [f64; NZ])],
    b: &[f64; NP],
    tol: &Tolerances<NP>,
    output: Response,
    sigma_allowed: f64,
    settings: &Settings,
) -> Result<SpeedWindows> {
    let valid = match output {
        Response::Z(i) => i < NZ,
        Response::Output(k) => k < M::OUTPUTS.len(),
    };
    if !(valid && sigma_allowed > 0.0 && sigma_allowed.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "speed windows need a valid output and a positive allowed σ, got {output:?} and {sigma_allowed}"
        )));
    }
    let active = tol.active();
    if active.is_empty() {
        return Err(Error::InvalidInput("speed windows need at least one toleranced parameter".into()));
    }
    let cov = tol.covariance();
    let sigma_at = |z: &[f64; NZ], w: f64| -> Option<([f64; NZ], f64)> {
        let e = solve(m, z, b, w, settings).ok()?;
        let s = crate::sensitivity::sensitivities_to(m, &e, &active);
        let g = s.gradient(output);
        // An output without a derivative here is a gap, like a failed solve.
        let sigma = crate::stats::propagate::first_order_sigma::<1, NP>(&[*g], &cov)[0];
        sigma.is_finite().then_some((e.z, sigma))
    };
    let mut vals: Vec<(f64, [f64; NZ], f64)> = Vec::new();
    let mut out = SpeedWindows { windows: Vec::new(), crossings: Vec::new(), unresolved: Vec::new() };
    // A point whose re-solve fails is a gap: the pair around it is not judged.
    let mut gaps: Vec<usize> = Vec::new();
    for (w, z) in points {
        match sigma_at(z, *w) {
            Some((z, s)) => vals.push((*w, z, s)),
            None => gaps.push(vals.len()),
        }
    }
    if vals.is_empty() {
        return Ok(out);
    }
    let inside = |s: f64| s <= sigma_allowed;
    // Pieces monotone in Ω; a pair that cannot be judged closes the open
    // window at its first point and opens one at its second if inside.
    let mut open: Option<f64> = inside(vals[0].2).then_some(vals[0].0);
    let mut dir = 0.0;
    for (pi, pair) in vals.windows(2).enumerate() {
        let (a, c) = (&pair[0], &pair[1]);
        let d = (c.0 - a.0).signum();
        let gap = gaps.contains(&(pi + 1));
        if d == 0.0 {
            continue;
        }
        let unresolved = |open: &mut Option<f64>, out: &mut SpeedWindows| {
            out.unresolved.push((a.0.min(c.0), a.0.max(c.0)));
            if let Some(s0) = open.take() {
                out.windows.push((s0.min(a.0), s0.max(a.0)));
            }
            if inside(c.2) {
                *open = Some(c.0);
            }
        };
        if (dir != 0.0 && d != dir) || gap {
            dir = d;
            unresolved(&mut open, &mut out);
            continue;
        }
        dir = d;
        if inside(a.2) == inside(c.2) {
            continue;
        }
        // Bisection on σ(Ω) − σ_allowed, each solve from the inside end's
        // equilibrium; σ is continuous along a branch, so at the end both
        // ends' σ must meet at the allowed σ, else the pair spans a jump
        // between branches (a branch switch) and is not judged.
        let a_in = inside(a.2);
        let (mut lo, mut hi) = (a.0, c.0);
        let (mut z_lo, mut z_hi) = (a.1, c.1);
        let (mut s_lo, mut s_hi) = (a.2, c.2);
        let mut ok = true;
        for _ in 0..80 {
            if (hi - lo).abs() <= 1e-10 * lo.abs().max(hi.abs()).max(1e-3) {
                break;
            }
            let mid = 0.5 * (lo + hi);
            match sigma_at(&z_lo, mid).or_else(|| sigma_at(&z_hi, mid)) {
                Some((zm, sm)) => {
                    if inside(sm) == a_in {
                        (lo, z_lo, s_lo) = (mid, zm, sm);
                    } else {
                        (hi, z_hi, s_hi) = (mid, zm, sm);
                    }
                }
                None => {
                    ok = false;
                    break;
                }
            }
        }
        if !ok || (s_lo - s_hi).abs() > 1e-3 * sigma_allowed {
            unresolved(&mut open, &mut out);
            continue;
        }
        let x = 0.5 * (lo + hi);
        out.crossings.push(x);
        if a_in {
            if let Some(s0) = open.take() {
                out.windows.push((s0.min(x), s0.max(x)));
            }
        } else {
            open = Some(x);
        }
    }
    if let (Some(s), Some(last)) = (open, vals.last()) {
        out.windows.push((s.min(last.0), s.max(last.0)));
    }
    for w in &mut out.windows {
        *w = (w.0.min(w.1), w.0.max(w.1));
    }
    crate::linalg::sort_by_f64(&mut out.windows, |x| x.0);
    out.crossings.sort_by(f64::total_cmp);
    Ok(out)
}

/// How a derived speed's gradient in the parameters is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SpeedKind {
    /// A critical speed of K φ = Ω² G φ about a state at rest: the crossing
    /// of the KKT matrix's simple zero eigenvalue ([`critical_speed_gradient`]);
    /// samples recompute the eigenproblem.
    Linearized,
    /// A pitchfork or transcritical point of the traced branch on a state
    /// at rest whose KKT matrix is not K − Ω² G (a rate not proportional to
    /// Ω): the same crossing; samples recompute it by Newton on the
    /// critical eigenvalue.
    TracedCritical(crate::sweep::BifurcationKind),
    /// A fold of the traced branch: the fold condition
    /// ([`fold_speed_gradient`]); no samples.
    Fold,
    /// A speed where ∂Y/∂B vanishes: the implicit function theorem
    /// ([`zero_speed_gradient`]); samples recompute it by Newton in Ω.
    ZeroSensitivity,
}

impl SpeedKind {
    /// How the gradient was obtained, in words.
    pub fn method(&self) -> String {
        match self {
            SpeedKind::Linearized => {
                "crossing of the KKT matrix's zero eigenvalue at the rest state (exact second derivatives)".into()
            }
            SpeedKind::TracedCritical(k) => format!(
                "{} of the traced branch on a state at rest: crossing of the KKT matrix's zero eigenvalue (exact second derivatives)",
                k.label()
            ),
            SpeedKind::Fold => {
                "fold condition ψᵀF_b db + ψᵀF_Ω dΩ = 0 (no Monte Carlo: only linearized speeds are recomputed)".into()
            }
            SpeedKind::ZeroSensitivity => {
                "implicit function theorem on ∂Y/∂B = 0 (exact second-order sensitivities)".into()
            }
        }
    }
}

/// Largest number of parameter samples of a speed scatter (each re-solves
/// the speed).
pub const MAX_SPEED_SAMPLES: usize = 100_000;

/// A Monte Carlo of a derived speed: `samples` parameter draws
/// ([`draw_parameters`], from `seed`), the speed recomputed at each.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SpeedSamples {
    /// Number of draws (1 to [`MAX_SPEED_SAMPLES`]).
    pub samples: usize,
    /// Seed of the draws.
    pub seed: u64,
}

/// The speeds recomputed at the parameter draws.
#[derive(Debug, Clone, PartialEq)]
pub struct Recomputed {
    /// Draws made.
    pub samples: usize,
    /// The speeds found, in draw order (a draw that found none is left out).
    pub values: Vec<f64>,
    /// Draws that found no speed.
    pub failed: usize,
    /// Why the first of them found none.
    pub first_failure: Option<Error>,
}

/// The statistics of recomputed speeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpeedMoments {
    /// Sample mean, rad/s.
    pub mean: f64,
    /// Sample standard deviation, rad/s.
    pub sigma: f64,
    /// Its standard error (from the sample kurtosis), rad/s.
    pub sigma_standard_error: f64,
}

/// A histogram: `counts[i]` values in [lo + i·width, lo + (i + 1)·width).
#[derive(Debug, Clone, PartialEq)]
pub struct Histogram {
    /// Left edge of the first bin.
    pub lo: f64,
    /// Width of every bin.
    pub width: f64,
    /// Values per bin.
    pub counts: Vec<usize>,
}

impl Histogram {
    /// Bin centres and probability densities (count / (n · width)).
    pub fn density(&self) -> Vec<(f64, f64)> {
        let n: usize = self.counts.iter().sum();
        let n = n.max(1) as f64;
        self.counts
            .iter()
            .enumerate()
            .map(|(i, &c)| (self.lo + (i as f64 + 0.5) * self.width, c as f64 / (n * self.width)))
            .collect()
    }
}

impl Recomputed {
    /// Mean, σ and the standard error of σ of the speeds found, with
    /// `nominal` as the origin of the sums (None with fewer than two).
    pub fn moments(&self, nominal: f64) -> Option<SpeedMoments> {
        let mut sums = crate::stats::streaming::Sums::default();
        for &x in &self.values {
            sums.push(x - nominal, 0.0);
        }
        let m = sums.moments()?;
        let (sigma, sigma_standard_error) = m.sigma_and_error(self.values.len() as f64);
        Some(SpeedMoments { mean: nominal + m.mean_y, sigma, sigma_standard_error })
    }

    /// The speeds' histogram: √n bins (10 to 60) over their range.
    pub fn histogram(&self) -> Option<Histogram> {
        let xs = &self.values;
        if xs.len() < 2 {
            return None;
        }
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
        let bins = ((xs.len() as f64).sqrt().round() as usize).clamp(10, 60);
        let width = if hi > lo { (hi - lo) / bins as f64 } else { 1e-12_f64.max(lo.abs() * 1e-12) };
        let mut counts = vec![0usize; bins];
        for &x in xs {
            counts[(((x - lo) / width) as usize).min(bins - 1)] += 1;
        }
        Some(Histogram { lo, width, counts })
    }
}

/// One derived speed's scatter under the tolerances.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedScatter<const NP: usize> {
    /// The speed, rad/s.
    pub omega: f64,
    /// How its gradient is obtained.
    pub kind: SpeedKind,
    /// dΩ/db for every parameter, or why it is not available.
    pub gradient: Result<[f64; NP]>,
    /// First-order σ of the speed under the tolerances ([`speed_sigma`]):
    /// None without a gradient.
    pub sigma: Option<Result<f64>>,
    /// The speed recomputed at parameter draws, if asked for and the kind
    /// allows it.
    pub recomputed: Option<Recomputed>,
    /// Parameter names, for [`SpeedScatter::d`].
    pub info: crate::model::ModelInfo,
}

impl<const NP: usize> SpeedScatter<NP> {
    /// dΩ/db of one parameter by name.
    pub fn d(&self, param: &str) -> Result<f64> {
        let k = self.info.param_index(param)?;
        self.gradient.clone().map(|g| g[k])
    }

    fn new(
        omega: f64,
        kind: SpeedKind,
        gradient: Result<[f64; NP]>,
        tol: &Tolerances<NP>,
        recomputed: Option<Recomputed>,
        info: crate::model::ModelInfo,
    ) -> Self {
        let sigma = gradient.as_ref().ok().map(|g| speed_sigma(g, tol));
        SpeedScatter { omega, kind, gradient, sigma, recomputed, info }
    }
}

/// The speed recomputed at `samples` parameter draws under `tol` around `b`.
fn recompute<const NP: usize>(
    tol: &Tolerances<NP>,
    b: &[f64; NP],
    samples: Option<SpeedSamples>,
    f: &dyn Fn(&[f64; NP]) -> Result<f64>,
) -> Result<Option<Recomputed>> {
    let Some(s) = samples else { return Ok(None) };
    if s.samples == 0 || s.samples > MAX_SPEED_SAMPLES {
        return Err(Error::InvalidInput(format!(
            "a speed scatter re-solves the speed per sample: {} samples, expected 1 to {MAX_SPEED_SAMPLES}",
            s.samples
        )));
    }
    let draws = draw_parameters(tol, b, s.samples, s.seed)?;
    let mut out =
        Recomputed { samples: s.samples, values: Vec::with_capacity(s.samples), failed: 0, first_failure: None };
    for p in &draws {
        match f(p) {
            Ok(w) if w.is_finite() => out.values.push(w),
            Ok(w) => {
                out.failed += 1;
                out.first_failure.get_or_insert(Error::NonFinite {
                    what: "recomputed speed",
                    at: NonFiniteAt::Whole,
                    omega: w,
                });
            }
            Err(e) => {
                out.failed += 1;
                out.first_failure.get_or_insert(e);
            }
        }
    }
    Ok(Some(out))
}

/// The scatter of every critical speed that `found` (a critical search,
/// which records its range and start) reports: the linearized speeds about
/// its state at rest (or, when the trace did not start from one, about the
/// equilibrium at the range's lower end if that is at rest), the traced
/// branch's other critical points on a state at rest, and its folds; each
/// with its gradient, σ under `tol` and, with `samples`, the speed
/// recomputed per draw.
pub fn critical_scatter<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    found: &crate::sweep::critical::CriticalSearch<NZ>,
    b: &[f64; NP],
    tol: &Tolerances<NP>,
    samples: Option<SpeedSamples>,
    settings: &Settings,
) -> Result<Vec<SpeedScatter<NP>>> {
    use crate::sweep::critical::{critical_speed_near, critical_speeds_in};
    use crate::sweep::BifurcationKind;
    let (lo, hi) = found.range;
    let mut rest: [f64; NZ] = found.start;
    let mut lin = found.linearized.clone().unwrap_or_default();
    // A guess that is not itself the rest state may still lead to one (a
    // pendulum guessed off the vertical settles on it at low speed).
    if found.linearized.is_none() {
        if let Ok(e) = solve(m, &found.start, b, lo, settings) {
            if let Ok(speeds) = critical_speeds_in(m, &e.z, b, (lo, hi)) {
                rest = e.z;
                lin = speeds;
            }
        }
    }
    let close = |w: f64, e: &crate::sweep::Bifurcation<NZ>| {
        (e.omega - w).abs() <= (1e-6 * e.omega.abs().max(w.abs())).max(2.0 * e.omega_error)
    };
    let mut out = Vec::new();
    for &w in &lin {
        let g = critical_speed_gradient(m, &rest, b, w);
        let mc = recompute(tol, b, samples, &|p| {
            // The rest state at the sample (it moves with b unless it is z = 0).
            let zr = if rest != [0.0; NZ] { solve(m, &rest, p, 0.0, settings)?.z } else { rest };
            // A sample whose rates are no longer proportional to Ω (a rotor's
            // rate toleranced about 0) has no K − Ω² G problem: Newton on its
            // critical eigenvalue from the nominal speed.
            match critical_speeds_in(m, &zr, p, (f64::MIN, f64::MAX)) {
                Ok(speeds) => speeds
                    .into_iter()
                    .min_by(|x, y| (x - w).abs().total_cmp(&(y - w).abs()))
                    .ok_or(Error::NoEquilibriumInRange { omega_min: w, omega_max: w }),
                Err(_) => critical_speed_near(m, &zr, p, w),
            }
        })?;
        out.push(SpeedScatter::new(w, SpeedKind::Linearized, g, tol, mc, M::INFO));
    }
    // Critical points of the traced branch that the linearized problem does
    // not give: moved along their own state at rest.
    for e in found.on_branch.iter().filter(|e| {
        matches!(e.kind, BifurcationKind::Pitchfork | BifurcationKind::Transcritical)
            && !lin.iter().any(|&w| close(w, e))
    }) {
        let g = critical_speed_gradient(m, &e.z, b, e.omega);
        let mc = match &g {
            Ok(_) => recompute(tol, b, samples, &|p| {
                let zr = solve(m, &e.z, p, 0.0, settings)?.z;
                critical_speed_near(m, &zr, p, e.omega)
            })?,
            Err(_) => None,
        };
        out.push(SpeedScatter::new(e.omega, SpeedKind::TracedCritical(e.kind), g, tol, mc, M::INFO));
    }
    for e in found.on_branch.iter().filter(|e| e.kind == BifurcationKind::Fold) {
        let g = fold_speed_gradient(m, &e.z, b, e.omega);
        out.push(SpeedScatter::new(e.omega, SpeedKind::Fold, g, tol, None, M::INFO));
    }
    Ok(out)
}

/// The scatter of every zero-sensitivity speed of ∂z_output/∂b_param that
/// `found` reports: gradient, σ under `tol` and, with `samples`, the speed
/// recomputed per draw (Newton in Ω from the nominal one).
#[allow(clippy::too_many_arguments)]
pub fn zero_scatter<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    found: &crate::sweep::zero::ZeroSearch<NZ>,
    b: &[f64; NP],
    output: Response,
    param: usize,
    tol: &Tolerances<NP>,
    samples: Option<SpeedSamples>,
    settings: &Settings,
) -> Result<Vec<SpeedScatter<NP>>> {
    found
        .speeds
        .iter()
        .map(|z| {
            let g = zero_speed_gradient(m, &z.z, b, z.omega, output, param, settings);
            let mc = recompute(tol, b, samples, &|p| zero_speed_near(m, &z.z, p, z.omega, output, param, settings))?;
            Ok(SpeedScatter::new(z.omega, SpeedKind::ZeroSensitivity, g, tol, mc, M::INFO))
        })
        .collect()
}

/// Where σ of an output is least along a traced branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LeastSigma {
    /// Refined between the grid point of least σ and its neighbours.
    Refined {
        /// Ω, rad/s.
        omega: f64,
        /// σ there, in the output's unit.
        sigma: f64,
    },
    /// At the grid point of least σ (the refinement did not improve on it).
    AtGridPoint {
        /// Ω, rad/s.
        omega: f64,
        /// σ there.
        sigma: f64,
    },
    /// σ is exactly zero at the grid points from `from` to `to`: the
    /// tolerances do not act on the output there, no speed is preferred.
    ZeroOver {
        /// First such grid speed, rad/s.
        from: f64,
        /// Last, rad/s.
        to: f64,
    },
    /// The branch carried no σ.
    Unknown,
}

/// A stretch of grid points inside a spec window where the branch is not
/// stable (not where the machine runs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnstableInWindow {
    /// The window, rad/s.
    pub window: (f64, f64),
    /// First and last grid speed in it that is not stable.
    pub from: f64,
    /// Last.
    pub to: f64,
}

/// Where an output meets its spec along a swept branch.
#[derive(Debug, Clone, PartialEq)]
pub struct SpecReport {
    /// The largest first-order σ that meets ±T at the reliability (T / k).
    pub sigma_allowed: f64,
    /// The windows, their refined edges and the stretches not judged.
    pub windows: SpeedWindows,
    /// Where σ is least on the traced branch.
    pub least_sigma: LeastSigma,
    /// Windows that include grid points where the branch is not stable.
    pub unstable: Vec<UnstableInWindow>,
}

/// The magnitudes of the terms summed into J (`jacobian_magnitude`).
pub(crate) fn magnitude<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> [[f64; NZ]; NZ] {
    let mut mag = [[0.0; NZ]; NZ];
    m.jacobian_magnitude(z, b, omega, &mut mag);
    mag
}
