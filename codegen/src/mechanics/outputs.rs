//! Output formulas: the kinematic and force quantities they call for, built
//! from the poses and substituted for their placeholders (SPEC §8).
//!
//! In the steady motion (q̇ = 0, driven coordinates φ_k turning at rates
//! ω_k) a point's inertial velocity and acceleration at the reference
//! instant (every φ_k = 0, the axes of the model file) are
//!
//! ```text
//! v_P = Σ_k ω_k ∂r_P/∂φ_k,   a_P = Σ_k Σ_l ω_k ω_l ∂²r_P/∂φ_k∂φ_l.
//! ```
//!
//! The reaction at a tree joint is what the parent exerts on the child's
//! subtree: with a virtual rigid displacement u of the subtree at the joint
//! (three translations along, three small rotations about the axes of the
//! child's frame at the joint origin), Lagrange's equation for u gives
//! R_u = d/dt(∂T/∂u̇) + ∂(V_eff + λ·Φᶜ)/∂u at u = 0. The first term is the
//! rate of change of the subtree's momentum along the turning axes of u:
//! zero when one rate drives everything (SPEC §8's formula), the
//! gyroscopic load of a rotor spinning in a precessing housing otherwise.

use super::constraints;
use super::energy;
use super::pose::{self, Pose, Vec3};
use crate::expr::{ExprId, SymId};
use crate::schema::{Force, Frame, Model, Quantity, Target};
use std::collections::HashMap;

/// Each output's expression in q, λ, b and Ω (driven coordinates at zero).
pub fn outputs(model: &mut Model, poses: &[Pose], lambda: &[SymId]) -> Vec<ExprId> {
    if model.outputs.is_empty() {
        return Vec::new();
    }
    let mut reactions: HashMap<usize, [ExprId; 6]> = HashMap::new();
    let mut subst: Vec<(SymId, ExprId)> = Vec::new();
    for (sym, q) in model.quantities.clone() {
        let e = match q {
            Quantity::Reaction(j, c) => reactions.entry(j).or_insert_with(|| reaction(model, j, lambda))[c],
            Quantity::Multiplier(k) => model.pool.symbol_expr(lambda[k]),
            other => kinematic(model, poses, other),
        };
        subst.push((sym, e));
    }
    let zero = model.pool.zero();
    let driven: Vec<(SymId, ExprId)> = model.coords.iter().filter(|c| c.driven).map(|c| (c.sym, zero)).collect();
    let exprs: Vec<ExprId> = model.outputs.iter().map(|o| o.expr).collect();
    exprs
        .into_iter()
        .map(|e| {
            let e = model.pool.substitute(e, &subst);
            model.pool.substitute(e, &driven)
        })
        .collect()
}

fn world(model: &mut Model, poses: &[Pose], t: Target) -> Vec3 {
    match t {
        Target::Point(p) => pose::point_world(model, poses, p),
        Target::BodyCom(b) => {
            let com = model.bodies[b].com;
            pose::frame_point(model, poses, Frame::Body(b), &com)
        }
    }
}

fn norm(model: &mut Model, v: &Vec3) -> ExprId {
    let pool = &mut model.pool;
    let s = pose::dot(pool, v, v);
    pool.sqrt(s)
}

/// The steady velocity (`order` 1) or acceleration (2) of `r`.
fn steady(model: &mut Model, r: &Vec3, order: usize) -> Vec3 {
    let driven: Vec<(SymId, ExprId)> = model
        .coords
        .iter()
        .filter(|c| c.driven)
        .map(|c| (c.sym, c.rate.expect("validated: every driven coordinate has a rate")))
        .collect();
    let pool = &mut model.pool;
    std::array::from_fn(|i| {
        let v = pose::rate_of(pool, r[i], &driven);
        if order == 1 {
            v
        } else {
            // Rates are constant: a = Σ_l ω_l ∂v/∂φ_l.
            pose::rate_of(pool, v, &driven)
        }
    })
}

fn kinematic(model: &mut Model, poses: &[Pose], q: Quantity) -> ExprId {
    match q {
        Quantity::Position(t, a) => world(model, poses, t)[a],
        Quantity::Distance(a, b) => {
            let (ra, rb) = (world(model, poses, a), world(model, poses, b));
            let d: Vec3 = std::array::from_fn(|i| model.pool.sub(ra[i], rb[i]));
            norm(model, &d)
        }
        Quantity::Radius(t, j) => {
            let r = world(model, poses, t);
            let joint = model.joints[j].clone();
            let origin = poses[joint.child].origin;
            let axis = match joint.parent {
                Frame::Ground => joint.axis,
                Frame::Body(p) => pose::mat_vec(&mut model.pool, &poses[p].rotation, &joint.axis),
            };
            let pool = &mut model.pool;
            let d: Vec3 = std::array::from_fn(|i| pool.sub(r[i], origin[i]));
            // |d × â| (â a unit vector): no difference of large terms, so
            // that a point near the axis keeps its digits (|d|² − (d·â)²
            // would leave round-off of |d|² where the radius is small).
            let c = cross(pool, &d, &axis);
            norm(model, &c)
        }
        Quantity::Velocity(t, c) | Quantity::Acceleration(t, c) => {
            let r = world(model, poses, t);
            let order = if matches!(q, Quantity::Velocity(..)) { 1 } else { 2 };
            let v = steady(model, &r, order);
            match c {
                Some(a) => v[a],
                None => norm(model, &v),
            }
        }
        Quantity::SpringLength(f) | Quantity::SpringForce(f) => {
            let Force::Spring { points, stiffness, free_length } = model.forces[f].clone() else {
                unreachable!("validated: a spring quantity names a spring")
            };
            let (a, b) = (pose::point_world(model, poses, points[0]), pose::point_world(model, poses, points[1]));
            let d: Vec3 = std::array::from_fn(|i| model.pool.sub(a[i], b[i]));
            let len = norm(model, &d);
            if matches!(q, Quantity::SpringLength(_)) {
                return len;
            }
            let pool = &mut model.pool;
            let s = pool.sub(len, free_length);
            pool.mul(stiffness, s)
        }
        Quantity::Multiplier(_) | Quantity::Reaction(..) => unreachable!("built by `outputs`"),
    }
}

/// The six components of the reaction at joint `j` (force, then moment
/// about the joint origin, in the child's frame), with u at zero.
fn reaction(model: &mut Model, j: usize, lambda: &[SymId]) -> [ExprId; 6] {
    let u: Vec<SymId> = (0..6).map(|i| model.pool.symbol(&format!("__virtual_{j}_{i}")).0).collect();
    let ue: [ExprId; 6] = std::array::from_fn(|i| model.pool.symbol_expr(u[i]));
    let poses = pose::poses_with(model, Some((j, ue)));
    let (v, _) = energy::potential_terms(model, &poses);
    let t0 = energy::kinetic_at_rest(model, &poses);
    let phi = constraints::constraint_equations(model, &poses);
    let pool = &mut model.pool;
    let mut terms = vec![pool.sub(v, t0)];
    for (k, &p) in phi.iter().enumerate() {
        let l = pool.symbol_expr(lambda[k]);
        terms.push(pool.mul(l, p));
    }
    let lagrangian = pool.sum(terms);
    let grad = pool.gradient(lagrangian, &u);
    let zero = pool.zero();
    let at_zero: Vec<(SymId, ExprId)> = u.iter().map(|&s| (s, zero)).collect();
    let static_part: [ExprId; 6] = std::array::from_fn(|i| pool.substitute(grad[i], &at_zero));
    let rate = momentum_rate(model, j);
    let pool = &mut model.pool;
    std::array::from_fn(|i| pool.add(static_part[i], rate[i]))
}

/// d/dt (∂T/∂u̇) at u = 0 along the steady motion: the rate of change of
/// the subtree's linear momentum P and of its angular momentum H about the
/// joint origin, as components along the child frame's axes,
/// Σ_k ω_k ∂(Rᵀ P, Rᵀ H)/∂φ_k. Zero when every driven joint turns at one
/// rate about one axis (the motion is then steady in the frame spinning
/// with the child); with several rates (a rotor spinning in a precessing
/// housing) the axes of u turn against the momentum and this is the
/// gyroscopic part of the reaction, which ∂(V − T₀)/∂u alone misses.
fn momentum_rate(model: &mut Model, j: usize) -> [ExprId; 6] {
    let zero = model.pool.zero();
    let child = model.joints[j].child;
    // The subtree: the child and every body below it (joints are ordered
    // parent first).
    let mut below = vec![false; model.bodies.len()];
    below[child] = true;
    for jt in &model.joints {
        if let Frame::Body(p) = jt.parent {
            if below[p] {
                below[jt.child] = true;
            }
        }
    }
    // One rate, driving the joint itself or a joint above it: the subtree
    // turns rigidly with the child's frame and its momentum along the
    // child's axes is constant. A driven joint inside the subtree (a rotor
    // on a free arm) turns the momentum against those axes.
    let drivens = model.coords.iter().filter(|c| c.driven).count();
    let driven_inside = model.joints.iter().enumerate().any(|(k, jt)| k != j && jt.driven && below[jt.child]);
    if drivens < 2 && !driven_inside {
        return [zero; 6];
    }
    let poses = pose::poses(model);
    let (driven, common) = pose::driven_rates(model);
    let o = poses[child].origin;
    let (mut p, mut h) = ([zero; 3], [zero; 3]);
    for bi in (0..model.bodies.len()).filter(|&b| below[b]) {
        let b = model.bodies[bi].clone();
        let r = pose::frame_point(model, &poses, Frame::Body(bi), &b.com);
        let pool = &mut model.pool;
        let v: Vec3 = std::array::from_fn(|i| pose::rate_of(pool, r[i], &driven));
        let mv: Vec3 = std::array::from_fn(|i| pool.mul(b.mass, v[i]));
        p = pose::add3(pool, &p, &mv);
        let d: Vec3 = std::array::from_fn(|i| pool.sub(r[i], o[i]));
        let moment = cross(pool, &d, &mv);
        h = pose::add3(pool, &h, &moment);
        // The spin part R I Rᵀ ω.
        let rot = poses[bi].rotation;
        let wb = pose::mat_t_vec(pool, &rot, &poses[bi].spin);
        let iw = pose::mat_vec(pool, &b.inertia, &wb);
        let spin = pose::mat_vec(pool, &rot, &iw);
        h = pose::add3(pool, &h, &spin);
    }
    let pool = &mut model.pool;
    let rc = poses[child].rotation;
    let (pc, hc) = (pose::mat_t_vec(pool, &rc, &p), pose::mat_t_vec(pool, &rc, &h));
    let momentum = [pc[0], pc[1], pc[2], hc[0], hc[1], hc[2]];
    std::array::from_fn(|i| {
        let sum = pose::rate_of(pool, momentum[i], &driven);
        match common {
            // Velocities per unit Ω, and the rate of change once more.
            Some(w) => {
                let w2 = pool.powi(w, 2);
                pool.mul(sum, w2)
            }
            None => sum,
        }
    })
}

fn cross(pool: &mut crate::expr::ExprPool, a: &Vec3, b: &Vec3) -> Vec3 {
    let c = |pool: &mut crate::expr::ExprPool, i: usize, k: usize| {
        let x = pool.mul(a[i], b[k]);
        let y = pool.mul(a[k], b[i]);
        pool.sub(x, y)
    };
    [c(pool, 1, 2), c(pool, 2, 0), c(pool, 0, 1)]
}
