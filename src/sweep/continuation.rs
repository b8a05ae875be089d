//! Pseudo-arclength continuation of an equilibrium branch in Ω.
//!
//! The branch is traced in x = (z, Ω) with the tangent t (from
//! [J F_Ω] t = 0, oriented like the previous one), predictor x + Δs t and a
//! Newton corrector on the bordered system
//!
//! ```text
//! F(z, Ω) = 0,   tᵀ (x − x_pred) = 0,   Jacobian [[J, F_Ω], [t_zᵀ, t_Ω]]
//! ```
//!
//! which stays regular at folds, where natural continuation in Ω breaks
//! down. The step Δs adapts to the corrector's iteration count. Every point
//! carries its stability verdict; the requested Ω grid is hit exactly (a
//! direct solve at each grid value crossed, warm-started by interpolation);
//! where det J changes sign between two points a critical point lies between
//! them, and it is located and classified (see [`super::bifurcation`]).

use super::bifurcation::{locate, Bifurcation};
use crate::error::{Error, Result};
use crate::model::Model;
use crate::solve::{check_inputs, solve, Settings, Stability};
use crate::stats::propagate::first_order_sigma;
use crate::stats::Tolerances;
use nalgebra::{DMatrix, DVector};

#[derive(Debug, Clone)]
pub struct ContinuationSettings<const NP: usize> {
    /// Ω range to stay in; the trace stops where it leaves it.
    pub omega_min: f64,
    pub omega_max: f64,
    /// Report exact points at Ω = grid_start + k · grid_step inside the range.
    pub grid_step: Option<f64>,
    /// Initial, smallest and largest arclength step.
    pub ds: f64,
    pub ds_min: f64,
    pub ds_max: f64,
    /// Largest number of arclength steps.
    pub max_steps: usize,
    pub newton: Settings,
    /// If given, first-order σ of every entry of z at every reported point.
    pub tolerances: Option<Tolerances<NP>>,
}

impl<const NP: usize> ContinuationSettings<NP> {
    pub fn new(omega_min: f64, omega_max: f64) -> Self {
        let span = (omega_max - omega_min).abs().max(1e-12);
        ContinuationSettings {
            omega_min,
            omega_max,
            grid_step: None,
            ds: span / 50.0,
            ds_min: span * 1e-9,
            ds_max: span / 10.0,
            max_steps: 100_000,
            newton: Settings::default(),
            tolerances: None,
        }
    }

    pub fn grid(mut self, step: f64) -> Self {
        self.grid_step = Some(step);
        self
    }

    fn validate(&self) -> Result<()> {
        let ok = self.omega_min.is_finite() && self.omega_max.is_finite() && self.omega_min < self.omega_max;
        if !ok {
            return Err(Error::InvalidInput(format!(
                "Ω range [{}, {}] is empty or not finite",
                self.omega_min, self.omega_max
            )));
        }
        if let Some(s) = self.grid_step {
            if !(s > 0.0) {
                return Err(Error::InvalidInput(format!("grid step {s} must be positive")));
            }
        }
        if !(self.ds > 0.0 && self.ds_min > 0.0 && self.ds_max >= self.ds_min) {
            return Err(Error::InvalidInput("arclength steps must be positive with ds_min ≤ ds_max".into()));
        }
        Ok(())
    }
}

/// One point of a branch.
#[derive(Debug, Clone, PartialEq)]
pub struct BranchPoint<const NZ: usize> {
    pub omega: f64,
    pub z: [f64; NZ],
    pub stability: Stability,
    /// Sign of det J (±1; 0 where J is singular to working precision).
    pub det_sign: f64,
    /// First-order σ of every entry of z, if tolerances were given.
    pub sigma: Option<[f64; NZ]>,
    /// True for the points on the requested Ω grid.
    pub on_grid: bool,
}

/// A traced branch: points in the order of the trace, and the critical
/// points found on it.
#[derive(Debug, Clone)]
pub struct Branch<const NZ: usize> {
    pub points: Vec<BranchPoint<NZ>>,
    pub bifurcations: Vec<Bifurcation<NZ>>,
    /// Why the trace ended.
    pub stop: String,
}

impl<const NZ: usize> Branch<NZ> {
    /// The grid points only, in trace order.
    pub fn grid(&self) -> impl Iterator<Item = &BranchPoint<NZ>> {
        self.points.iter().filter(|p| p.on_grid)
    }
}

pub(crate) fn vec_of<const NZ: usize>(z: &[f64; NZ], w: f64) -> DVector<f64> {
    DVector::from_iterator(NZ + 1, z.iter().copied().chain(std::iter::once(w)))
}

pub(crate) fn split<const NZ: usize>(x: &DVector<f64>) -> ([f64; NZ], f64) {
    (std::array::from_fn(|i| x[i]), x[NZ])
}

/// [J F_Ω] at x.
pub(crate) fn augmented<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z: &[f64; NZ],
    w: f64,
) -> DMatrix<f64> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut j);
    let mut fw = [0.0; NZ];
    m.d_omega(z, b, w, &mut fw);
    DMatrix::from_fn(NZ, NZ + 1, |r, c| if c < NZ { j[r][c] } else { fw[r] })
}

/// The bordered matrix [[J, F_Ω], [rowᵀ]] at (z, Ω).
pub(crate) fn bordered<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z: &[f64; NZ],
    w: f64,
    row: &DVector<f64>,
) -> DMatrix<f64> {
    let mut jac = DMatrix::zeros(NZ + 1, NZ + 1);
    jac.view_mut((0, 0), (NZ, NZ + 1)).copy_from(&augmented(m, b, z, w));
    jac.row_mut(NZ).copy_from(&row.transpose());
    jac
}

/// Unit tangent of the branch at x, oriented along `prev`.
pub(crate) fn tangent<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z: &[f64; NZ],
    w: f64,
    prev: &DVector<f64>,
) -> Option<DVector<f64>> {
    let mut rhs = DVector::zeros(NZ + 1);
    rhs[NZ] = 1.0;
    let t = bordered(m, b, z, w, prev).lu().solve(&rhs)?;
    let n = t.norm();
    (n.is_finite() && n > 0.0).then(|| t / n)
}

/// Newton on the bordered system F = 0, nᵀ(x − x_pred) = 0 from `x_pred`.
pub(crate) fn correct<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    x_pred: &DVector<f64>,
    n: &DVector<f64>,
) -> Option<(DVector<f64>, usize)> {
    let mut x = x_pred.clone();
    let mut f = [0.0; NZ];
    for it in 0..15 {
        let (z, w) = split::<NZ>(&x);
        m.residual(&z, b, w, &mut f);
        let g = DVector::from_iterator(NZ + 1, f.iter().copied().chain(std::iter::once(n.dot(&(&x - x_pred)))));
        if !g.iter().all(|v| v.is_finite()) {
            return None;
        }
        let dx = bordered(m, b, &z, w, n).lu().solve(&g)?;
        x -= &dx;
        if dx.amax() <= 1e-13 * (1.0 + x.amax()) {
            return Some((x, it + 1));
        }
    }
    None
}

fn point<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    z: [f64; NZ],
    w: f64,
    tol: &Option<Tolerances<NP>>,
    on_grid: bool,
) -> BranchPoint<NZ> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(&z, b, w, &mut j);
    let stability = crate::solve::stability_of(&j, M::NQ);
    let lu = crate::linalg::Lu::factor(&j);
    let det_sign = lu.as_ref().map_or(0.0, |l| l.determinant_sign());
    let sigma = match (tol, &lu) {
        (Some(t), Ok(lu)) => {
            let mut fb = [[0.0; NP]; NZ];
            m.d_params(&z, b, w, &mut fb);
            let mut dz = [[0.0; NP]; NZ];
            for k in 0..NP {
                let col = lu.solve(&std::array::from_fn(|i| -fb[i][k]));
                for i in 0..NZ {
                    dz[i][k] = col[i];
                }
            }
            Some(first_order_sigma(&dz, &t.covariance()))
        }
        _ => None,
    };
    BranchPoint { omega: w, z, stability, det_sign, sigma, on_grid }
}

/// Traces the branch through the equilibrium near `z0` at Ω = `omega0`, in
/// the direction of increasing Ω if `increasing`, until it leaves the range.
pub fn continuation<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    omega0: f64,
    increasing: bool,
    settings: &ContinuationSettings<NP>,
) -> Result<Branch<NZ>> {
    let mut dir = DVector::zeros(NZ + 1);
    dir[NZ] = if increasing { 1.0 } else { -1.0 };
    trace(model, b, z0, omega0, &dir, settings)
}

/// Traces the branch through the equilibrium near (`z0`, `omega0`), leaving
/// in the direction of `orient` in (z, Ω) (for a branch switch: the null
/// vector, away from the bifurcation).
pub fn trace<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    model: &M,
    b: &[f64; NP],
    z0: &[f64; NZ],
    omega0: f64,
    orient: &DVector<f64>,
    settings: &ContinuationSettings<NP>,
) -> Result<Branch<NZ>> {
    settings.validate()?;
    check_inputs(z0, b, omega0)?;
    let eq = solve(model, omega0, b, z0, &settings.newton)?;
    let mut branch = Branch { points: Vec::new(), bifurcations: Vec::new(), stop: String::new() };
    let on_grid0 = settings
        .grid_step
        .is_some_and(|s| ((omega0 - settings.omega_min) / s).round() * s + settings.omega_min == omega0);
    branch.points.push(point(model, b, eq.z, omega0, &settings.tolerances, on_grid0));
    let mut x = vec_of(&eq.z, omega0);
    let mut t = tangent(model, b, &eq.z, omega0, orient).ok_or(Error::Singular {
        omega: omega0,
        pivot: 0.0,
        index: NZ,
        scale: 0.0,
    })?;
    if t.dot(orient) < 0.0 {
        t = -t;
    }
    let mut ds = settings.ds;
    let mut steps = 0;
    loop {
        if steps >= settings.max_steps {
            branch.stop = format!("stopped after {} steps", settings.max_steps);
            break;
        }
        steps += 1;
        let x_pred = &x + &t * ds;
        let Some((x_new, its)) = correct(model, b, &x_pred, &t) else {
            ds *= 0.5;
            if ds < settings.ds_min {
                let (_, w) = split::<NZ>(&x);
                branch.stop = format!("corrector failed at Ω = {w} rad/s with the smallest step");
                break;
            }
            continue;
        };
        let (z_old, w_old) = split::<NZ>(&x);
        let (z_new, w_new) = split::<NZ>(&x_new);
        // Grid values crossed between the two points, solved exactly.
        if let Some(step) = settings.grid_step {
            let (lo, hi) = if w_new > w_old { (w_old, w_new) } else { (w_new, w_old) };
            let k0 = ((lo - settings.omega_min) / step).floor() as i64 + 1;
            let k1 = ((hi - settings.omega_min) / step).floor() as i64;
            let mut ks: Vec<i64> = (k0..=k1).collect();
            if w_new < w_old {
                ks.reverse();
            }
            for k in ks {
                let wg = settings.omega_min + k as f64 * step;
                // The segment's start was reported by the previous segment.
                if wg > settings.omega_max + 1e-12 * step || (wg - w_old).abs() < 1e-12 * step {
                    continue;
                }
                let s = (wg - w_old) / (w_new - w_old);
                let guess: [f64; NZ] = std::array::from_fn(|i| z_old[i] + s * (z_new[i] - z_old[i]));
                if let Ok(e) = solve(model, wg, b, &guess, &settings.newton) {
                    branch.points.push(point(model, b, e.z, wg, &settings.tolerances, true));
                }
            }
        }
        let p_new = point(model, b, z_new, w_new, &settings.tolerances, false);
        let p_old_sign = branch.points.iter().rev().find(|p| !p.on_grid).map_or(0.0, |p| p.det_sign);
        if p_new.det_sign != 0.0 && p_old_sign != 0.0 && p_new.det_sign != p_old_sign {
            if let Some(bif) = locate(model, b, (&z_old, w_old), (&z_new, w_new), &settings.newton) {
                branch.bifurcations.push(bif);
            }
        }
        branch.points.push(p_new);
        let t_new = tangent(model, b, &z_new, w_new, &t).unwrap_or_else(|| t.clone());
        x = x_new;
        t = t_new;
        ds = if its <= 3 {
            (ds * 1.5).min(settings.ds_max)
        } else if its >= 7 {
            (ds * 0.5).max(settings.ds_min)
        } else {
            ds
        };
        if w_new > settings.omega_max || w_new < settings.omega_min {
            branch.stop = format!("left the Ω range at {w_new} rad/s");
            break;
        }
    }
    // Points past the range are not part of the result.
    branch.points.retain(|p| p.omega >= settings.omega_min - 1e-12 && p.omega <= settings.omega_max + 1e-12);
    Ok(branch)
}
