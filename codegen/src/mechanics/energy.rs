//! Energies: V (gravity, springs and constant loads) and T₀, the kinetic
//! energy at q̇ = 0 with each driven coordinate q_p turning at its rate
//! q̇_p (Ω unless the joint gives a `rate`):
//!
//! ```text
//! T₀ = Σ_bodies ½ m |v_G|² + ½ ω_bᵀ I_G ω_b,   v_G = Σ_p ∂r_G/∂q_p · q̇_p,
//!                                               ω_b = Rᵀ ω (body frame)
//! ```
//!
//! and the check that the driven coordinates are cyclic.

use super::pose::{self, Pose, Vec3};
use crate::diag::Diagnostic;
use crate::expr::{eval_all, ExprId};
use crate::schema::{CoordKind, Force, Frame, Model};

/// V, and for each spring its squared length and for each point force its
/// point's world coordinates (by the force's index), from which
/// [`check_forces_act`] judges that each acts as the mechanism moves.
pub fn potential_terms(model: &mut Model, poses: &[Pose]) -> (ExprId, Vec<(usize, Vec<ExprId>)>) {
    let mut terms = Vec::new();
    let mut by_force = Vec::new();
    let g = model.gravity;
    for bi in 0..model.bodies.len() {
        let b = model.bodies[bi].clone();
        let r = pose::frame_point(model, poses, Frame::Body(bi), &b.com);
        let pool = &mut model.pool;
        let gr = pose::dot(pool, &g, &r);
        let mgr = pool.mul(b.mass, gr);
        terms.push(pool.neg(mgr));
    }
    for (fi, f) in model.forces.clone().into_iter().enumerate() {
        match f {
            Force::Spring { points, stiffness, free_length } => {
                let a = pose::point_world(model, poses, points[0]);
                let b = pose::point_world(model, poses, points[1]);
                let pool = &mut model.pool;
                let sq: Vec<ExprId> = (0..3)
                    .map(|i| {
                        let d = pool.sub(a[i], b[i]);
                        pool.powi(d, 2)
                    })
                    .collect();
                let len2 = pool.sum(sq);
                by_force.push((fi, vec![len2]));
                // ½ k (|d| − L₀)²; with L₀ = 0 this is ½ k |d|², no root needed.
                let stretch2 = if pool.is_zero(free_length) {
                    len2
                } else {
                    let len = pool.sqrt(len2);
                    let s = pool.sub(len, free_length);
                    pool.powi(s, 2)
                };
                let ks = pool.mul(stiffness, stretch2);
                terms.push(pool.scale(0.5, ks));
            }
            Force::TorsionSpring { joint, stiffness, free_angle } => {
                let phi = model.joints[joint].displacement;
                let pool = &mut model.pool;
                let s = pool.sub(phi, free_angle);
                let s2 = pool.powi(s, 2);
                let ks = pool.mul(stiffness, s2);
                terms.push(pool.scale(0.5, ks));
            }
            Force::JointLoad { joint, value } => {
                // A constant generalized force Q on the joint: V = −Q φ.
                let phi = model.joints[joint].displacement;
                let pool = &mut model.pool;
                let w = pool.mul(value, phi);
                terms.push(pool.neg(w));
            }
            Force::PointForce { point, force } => {
                // A constant world force F on a point: V = −F·r.
                let r = pose::point_world(model, poses, point);
                by_force.push((fi, r.to_vec()));
                let pool = &mut model.pool;
                let w = pose::dot(pool, &force, &r);
                terms.push(pool.neg(w));
            }
        }
    }
    (model.pool.sum(terms), by_force)
}

/// Rejects a spring whose length, or a point force whose point, does not
/// change as the free coordinates move (a spring between two bodies welded
/// together, a force on a body welded to ground or on a point of a driven
/// axis): it acts on nothing. Judged at a few pseudo-random configurations
/// by central differences of the values (no new expression is built, so
/// the generated code does not change).
pub fn check_forces_act(model: &Model, terms: &[(usize, Vec<ExprId>)]) -> Result<(), Vec<Diagnostic>> {
    let free: Vec<usize> = (0..model.coords.len()).filter(|&i| !model.coords[i].driven).collect();
    let mut rand = crate::sample::uniform(0x6A09_E667_F3BC_C909);
    let mut configs = Vec::new();
    for _ in 0..4 {
        let mut vals = model.nominal_symbols();
        for c in &model.coords {
            vals[c.sym.0 as usize] = match c.kind {
                CoordKind::Angle => (2.0 * rand() - 1.0) * 3.0,
                CoordKind::Length => c.initial + (2.0 * rand() - 1.0) * (0.5 * c.initial.abs() + 0.1),
            };
        }
        configs.push(vals);
    }
    let mut diags = Vec::new();
    for (fi, exprs) in terms {
        let fi = *fi;
        let acts = exprs.iter().any(|&term| {
            configs.iter().any(|vals| {
                let v0 = model.pool.eval(term, vals);
                free.iter().any(|&i| {
                    let s = model.coords[i].sym.0 as usize;
                    let h = 1e-4 * (vals[s].abs() + 1e-2);
                    let (mut p, mut m) = (vals.clone(), vals.clone());
                    p[s] += h;
                    m[s] -= h;
                    let (vp, vm) = (model.pool.eval(term, &p), model.pool.eval(term, &m));
                    // NaN cannot tell: it counts as acting (other checks see it).
                    !((vp - vm).abs() <= 1e-10 * (v0.abs() + vp.abs() + vm.abs()))
                })
            })
        });
        if !acts {
            let what = match model.forces[fi] {
                Force::Spring { .. } => "this spring's length does not change as the mechanism moves (its points are on bodies that move together)",
                _ => "this force does no work as the mechanism moves (its point does not move with any free coordinate)",
            };
            diags.push(
                model
                    .diag_at(&model.force_paths[fi], format!("{what}, so it acts on nothing"))
                    .with_hint("expected a force between parts that move relative to each other"),
            );
        }
    }
    if diags.is_empty() {
        Ok(())
    } else {
        Err(diags)
    }
}

/// Each body's ½ m |v_G|² and ½ ω_bᵀ I ω_b (ω_b = Rᵀ ω), in body order,
/// with the coordinates moving at `rates` (symbol, velocity: v_G =
/// Σ ∂r_G/∂q · q̇) and the bodies' world angular velocities `omegas`.
fn body_energies(
    model: &mut Model,
    poses: &[Pose],
    rates: &[(crate::expr::SymId, ExprId)],
    omegas: &[Vec3],
) -> Vec<ExprId> {
    let mut terms = Vec::new();
    for bi in 0..model.bodies.len() {
        let b = model.bodies[bi].clone();
        let r = pose::frame_point(model, poses, Frame::Body(bi), &b.com);
        let pool = &mut model.pool;
        let v: Vec3 = std::array::from_fn(|i| pose::rate_of(pool, r[i], rates));
        let v2 = pose::dot(pool, &v, &v);
        let mv2 = pool.mul(b.mass, v2);
        terms.push(pool.scale(0.5, mv2));
        let wb = pose::mat_t_vec(pool, &poses[bi].rotation, &omegas[bi]);
        let iw = pose::mat_vec(pool, &b.inertia, &wb);
        let wiw = pose::dot(pool, &wb, &iw);
        terms.push(pool.scale(0.5, wiw));
    }
    terms
}

pub fn kinetic_at_rest(model: &mut Model, poses: &[Pose]) -> ExprId {
    let (driven, common) = pose::driven_rates(model);
    let spins: Vec<Vec3> = poses.iter().map(|p| p.spin).collect();
    let terms = body_energies(model, poses, &driven, &spins);
    let pool = &mut model.pool;
    let t = pool.sum(terms);
    match common {
        Some(omega) => {
            let w2 = pool.powi(omega, 2);
            pool.mul(t, w2)
        }
        None => t,
    }
}

/// Rejects a model whose amended potential or constraints depend on a driven
/// coordinate: it has no steady (relative) equilibrium. The test is numeric,
/// at a few fixed pseudo-random configurations, because a dependence that
/// cancels (sin² + cos²) need not simplify to a symbolic zero.
pub fn check_cyclic(model: &mut Model, v_eff: ExprId, phi: &[ExprId]) -> Result<(), Vec<Diagnostic>> {
    // A driven joint at `rate: 0` does not turn: it is held at angle 0, and
    // what it carries need not be symmetric.
    let turning = |c: &crate::schema::Coord| c.driven && !c.rate.is_some_and(|r| model.pool.is_zero(r));
    let driven: Vec<usize> = (0..model.coords.len()).filter(|&i| turning(&model.coords[i])).collect();
    let free: Vec<usize> = (0..model.coords.len()).filter(|&i| !model.coords[i].driven).collect();
    // One reverse sweep for ∂V_eff/∂(every coordinate).
    let order: Vec<usize> = free.iter().chain(&driven).copied().collect();
    let syms: Vec<_> = order.iter().map(|&i| model.coords[i].sym).collect();
    let grad = model.pool.gradient(v_eff, &syms);
    let mut roots = vec![v_eff];
    roots.extend_from_slice(&grad[..free.len()]);
    let n_scale = roots.len();
    for (k, &d) in driven.iter().enumerate() {
        let s = model.coords[d].sym;
        roots.push(grad[free.len() + k]);
        for &p in phi {
            roots.push(model.pool.diff(p, s));
        }
    }
    let mut rand = crate::sample::uniform(0x9E37_79B9_7F4A_7C15);
    let nominal = model.nominal_symbols();
    let mut vals = nominal.clone();
    // The first configuration at the nominal parameters, the others with
    // every parameter moved by up to ±10 % (±0.05 if it is zero): a
    // symmetry that holds only at the nominal values (two equal inertias
    // given as separate parameters, an offset or a gravity component that
    // is zero at nominal) is no steady state once the parameters vary.
    for trial in 0..4 {
        // A perturbed trial that evaluates to NaN (a geometry that does not
        // close at those parameters) is retried with smaller perturbations,
        // so that it does not pass vacuously.
        let amplitudes: &[f64] = if trial == 0 { &[0.0] } else { &[0.2, 0.02, 0.002] };
        let mut r = Vec::new();
        for &amp in amplitudes {
            for p in &model.params {
                let i = p.sym.0 as usize;
                vals[i] = if amp == 0.0 {
                    nominal[i]
                } else if p.nominal != 0.0 {
                    p.nominal * (1.0 + amp * (rand() - 0.5))
                } else {
                    0.5 * amp * (rand() - 0.5)
                };
            }
            for c in &model.coords {
                vals[c.sym.0 as usize] = match c.kind {
                    CoordKind::Angle => (2.0 * rand() - 1.0) * 3.0,
                    CoordKind::Length => c.initial + (2.0 * rand() - 1.0) * (0.5 * c.initial.abs() + 0.1),
                };
            }
            vals[model.omega.0 as usize] = 0.5 + 2.0 * rand();
            r = eval_all(&model.pool, &roots, &vals);
            if r.iter().all(|x| !x.is_nan()) {
                break;
            }
        }
        let scale = r[..n_scale].iter().fold(1e-300_f64, |m, x| m.max(x.abs()));
        let per = 1 + phi.len();
        for (k, &d) in driven.iter().enumerate() {
            let base = n_scale + k * per;
            let dv = r[base];
            let dphi = r[base + 1..base + per].iter().fold(0.0_f64, |m, x| m.max(x.abs()));
            if dv.abs() > 1e-9 * scale || dphi > 1e-9 {
                if dphi <= 1e-9 {
                    if let Some(diag) = load_culprit(model, d, &vals, scale) {
                        return Err(vec![diag]);
                    }
                }
                let mut diag = non_cyclic_diagnostic(model, d, dphi > 1e-9, &vals);
                if trial > 0 {
                    diag.message.push_str(" (at parameters within ±10 % of nominal: it is steady only at the nominal values, for instance with equal inertias given as separate parameters or an offset that is zero at nominal)");
                }
                return Err(vec![diag]);
            }
        }
    }
    Ok(())
}

/// The point force whose work changes with driven coordinate `coord` at
/// the configuration `vals`, as a diagnostic at the force.
fn load_culprit(model: &mut Model, coord: usize, vals: &[f64], scale: f64) -> Option<Diagnostic> {
    let poses = pose::poses(model);
    let sym = model.coords[coord].sym;
    for (fi, f) in model.forces.clone().into_iter().enumerate() {
        let Force::PointForce { point, force } = f else { continue };
        let r = pose::point_world(model, &poses, point);
        let pool = &mut model.pool;
        let w = pose::dot(pool, &force, &r);
        let dw = pool.diff(w, sym);
        if pool.eval(dw, vals).abs() > 1e-9 * scale {
            let name = model.coords[coord].name.clone();
            return Some(
                model
                    .diag_at(&model.force_paths[fi], format!("the work of this point force changes as the driven coordinate `{name}` turns, so the mechanism has no steady equilibrium"))
                    .with_hint("expected a force along the driven axis through the point's path (a thrust or dead load along the spin axis)"),
            );
        }
    }
    None
}

/// Why driven coordinate `coord` is not cyclic, at the place that causes
/// it: a free joint whose displacement formula names the driven
/// coordinate, gravity off the spin axis (at the parameters `vals` of the
/// failing trial), or else the driven joint with what it must carry.
fn non_cyclic_diagnostic(model: &Model, coord: usize, through_constraints: bool, vals: &[f64]) -> Diagnostic {
    let c = &model.coords[coord];
    if let Some(j) = model.joints.iter().find(|j| !j.driven && model.pool.depends_on(j.displacement, c.sym)) {
        return model
            .diag_at(&format!("{}.displacement", j.path), format!("the displacement of joint `{}` depends on the driven coordinate `{}`, so the mechanism's configuration changes as it turns and there is no steady equilibrium", j.name, c.name))
            .with_hint("expected a displacement formula in the joint's own (free) coordinates; the driven rotation is already carried by the joint tree");
    }
    let joint = model.joints.iter().find(|j| j.driven && model.pool.depends_on(j.displacement, c.sym));
    let g: Vec<f64> = model.gravity.iter().map(|&e| model.pool.eval(e, vals)).collect();
    let axis: Option<Vec<f64>> = joint.map(|j| j.axis.iter().map(|&e| model.pool.eval(e, vals)).collect());
    let gravity_off_axis = match &axis {
        Some(a) => {
            let cross = [a[1] * g[2] - a[2] * g[1], a[2] * g[0] - a[0] * g[2], a[0] * g[1] - a[1] * g[0]];
            let gn = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            cross.iter().map(|x| x * x).sum::<f64>().sqrt() > 1e-9 * gn.max(1e-300)
        }
        None => false,
    };
    let on_ground = joint.is_some_and(|j| j.parent == crate::schema::Frame::Ground);
    if gravity_off_axis && !through_constraints && on_ground {
        // At the component that leaves the axis most (g − (g·a) a).
        let a = axis.clone().unwrap_or_default();
        let ga: f64 = g.iter().zip(&a).map(|(x, y)| x * y).sum();
        let off: Vec<f64> = g.iter().zip(&a).map(|(x, y)| (x - ga * y).abs()).collect();
        let k = (0..3).fold(0, |k, i| if off[i] > off[k] { i } else { k });
        let path = if model.gravity_path.is_empty() { String::new() } else { format!("{}[{k}]", model.gravity_path) };
        return model
            .diag_at(&path, format!("gravity is not along the spin axis of driven joint `{}`: the potential changes as the mechanism turns, so there is no steady equilibrium", c.name))
            .with_hint(format!("expected gravity parallel to the driven axis {:?}", axis.unwrap_or_default()));
    }
    let path = joint.map_or_else(|| "joints".to_string(), |j| j.path.clone());
    let what = if through_constraints { "the constraints depend" } else { "the amended potential depends" };
    let hint = if on_ground {
        "expected everything anchored to ground to be symmetric about the driven axis (springs and constraints to ground on the axis)"
    } else {
        "expected what this driven joint carries to be symmetric about its axis (a rotor with its centre of mass on the axis and equal inertias across it), and gravity or loads not to change as it turns"
    };
    model
        .diag_at(&path, format!("{what} on the driven coordinate `{}`, so the mechanism has no steady equilibrium at constant spin rates", c.name))
        .with_hint(hint)
}

/// The kinetic terms of small vibrations (SPEC §9), over the free
/// coordinates, with the driven coordinates at zero.
pub struct Kinetic {
    /// The mass matrix M (symmetric).
    pub mass: Vec<Vec<ExprId>>,
    /// The gyroscopic matrix G (skew).
    pub gyro: Vec<Vec<ExprId>>,
    /// The kinetic energy T in the velocity symbols `qdot`.
    pub energy: ExprId,
    /// One velocity symbol per free coordinate.
    pub qdot: Vec<crate::expr::SymId>,
}

/// The kinetic terms of small motions about a steady state (SPEC §9): with
/// free velocities q̇ and the driven coordinates turning at their rates,
/// T = ½ q̇ᵀ M q̇ + q̇ᵀ g + T₀. Returns M (symmetric) and the gyroscopic
/// matrix G_ij = ∂g_i/∂q_j − ∂g_j/∂q_i (skew), both over the free
/// coordinates `q` and with the driven coordinates at zero (they are
/// cyclic), and T itself (in the velocity symbols, for `verify`). T is
/// built with a velocity symbol per free coordinate and differentiated:
/// M = ∂²T/∂q̇², g = ∂T/∂q̇ at q̇ = 0.
pub fn kinetic_matrices(model: &mut Model, poses: &[Pose], q: &[crate::expr::SymId]) -> Kinetic {
    let qdot: Vec<crate::expr::SymId> = (0..q.len()).map(|i| model.pool.symbol(&format!("__qdot_{i}")).0).collect();
    let mut rates: Vec<(crate::expr::SymId, ExprId)> =
        q.iter().zip(&qdot).map(|(&s, &d)| (s, model.pool.symbol_expr(d))).collect();
    rates.extend(
        model
            .coords
            .iter()
            .filter(|c| c.driven)
            .map(|c| (c.sym, c.rate.expect("validated: every driven coordinate has a rate"))),
    );
    let omegas = angular_velocities(model, poses, &rates);
    let terms = body_energies(model, poses, &rates, &omegas);
    let pool = &mut model.pool;
    let t = pool.sum(terms);
    let zero = pool.zero();
    let mut at_rest: Vec<(crate::expr::SymId, ExprId)> = qdot.iter().map(|&d| (d, zero)).collect();
    at_rest.extend(model.coords.iter().filter(|c| c.driven).map(|c| (c.sym, zero)));
    let driven_zero: Vec<(crate::expr::SymId, ExprId)> = at_rest[qdot.len()..].to_vec();
    let first: Vec<ExprId> = qdot.iter().map(|&d| pool.diff(t, d)).collect();
    let n = q.len();
    // Symmetric: the lower triangle, mirrored.
    let mut mass = vec![vec![zero; n]; n];
    for i in 0..n {
        for j in 0..=i {
            let e = pool.diff(first[i], qdot[j]);
            let e = pool.substitute(e, &driven_zero);
            mass[i][j] = e;
            mass[j][i] = e;
        }
    }
    let g: Vec<ExprId> = first.iter().map(|&e| pool.substitute(e, &at_rest)).collect();
    let dg: Vec<Vec<ExprId>> = g.iter().map(|&gi| q.iter().map(|&qj| pool.diff(gi, qj)).collect()).collect();
    let gyro =
        (0..n).map(|i| (0..n).map(|j| if i == j { zero } else { pool.sub(dg[i][j], dg[j][i]) }).collect()).collect();
    let energy = pool.substitute(t, &driven_zero);
    Kinetic { mass, gyro, energy, qdot }
}

/// World angular velocity of every body with the coordinates moving at
/// `rates` (symbol, velocity): each revolute joint adds its world axis
/// times its displacement's rate to its parent's.
fn angular_velocities(model: &mut Model, poses: &[Pose], rates: &[(crate::expr::SymId, ExprId)]) -> Vec<Vec3> {
    let zero = model.pool.zero();
    let mut out: Vec<Vec3> = vec![[zero; 3]; model.bodies.len()];
    for j in model.joints.clone() {
        let (parent_w, parent_r) = match j.parent {
            Frame::Ground => ([zero; 3], None),
            Frame::Body(p) => (out[p], Some(poses[p].rotation)),
        };
        let pool = &mut model.pool;
        out[j.child] = match j.kind {
            crate::schema::JointKind::Revolute => {
                let axis = match parent_r {
                    Some(r) => pose::mat_vec(pool, &r, &j.axis),
                    None => j.axis,
                };
                let rate = pose::rate_of(pool, j.displacement, rates);
                let extra: Vec3 = std::array::from_fn(|i| pool.mul(axis[i], rate));
                pose::add3(pool, &parent_w, &extra)
            }
            _ => parent_w,
        };
    }
    out
}
