//! Robust design: choosing the design so that tolerances matter less.
//!
//! - [`place`]: the value of design parameters P at which ∂Y/∂B = 0 at a
//!   given speed, so that the tolerance on B does not act on the output Y
//!   to first order where the machine runs (Newton on ∂Y/∂B with the exact
//!   ∂²Y/∂B∂P; bracketing over a range when one is given; for several
//!   adjusted parameters the least relative change).
//! - [`allocate`]: the loosest tolerances that keep Y within ±T_Y at a
//!   reliability, minimising a cost model Σ (A_i + B_i / T_i^k_i), by
//!   Lagrange multipliers in closed form for given multiplier (statistical,
//!   root-sum-square, or worst case), with bounds per parameter, and
//!   iterated on the second-order σ when the first order misses the spec.
//! - [`zero_speed_gradient`] and [`critical_speed_gradient`]: how the
//!   derived speeds move with every parameter (implicit function theorem
//!   on ∂Y/∂B(Ω₀; b) = 0; the derivative of the crossing of a simple zero
//!   eigenvalue of the KKT matrix for a critical speed), hence their σ under
//!   the tolerances ([`speed_sigma`]).
//!
//! All derivatives come from the generated functions, none from differences.

use crate::error::{Error, Result};
use crate::model::ScalarResidual;
use crate::sensitivity::sensitivities;
use crate::solve::{solve, Equilibrium, Settings};
use crate::stats::propagate::propagate;
use crate::stats::{sigmas_for, Tolerance, Tolerances};

/// One adjusted parameter of a [`Placement`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adjusted {
    /// Its index in the model's parameters.
    pub index: usize,
    /// Value before.
    pub before: f64,
    /// Value found.
    pub after: f64,
}

/// The result of [`place`].
#[derive(Debug, Clone, PartialEq)]
pub struct Placement<const NZ: usize, const NP: usize> {
    /// The new design: the parameters with the adjusted ones changed.
    pub params: [f64; NP],
    /// The adjusted parameters, before and after.
    pub adjusted: Vec<Adjusted>,
    /// ∂Y/∂B at the speed before.
    pub sensitivity_before: f64,
    /// ∂Y/∂B at the speed after (zero to the solver's accuracy).
    pub sensitivity_after: f64,
    /// The equilibrium of the new design at the speed.
    pub z: [f64; NZ],
    /// Newton iterations (each one equilibrium solve with second-order
    /// sensitivities).
    pub iterations: usize,
    /// With several adjusted parameters: the solution of least relative
    /// change Σ ((P_i − P_i⁰)/P_i⁰)² (a stationary point of that problem:
    /// the change is parallel to the gradient of ∂Y/∂B there).
    pub least_change: bool,
    /// With a range: the other values of the (single) adjusted parameter in
    /// it where ∂Y/∂B also vanishes (the one closest to the start is
    /// returned).
    pub other_solutions: Vec<f64>,
    /// ∂Y/∂B already vanished at the start (to 1e-12 of its natural size,
    /// Y's unit over |B|): nothing was adjusted.
    pub already_zero: bool,
}

/// Options of [`place`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlaceOptions {
    /// Search range of the adjusted parameter (one adjusted parameter
    /// only): bracketing over `samples` intervals, each sign change refined.
    pub range: Option<(f64, f64)>,
    /// Intervals of the bracketing scan (default 40; refined where the cubic
    /// interpolant from the exact derivatives suggests hidden roots).
    pub samples: usize,
    /// Largest number of Newton iterations (default 60).
    pub max_iterations: usize,
}

impl Default for PlaceOptions {
    fn default() -> Self {
        PlaceOptions { range: None, samples: 40, max_iterations: 60 }
    }
}

/// ∂Y/∂B at (b, Ω) and its gradient in the adjusted parameters, with the
/// equilibrium (solved from `guess`).
struct Eval<const NZ: usize> {
    z: [f64; NZ],
    g: f64,
    grad: Vec<f64>,
    /// The largest |∂z_r/∂B| over all entries (the sensitivity's natural size).
    gmax: f64,
    /// ∂z/∂P of each adjusted parameter (the branch's first-order prediction).
    dz_dp: Vec<[f64; NZ]>,
    /// Which kind of state it is: a placement stays on the branch it starts
    /// from, so every state it passes has the start's.
    class: BranchClass,
}

/// The kind of equilibrium a branch is made of: its stability verdict and
/// whether it is a state at rest (an equilibrium at every Ω, whose
/// coordinates' sensitivities to many parameters vanish identically).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct BranchClass {
    stability: crate::solve::Stability,
    at_rest: bool,
}

impl BranchClass {
    fn of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, e: &Equilibrium<NZ, NP>) -> Self {
        BranchClass { stability: e.stability().verdict, at_rest: at_rest(m, &e.z, &e.b, e.omega) }
    }

    fn describe(&self) -> String {
        format!(
            "{}{}",
            self.stability.label(),
            if self.at_rest { ", at rest (an equilibrium at every speed)" } else { "" }
        )
    }
}

/// Whether z, an equilibrium at Ω, is one at every speed: F(z; b, Ω′) = 0
/// also at Ω′ = 0 and 2Ω, to 1e-9 of the magnitudes of its terms.
fn at_rest<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> bool {
    let mut f = [0.0; NZ];
    [0.0, 2.0 * omega].iter().all(|&w| {
        m.residual(z, b, w, &mut f);
        let mag = magnitude(m, z, b, w);
        (0..NZ).all(|i| {
            let size = (0..NZ).fold(0.0_f64, |a, c| a.max(mag[i][c] * (1.0 + z[c].abs())));
            f[i].abs() <= 1e-9 * size.max(1e-300)
        })
    })
}

fn eval_at<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    guess: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    output: usize,
    param: usize,
    adjust: &[usize],
    settings: &Settings,
) -> Result<Eval<NZ>> {
    let mut ps = vec![param];
    ps.extend(adjust.iter().copied().filter(|&k| k != param));
    let (e, s, so) = crate::sweep::zero::sens_at(m, b, guess, omega, &ps, settings)?;
    let grad = adjust.iter().map(|&k| so.d2z_db2[output][param][k]).collect();
    let gmax = (0..NZ).fold(0.0_f64, |a, r| a.max(s.dz_db[r][param].abs()));
    let dz_dp = adjust.iter().map(|&k| std::array::from_fn(|r| s.dz_db[r][k])).collect();
    Ok(Eval { z: e.z, g: s.dz_db[output][param], grad, gmax, dz_dp, class: BranchClass::of(m, &e) })
}

/// Whether `next`, solved at the parameters `to` from `from` (at `at`),
/// continues the branch of `from`: the same kind of state, and within a
/// quarter of the first-order prediction's move of it (in the coordinates,
/// rad for angles and the model's length scale for lengths): a Newton
/// solve that lands on another branch does neither.
fn continues<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    from: &Eval<NZ>,
    at: &[f64; NP],
    next: &Eval<NZ>,
    to: &[f64; NP],
    adjust: &[usize],
) -> bool {
    if next.class != from.class {
        return false;
    }
    let length = crate::solve::scales::<M, NZ, NP>(&from.z).1;
    let size = |i: usize| if M::COORDINATES[i].kind == crate::model::CoordKind::Angle { 1.0 } else { length };
    let (mut err, mut moved) = (0.0_f64, 0.0_f64);
    for i in 0..M::NQ {
        let d: f64 = adjust.iter().enumerate().map(|(a, &k)| from.dz_dp[a][i] * (to[k] - at[k])).sum();
        moved = moved.max((d / size(i)).abs());
        err = err.max(((next.z[i] - from.z[i] - d) / size(i)).abs());
    }
    err <= 0.25 * moved + 1e-9
}

/// The value of the design parameters `adjust` at which ∂z_output/∂b_param
/// vanishes at Ω = `omega`, from the equilibrium near `z0` at `b`.
///
/// One adjusted parameter: Newton on g(P) = ∂Y/∂B with the exact
/// g′(P) = ∂²Y/∂B∂P (steps limited to half the parameter's size), or, with
/// a range, every sign change of g over it bracketed and refined, the
/// solution closest to the start returned and the others listed. Several:
/// the least relative change — iterated linearisation
/// u = −G (g − G·u)/|G|² in the relative changes u_i = (P_i − P_i⁰)/|P_i⁰|,
/// whose fixed point has g = 0 with the change parallel to the gradient G.
/// Errors: [`Error::NoPlacement`] with the closest value found when no
/// such design exists in the range (or Newton does not converge).
///
/// ```
/// use spintol::models::governor::Governor;
/// use spintol::design::{place, PlaceOptions};
/// use spintol::Model;
/// // Put the ball-mass zero of the collar position d at 10 rad/s by the arm length L.
/// let (d, m_ball, l) = (0, 5, 0);
/// let p = place(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 10.0, d, m_ball, &[l], &PlaceOptions::default())?;
/// assert!((p.adjusted[0].after - 0.12533).abs() < 1e-4); // closed form: g / (Ω² cos θ₀)
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn place<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    output: usize,
    param: usize,
    adjust: &[usize],
    options: &PlaceOptions,
) -> Result<Placement<NZ, NP>> {
    let names = M::INFO.param_names();
    if output >= NZ || param >= NP || adjust.is_empty() || adjust.iter().any(|&k| k >= NP) {
        return Err(Error::InvalidInput(format!(
            "placement needs an output, a parameter and at least one parameter to adjust (got output {output}, parameter {param}, adjust {adjust:?})"
        )));
    }
    if (1..adjust.len()).any(|i| adjust[..i].contains(&adjust[i])) {
        return Err(Error::InvalidInput("each adjusted parameter once, expected distinct names".into()));
    }
    if !omega.is_finite() {
        return Err(Error::InvalidInput(format!("the speed must be finite, got {omega:?}")));
    }
    if options.range.is_some() && adjust.len() > 1 {
        return Err(Error::InvalidInput("a search range applies to one adjusted parameter, expected one".into()));
    }
    if options.samples == 0 || options.samples > 100_000 || options.max_iterations == 0 {
        return Err(Error::InvalidInput(format!(
            "placement needs 1 to 100 000 scan intervals and at least one iteration, got {} and {}",
            options.samples, options.max_iterations
        )));
    }
    let settings = Settings::default();
    let start = eval_at(m, z0, b, omega, output, param, adjust, &settings)?;
    let g0 = start.g;
    // The sensitivity's natural size: Y's unit (1 rad for an angle, |Y| for
    // a length or a force) over |B|, at least the largest |∂z/∂B|.
    let unit_y = M::INFO.natural_size(output, start.z[output]);
    let b_size = if b[param] != 0.0 { b[param].abs() } else { 1.0 };
    let natural = start.gmax.max(g0.abs()).max(unit_y / b_size).max(1e-300);
    let adjust_names = adjust.iter().map(|&k| names[k]).collect::<Vec<_>>().join(", ");
    let done = |params: [f64; NP], e: &Eval<NZ>, it: usize, others: Vec<f64>| Placement {
        params,
        adjusted: adjust.iter().map(|&k| Adjusted { index: k, before: b[k], after: params[k] }).collect(),
        sensitivity_before: g0,
        sensitivity_after: e.g,
        z: e.z,
        iterations: it,
        least_change: adjust.len() > 1,
        other_solutions: others,
        already_zero: false,
    };
    if g0 == 0.0 || g0.abs() <= 1e-12 * natural {
        // Zero here, or zero everywhere on this branch (a coordinate of a
        // state at rest): the second leaves nothing to place.
        let vanishes = |w: f64| {
            eval_at(m, &start.z, b, w, output, param, adjust, &settings)
                .is_ok_and(|e| e.class.at_rest == start.class.at_rest && e.g.abs() <= 1e-12 * natural.max(e.gmax))
        };
        let flat = start.grad.iter().zip(adjust).all(|(d, &k)| {
            let p = if b[k] != 0.0 { b[k].abs() } else { 1.0 };
            (d * p).abs() <= 1e-12 * natural
        });
        if flat && vanishes(0.9 * omega) && vanishes(1.1 * omega) {
            return Err(Error::NoPlacement {
                adjust: adjust_names,
                closest: b[adjust[0]],
                sensitivity: g0.abs(),
                reason: format!(
                    "∂Y/∂B vanishes identically on this branch ({}): at Ω = {omega:?} rad/s and ±10 % of it, and so does its derivative in the adjusted parameters, so there is no zero to place",
                    start.class.describe()
                ),
            });
        }
        return Ok(Placement { already_zero: true, ..done(*b, &start, 0, Vec::new()) });
    }
    // A zero where an adjusted parameter vanishes or changes sign is the
    // trivial one (a pendulum of length 0, no gravity), not a design; and a
    // design must satisfy the model's parameter conditions.
    let trivial = |p: &[f64; NP]| -> Option<String> {
        for &k in adjust {
            if b[k] != 0.0 && (p[k].abs() <= 1e-6 * b[k].abs() || p[k].signum() != b[k].signum()) {
                return Some(format!(
                    "the zero reached is at {} = {:?}, where the parameter vanishes or changes sign: a trivial zero, not a design (give a --range that excludes it)",
                    names[k], p[k]
                ));
            }
        }
        m.parameter_domain(p).map(|v| {
            format!("the design found violates the model's domain: {} does not hold (value {:?})", v.condition, v.value)
        })
    };
    if let Some((lo, hi)) = options.range {
        let k = adjust[0];
        if !(lo < hi && lo.is_finite() && hi.is_finite()) {
            return Err(Error::InvalidInput(format!("the range must be finite with lo < hi, got [{lo:?}, {hi:?}]")));
        }
        return place_in_range(m, &start, b, omega, output, param, k, (lo, hi), options, natural)
            .map(|(p, e, it, others)| done(p, &e, it, others));
    }
    let result = place_newton(m, b, omega, output, param, adjust, options, &start, natural, &settings)?;
    if let Some(reason) = trivial(&result.0) {
        return Err(Error::NoPlacement {
            adjust: adjust_names,
            closest: result.0[adjust[0]],
            sensitivity: result.1.g.abs(),
            reason,
        });
    }
    Ok(done(result.0, &result.1, result.2, Vec::new()))
}

/// Newton (one adjusted parameter) or the least-change iteration (several)
/// from the start: the parameters, the evaluation there, the iterations.
fn place_newton<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    b: &[f64; NP],
    omega: f64,
    output: usize,
    param: usize,
    adjust: &[usize],
    options: &PlaceOptions,
    start: &Eval<NZ>,
    natural: f64,
    settings: &Settings,
) -> Result<([f64; NP], Eval<NZ>, usize)> {
    let names = M::INFO.param_names();
    let adjust_names = adjust.iter().map(|&k| names[k]).collect::<Vec<_>>().join(", ");
    let g0 = start.g;
    // Relative-change variables u_i = (P_i − P_i⁰)/s_i.
    let s: Vec<f64> = adjust.iter().map(|&k| if b[k] != 0.0 { b[k].abs() } else { 1.0 }).collect();
    let mut u = vec![0.0; adjust.len()];
    let mut cur = start.clone();
    let mut best = (g0.abs(), *b);
    let params_of = |u: &[f64]| -> [f64; NP] {
        let mut p = *b;
        for (i, &k) in adjust.iter().enumerate() {
            p[k] = b[k] + s[i] * u[i];
        }
        p
    };
    for it in 1..=options.max_iterations {
        let gu: Vec<f64> = cur.grad.iter().zip(&s).map(|(g, s)| g * s).collect();
        let n2: f64 = gu.iter().map(|x| x * x).sum();
        if !(n2 > 0.0 && n2.is_finite()) {
            return Err(Error::NoPlacement {
                adjust: adjust_names,
                closest: best.1[adjust[0]],
                sensitivity: best.0,
                reason: "∂²Y/∂B∂P vanishes: the adjusted parameters do not act on the sensitivity there".into(),
            });
        }
        let gdotu: f64 = gu.iter().zip(&u).map(|(a, b)| a * b).sum();
        let target: Vec<f64> = gu.iter().map(|x| -x * (cur.g - gdotu) / n2).collect();
        let mut step: Vec<f64> = target.iter().zip(&u).map(|(t, u)| t - u).collect();
        // At most half of each parameter's current size per iteration (so
        // that none crosses zero), and half its original size.
        let cur_p = params_of(&u);
        let big = step
            .iter()
            .enumerate()
            .map(|(i, x)| {
                let here = if cur_p[adjust[i]] != 0.0 { cur_p[adjust[i]].abs() / s[i] } else { 1.0 };
                x.abs() / here.min(1.0)
            })
            .fold(0.0_f64, f64::max);
        if big > 0.5 {
            step.iter_mut().for_each(|x| *x *= 0.5 / big);
        }
        // Halve the step while the solve fails (a design without an
        // equilibrium near the previous one) or lands on another branch.
        let mut alpha = 1.0;
        let mut elsewhere = None;
        let next = loop {
            let un: Vec<f64> = u.iter().zip(&step).map(|(u, d)| u + alpha * d).collect();
            let p = params_of(&un);
            match eval_at(m, &cur.z, &p, omega, output, param, adjust, settings) {
                Ok(e) if continues::<M, NZ, NP>(&cur, &cur_p, &e, &p, adjust) => break Some((un, e)),
                Ok(e) => elsewhere = Some(e.class),
                Err(_) => {}
            }
            if alpha <= 1e-3 {
                break None;
            }
            alpha *= 0.5;
        };
        let Some((un, e)) = next else {
            // Heading for a parameter of zero is the trivial zero, whatever
            // state it ends in.
            let vanishing = adjust.iter().find(|&&k| b[k] != 0.0 && cur_p[k].abs() <= 1e-3 * b[k].abs());
            let reason = match (elsewhere, vanishing) {
                (_, Some(&k)) => format!(
                    "the design heads for {} = {:?}, where the parameter vanishes: a trivial zero, not a design (bracket the real one with a range that excludes it)",
                    names[k], cur_p[k]
                ),
                (Some(other), None) => format!(
                    "the branch the design started on ({}) ends near {} = {:?} before ∂Y/∂B vanishes: beyond it the equilibrium is another state ({})",
                    start.class.describe(),
                    names[adjust[0]],
                    cur_p[adjust[0]],
                    other.describe()
                ),
                (None, None) => format!("no equilibrium near the design reached after {it} iterations"),
            };
            return Err(Error::NoPlacement {
                adjust: adjust_names,
                closest: best.1[adjust[0]],
                sensitivity: best.0,
                reason,
            });
        };
        let moved = step.iter().fold(0.0_f64, |a, x| a.max((alpha * x).abs()));
        u = un;
        cur = e;
        if cur.g.abs() < best.0 {
            best = (cur.g.abs(), params_of(&u));
        }
        let natural_here = natural.max(cur.gmax);
        // On the constraint (g = 0 to working precision) and, with several
        // parameters, settled at the least-change point.
        let on = cur.g.abs() <= 1e-11 * natural_here || (moved <= 1e-12 && cur.g.abs() <= 1e-8 * natural_here);
        if on && (adjust.len() == 1 || moved <= 1e-9) {
            return Ok((params_of(&u), cur, it));
        }
    }
    Err(Error::NoPlacement {
        adjust: adjust_names,
        closest: best.1[adjust[0]],
        sensitivity: best.0,
        reason: format!("Newton did not converge in {} iterations (give a --range to bracket)", options.max_iterations),
    })
}

/// A scan sample of g over the adjusted parameter.
#[derive(Clone)]
struct ScanPoint<const NZ: usize> {
    p: f64,
    e: Eval<NZ>,
}

impl<const NZ: usize> Clone for Eval<NZ> {
    fn clone(&self) -> Self {
        Eval {
            z: self.z,
            g: self.g,
            grad: self.grad.clone(),
            gmax: self.gmax,
            dz_dp: self.dz_dp.clone(),
            class: self.class,
        }
    }
}

/// Whether the cubic Hermite interpolant of g on [a, c] changes sign
/// inside (roots hidden between samples of equal sign).
fn hermite_sign_change(a: (f64, f64, f64), c: (f64, f64, f64)) -> bool {
    let h = c.0 - a.0;
    (1..16).any(|k| {
        let t = k as f64 / 16.0;
        let (t2, t3) = (t * t, t * t * t);
        let v = (2.0 * t3 - 3.0 * t2 + 1.0) * a.1
            + (t3 - 2.0 * t2 + t) * h * a.2
            + (-2.0 * t3 + 3.0 * t2) * c.1
            + (t3 - t2) * h * c.2;
        v.signum() != a.1.signum()
    })
}

type Found<const NZ: usize, const NP: usize> = ([f64; NP], Eval<NZ>, usize, Vec<f64>);

fn place_in_range<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    start: &Eval<NZ>,
    b: &[f64; NP],
    omega: f64,
    output: usize,
    param: usize,
    k: usize,
    (lo, hi): (f64, f64),
    options: &PlaceOptions,
    natural: f64,
) -> Result<Found<NZ, NP>> {
    let settings = Settings::default();
    let with = |p: f64| {
        let mut q = *b;
        q[k] = p;
        q
    };
    // From the neighbour's equilibrium, else from the start's, else from
    // the model's initial guess; only states of the start's kind count (a
    // placement stays on its branch: a state at rest reached instead of a
    // lifted one has a sensitivity that vanishes for another reason).
    let elsewhere = std::cell::Cell::new(0usize);
    let at = |guess: &[f64; NZ], p: f64| {
        let found: Vec<Eval<NZ>> = [*guess, start.z, M::INITIAL_GUESS]
            .iter()
            .filter_map(|g| eval_at(m, g, &with(p), omega, output, param, &[k], &settings).ok())
            .collect();
        let on = found.iter().find(|e| e.class == start.class).cloned();
        if on.is_none() && !found.is_empty() {
            elsewhere.set(elsewhere.get() + 1);
        }
        on
    };
    // Scan outward from the start (continuation in P), each solve from its
    // neighbour's equilibrium.
    let n = options.samples;
    let grid: Vec<f64> = (0..=n).map(|i| lo + (hi - lo) * i as f64 / n as f64).collect();
    let p0 = b[k].clamp(lo, hi);
    let first = grid.iter().position(|&p| p >= p0).unwrap_or(n);
    let mut pts: Vec<Option<ScanPoint<NZ>>> = vec![None; n + 1];
    let mut z = start.z;
    for i in first..=n {
        if let Some(e) = at(&z, grid[i]) {
            z = e.z;
            pts[i] = Some(ScanPoint { p: grid[i], e });
        }
    }
    z = start.z;
    for i in (0..first).rev() {
        if let Some(e) = at(&z, grid[i]) {
            z = e.z;
            pts[i] = Some(ScanPoint { p: grid[i], e });
        }
    }
    let solved: Vec<ScanPoint<NZ>> = pts.into_iter().flatten().collect();
    if solved.is_empty() {
        return Err(Error::NoPlacement {
            adjust: M::INFO.param_names()[k].to_string(),
            closest: b[k],
            sensitivity: start.g.abs(),
            reason: format!("no equilibrium at any of the {} scan values in [{lo:?}, {hi:?}]", n + 1),
        });
    }
    let unsolved = n + 1 - solved.len();
    // Brackets: sign changes, and intervals whose Hermite interpolant
    // changes sign (subdivided, bounded).
    let mut brackets: Vec<(ScanPoint<NZ>, ScanPoint<NZ>)> = Vec::new();
    let mut budget = 2000usize;
    // A sign change between two values that are both zero to round-off of
    // the sensitivity's natural size is not a zero crossing.
    let noise = |e: &Eval<NZ>| e.g.abs() <= 1e-10 * natural.max(e.gmax);
    for w in solved.windows(2) {
        let mut stack = vec![(w[0].clone(), w[1].clone(), 0u32)];
        while let Some((a, c, depth)) = stack.pop() {
            if noise(&a.e) && noise(&c.e) {
                continue;
            }
            if a.e.g == 0.0 || a.e.g.signum() != c.e.g.signum() {
                brackets.push((a, c));
                continue;
            }
            if depth >= 12 || budget == 0 || !hermite_sign_change((a.p, a.e.g, a.e.grad[0]), (c.p, c.e.g, c.e.grad[0]))
            {
                continue;
            }
            budget -= 1;
            let mid = 0.5 * (a.p + c.p);
            if let Some(e) = at(&a.e.z, mid) {
                let mp = ScanPoint { p: mid, e };
                stack.push((mp.clone(), c, depth + 1));
                stack.push((a, mp, depth + 1));
            }
        }
    }
    let mut roots: Vec<(f64, Eval<NZ>, usize)> = Vec::new();
    let mut unrefined = Vec::new();
    for (a, c) in &brackets {
        match refine_in_bracket(a, c, options.max_iterations, natural, |guess, p| at(guess, p)) {
            Some(r) => roots.push(r),
            None => unrefined.push((a.p.min(c.p), a.p.max(c.p))),
        }
    }
    // Drop the trivial zero at P = 0 and designs outside the model's domain.
    let size = lo.abs().max(hi.abs());
    let found_any = !roots.is_empty();
    roots.retain(|r| r.0.abs() > 1e-9 * size && m.parameter_domain(&with(r.0)).is_none());
    if roots.is_empty() {
        let closest = solved.iter().min_by(|x, y| x.e.g.abs().total_cmp(&y.e.g.abs())).expect("non-empty");
        let mut reason = if !unrefined.is_empty() {
            format!(
                "∂Y/∂B changes sign in {} but the refinement could not solve there",
                unrefined.iter().map(|(x, y)| format!("[{x:?}, {y:?}]")).collect::<Vec<_>>().join(", ")
            )
        } else if found_any {
            format!(
                "the only zeros in [{lo:?}, {hi:?}] are at {} = 0 (trivial) or outside the model's domain",
                M::INFO.param_names()[k]
            )
        } else {
            format!("∂Y/∂B keeps its sign over [{lo:?}, {hi:?}]")
        };
        reason.push_str(&format!(
            " on the branch the design started on ({}) ({} of {} scan values on it",
            start.class.describe(),
            solved.len(),
            n + 1
        ));
        if elsewhere.get() > 0 {
            reason.push_str(&format!(
                "; {} solves reached another kind of state, which is not this branch",
                elsewhere.get()
            ));
        }
        if unsolved > 0 {
            reason.push_str(
                "; the others have no equilibrium of this kind near their neighbours', so a zero may lie between",
            );
        }
        reason.push(')');
        return Err(Error::NoPlacement {
            adjust: M::INFO.param_names()[k].to_string(),
            closest: closest.p,
            sensitivity: closest.e.g.abs(),
            reason,
        });
    }
    roots.sort_by(|x, y| (x.0 - b[k]).abs().total_cmp(&(y.0 - b[k]).abs()));
    roots.dedup_by(|x, y| (x.0 - y.0).abs() <= 1e-10 * x.0.abs().max(1e-300));
    let (p, e, it) = roots.remove(0);
    let mut others: Vec<f64> = roots.into_iter().map(|r| r.0).collect();
    others.sort_by(f64::total_cmp);
    Ok((with(p), e, it, others))
}

/// Safeguarded Newton on g(p) = 0 inside the bracket [a, c] (bisection
/// when the Newton step leaves it).
fn refine_in_bracket<const NZ: usize>(
    a: &ScanPoint<NZ>,
    c: &ScanPoint<NZ>,
    max_iterations: usize,
    natural: f64,
    at: impl Fn(&[f64; NZ], f64) -> Option<Eval<NZ>>,
) -> Option<(f64, Eval<NZ>, usize)> {
    if a.e.g == 0.0 {
        return Some((a.p, a.e.clone(), 0));
    }
    let (mut lo, mut hi) = (a.clone(), c.clone());
    if lo.p > hi.p {
        std::mem::swap(&mut lo, &mut hi);
    }
    let mut x = lo.p - lo.e.g * (hi.p - lo.p) / (hi.e.g - lo.e.g);
    let mut z = lo.e.z;
    for it in 1..=max_iterations {
        let e = at(&z, x)?;
        z = e.z;
        let nat = natural.max(e.gmax);
        if e.g.abs() <= 1e-11 * nat {
            return Some((x, e, it));
        }
        if e.g.signum() == lo.e.g.signum() {
            lo = ScanPoint { p: x, e: e.clone() };
        } else {
            hi = ScanPoint { p: x, e: e.clone() };
        }
        if hi.p - lo.p <= 1e-14 * x.abs().max(1e-300) {
            return (e.g.abs() <= 1e-8 * nat).then_some((x, e, it));
        }
        let newton = x - e.g / e.grad[0];
        x = if e.grad[0] != 0.0 && newton > lo.p && newton < hi.p { newton } else { 0.5 * (lo.p + hi.p) };
    }
    None
}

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

/// What [`allocate`] allocates, and to what.
#[derive(Debug, Clone, PartialEq)]
pub struct AllocateOptions<const NP: usize> {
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

impl<const NP: usize> AllocateOptions<NP> {
    /// Statistical allocation of `params` with the default costs, no bounds,
    /// normal tolerances at 99.73 %.
    pub fn new(params: Vec<usize>) -> Self {
        AllocateOptions {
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

/// One allocated tolerance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocated {
    /// Parameter index.
    pub index: usize,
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
    /// The held (toleranced, not allocated) parameters.
    pub held: Vec<usize>,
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
}

/// The loosest tolerances on `options.params` that keep z_output within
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
/// use spintol::design::{allocate, AllocateOptions};
/// use spintol::models::governor::Governor;
/// let eq = Governor::study(4.0).equilibrium()?;
/// // d within ±50 µm at 99.73 % by the tolerances of a and k.
/// let a = allocate(&Governor, &eq, 0, 50e-6, 0.9973, &AllocateOptions::new(vec![1, 3]))?;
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
    output: usize,
    spec: f64,
    reliability: f64,
    options: &AllocateOptions<NP>,
) -> Result<Allocation<NP>> {
    let names = M::INFO.param_names();
    if output >= NZ {
        return Err(Error::InvalidInput(format!("output index {output} out of range")));
    }
    if !(spec > 0.0 && spec.is_finite()) {
        return Err(Error::InvalidInput(format!("the spec half-width must be positive and finite, got {spec}")));
    }
    if !(0.01..1.0).contains(&reliability) {
        return Err(Error::InvalidInput(format!("the spec reliability must be in [0.01, 1), got {reliability}")));
    }
    // A spread below what f64 resolves at the output's value is round-off.
    let resolution = 64.0 * f64::EPSILON * eq.z.get(output).map_or(0.0, |y| y.abs());
    if spec <= resolution {
        return Err(Error::InfeasibleAllocation {
            reason: format!(
                "the spec ±{spec:e} is below the resolution of the output at its value ({resolution:.2e} = 64 ε |Y|): a spread that small cannot be told from round-off, expected a larger spec"
            ),
        });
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
    let s = sensitivities(m, eq);
    let ks = sigmas_for(reliability);
    let sigma_allowed = spec / ks;
    let p = &options.params;
    // The held tolerances: every toleranced parameter not allocated keeps
    // its tolerance and its share of the spec.
    let mut held = options.held.clone();
    for &k in p {
        held.set(k, None);
    }
    held.validate(&names)?;
    for &k in p {
        for j in held.active() {
            if options.held.correlation[k][j] != 0.0 {
                return Err(Error::InvalidInput(format!(
                    "`{}` is allocated but correlated with the held `{}`, expected correlations only among held parameters",
                    names[k], names[j]
                )));
            }
        }
    }
    for (a, &k) in p.iter().enumerate() {
        for &j in &p[a + 1..] {
            if options.held.correlation[k][j] != 0.0 {
                return Err(Error::InvalidInput(format!(
                    "`{}` and `{}` are both allocated and correlated: the closed-form allocation assumes independent tolerances, expected to allocate one of them or drop the correlation",
                    names[k], names[j]
                )));
            }
        }
    }
    let held_active = held.active();
    let held_measure = if options.worst_case {
        held_active.iter().map(|&j| (s.dz_db[output][j] * held.entries[j].map_or(0.0, |t| t.half_width)).abs()).sum()
    } else {
        let cov = held.covariance();
        let mut v = 0.0;
        for &i in &held_active {
            for &j in &held_active {
                v += s.dz_db[output][i] * cov[i][j] * s.dz_db[output][j];
            }
        }
        v.max(0.0).sqrt()
    };
    // c_i = T_i / σ_i.
    let c: Vec<f64> = p
        .iter()
        .map(|&k| 1.0 / Tolerance { half_width: 1.0, distribution: options.distributions[k] }.sigma())
        .collect();
    let g: Vec<f64> = p.iter().map(|&k| s.dz_db[output][k]).collect();
    if g.iter().any(|x| !x.is_finite()) {
        return Err(Error::InvalidInput("a sensitivity is not finite at this equilibrium".into()));
    }
    // Y's natural size over each parameter's: a sensitivity below 1e-12 of
    // it is no first-order effect.
    let unit_y = M::INFO.natural_size(output, eq.z[output]);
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
                    reason: format!(
                        "the lower bound {} of `{}` is above {d:.4e}, the largest half-width inside the model's parameter domain",
                        lo, names[k]
                    ),
                });
            }
        }
    }
    let upper_of = |i: usize| -> (f64, bool) {
        let user = options.max[p[i]].unwrap_or(f64::INFINITY);
        match domain_max[i] {
            Some(d) if d < user => (d, true),
            _ => (user, false),
        }
    };
    // T_i as a function of the log multiplier λ = ln μ, in logarithms so
    // that no exponent overflows whatever the cost exponents, clamped to
    // the bounds: T_i = exp((ln K_i − λ)/(k_i + 2)) (RSS) or
    // exp((ln K_i − λ)/(k_i + 1)) (worst case).
    let t_of = |lambda: f64| -> Vec<f64> {
        (0..p.len())
            .map(|i| {
                let k = p[i];
                let cost = options.costs[k];
                let raw = if free[i] {
                    f64::INFINITY
                } else if options.worst_case {
                    (((cost.k * cost.b / g[i].abs()).ln() - lambda) / (cost.k + 1.0)).exp()
                } else {
                    (((cost.k * cost.b * c[i] * c[i] / (2.0 * g[i] * g[i])).ln() - lambda) / (cost.k + 2.0)).exp()
                };
                let lo = options.min[k].unwrap_or(0.0);
                raw.clamp(lo, upper_of(i).0.max(lo))
            })
            .collect()
    };
    let measure = |t: &[f64]| -> f64 {
        if options.worst_case {
            (0..p.len()).filter(|&i| !free[i]).map(|i| g[i].abs() * t[i]).sum()
        } else {
            (0..p.len()).filter(|&i| !free[i]).map(|i| (g[i] * t[i] / c[i]).powi(2)).sum::<f64>().sqrt()
        }
    };
    // What the allocated parameters may use of a target once the held ones
    // have taken theirs.
    let budget = |target: f64| -> f64 {
        if options.worst_case {
            target - held_measure
        } else {
            (target * target - held_measure * held_measure).max(0.0).sqrt()
        }
    };
    let held_names = || held_active.iter().map(|&j| names[j]).collect::<Vec<_>>().join(", ");
    let solve_for = |target: f64| -> Result<(Vec<f64>, bool)> {
        if held_measure >= target {
            return Err(Error::InfeasibleAllocation {
                reason: format!(
                    "the tolerances held ({}) already give {} {:.4e}, at or above the {:.4e} the spec allows",
                    held_names(),
                    if options.worst_case { "a worst-case deviation of" } else { "σ =" },
                    held_measure,
                    target
                ),
            });
        }
        let target = budget(target);
        // Every parameter at its upper bound (free ones too) meets it: slack.
        let upper: Vec<f64> = t_of(f64::NEG_INFINITY);
        if upper.iter().zip(&free).all(|(t, f)| t.is_finite() || *f) && measure(&upper) <= target {
            return Ok((upper, true));
        }
        let lower: Vec<f64> = t_of(f64::INFINITY);
        if measure(&lower) > target * (1.0 + 1e-12) {
            return Err(Error::InfeasibleAllocation {
                reason: format!(
                    "even at the lower bounds the {} is {:.4e}, above the {:.4e} the spec leaves them",
                    if options.worst_case { "worst-case deviation" } else { "first-order σ" },
                    measure(&lower),
                    target
                ),
            });
        }
        // Bisection on λ = ln μ (the measure decreases with λ), from a
        // bracket widened until it holds.
        let (mut lo, mut hi) = (-50.0_f64, 50.0_f64);
        for _ in 0..60 {
            if measure(&t_of(lo)) > target {
                break;
            }
            lo *= 2.0;
        }
        for _ in 0..60 {
            if measure(&t_of(hi)) <= target {
                break;
            }
            hi *= 2.0;
        }
        for _ in 0..400 {
            let mid = 0.5 * (lo + hi);
            if measure(&t_of(mid)) > target {
                lo = mid;
            } else {
                hi = mid;
            }
            if hi - lo <= 1e-13 * hi.abs().max(1.0) {
                break;
            }
        }
        let t = t_of(hi);
        if let Some(i) = (0..p.len()).find(|&i| !free[i] && !t[i].is_finite()) {
            return Err(Error::InvalidInput(format!(
                "the spec leaves the tolerance of `{}` unbounded (it overflows f64), expected a spec of the output's physical size or a --max for it",
                names[p[i]]
            )));
        }
        if !(measure(&t) <= target * (1.0 + 1e-9)) {
            return Err(Error::InfeasibleAllocation {
                reason: format!(
                    "the multiplier search did not meet the target (measure {:.4e} against {:.4e}): costs of very different scales or exponents",
                    measure(&t),
                    target
                ),
            });
        }
        Ok((t, false))
    };
    let allowed = if options.worst_case { spec } else { sigma_allowed };
    let tolerances_of = |t: &[f64]| -> Tolerances<NP> {
        let mut tol = held.clone();
        for (i, &k) in p.iter().enumerate() {
            if t[i].is_finite() {
                tol.set(k, Some(Tolerance { half_width: t[i], distribution: options.distributions[k] }));
            }
        }
        tol
    };
    let second_order_sigma = |t: &[f64]| -> Result<Option<f64>> {
        let tol = tolerances_of(t);
        if tol.active().is_empty() {
            return Ok(None);
        }
        let pr = propagate(m, eq, &tol)?;
        Ok(Some(pr.responses[output].sigma_second_order.unwrap_or(pr.responses[output].sigma_first_order)))
    };
    let (mut t, mut slack) = solve_for(allowed)?;
    let mut iterations = 0;
    let mut sigma2 = None;
    if !options.worst_case {
        sigma2 = second_order_sigma(&t)?;
        if options.second_order && !slack && sigma2.is_some_and(|s2| s2 > allowed * 1.001) {
            // Lower the first-order target until the second-order σ meets
            // the spec: a few fixed-point steps, then bisection in log.
            let mut target = allowed;
            let mut done = false;
            while iterations < 8 {
                let s2 = sigma2.unwrap_or(allowed);
                target *= allowed / s2;
                iterations += 1;
                let (tn, sl) = solve_for(target)?;
                t = tn;
                slack = sl;
                sigma2 = second_order_sigma(&t)?;
                if sigma2.is_some_and(|s2| s2 <= allowed * 1.001 && s2 >= allowed * 0.99) {
                    done = true;
                    break;
                }
            }
            if !done {
                let (mut lo, mut hi) = ((allowed * 1e-9).ln(), allowed.ln());
                let (t_lo, _) = solve_for(lo.exp())?;
                if second_order_sigma(&t_lo)?.is_some_and(|s2| s2 > allowed * 1.001) {
                    return Err(Error::InfeasibleAllocation {
                        reason: format!(
                            "the second-order σ stays above the allowed {allowed:e} even with the first-order target 10⁹ times smaller"
                        ),
                    });
                }
                for _ in 0..80 {
                    let mid = 0.5 * (lo + hi);
                    let (tm, _) = solve_for(mid.exp())?;
                    if second_order_sigma(&tm)?.is_some_and(|s2| s2 > allowed) {
                        hi = mid;
                    } else {
                        lo = mid;
                    }
                    iterations += 1;
                    if hi - lo < 1e-9 {
                        break;
                    }
                }
                let (tn, sl) = solve_for(lo.exp())?;
                t = tn;
                slack = sl;
                sigma2 = second_order_sigma(&t)?;
            }
        }
    }
    // Tolerances so wide that the expansion no longer describes the output
    // (a spec of kilometres on a 0.1 m part) are no allocation: the linear
    // model that sized them does not hold there.
    let final_tol = tolerances_of(&t);
    if !final_tol.active().is_empty() {
        let r = &propagate(m, eq, &final_tol)?.responses[output];
        if r.nonlinearity > 0.5 {
            return Err(Error::InfeasibleAllocation {
                reason: format!(
                    "the tolerances that meet ±{spec:e} reach beyond the second-order expansion (its terms are {:.3e} times the first-order σ): only a Monte Carlo describes the spread there; expected a tighter spec or upper bounds on the tolerances",
                    r.nonlinearity
                ),
            });
        }
    }
    let m1 = measure(&t);
    let total1 = if options.worst_case { m1 + held_measure } else { m1.hypot(held_measure) };
    let allocated = (0..p.len())
        .map(|i| {
            let k = p[i];
            let share = if free[i] || total1 == 0.0 {
                0.0
            } else if options.worst_case {
                g[i].abs() * t[i] / total1
            } else {
                (g[i] * t[i] / c[i]).powi(2) / (total1 * total1)
            };
            let (hi, from_domain) = upper_of(i);
            let at_bound = if options.min[k] == Some(t[i]) {
                Some(true)
            } else if hi == t[i] && hi.is_finite() {
                Some(false)
            } else {
                None
            };
            Allocated {
                index: k,
                gradient: g[i],
                half_width: t[i],
                share,
                at_bound,
                bound_from_domain: at_bound == Some(false) && from_domain,
                free: free[i],
            }
        })
        .collect::<Vec<_>>();
    let cost: f64 =
        allocated.iter().filter(|a| a.half_width.is_finite()).map(|a| options.costs[a.index].of(a.half_width)).sum();
    if !cost.is_finite() {
        return Err(Error::InvalidInput(
            "the cost model overflows: Σ (A + B/T^k) is not finite at the allocated tolerances, expected costs of a representable size".into(),
        ));
    }
    Ok(Allocation {
        tolerances: tolerances_of(&t),
        allocated,
        cost,
        sigma_first_order: total1,
        sigma_second_order: sigma2,
        sigma_allowed,
        second_order_iterations: iterations,
        slack,
        held: held_active,
    })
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

/// The unit eigenvector of the simple zero eigenvalue of the symmetric
/// part of `j`, or the reason there is none.
/// The magnitudes of the terms summed into J (`jacobian_magnitude`).
fn magnitude<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
) -> [[f64; NZ]; NZ] {
    let mut mag = [[0.0; NZ]; NZ];
    m.jacobian_magnitude(z, b, omega, &mut mag);
    mag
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
