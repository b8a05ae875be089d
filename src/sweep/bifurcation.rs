//! Critical points on a branch. Where det J changes sign between two traced
//! points ([`locate`]), or where the tangent's Ω component does (a
//! turning point), the point is located by bisection
//! along the chord between them, each trial point solved exactly on the
//! branch with the bordered corrector, so folds and bifurcations alike are
//! bracketed. It is classified with the null vectors of J (φ right, ψ left):
//!
//! - fold (turning point): ψᵀ F_Ω ≠ 0;
//! - symmetry-breaking pitchfork: ψᵀ F_Ω = 0 and ψᵀ F_zz[φ, φ] = 0;
//! - transcritical: ψᵀ F_Ω = 0 and ψᵀ F_zz[φ, φ] ≠ 0.
//!
//! A pitchfork is met as a det J sign change on the branch that crosses it
//! and as a turning point (det J keeps its sign) on the branch that is born
//! there. [`switch_branch`] leaves a bifurcation point on the emerging
//! branch by solving F(z, Ω) = 0 with the amplitude φᵀ(z − z_c) = ε fixed
//! (Ω free), which is regular on the new branch; a sweep with a branch
//! switch ([`super::sweep`] with `switch`) finds the second branch through a
//! branch point from either one, along the part of the two-dimensional null
//! space of `[J, F_Ω]` there that is orthogonal to the incoming tangent.

use super::arclength::{bordered, correct, split, vec_of};
use crate::error::{BranchLostReason, Error, NonFiniteAt, Result};
use crate::linalg::Lu;
use crate::model::Model;
use crate::solve::{solve, Equilibrium, Settings};
use nalgebra::{DMatrix, DVector};

pub use crate::kinds::BifurcationKind;

/// A located critical point on a branch and its classification.
#[derive(Debug, Clone, PartialEq)]
pub struct Bifurcation<const NZ: usize> {
    /// Spin rate Ω of the point, rad/s.
    pub omega: f64,
    /// z = [q; λ] at the point.
    pub z: [f64; NZ],
    /// Its classification.
    pub kind: BifurcationKind,
    /// Unit right null vector φ of J, signed so that its largest entry is
    /// positive.
    pub null_vector: [f64; NZ],
    /// |ψᵀ F_Ω| / ‖F_Ω‖ (0 where F_Ω = 0), ψ the unit left null vector of
    /// J: [`classify`] calls the point a fold above 10⁻⁶.
    pub fold_indicator: f64,
    /// |ψᵀ F_zz[φ, φ]| relative to the largest magnitude of the Jacobian's
    /// terms (per unit of z): [`classify`] calls a point that is not a fold
    /// transcritical above 10⁻⁶, else a pitchfork.
    pub quadratic_indicator: f64,
    /// An upper estimate of the error of `omega`: the spread of Ω over the
    /// last bracket of the location (round-off where the bisection ran to
    /// the end; larger where the corrector could not follow the branch
    /// closer, as next to a singular configuration).
    pub omega_error: f64,
}

impl<const NZ: usize> Bifurcation<NZ> {
    /// The same point with another kind.
    pub fn with_kind(mut self, kind: BifurcationKind) -> Self {
        self.kind = kind;
        self
    }
}

fn det_sign<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, z: &[f64; NZ], b: &[f64; NP], w: f64) -> f64 {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut j);
    Lu::factor(&j).map_or(0.0, |l| l.determinant_sign())
}

/// Locates and classifies the critical point between two branch points
/// whose det J signs differ.
pub fn locate<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    a: (&[f64; NZ], f64),
    c: (&[f64; NZ], f64),
    _settings: &Settings,
) -> Option<Bifurcation<NZ>> {
    let xa = vec_of(a.0, a.1);
    let xc = vec_of(c.0, c.1);
    let chord = &xc - &xa;
    let len = chord.norm();
    if !(len > 0.0) {
        return None;
    }
    let n = &chord / len;
    let sa = det_sign(m, a.0, b, a.1);
    let (mut lo, mut hi) = (0.0_f64, len);
    let (mut w_lo, mut w_hi) = (a.1, c.1);
    let mut best = xa.clone();
    let mut located = false;
    for _ in 0..200 {
        if hi - lo <= 1e-15 * (1.0 + xa.amax()) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let pred = &xa + &n * mid;
        let Some((x, _)) = correct(m, b, &pred, &n) else { break };
        best = x.clone();
        located = true;
        let (z, w) = split::<NZ>(&x);
        let s = det_sign(m, &z, b, w);
        if s == 0.0 {
            w_lo = w;
            w_hi = w;
            break;
        }
        if s == sa {
            lo = mid;
            w_lo = w;
        } else {
            hi = mid;
            w_hi = w;
        }
    }
    if !located {
        return None;
    }
    let (z, w) = split::<NZ>(&best);
    let mut bif = classify(m, &z, b, w);
    bif.omega_error = (w_lo - w).abs().max((w_hi - w).abs());
    Some(bif)
}

/// Locates the turning point between two branch points (x, t) and
/// (x_new, t_new) whose tangents' Ω components have opposite signs, and
/// classifies it. Returns the point with the located x.
pub(crate) fn locate_turn<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    x: &DVector<f64>,
    t: &DVector<f64>,
    x_new: &DVector<f64>,
    t_new: &DVector<f64>,
) -> Option<(Bifurcation<NZ>, DVector<f64>)> {
    let chord = x_new - x;
    let len = chord.norm();
    if !(len > 0.0) {
        return None;
    }
    let n = &chord / len;
    let s0 = t[NZ].signum();
    let (mut lo, mut hi) = (0.0_f64, len);
    let (mut w_lo, mut w_hi) = (x[NZ], x_new[NZ]);
    let mut best = (x.clone(), t.clone());
    let reference = (t + t_new).normalize();
    for _ in 0..200 {
        if hi - lo <= 1e-15 * (1.0 + x.amax()) {
            break;
        }
        let mid = 0.5 * (lo + hi);
        let pred = x + &n * mid;
        let Some((xm, _)) = correct(m, b, &pred, &n) else { break };
        let (zm, wm) = split::<NZ>(&xm);
        let Some(tm) = super::arclength::tangent(m, &zm, b, wm, &reference) else { break };
        if tm[NZ] == 0.0 {
            (w_lo, w_hi) = (wm, wm);
            best = (xm, tm);
            break;
        }
        if tm[NZ].signum() == s0 {
            lo = mid;
            w_lo = wm;
        } else {
            hi = mid;
            w_hi = wm;
        }
        best = (xm, tm);
    }
    let (z, w) = split::<NZ>(&best.0);
    let mut bif = classify(m, &z, b, w);
    // The vertex lies in the last bracket, whose ends are on the branch.
    bif.omega_error = (w_lo - w).abs().max((w_hi - w).abs());
    Some((bif, best.0))
}

/// Null vectors and the kind of the critical point at (z, Ω).
pub fn classify<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
) -> Bifurcation<NZ> {
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(z, b, w, &mut j);
    let jm = DMatrix::from_fn(NZ, NZ, |r, c| j[r][c]);
    let svd = jm.svd(true, true);
    let k = (0..NZ).min_by(|&p, &q| svd.singular_values[p].total_cmp(&svd.singular_values[q])).unwrap_or(0);
    let v_t = svd.v_t.as_ref().expect("requested V");
    let u = svd.u.as_ref().expect("requested U");
    let phi: [f64; NZ] = std::array::from_fn(|i| v_t[(k, i)]);
    let psi: [f64; NZ] = std::array::from_fn(|i| u[(i, k)]);
    let mut fw = [0.0; NZ];
    m.d_omega(z, b, w, &mut fw);
    let mut q = [0.0; NZ];
    m.d2_zz(z, b, w, &phi, &phi, &mut q);
    // ψᵀF_Ω against ‖F_Ω‖ (a fold has F_Ω outside the range of J), and
    // ψᵀF_zz[φ, φ] against the size of the Jacobian's terms: at a symmetric
    // point F_zz[φ, φ] is round-off, whose own norm is no scale.
    let mut mag = [[0.0; NZ]; NZ];
    m.jacobian_magnitude(z, b, w, &mut mag);
    let jscale = crate::linalg::max_abs(0.0, mag.as_flattened());
    let dot = |v: &[f64; NZ]| psi.iter().zip(v).map(|(p, x)| p * x).sum::<f64>().abs();
    let norm = |v: &[f64; NZ]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let fold_indicator = if norm(&fw) > 0.0 { dot(&fw) / norm(&fw) } else { 0.0 };
    let quadratic_indicator = if jscale > 0.0 { dot(&q) / jscale } else { 0.0 };
    let kind = if fold_indicator > 1e-6 {
        BifurcationKind::Fold
    } else if quadratic_indicator > 1e-6 {
        BifurcationKind::Transcritical
    } else {
        BifurcationKind::Pitchfork
    };
    // Orient φ so that its largest entry is positive (a reproducible sign).
    let big = (0..NZ).max_by(|&p, &q| phi[p].abs().total_cmp(&phi[q].abs())).unwrap_or(0);
    let s = phi[big].signum();
    Bifurcation {
        omega: w,
        z: *z,
        kind,
        null_vector: phi.map(|x| s * x),
        fold_indicator,
        quadratic_indicator,
        omega_error: 0.0,
    }
}

/// A point on the other branch through the branch point `bif`, reached
/// from the traced branch whose tangent there is `incoming`, and the
/// direction in which to trace it. The second branch's direction is the
/// part of the null space of [J F_Ω] at the point (two-dimensional at a
/// simple branch point) orthogonal to `incoming`; it is taken towards
/// increasing Ω if `increasing` (decreasing otherwise) where it has an Ω
/// component, else towards positive null-vector amplitude.
pub(crate) fn other_branch<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    bif: &Bifurcation<NZ>,
    incoming: &DVector<f64>,
    increasing: bool,
) -> Result<([f64; NZ], f64, DVector<f64>)> {
    if bif.kind == BifurcationKind::Fold || bif.kind == BifurcationKind::SingularConfiguration {
        return Err(Error::NotABranchPoint { omega: bif.omega, kind: bif.kind });
    }
    let t = incoming.normalize();
    let mut d = crossing_direction(m, &bif.z, b, bif.omega, &t);
    let phi_dot: f64 = (0..NZ).map(|i| bif.null_vector[i] * d[i]).sum();
    let flip = if d[NZ].abs() > 0.1 { (d[NZ] > 0.0) != increasing } else { phi_dot < 0.0 };
    if flip {
        d = -d;
    }
    let scale = bif.z.iter().fold(1.0_f64, |s, v| s.max(v.abs())).max(bif.omega.abs());
    let eps = 1e-3 * scale;
    let xc = vec_of(&bif.z, bif.omega);
    let start = &xc + &d * eps;
    let Some((x, _)) = correct(m, b, &start, &d) else {
        return Err(Error::BranchLost { omega: bif.omega, reason: BranchLostReason::SwitchDidNotConverge });
    };
    // On the other branch the offset from the branch point lies along d,
    // not along the incoming tangent.
    let off = &x - &xc;
    if !(off.dot(&t).abs() <= 0.5 * off.dot(&d).abs()) {
        return Err(Error::BranchLost { omega: bif.omega, reason: BranchLostReason::FellBack });
    }
    let (z, w) = split::<NZ>(&x);
    Ok((z, w, d))
}

/// The direction of the second branch through a branch point at (z, Ω):
/// the part of the (two-dimensional) null space of [J F_Ω] there that is
/// orthogonal to the unit tangent `t` of the first.
fn crossing_direction<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    w: f64,
    t: &DVector<f64>,
) -> DVector<f64> {
    let a = super::arclength::augmented(m, z, b, w);
    let eig = nalgebra::SymmetricEigen::new(a.transpose() * &a);
    let order = crate::linalg::order_by(eig.eigenvalues.as_slice());
    let v1 = eig.eigenvectors.column(order[0]).into_owned();
    let v2 = eig.eigenvectors.column(order[1]).into_owned();
    let d = &v1 * t.dot(&v2) - &v2 * t.dot(&v1);
    if d.norm() > 1e-8 {
        d.normalize()
    } else {
        v1
    }
}

/// A pitchfork located as a turning point on the branch born there is only
/// as accurate as a turning point near a crossing can be (about 1e-6
/// relative in Ω): the corrector near the vertex may land on the other
/// branch. The other branch crosses the point transversally, with a det J
/// sign change, which locates it to full precision: step onto it on both
/// sides of the approximate point and bisect there. None if that fails (the
/// caller keeps the approximate point).
pub(crate) fn refine_branch_point<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    approx: &Bifurcation<NZ>,
    incoming: &DVector<f64>,
    settings: &Settings,
) -> Option<Bifurcation<NZ>> {
    let t = incoming.normalize();
    let d = crossing_direction(m, &approx.z, b, approx.omega, &t);
    let xc = vec_of(&approx.z, approx.omega);
    let eps = 1e-3 * approx.z.iter().fold(1.0_f64, |s, v| s.max(v.abs())).max(approx.omega.abs());
    let side = |sign: f64| correct(m, b, &(&xc + &d * (sign * eps)), &d).map(|(x, _)| split::<NZ>(&x));
    let ((za, wa), (zc, wc)) = (side(-1.0)?, side(1.0)?);
    if det_sign(m, &za, b, wa) * det_sign(m, &zc, b, wc) >= 0.0 {
        return None;
    }
    locate(m, b, (&za, wa), (&zc, wc), settings)
}

/// A point on the branch emerging from a pitchfork or transcritical point,
/// at amplitude `epsilon` along the null vector (its sign picks the side).
pub fn switch_branch<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    bif: &Bifurcation<NZ>,
    epsilon: f64,
) -> Result<([f64; NZ], f64)> {
    if bif.kind == BifurcationKind::Fold {
        return Err(Error::NotABranchPoint { omega: bif.omega, kind: bif.kind });
    }
    let guess: [f64; NZ] = std::array::from_fn(|i| bif.z[i] + epsilon * bif.null_vector[i]);
    amplitude_solve(m, &guess, b, bif.omega, bif, epsilon)
}

/// Solves F(z, Ω) = 0 with φᵀ(z − z_c) = ε, Ω free, from (z, Ω) = guess.
fn amplitude_solve<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z_guess: &[f64; NZ],
    b: &[f64; NP],
    w_guess: f64,
    bif: &Bifurcation<NZ>,
    epsilon: f64,
) -> Result<([f64; NZ], f64)> {
    let phi = DVector::from_iterator(NZ, bif.null_vector.iter().copied());
    // The amplitude equation's row: φ in z, nothing in Ω.
    let row = DVector::from_iterator(NZ + 1, bif.null_vector.iter().copied().chain(std::iter::once(0.0)));
    let zc = DVector::from_iterator(NZ, bif.z.iter().copied());
    let mut x = vec_of(z_guess, w_guess);
    let mut f = [0.0; NZ];
    let mut last_correction = f64::INFINITY;
    for _ in 0..30 {
        let (z, w) = split::<NZ>(&x);
        m.residual(&z, b, w, &mut f);
        let amp = phi.dot(&(DVector::from_iterator(NZ, z.iter().copied()) - &zc)) - epsilon;
        let g = DVector::from_iterator(NZ + 1, f.iter().copied().chain(std::iter::once(amp)));
        let Some(dx) = bordered(m, &z, b, w, &row).lu().solve(&g) else {
            return Err(Error::SingularBordered {
                omega: w,
                during: "solving at a fixed amplitude on the emerging branch",
            });
        };
        x -= &dx;
        last_correction = dx.amax();
        if !x.iter().all(|v| v.is_finite()) {
            let at = match x.iter().position(|v| !v.is_finite()) {
                Some(i) if i < NZ => NonFiniteAt::Entry(i),
                Some(_) => NonFiniteAt::Omega,
                None => NonFiniteAt::Whole,
            };
            return Err(Error::NonFinite { what: "branch-switch iterate", at, omega: w });
        }
        if dx.amax() <= 1e-13 * (1.0 + x.amax()) {
            return Ok(split::<NZ>(&x));
        }
    }
    Err(Error::BranchLost {
        omega: bif.omega,
        reason: BranchLostReason::AmplitudeDiverged {
            steps: 30,
            residual: f.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
            last_step: last_correction,
        },
    })
}

/// The equilibrium at `omega` on the branch emerging from `bif`, on the side
/// of the null vector's sign `side` (±1). A switch at a small amplitude ε₀
/// measures c in the normal form Ω − Ω_c ≈ c ε². Close to Ω_c (ε ≤ 0.05 of
/// the state's scale) Newton starts from z_c + ε φ with ε = √((Ω − Ω_c)/c)
/// and the result must have an amplitude within a factor two of ε; farther
/// away the branch is followed from the switch point by natural
/// continuation. Fails with a clear message if the branch does not exist at
/// that speed or Newton falls onto another branch.
pub fn solve_on_emerging_branch<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    bif: &Bifurcation<NZ>,
    omega: f64,
    side: f64,
    settings: &Settings,
) -> Result<Equilibrium<NZ, NP>> {
    let scale = bif.z.iter().fold(1.0_f64, |a, v| a.max(v.abs()));
    let eps0 = 1e-3 * scale * side.signum();
    let (z0, w0) = switch_branch(m, b, bif, eps0)?;
    let c = (w0 - bif.omega) / (eps0 * eps0);
    let ratio = (omega - bif.omega) / c;
    if !(ratio > 0.0) {
        return Err(Error::NoEmergingBranch { omega_c: bif.omega, omega, coefficient: c });
    }
    let eps = ratio.sqrt() * side.signum();
    let amplitude = |z: &[f64; NZ]| -> f64 { (0..NZ).map(|i| bif.null_vector[i] * (z[i] - bif.z[i])).sum() };
    if eps.abs() <= 0.05 * scale {
        let guess: [f64; NZ] = std::array::from_fn(|i| bif.z[i] + eps * bif.null_vector[i]);
        let eq = solve(m, &guess, b, omega, settings)?;
        let amp = amplitude(&eq.z);
        if !(amp / eps > 0.5 && amp / eps < 2.0) {
            return Err(Error::BranchLost {
                omega,
                reason: BranchLostReason::LeftEmergingBranch { amplitude: amp, expected: eps },
            });
        }
        return Ok(eq);
    }
    // Farther away: continue in the amplitude (the branch is a graph over ε
    // where it is vertical over Ω), with a secant predictor, until Ω has
    // covered a tenth of the way to the target; from there the branch is a
    // graph over Ω and natural continuation takes it to the target.
    let mut prev = (eps0, z0, w0);
    let mut cur = prev;
    let mut growth = 1.25;
    for _ in 0..400 {
        if (cur.2 - bif.omega).abs() >= 0.1 * (omega - bif.omega).abs() {
            break;
        }
        let e_next = cur.0 * growth;
        let t = if cur.0 != prev.0 { (e_next - cur.0) / (cur.0 - prev.0) } else { 0.0 };
        let zg: [f64; NZ] = std::array::from_fn(|i| cur.1[i] + t * (cur.1[i] - prev.1[i]));
        let wg = cur.2 + t * (cur.2 - prev.2);
        match amplitude_solve(m, &zg, b, wg, bif, e_next) {
            Ok((zn, wn)) => {
                prev = cur;
                cur = (e_next, zn, wn);
            }
            // Past the branch's reach at this growth: smaller amplitude steps.
            Err(_) if growth > 1.001 => growth = 1.0 + 0.5 * (growth - 1.0),
            Err(e) => return Err(e),
        }
    }
    let steps = 200;
    let omegas: Vec<f64> = (1..=steps).map(|k| cur.2 + (omega - cur.2) * k as f64 / steps as f64).collect();
    let mut last = None;
    for (k, e) in super::natural::natural_sweep(m, &cur.1, b, &omegas, settings).into_iter().enumerate() {
        match e {
            Some(e) => last = Some(e),
            None => return Err(Error::BranchLost { omega: omegas[k], reason: BranchLostReason::NotFollowedPast }),
        }
    }
    let eq = last.ok_or(Error::BranchLost { omega, reason: BranchLostReason::NoSpeedsToTarget })?;
    if amplitude(&eq.z).signum() != side.signum() {
        return Err(Error::BranchLost { omega, reason: BranchLostReason::LeftBeforeTarget });
    }
    Ok(eq)
}
