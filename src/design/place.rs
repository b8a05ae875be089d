//! Placing a zero of a sensitivity: the design parameters P at which
//! ∂Y/∂B = 0 at a given speed (Newton on ∂Y/∂B with the exact ∂²Y/∂B∂P,
//! bracketing over a range, the least relative change for several), on the
//! branch the design starts from.

use super::speeds::magnitude;
use crate::error::{Error, NonFiniteAt, PlacementFailure, Result, ScanFailure};
use crate::kinds::StateClass;
use crate::model::{Response, ScalarResidual};
use crate::solve::{Equilibrium, Settings};

/// One adjusted parameter of a [`Placement`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Adjusted {
    /// Its index in the model's parameters.
    pub index: usize,
    /// Its name.
    name: &'static str,
    /// Value before.
    pub before: f64,
    /// Value found.
    pub after: f64,
}

impl Adjusted {
    /// The parameter's name.
    pub fn name(&self) -> &'static str {
        self.name
    }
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
    /// The response's value.
    y: f64,
    g: f64,
    grad: Vec<f64>,
    /// The sensitivity's natural size: the largest |∂z_r/∂B| over all
    /// entries of z, or an output's size of terms over |B|.
    gmax: f64,
    /// ∂z/∂P of each adjusted parameter (the branch's first-order prediction).
    dz_dp: Vec<[f64; NZ]>,
    /// Which kind of state it is: a placement stays on the branch it starts
    /// from, so every state it passes has the start's.
    class: StateClass,
}

/// The class of an equilibrium (stability, and whether it is at rest: an
/// equilibrium at every Ω, whose coordinates' sensitivities to many
/// parameters vanish identically).
fn class_of<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: &M, e: &Equilibrium<NZ, NP>) -> StateClass {
    StateClass { stability: e.stability().verdict, at_rest: at_rest(m, &e.z, &e.b, e.omega) }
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
    output: Response,
    param: usize,
    adjust: &[usize],
    settings: &Settings,
) -> Result<Eval<NZ>> {
    let mut ps = vec![param];
    ps.extend(adjust.iter().copied().filter(|&k| k != param));
    let (e, s, so) = crate::sweep::zero::sens_at(m, b, guess, omega, &ps, settings)?;
    let grad: Vec<f64> = adjust.iter().map(|&k| so.hessian(output)[param][k]).collect();
    let g = s.gradient(output)[param];
    if !(g.is_finite() && grad.iter().all(|x| x.is_finite())) {
        let at = match output {
            Response::Z(i) => NonFiniteAt::Entry(i),
            Response::Output(k) => NonFiniteAt::Output(M::OUTPUTS[k].name),
        };
        return Err(Error::NonFinite { what: "sensitivity ∂Y/∂B or its derivative", at, omega });
    }
    let gmax = match output {
        Response::Z(_) => (0..NZ).fold(0.0_f64, |a, r| a.max(s.dz_db[r][param].abs())),
        Response::Output(_) => {
            let b_size = if b[param] != 0.0 { b[param].abs() } else { 1.0 };
            crate::sensitivity::response_size_at(m, output, &e.z, b, omega) / b_size
        }
    };
    let dz_dp = adjust.iter().map(|&k| std::array::from_fn(|r| s.dz_db[r][k])).collect();
    let y = e.response_value(output)?;
    Ok(Eval { z: e.z, y, g, grad, gmax, dz_dp, class: class_of(m, &e) })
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
/// use spintol::{Model, Response};
/// // Put the ball-mass zero of the collar position d at 10 rad/s by the arm length L.
/// let (d, m_ball, l) = (Response::Z(0), 5, 0);
/// let p = place(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 10.0, d, m_ball, &[l], &PlaceOptions::default())?;
/// assert!((p.adjusted[0].after - 0.12533).abs() < 1e-4); // closed form: g / (Ω² cos θ₀)
/// # Ok::<(), spintol::Error>(())
/// ```
pub fn place<M: ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: &M,
    z0: &[f64; NZ],
    b: &[f64; NP],
    omega: f64,
    output: Response,
    param: usize,
    adjust: &[usize],
    options: &PlaceOptions,
) -> Result<Placement<NZ, NP>> {
    let names = M::INFO.param_names();
    let valid = match output {
        Response::Z(i) => i < NZ,
        Response::Output(k) => k < M::OUTPUTS.len(),
    };
    if !valid || param >= NP || adjust.is_empty() || adjust.iter().any(|&k| k >= NP) {
        return Err(Error::InvalidInput(format!(
            "placement needs an output, a parameter and at least one parameter to adjust (got output {output:?}, parameter {param}, adjust {adjust:?})"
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
    let unit_y = match output {
        Response::Z(i) => M::INFO.natural_size(i, start.y),
        Response::Output(_) => start.y.abs(),
    };
    let b_size = if b[param] != 0.0 { b[param].abs() } else { 1.0 };
    let natural = start.gmax.max(g0.abs()).max(unit_y / b_size).max(1e-300);
    let done = |params: [f64; NP], e: &Eval<NZ>, it: usize, others: Vec<f64>| Placement {
        params,
        adjusted: adjust
            .iter()
            .map(|&k| Adjusted { index: k, name: names[k], before: b[k], after: params[k] })
            .collect(),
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
                closest: adjust.iter().map(|&k| (names[k], b[k])).collect(),
                sensitivity: g0.abs(),
                reason: PlacementFailure::VanishesIdentically { state: start.class, omega },
            });
        }
        return Ok(Placement { already_zero: true, ..done(*b, &start, 0, Vec::new()) });
    }
    // A zero where an adjusted parameter vanishes or changes sign is the
    // trivial one (a pendulum of length 0, no gravity), not a design; and a
    // design must satisfy the model's parameter conditions.
    let trivial = |p: &[f64; NP]| -> Option<PlacementFailure> {
        for &k in adjust {
            if b[k] != 0.0 && (p[k].abs() <= 1e-6 * b[k].abs() || p[k].signum() != b[k].signum()) {
                return Some(PlacementFailure::TrivialZero { parameter: names[k], value: p[k] });
            }
        }
        m.parameter_domain(p).map(|v| PlacementFailure::OutsideDomain { condition: v.condition, value: v.value })
    };
    if let Some((lo, hi)) = options.range {
        let k = adjust[0];
        if !(lo < hi && lo.is_finite() && hi.is_finite()) {
            return Err(Error::InvalidInput(format!("the range must be finite with lo < hi, got [{lo:?}, {hi:?}]")));
        }
        return place_in_range(m, &start, b, omega, output, param, k, (lo, hi), options, natural)
            .map(|(p, e, it, others)| done(p, &e, it, others));
    }
    let result = place_newton(m, b, omega, output, param, adjust, options, &start, &settings)?;
    if let Some(reason) = trivial(&result.0) {
        return Err(Error::NoPlacement {
            closest: adjust.iter().map(|&k| (names[k], result.0[k])).collect(),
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
    output: Response,
    param: usize,
    adjust: &[usize],
    options: &PlaceOptions,
    start: &Eval<NZ>,
    settings: &Settings,
) -> Result<([f64; NP], Eval<NZ>, usize)> {
    let names = M::INFO.param_names();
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
                closest: adjust.iter().map(|&k| (names[k], best.1[k])).collect(),
                sensitivity: best.0,
                reason: PlacementFailure::NoLeverage,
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
                (_, Some(&k)) => PlacementFailure::HeadsForZero { parameter: names[k], value: cur_p[k] },
                (Some(other), None) => PlacementFailure::BranchEnds {
                    state: start.class,
                    parameter: names[adjust[0]],
                    value: cur_p[adjust[0]],
                    beyond: other,
                },
                (None, None) => PlacementFailure::NoEquilibriumNear { iterations: it },
            };
            return Err(Error::NoPlacement {
                closest: adjust.iter().map(|&k| (names[k], best.1[k])).collect(),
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
        // Judged at the current design: a sensitivity that shrinks only
        // because the output does (a radius ∝ an arm length heading for 0)
        // is not a zero.
        let b_size = if b[param] != 0.0 { b[param].abs() } else { 1.0 };
        let unit_here = match output {
            Response::Z(i) => M::INFO.natural_size(i, cur.y),
            Response::Output(_) => cur.y.abs(),
        };
        let natural_here = cur.gmax.max(unit_here / b_size).max(1e-300);
        // On the constraint (g = 0 to working precision) and, with several
        // parameters, settled at the least-change point.
        let on = cur.g.abs() <= 1e-11 * natural_here || (moved <= 1e-12 && cur.g.abs() <= 1e-8 * natural_here);
        if on && (adjust.len() == 1 || moved <= 1e-9) {
            return Ok((params_of(&u), cur, it));
        }
    }
    Err(Error::NoPlacement {
        closest: adjust.iter().map(|&k| (names[k], best.1[k])).collect(),
        sensitivity: best.0,
        reason: PlacementFailure::NoConvergence { iterations: options.max_iterations },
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
            y: self.y,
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
    output: Response,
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
            closest: vec![(M::INFO.param_names()[k], b[k])],
            sensitivity: start.g.abs(),
            reason: PlacementFailure::NoEquilibriumInScan { values: n + 1, range: (lo, hi) },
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
        match refine_in_bracket(a, c, options.max_iterations, natural, &|guess, p| at(guess, p)) {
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
        let reason = PlacementFailure::NoZeroInScan(Box::new(ScanFailure {
            parameter: M::INFO.param_names()[k],
            range: (lo, hi),
            unrefined,
            only_excluded: found_any,
            state: start.class,
            on_branch: solved.len(),
            values: n + 1,
            elsewhere: elsewhere.get(),
            unsolved,
        }));
        return Err(Error::NoPlacement {
            closest: vec![(M::INFO.param_names()[k], closest.p)],
            sensitivity: closest.e.g.abs(),
            reason,
        });
    }
    crate::linalg::sort_by_f64(&mut roots, |x| (x.0 - b[k]).abs());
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
    at: &dyn Fn(&[f64; NZ], f64) -> Option<Eval<NZ>>,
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
