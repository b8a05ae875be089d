//! Dynamic equilibria: Newton's method on F(z; b, Ω) = [Π; Φᶜ] = 0.
//!
//! Each iteration solves J Δz = −F with the generated KKT Jacobian and a
//! static-size LU, limits the step so that no angle moves by more than
//! [`Settings::max_angle_step`], and backtracks until the scaled residual
//! ‖D F‖∞ decreases (Armijo, D = inverse row norms of J at the start, frozen
//! so that the merit function does not change under the iteration). The
//! factorization of J at the solution is kept in the [`Equilibrium`]: the
//! sensitivities solve J · ∂z/∂b_k = −∂F/∂b_k with it, at the cost of two
//! triangular solves each.

pub(crate) mod stability;

pub use stability::{Stability, StabilityReport};

use crate::error::{Error, NonFiniteAt, Result};
use crate::linalg::{Lu, SingularPivot};
use crate::model::{CoordKind, Model, ModelInfo};

/// Newton settings. Defaults are near machine precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Maximum Newton iterations (default 50).
    max_iterations: usize,
    /// Converged when the scaled residual ‖D F‖∞ ≤ this × max(1, largest
    /// length coordinate in m) (default 1e-12; D F is in the units of z, a
    /// Newton-step estimate). Angles do not enlarge the tolerance: an angle
    /// of 10⁶ rad is resolved no better than 10⁻¹⁰ rad, and a guess there
    /// must fail rather than be returned as its own answer.
    residual_tolerance: f64,
    /// And when the Newton correction δ = −J⁻¹F *at the returned point* is
    /// at most this in every coordinate: in rad for angles, relative to the
    /// model's length scale (the largest length coordinate of the solution
    /// and of the model's guess) for lengths (default 1e-9). In Newton's
    /// quadratic regime the returned point is then within about |δ| of the
    /// exact equilibrium, whatever the conditioning of J.
    correction_tolerance: f64,
    /// Round-off stagnation: also converged when the last step was at most
    /// this relative to (|z_j| + 1), the residual within 10⁴ of its tolerance
    /// and the correction within its tolerance (default 1e-14).
    step_tolerance: f64,
    /// Largest change of any angle in one step, rad (default 0.5).
    max_angle_step: f64,
    /// Step halvings before the line search gives up (default 30).
    max_backtracks: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iterations: 50,
            residual_tolerance: 1e-12,
            correction_tolerance: 1e-9,
            step_tolerance: 1e-14,
            max_angle_step: 0.5,
            max_backtracks: 30,
        }
    }
}

impl Settings {
    /// Maximum Newton iterations.
    pub fn max_iterations(&self) -> usize {
        self.max_iterations
    }

    /// The residual tolerance (see the field docs).
    pub fn residual_tolerance(&self) -> f64 {
        self.residual_tolerance
    }

    /// The correction tolerance (see the field docs).
    pub fn correction_tolerance(&self) -> f64 {
        self.correction_tolerance
    }

    /// The largest angle step, rad.
    pub fn max_angle_step(&self) -> f64 {
        self.max_angle_step
    }

    /// Sets the round-off stagnation tolerance; an error unless `tol` is
    /// finite and ≥ 0.
    pub fn with_step_tolerance(mut self, tol: f64) -> Result<Self> {
        if !(tol >= 0.0 && tol.is_finite()) {
            return Err(Error::InvalidInput(format!("step tolerance {tol} must be finite and ≥ 0")));
        }
        self.step_tolerance = tol;
        Ok(self)
    }

    /// Sets the step halvings of the line search; an error above 1 000.
    pub fn with_max_backtracks(mut self, n: usize) -> Result<Self> {
        if n > 1_000 {
            return Err(Error::InvalidInput(format!("max backtracks {n}: expected at most 1 000")));
        }
        self.max_backtracks = n;
        Ok(self)
    }

    /// Sets the maximum number of Newton iterations; an error unless
    /// 1 ≤ `n` ≤ 100 000.
    pub fn with_max_iterations(mut self, n: usize) -> Result<Self> {
        if n == 0 || n > 100_000 {
            return Err(Error::InvalidInput(format!("max_iterations {n}: expected 1 to 100 000")));
        }
        self.max_iterations = n;
        Ok(self)
    }

    /// Sets [`Settings::residual_tolerance`]; an error unless `tol` is
    /// positive and finite.
    pub fn with_residual_tolerance(mut self, tol: f64) -> Result<Self> {
        if !(tol > 0.0 && tol.is_finite()) {
            return Err(Error::InvalidInput(format!("residual tolerance {tol} must be positive and finite")));
        }
        self.residual_tolerance = tol;
        Ok(self)
    }

    /// Sets [`Settings::correction_tolerance`]; an error unless `tol` is
    /// positive and finite.
    pub fn with_correction_tolerance(mut self, tol: f64) -> Result<Self> {
        if !(tol > 0.0 && tol.is_finite()) {
            return Err(Error::InvalidInput(format!("correction tolerance {tol} must be positive and finite")));
        }
        self.correction_tolerance = tol;
        Ok(self)
    }

    /// Sets [`Settings::max_angle_step`] (rad); an error unless `step` is
    /// positive and finite.
    pub fn with_max_angle_step(mut self, step: f64) -> Result<Self> {
        if !(step > 0.0 && step.is_finite()) {
            return Err(Error::InvalidInput(format!("max angle step {step} must be positive and finite")));
        }
        self.max_angle_step = step;
        Ok(self)
    }

    fn validate(&self) -> Result<()> {
        let positive = |x: f64| x > 0.0 && x.is_finite();
        if self.max_iterations == 0
            || self.max_iterations > 100_000
            || self.max_backtracks > 1_000
            || !positive(self.residual_tolerance)
            || !positive(self.correction_tolerance)
            || !(self.step_tolerance >= 0.0 && self.step_tolerance.is_finite())
            || !positive(self.max_angle_step)
        {
            return Err(Error::InvalidInput(format!("invalid Newton settings {self:?}")));
        }
        Ok(())
    }
}

/// A converged dynamic equilibrium with the factorization of its KKT matrix.
#[derive(Debug, Clone)]
pub struct Equilibrium<const NZ: usize, const NP: usize> {
    /// z = [q; λ]: coordinates in rad or m, multipliers in N (every
    /// constraint equation is a length, so λ is a force).
    pub z: [f64; NZ],
    /// The design parameters it was solved at, in the model's order and
    /// units.
    pub b: [f64; NP],
    /// Spin rate Ω, rad/s.
    pub omega: f64,
    /// Newton iterations taken (0 if the guess already met the tolerances).
    pub iterations: usize,
    /// Final scaled residual ‖D F‖∞.
    pub residual: f64,
    /// Newton correction at the solution, scaled as in
    /// [`Settings::correction_tolerance`]: about the accuracy of q.
    pub correction: f64,
    /// Final ‖F‖∞, unscaled.
    pub max_abs_residual: f64,
    /// KKT matrix at the solution ([`Equilibrium::jacobian`]).
    pub(crate) jacobian: [[f64; NZ]; NZ],
    /// Its LU factorization, reused by the sensitivities (private, so that
    /// an equilibrium is only ever made by a solve).
    pub(crate) lu: Lu<NZ>,
    /// The names of the model's z and b (read by [`Equilibrium::value`]).
    pub info: ModelInfo,
    /// The model's outputs Y at the solution, in [`ModelInfo::outputs`]
    /// order (empty for a model without outputs; an output that is not
    /// finite here, such as a radius's square root at zero, is an error
    /// when it is read by name).
    pub outputs: Vec<f64>,
}

impl<const NZ: usize, const NP: usize> Equilibrium<NZ, NP> {
    /// The KKT matrix J = ∂F/∂z at the solution.
    pub fn jacobian(&self) -> &[[f64; NZ]; NZ] {
        &self.jacobian
    }

    /// 1-norm condition number κ₁ of J at the solution (computed on request
    /// from the stored factorization: NZ triangular solves).
    pub fn condition(&self) -> f64 {
        self.lu.condition_1(&self.jacobian)
    }

    /// Whether the equilibrium is a minimum of the amended potential
    /// V_eff = V − T₀ on the constraint manifold: the verdict from the
    /// eigenvalues of the Hessian of V_eff + λ·Φᶜ projected onto the null
    /// space of Φᶜ_q (all positive: stable; one negative: unstable; ...).
    pub fn stability(&self) -> StabilityReport {
        stability::classify(&self.jacobian, self.info.nq())
    }

    /// The value of a coordinate, multiplier or output by name (`"theta"`,
    /// `"lambda_c"`, `"r_ball"`), or [`Error::UnknownName`].
    pub fn value(&self, name: &str) -> Result<f64> {
        self.response_value(self.info.response(name)?)
    }

    /// The value of a response (an entry of z or an output); an output that
    /// is not finite here is [`Error::NonFinite`].
    pub fn response_value(&self, r: crate::model::Response) -> Result<f64> {
        match r {
            crate::model::Response::Z(i) => Ok(self.z[i]),
            crate::model::Response::Output(k) => {
                let v = self.outputs[k];
                if v.is_finite() {
                    Ok(v)
                } else {
                    Err(Error::NonFinite {
                        what: "output",
                        at: NonFiniteAt::Output(self.info.outputs[k].name),
                        omega: self.omega,
                    })
                }
            }
        }
    }

    /// The free coordinates q (the first NQ entries of z).
    pub fn q(&self) -> &[f64] {
        &self.z[..self.info.nq()]
    }

    /// The Lagrange multipliers λ (the entries of z after q).
    pub fn multipliers(&self) -> &[f64] {
        &self.z[self.info.nq()..]
    }

    /// A parameter's value at this equilibrium, by name.
    pub fn param(&self, name: &str) -> Result<f64> {
        Ok(self.b[self.info.param_index(name)?])
    }
}

/// The stability verdict of a KKT matrix with `nq` coordinates.
pub fn stability_of<const NZ: usize>(jacobian: &[[f64; NZ]; NZ], nq: usize) -> Stability {
    stability::classify(jacobian, nq).verdict
}

/// The stability verdict of a KKT matrix with `nq` coordinates, with the
/// eigenvalues of the constrained Hessian.
pub fn stability_report<const NZ: usize>(jacobian: &[[f64; NZ]; NZ], nq: usize) -> StabilityReport {
    stability::classify(jacobian, nq)
}

/// The stability verdict and the number of negative modes from the
/// inertia of the KKT matrix (one symmetric indefinite LDLᵀ, no
/// eigen-decomposition), or None where the matrix is not clearly
/// nonsingular (the eigenvalues of [`stability_report`] decide there).
pub fn stability_fast_verdict<const NZ: usize>(jacobian: &[[f64; NZ]; NZ], nq: usize) -> Option<(Stability, usize)> {
    stability::fast_verdict(jacobian, nq)
}

/// The inertia (positive, negative eigenvalue counts) of a symmetric
/// matrix by a Bunch–Kaufman LDLᵀ, or None when a pivot is below `rel`
/// times its largest entry.
pub fn inertia<const N: usize>(a: &[[f64; N]; N], rel: f64) -> Option<(usize, usize)> {
    stability::inertia(a, rel)
}

/// Smallest and largest singular values of Φᶜ_q in a KKT matrix with `nq`
/// coordinates (None without constraints).
pub fn constraint_singular_values<const NZ: usize>(jacobian: &[[f64; NZ]; NZ], nq: usize) -> Option<(f64, f64)> {
    stability::constraint_singular_values(jacobian, nq)
}

fn scaled_norm<const N: usize>(f: &[f64; N], d: &[f64; N]) -> f64 {
    f.iter().zip(d).fold(0.0_f64, |m, (a, b)| m.max((a * b).abs()))
}

pub(crate) fn check_finite<const N: usize>(v: &[f64; N], what: &'static str, omega: f64) -> Result<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(Error::NonFinite { what, at: NonFiniteAt::Entry(index), omega }),
        None => Ok(()),
    }
}

fn check_finite_matrix<const N: usize>(m: &[[f64; N]; N], omega: f64) -> Result<()> {
    match m.iter().flatten().position(|x| !x.is_finite()) {
        Some(index) => Err(Error::NonFinite { what: "Jacobian", at: NonFiniteAt::Matrix(index / N, index % N), omega }),
        None => Ok(()),
    }
}

/// Checks the inputs of a solve: finite Ω, parameters and guess.
pub(crate) fn check_inputs<const NZ: usize, const NP: usize>(z: &[f64; NZ], b: &[f64; NP], omega: f64) -> Result<()> {
    if !omega.is_finite() {
        return Err(Error::InvalidInput(format!("spin rate Ω = {omega:?} is not finite")));
    }
    if let Some(k) = b.iter().position(|x| !x.is_finite()) {
        return Err(Error::InvalidInput(format!("parameter {k} is {} (not finite)", b[k])));
    }
    if let Some(k) = z.iter().position(|x| !x.is_finite()) {
        return Err(Error::InvalidInput(format!("initial guess entry {k} is {} (not finite)", z[k])));
    }
    Ok(())
}

/// Row scaling: inverse ∞-norms of the rows of J (1 for a zero row).
fn row_scaling<const N: usize>(j: &[[f64; N]; N]) -> [f64; N] {
    std::array::from_fn(|i| {
        let n = j[i].iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        if n > 0.0 {
            1.0 / n
        } else {
            1.0
        }
    })
}

/// Turns a failed factorization into the error that explains it: lost
/// constraint rank, or else a critical point if the residual there met its
/// tolerance (`converged`: Some(scaled residual)), or a singular iterate.
pub(crate) fn singular_error<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    j: &[[f64; NZ]; NZ],
    p: SingularPivot,
    omega: f64,
    converged: Option<f64>,
) -> Error {
    // A KKT pivot vanishes like σ_min(Φ_q)² as the constraints lose rank,
    // so σ_min ≤ 1e-6 σ_max is what makes it singular to working precision.
    if let Some((smallest, largest)) = stability::constraint_singular_values(j, M::NQ) {
        if !(smallest > 1e-6 * largest) {
            return Error::ConstraintRankLoss {
                omega,
                smallest_singular_value: smallest,
                largest_singular_value: largest,
            };
        }
    }
    match converged {
        Some(residual) => Error::CriticalPoint { omega, residual, pivot: p.pivot, index: p.index, scale: p.scale },
        None => Error::Singular { omega, pivot: p.pivot, index: p.index, scale: p.scale },
    }
}

/// Checks that `b` meets the model's parameter conditions and (b, Ω) the
/// conditions of its rates.
pub(crate) fn check_domain<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    omega: f64,
) -> Result<()> {
    match model.parameter_domain(b).or_else(|| model.speed_domain(b, omega)) {
        Some(v) => Err(Error::OutsideDomain { condition: v.condition, value: v.value }),
        None => Ok(()),
    }
}

/// The scales of the convergence test: the residual tolerance's factor
/// max(1, largest length coordinate) and the model's length scale for the
/// correction (the largest length coordinate of `z` and of the model's
/// guess; 1 m if there is none).
pub(crate) fn scales<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(z: &[f64; NZ]) -> (f64, f64) {
    let is_length = |i: &usize| M::COORDINATES[*i].kind == CoordKind::Length;
    let largest = (0..M::NQ).filter(is_length).fold(0.0_f64, |m, i| m.max(z[i].abs()));
    let guess = (0..M::NQ).filter(is_length).fold(0.0_f64, |m, i| m.max(M::INITIAL_GUESS[i].abs()));
    let length_scale = largest.max(guess);
    (largest.max(1.0), if length_scale > 0.0 && length_scale.is_finite() { length_scale } else { 1.0 })
}

/// The scaled size of a Newton correction over the coordinates: rad for
/// angles, relative to `length_scale` for lengths.
fn correction_size<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(dz: &[f64; NZ], length_scale: f64) -> f64 {
    (0..M::NQ).fold(0.0_f64, |m, i| {
        let s = if M::COORDINATES[i].kind == CoordKind::Length { length_scale } else { 1.0 };
        m.max((dz[i] / s).abs())
    })
}

/// Solves for the equilibrium from the guess `z0`.
///
/// Returns an equilibrium only when, at the returned point, the scaled
/// residual and the Newton correction meet [`Settings`]; everything else is
/// a typed error with the numbers that show it. Every solve of the crate
/// (studies, sweeps, Monte Carlo fallbacks, zero and critical speeds) ends
/// here.
///
/// An angle guessed more than half a turn from zero, in which the model is
/// periodic (F the same at θ and θ − 2πk, as for every revolute joint
/// without a torsion spring), is resolved by sin and cos no better than
/// |θ| ε: at 10⁶ rad the residual cannot fall below its tolerance. When the
/// iteration from such a guess fails, it is repeated from the guess with
/// those angles reduced to (−π, π], and the equilibrium found there is
/// returned (with its angles in that range).
pub fn solve<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    settings: &Settings,
) -> Result<Equilibrium<NZ, NP>> {
    let first = solve_from(model, z0, b, omega, settings);
    match first {
        Err(e @ (Error::NoConvergence { .. } | Error::LineSearchFailed { .. })) => {
            match reduced_angles(model, z0, b, omega) {
                Some(z) => solve_from(model, &z, b, omega, settings).map_err(|_| e),
                None => Err(e),
            }
        }
        other => other,
    }
}

/// `z` with every angle beyond (−π, π] reduced into it, if there is such an
/// angle and the model is periodic in it at (z, b, Ω): the residual at the
/// reduced point equals the residual at `z` within the round-off of the
/// terms (1e-6 of their magnitudes times the turns taken off). None
/// otherwise.
fn reduced_angles<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> Option<[f64; NZ]> {
    let mut r = *z;
    let mut any = false;
    for i in 0..M::NQ {
        if M::COORDINATES[i].kind == CoordKind::Angle && z[i].abs() > std::f64::consts::PI && z[i].is_finite() {
            r[i] = reduce_angle(z[i]);
            any = true;
        }
    }
    if !any {
        return None;
    }
    let (mut f, mut g) = ([0.0; NZ], [0.0; NZ]);
    model.residual(z, b, omega, &mut f);
    model.residual(&r, b, omega, &mut g);
    let mut mag = [[0.0; NZ]; NZ];
    model.jacobian_magnitude(&r, b, omega, &mut mag);
    let periodic = (0..NZ).all(|row| {
        let size = mag[row].iter().fold(f[row].abs().max(g[row].abs()), |m, x| m.max(*x));
        (f[row] - g[row]).abs() <= 1e-6 * size
    });
    periodic.then_some(r)
}

/// θ − 2πk in (−π, π] with k = round(θ/2π), 2π in two parts (its f64 value
/// and the remainder) so that the reduction stays accurate to about 10⁻¹⁵
/// rad up to |θ| ≈ 10¹⁵.
fn reduce_angle(theta: f64) -> f64 {
    const TAU_HI: f64 = std::f64::consts::TAU;
    const TAU_LO: f64 = 2.449_293_598_294_706_4e-16;
    let k = (theta / TAU_HI).round();
    let mut x = (-k).mul_add(TAU_LO, (-k).mul_add(TAU_HI, theta));
    if x > std::f64::consts::PI {
        x -= TAU_HI;
    } else if x <= -std::f64::consts::PI {
        x += TAU_HI;
    }
    x
}

fn solve_from<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    settings: &Settings,
) -> Result<Equilibrium<NZ, NP>> {
    settings.validate()?;
    check_inputs(z0, b, omega)?;
    check_domain(model, b, omega)?;
    let mut z = *z0;
    let mut f = [0.0; NZ];
    let mut j = [[0.0; NZ]; NZ];
    model.residual_jacobian(&z, b, omega, &mut f, &mut j);
    check_finite(&f, "residual", omega)?;
    check_finite_matrix(&j, omega)?;
    let d = row_scaling(&j);
    let mut r = scaled_norm(&f, &d);
    let magnitude = |z: &[f64; NZ]| {
        let mut m = [[0.0; NZ]; NZ];
        model.jacobian_magnitude(z, b, omega, &mut m);
        crate::linalg::max_abs(0.0, m.as_flattened())
    };
    let angle = |i: usize| i < M::NQ && M::COORDINATES[i].kind == CoordKind::Angle;
    let mut last_step = f64::INFINITY;
    let mut correction = f64::INFINITY;
    let mut r_last = r;

    for it in 0..=settings.max_iterations {
        let (zscale, length_scale) = scales::<M, NZ, NP>(&z);
        let ftol = settings.residual_tolerance * zscale;
        // Convergence is judged with the scaling of J here, at the point
        // that would be returned (the line search keeps the scaling of the
        // start, so that its merit function does not change under it).
        let r_here = scaled_norm(&f, &row_scaling(&j));
        r_last = r_here;
        let near = r_here <= ftol || (last_step <= settings.step_tolerance && r_here <= 1e4 * ftol);
        // Near the solution a small pivot is judged against the magnitudes
        // of the terms summed into J (cancellation), else against max|J|.
        let mag = if near { magnitude(&z) } else { 0.0 };
        let lu = Lu::factor_with_scale(&j, mag)
            .map_err(|p| singular_error::<M, NZ, NP>(&j, p, omega, near.then_some(r_here)))?;
        let rhs: [f64; NZ] = std::array::from_fn(|i| -f[i]);
        let dz = lu.solve(&rhs);
        check_finite(&dz, "Newton step", omega)?;
        correction = correction_size::<M, NZ, NP>(&dz, length_scale);
        if near && correction <= settings.correction_tolerance {
            let mut outputs = vec![0.0; M::OUTPUTS.len()];
            model.outputs(&z, b, omega, &mut outputs);
            return Ok(finish(M::INFO, z, *b, omega, it, r_here, correction, &f, j, lu, outputs));
        }
        if it == settings.max_iterations {
            break;
        }
        let largest_angle = (0..NZ).filter(|&i| angle(i)).fold(0.0_f64, |m, i| m.max(dz[i].abs()));
        let mut alpha =
            if largest_angle > settings.max_angle_step { settings.max_angle_step / largest_angle } else { 1.0 };
        let mut accepted = false;
        let mut z_try = z;
        let mut f_try = f;
        // The first trial point usually is the next iterate: evaluate F and
        // J there together; backtracked trials need F only.
        let mut j_at_try = false;
        for k in 0..=settings.max_backtracks {
            z_try = std::array::from_fn(|i| z[i] + alpha * dz[i]);
            if k == 0 {
                model.residual_jacobian(&z_try, b, omega, &mut f_try, &mut j);
                j_at_try = true;
            } else {
                model.residual(&z_try, b, omega, &mut f_try);
                j_at_try = false;
            }
            if f_try.iter().all(|x| x.is_finite()) {
                let r_try = scaled_norm(&f_try, &d);
                if r_try <= (1.0 - 1e-4 * alpha) * r || r_try <= ftol {
                    r = r_try;
                    accepted = true;
                    break;
                }
            }
            alpha *= 0.5;
        }
        if !accepted {
            return Err(Error::LineSearchFailed { omega, iterations: it + 1, residual: r });
        }
        last_step = (0..NZ).fold(0.0_f64, |m, i| m.max((z_try[i] - z[i]).abs() / (z[i].abs() + 1.0)));
        z = z_try;
        f = f_try;
        if !j_at_try {
            model.jacobian(&z, b, omega, &mut j);
        }
        check_finite_matrix(&j, omega)?;
    }
    Err(Error::NoConvergence {
        omega,
        iterations: settings.max_iterations,
        residual: r_last,
        tolerance: settings.residual_tolerance * scales::<M, NZ, NP>(&z).0,
        correction,
        correction_tolerance: settings.correction_tolerance,
    })
}

fn finish<const NZ: usize, const NP: usize>(
    info: ModelInfo,
    z: [f64; NZ],
    b: [f64; NP],
    omega: f64,
    iterations: usize,
    residual: f64,
    correction: f64,
    f: &[f64; NZ],
    jacobian: [[f64; NZ]; NZ],
    lu: Lu<NZ>,
    outputs: Vec<f64>,
) -> Equilibrium<NZ, NP> {
    let max_abs_residual = f.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    Equilibrium { z, b, omega, iterations, residual, correction, max_abs_residual, jacobian, lu, info, outputs }
}

/// The stable equilibria reached from the unstable equilibrium `eq` by
/// descending along each of its unstable modes, both ways: along the mode's
/// direction d (tangent to the constraints, in q) the amended potential
/// V_eff(q + a d) is followed over growing amplitudes a (0.01 to 4, in rad
/// for angles and in the model's length scale for lengths) to its first
/// minimum, and Newton starts there (then, if that does not reach a stable
/// state, from the amplitudes before it). Each stable state is returned
/// once, lowest V_eff first; an empty list if none is reached (or if `eq`
/// is not unstable).
pub fn descend<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    eq: &Equilibrium<NZ, NP>,
    settings: &Settings,
) -> Vec<Equilibrium<NZ, NP>> {
    let (b, w) = (eq.b, eq.omega);
    let length = scales::<M, NZ, NP>(&eq.z).1;
    let mut found: Vec<(f64, Equilibrium<NZ, NP>)> = Vec::new();
    for (_, d) in stability::descent_directions(&eq.jacobian, M::NQ) {
        // The direction in the coordinates' own units.
        let dir: Vec<f64> = (0..M::NQ)
            .map(|i| if M::COORDINATES[i].kind == CoordKind::Length { d[i] * length } else { d[i] })
            .collect();
        for sign in [1.0, -1.0] {
            let at = |a: f64| -> [f64; NZ] {
                let mut z = eq.z;
                for i in 0..M::NQ {
                    z[i] += sign * a * dir[i];
                }
                z
            };
            let amplitudes: Vec<f64> = (0..=20).map(|k| 0.01 * 400f64.powf(k as f64 / 20.0)).collect();
            let mut tried: Vec<f64> = Vec::new();
            let mut last = model.v_eff(&eq.z, &b, w);
            for &a in &amplitudes {
                let v = model.v_eff(&at(a), &b, w);
                if !(v < last) {
                    break;
                }
                last = v;
                tried.push(a);
            }
            for &a in tried.iter().rev() {
                let Ok(mut e) = solve(model, &at(a), &b, w, settings) else { continue };
                // Angles reported in (−π, π] where the model is periodic in
                // them (a descent from θ = π may end at 2π, the bottom).
                if let Some(r) = reduced_angles(model, &e.z, &b, w) {
                    e.z = r;
                    // The outputs at the reported state (an output may be
                    // an angle itself).
                    model.outputs(&e.z, &e.b, e.omega, &mut e.outputs);
                }
                if e.stability().verdict != Stability::Stable {
                    continue;
                }
                let v = model.v_eff(&e.z, &b, w);
                let same =
                    |o: &Equilibrium<NZ, NP>| (0..NZ).all(|i| (o.z[i] - e.z[i]).abs() <= 1e-7 * (1.0 + e.z[i].abs()));
                if !found.iter().any(|(_, o)| same(o)) {
                    found.push((v, e));
                }
                break;
            }
        }
    }
    // Lowest V_eff first; states equal in V_eff to round-off (mirror
    // images) keep the order they were found in (the mode's + side first).
    let mut out = Vec::with_capacity(found.len());
    while !found.is_empty() {
        let min = found.iter().fold(f64::INFINITY, |m, x| m.min(x.0));
        let k = found.iter().position(|x| x.0 - min <= 1e-12 * min.abs()).unwrap_or(0);
        out.push(found.remove(k).1);
    }
    out
}

/// Solves from the model's initial guess with the nominal parameters.
pub fn solve_nominal<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    omega: f64,
) -> Result<Equilibrium<NZ, NP>> {
    solve(model, &M::INITIAL_GUESS, &M::NOMINAL, omega, &Settings::default())
}

/// How a warm re-solve converged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarmPath {
    /// Chord iterations with the base point's LU: the sample lies in the
    /// contraction region of the base branch.
    Chord(usize),
    /// The chord iteration did not contract; full Newton from the predictor.
    Newton(usize),
}

/// Result of a warm re-solve.
#[derive(Debug, Clone, Copy)]
pub struct WarmSolution<const NZ: usize> {
    /// The solution z = [q; λ].
    pub z: [f64; NZ],
    /// Which iteration converged, with its iteration count.
    pub path: WarmPath,
    /// Sign of det J at the solution when Newton was needed (chord
    /// convergence already implies the base branch, see [`resolve`]).
    pub det_sign: Option<f64>,
}

/// The parameters and ∂²z/∂b² of a second-order predictor.
type SecondOrderPredictor<'a, const NZ: usize, const NP: usize> = (&'a [usize], &'a [[[f64; NP]; NP]; NZ]);

/// Everything a warm re-solve needs from the base point, computed once:
/// the base equilibrium and its factorization, dz/db for the predictor, the
/// residual scaling and the tolerance.
pub struct WarmStart<'a, M, const NZ: usize, const NP: usize> {
    model: &'a M,
    base: &'a Equilibrium<NZ, NP>,
    dz_db: &'a [[f64; NP]; NZ],
    /// Optional second-order predictor: (parameters, ∂²z/∂b²).
    second: Option<SecondOrderPredictor<'a, NZ, NP>>,
    /// Optional absolute step tolerance per entry of z (see [`WarmStart::with_step_tolerance`]).
    step_tol: Option<[f64; NZ]>,
    scaling: [f64; NZ],
    ftol: f64,
    settings: Settings,
    /// J_base⁻¹, row-major, for the chord steps: one matrix-vector product
    /// instead of two triangular solves with a permutation. Its rounding
    /// only changes the contraction rate, not the limit: every iterate's
    /// residual is evaluated afresh.
    inverse: [[f64; NZ]; NZ],
}

impl<'a, M: Model<NZ, NP>, const NZ: usize, const NP: usize> WarmStart<'a, M, NZ, NP> {
    /// Prepares re-solves near `base`, with `dz_db[i][k] = ∂z_i/∂b_k` there
    /// (from [`crate::sensitivity`]) for the first-order predictor, the row
    /// scaling of `base.jacobian` for the residual test and the residual
    /// tolerance of `settings` at `base.z`.
    pub fn new(model: &'a M, base: &'a Equilibrium<NZ, NP>, dz_db: &'a [[f64; NP]; NZ], settings: &Settings) -> Self {
        let (zscale, _) = scales::<M, NZ, NP>(&base.z);
        WarmStart {
            model,
            base,
            dz_db,
            second: None,
            step_tol: None,
            scaling: row_scaling(&base.jacobian),
            ftol: settings.residual_tolerance * zscale,
            settings: *settings,
            inverse: {
                let mut inv = [[0.0; NZ]; NZ];
                for j in 0..NZ {
                    let mut e = [0.0; NZ];
                    e[j] = 1.0;
                    let col = base.lu.solve(&e);
                    for i in 0..NZ {
                        inv[i][j] = col[i];
                    }
                }
                inv
            },
        }
    }

    /// Adds the second-order term ½ Δbᵀ (∂²z/∂b²) Δb to the predictor, for
    /// the parameters in `params` (the others must not vary). Its error is
    /// third order in Δb, which saves chord iterations at large tolerances.
    pub fn with_second_order(mut self, params: &'a [usize], d2z_db2: &'a [[[f64; NP]; NP]; NZ]) -> Self {
        self.second = Some((params, d2z_db2));
        self
    }

    /// Also accepts a chord iterate once every step component is below
    /// `tol[i]`. While the iteration contracts with ratio ρ ≤ ½ (checked), the
    /// remaining error is at most ρ/(1 − ρ) ≤ 1 times the last step, so the
    /// solution is within `tol` entrywise. Monte Carlo sets it to a small
    /// fraction of each output's first-order σ: far below sampling error, at a
    /// fraction of the iterations needed for machine precision.
    pub fn with_step_tolerance(mut self, tol: [f64; NZ]) -> Self {
        self.step_tol = Some(tol);
        self
    }

    /// The first-order change (dz/db)(b − b_base).
    pub fn linear(&self, b: &[f64; NP]) -> [f64; NZ] {
        std::array::from_fn(|i| (0..NP).map(|k| self.dz_db[i][k] * (b[k] - self.base.b[k])).sum::<f64>())
    }

    /// The predictor z_base + (dz/db) Δb (+ ½ Δbᵀ (∂²z/∂b²) Δb with second order).
    pub fn predict(&self, b: &[f64; NP]) -> [f64; NZ] {
        self.predict_from_linear(b, &self.linear(b))
    }

    /// The predictor when the first-order change [`WarmStart::linear`] is
    /// already at hand (Monte Carlo keeps it as its control variate).
    pub fn predict_from_linear(&self, b: &[f64; NP], linear: &[f64; NZ]) -> [f64; NZ] {
        let mut z: [f64; NZ] = std::array::from_fn(|i| self.base.z[i] + linear[i]);
        if let Some((params, h)) = self.second {
            for i in 0..NZ {
                let mut q = 0.0;
                for (a, &k) in params.iter().enumerate() {
                    let dk = b[k] - self.base.b[k];
                    q += 0.5 * h[i][k][k] * dk * dk;
                    for &l in &params[a + 1..] {
                        q += h[i][k][l] * dk * (b[l] - self.base.b[l]);
                    }
                }
                z[i] += q;
            }
        }
        z
    }

    /// Re-solves at parameters `b` near the base point, starting from the
    /// first-order predictor and iterating with the base point's
    /// factorization (chord method; no Jacobian evaluation, no new LU). If
    /// the chord iteration stops contracting (ratio above ½), full Newton
    /// takes over from the predictor.
    ///
    /// Chord convergence with J(z_base) also certifies the branch: its
    /// iteration matrix I − J_base⁻¹ J(z*) has an eigenvalue above one
    /// wherever J(z*) has an eigenvalue of the opposite sign to J_base's, so
    /// it cannot converge to a solution across a fold or bifurcation.
    pub fn solve(&self, b: &[f64; NP]) -> Result<WarmSolution<NZ>> {
        self.solve_from(b, self.predict(b))
    }

    /// [`WarmStart::solve`] from a given predictor.
    pub fn solve_from(&self, b: &[f64; NP], predictor: [f64; NZ]) -> Result<WarmSolution<NZ>> {
        let omega = self.base.omega;
        let mut z = predictor;
        let mut f = [0.0; NZ];
        let mut last = f64::INFINITY;
        let mut last_step = [f64::INFINITY; NZ];
        for it in 0..12 {
            self.model.residual(&z, b, omega, &mut f);
            let r = scaled_norm(&f, &self.scaling);
            if !r.is_finite() {
                break;
            }
            if r <= self.ftol {
                return Ok(WarmSolution { z, path: WarmPath::Chord(it), det_sign: None });
            }
            if r > 0.5 * last {
                break;
            }
            last = r;
            let dz: [f64; NZ] = std::array::from_fn(|i| {
                let row = &self.inverse[i];
                let mut s = 0.0;
                for j in 0..NZ {
                    s += row[j] * f[j];
                }
                s
            });
            for i in 0..NZ {
                z[i] -= dz[i];
            }
            if let Some(tol) = &self.step_tol {
                if it > 0 && accept_step(&dz, &last_step, tol) {
                    return Ok(WarmSolution { z, path: WarmPath::Chord(it + 1), det_sign: None });
                }
                last_step = std::array::from_fn(|i| dz[i].abs());
            }
        }
        let eq = solve(self.model, &predictor, b, omega, &self.settings)?;
        Ok(WarmSolution { z: eq.z, path: WarmPath::Newton(eq.iterations), det_sign: Some(eq.lu.determinant_sign()) })
    }
}

/// Whether a chord step `dz` ends the iteration: every entry within its
/// tolerance and contracting with ratio ≤ ½ since the previous step (or
/// below 1 % of its tolerance, negligible either way), so that the
/// remaining error is at most the last step. Kept out of line: the loop
/// that calls it is the Monte Carlo hot path.
#[inline(never)]
fn accept_step<const NZ: usize>(dz: &[f64; NZ], last_step: &[f64; NZ], tol: &[f64; NZ]) -> bool {
    (0..NZ).all(|i| dz[i].abs() <= tol[i])
        && (0..NZ).all(|i| dz[i].abs() <= 0.5 * last_step[i] || dz[i].abs() <= 0.01 * tol[i])
}

/// One warm re-solve at `b` near `base` (see [`WarmStart::solve`]); for many
/// samples build the [`WarmStart`] once.
pub fn resolve<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    base: &Equilibrium<NZ, NP>,
    dz_db: &[[f64; NP]; NZ],
    b: &[f64; NP],
    settings: &Settings,
) -> Result<WarmSolution<NZ>> {
    WarmStart::new(model, base, dz_db, settings).solve(b)
}
