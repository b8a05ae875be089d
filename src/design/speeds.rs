//! Derived speeds under the tolerances: how zero-sensitivity, critical and
//! fold speeds move with every parameter (implicit function theorem, the
//! crossing of a simple zero eigenvalue, the fold condition), their σ, and
//! the windows of speed in which an output meets its spec.

use super::magnitude;
use crate::error::{Error, Result};
use crate::model::ScalarResidual;
use crate::solve::{solve, Settings};
use crate::stats::Tolerances;

/// dΩ₀/db_k for every parameter at a zero-sensitivity speed Ω₀ of
/// ∂z_output/∂b_param, by the implicit function theorem on
/// h(Ω, b) = ∂Y/∂B = 0: dΩ₀/db_k = −(∂²Y/∂B∂b_k) / (∂²Y/∂B∂Ω), all exact
/// second-order sensitivities at (z0 near Ω₀, b).
///
/// ```
/// use spintol::design::zero_speed_gradient;
/// use spintol::models::governor::Governor;
/// use spintol::solve::Settings;
/// use spintol::Model;
/// // The ball-mass zero of the collar position d (index 0; m_ball is parameter 5).
/// let zs = Governor::study(1.0).zero_sensitivity_speeds("d", "m_ball", (1.0, 14.0), 20)?;
/// let w0 = zs.speeds[0].omega;
/// let g = zero_speed_gradient(&Governor, &zs.speeds[0].z, &Governor::NOMINAL, w0, 0, 5, &Settings::default())?;
/// // Ω₀ = √(g / (L cos θ₀)) with θ₀ independent of L: dΩ₀/dL = −Ω₀/(2L).
/// assert!((g[0] + w0 / (2.0 * 0.16)).abs() < 1e-8 * w0);
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn zero_speed_gradient<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega0: f64,
    output: usize,
    param: usize,
    settings: &Settings,
) -> Result<[f64; NP]> {
    let all: Vec<usize> = (0..NP).collect();
    let (_, _, so) = crate::sweep::zero::sens_at(m, b, z0, omega0, &all, settings)?;
    let slope = so.d2z_db_domega[output][param];
    let gmax = (0..NP).fold(0.0_f64, |a, k| a.max(so.d2z_db2[output][param][k].abs()));
    if !(slope.abs() > 1e-12 * gmax) || !slope.is_finite() {
        return Err(Error::NoDerivative {
            reason: format!("∂²Y/∂B∂Ω = {slope:e} vanishes at Ω₀ = {omega0:?} rad/s: a double zero, whose position is not differentiable"),
        });
    }
    Ok(std::array::from_fn(|k| -so.d2z_db2[output][param][k] / slope))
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
    output: usize,
    param: usize,
    settings: &Settings,
) -> Result<f64> {
    let mut w = omega0;
    let mut z = *z0;
    for _ in 0..40 {
        let (e, s, so) = crate::sweep::zero::sens_at(m, b, &z, w, &[param], settings)?;
        z = e.z;
        let (g, dg) = (s.dz_db[output][param], so.d2z_db_domega[output][param]);
        if !(dg != 0.0 && dg.is_finite() && g.is_finite()) {
            return Err(Error::NoZeroSpeedNear {
                omega: omega0,
                reason: format!("∂²Y/∂B∂Ω = {dg:e} at {w} rad/s: no Newton step"),
            });
        }
        let step = (g / dg).clamp(-0.1 * w.abs().max(0.1), 0.1 * w.abs().max(0.1));
        w -= step;
        if step.abs() <= 1e-13 * w.abs().max(1e-3) {
            return Ok(w);
        }
    }
    Err(Error::NoZeroSpeedNear {
        omega: omega0,
        reason: format!("Newton in Ω did not settle in 40 iterations (last at {w} rad/s)"),
    })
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
    let scale = j0.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs())).max(1e-300);
    let mut f = [0.0; NZ];
    for w in [0.0, omega_c] {
        m.residual(z_rest, b, w, &mut f);
        if let Some(i) = f.iter().position(|x| !(x.abs() <= 1e-9 * scale)) {
            return Err(Error::NotARestState {
                reason: format!("z is not an equilibrium at Ω = {w} rad/s (residual {:e} in equation {i}), expected the rest state of the critical speed", f[i]),
            });
        }
    }
    let lu0 = crate::linalg::Lu::factor(&j0).map_err(|_| Error::NotARestState {
        reason: "the KKT matrix at Ω = 0 is singular, so the rest state's dependence on the parameters is not defined"
            .into(),
    })?;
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
        return Err(Error::NoDerivative {
            reason: format!(
                "vᵀ ∂J/∂Ω v = {denom:e} at Ω = {omega_c:?} rad/s: the eigenvalue does not cross zero there"
            ),
        });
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
                v += (s[i] / m) * tol.correlation[i][j] * (s[j] / m);
            }
        }
    }
    let sigma = m * v.max(0.0).sqrt();
    if !sigma.is_finite() {
        return Err(Error::InvalidInput(format!(
            "the σ of the speed is not finite (a gradient times σ of {m:e}): expected tolerances of a physical size"
        )));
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
        return Err(Error::NoDerivative {
            reason: format!("vᵀ ∂F/∂Ω vanishes at Ω = {omega:?} rad/s: a pitchfork or transcritical point, not a fold"),
        });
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
    let mut order: Vec<usize> = (0..NZ).collect();
    order.sort_by(|&a, &c| eig.eigenvalues[a].abs().total_cmp(&eig.eigenvalues[c].abs()));
    let terms = mag.iter().flatten().fold(0.0_f64, |a, x| a.max(x.abs()));
    let scale = eig.eigenvalues.amax().max(terms).max(1e-300);
    let smallest = eig.eigenvalues[order[0]].abs();
    let second = if NZ > 1 { eig.eigenvalues[order[1]].abs() } else { scale };
    if smallest > 1e-6 * scale {
        return Err(Error::NoDerivative {
            reason: format!(
                "J is not singular at Ω = {omega:?} rad/s (smallest eigenvalue {smallest:e} of {scale:e}): not a critical speed of this state"
            ),
        });
    }
    if second <= 1e-6 * scale {
        return Err(Error::NoDerivative {
            reason: format!("J has a repeated zero eigenvalue at Ω = {omega:?} rad/s (two critical speeds coincide): their derivatives are not defined one by one"),
        });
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
/// let st = Governor::study(1.0).model_tolerances();
/// let sweep = st.sweep(14.0, &SweepOptions::grid(0.5))?;
/// let pts: Vec<_> = sweep.points.iter().map(|p| (p.omega, p.z)).collect();
/// // d within ±0.2 mm at 99.73 %: σ(d) ≤ 0.2 mm / 3.
/// let w = speed_windows(&Governor, &pts, &st.params, &st.tolerances, 0, 0.2e-3 / 3.0, &st.settings)?;
/// assert_eq!(w.windows.len(), 1); // around the least-σ speed near 8 rad/s
/// assert!(w.windows[0].0 < 8.0 && w.windows[0].1 > 8.0);
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn speed_windows<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    points: &[(f64, [f64; NZ])],
    b: &[f64; NP],
    tol: &Tolerances<NP>,
    output: usize,
    sigma_allowed: f64,
    settings: &Settings,
) -> Result<SpeedWindows> {
    if output >= NZ || !(sigma_allowed > 0.0 && sigma_allowed.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "speed windows need a valid output and a positive allowed σ, got {output} and {sigma_allowed}"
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
        Some((e.z, crate::stats::propagate::first_order_sigma(&s.dz_db, &cov)[output]))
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
    out.windows.sort_by(|x, y| x.0.total_cmp(&y.0));
    out.crossings.sort_by(f64::total_cmp);
    Ok(out)
}

