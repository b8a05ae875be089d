//! Symbolic poses of every body from the spanning tree, and angular
//! velocities at q̇ = 0 with the driven joints turning at Ω.
//!
//! A joint's frame sits at `at` in its parent's frame. A revolute joint turns
//! the child about the unit axis a by its displacement φ (Rodrigues:
//! R = cos φ I + sin φ \[a\]× + (1 − cos φ) a aᵀ); a prismatic joint moves it
//! by φ·a; a fixed joint does neither.

use crate::expr::{ExprId, ExprPool};
use crate::schema::{Frame, JointKind, Model};

pub type Vec3 = [ExprId; 3];
pub type Mat3 = [[ExprId; 3]; 3];

/// World pose of a body frame and its angular velocity divided by Ω.
#[derive(Clone, Copy)]
pub struct Pose {
    pub rotation: Mat3,
    pub origin: Vec3,
    /// ω / Ω in world coordinates.
    pub spin: Vec3,
}

fn identity(pool: &mut ExprPool) -> Mat3 {
    let (z, o) = (pool.zero(), pool.one());
    [[o, z, z], [z, o, z], [z, z, o]]
}

pub fn mat_vec(pool: &mut ExprPool, m: &Mat3, v: &Vec3) -> Vec3 {
    std::array::from_fn(|i| {
        let terms: Vec<ExprId> = (0..3).map(|k| pool.mul(m[i][k], v[k])).collect();
        pool.sum(terms)
    })
}

pub fn mat_t_vec(pool: &mut ExprPool, m: &Mat3, v: &Vec3) -> Vec3 {
    std::array::from_fn(|i| {
        let terms: Vec<ExprId> = (0..3).map(|k| pool.mul(m[k][i], v[k])).collect();
        pool.sum(terms)
    })
}

fn mat_mul(pool: &mut ExprPool, a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let terms: Vec<ExprId> = (0..3).map(|k| pool.mul(a[i][k], b[k][j])).collect();
            pool.sum(terms)
        })
    })
}

pub fn add3(pool: &mut ExprPool, a: &Vec3, b: &Vec3) -> Vec3 {
    std::array::from_fn(|i| pool.add(a[i], b[i]))
}

pub fn dot(pool: &mut ExprPool, a: &Vec3, b: &Vec3) -> ExprId {
    let terms: Vec<ExprId> = (0..3).map(|i| pool.mul(a[i], b[i])).collect();
    pool.sum(terms)
}

fn rodrigues(pool: &mut ExprPool, a: &Vec3, phi: ExprId) -> Mat3 {
    let c = pool.cos(phi);
    let s = pool.sin(phi);
    let one = pool.one();
    let omc = pool.sub(one, c);
    let skew = |pool: &mut ExprPool, i: usize, j: usize| -> ExprId {
        // [a]× entries: (0,1) = −a_z, (0,2) = a_y, (1,2) = −a_x and antisymmetric.
        match (i, j) {
            (0, 1) => pool.neg(a[2]),
            (1, 0) => a[2],
            (0, 2) => a[1],
            (2, 0) => pool.neg(a[1]),
            (1, 2) => pool.neg(a[0]),
            (2, 1) => a[0],
            _ => pool.zero(),
        }
    };
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let diag = if i == j { c } else { pool.zero() };
            let k = skew(pool, i, j);
            let sk = pool.mul(s, k);
            let aa = pool.mul(a[i], a[j]);
            let outer = pool.mul(omc, aa);
            let t = pool.add(diag, sk);
            pool.add(t, outer)
        })
    })
}

/// A rotation kept as `base · Rot(axis, angle)` with a constant unit axis:
/// revolute joints about the same axis (a planar chain, a joint angle given
/// relative to its parent) add their angles, so that a body's rotation is
/// one sin/cos of the angle sum instead of a product of rotation matrices.
/// `Rot(a, α)` leaves `a` fixed, so the axis is the same in the body frame.
#[derive(Clone, Copy)]
struct Turn {
    base: Mat3,
    axis: [f64; 3],
    angle: ExprId,
}

/// The axis as constants, if it is constant.
fn constant_axis(pool: &ExprPool, axis: &Vec3) -> Option<[f64; 3]> {
    Some([pool.as_const(axis[0])?, pool.as_const(axis[1])?, pool.as_const(axis[2])?])
}

/// The rate of change of `e` along the steady motion: Σ_k ∂e/∂φ_k · rate_k
/// over the driven coordinates φ_k with their rates (or factors).
pub fn rate_of(pool: &mut ExprPool, e: ExprId, driven: &[(crate::expr::SymId, ExprId)]) -> ExprId {
    let parts: Vec<ExprId> = driven
        .iter()
        .map(|&(s, rate)| {
            let d = pool.diff(e, s);
            pool.mul(d, rate)
        })
        .collect();
    pool.sum(parts)
}

/// The driven coordinates with the factor their velocities carry, and the
/// factor taken out of T₀. When every driven joint turns at Ω (no `rate`),
/// velocities are per unit Ω (factor 1) and T₀ is multiplied by Ω² once at
/// the end, as before per-joint rates existed (the same generated code);
/// otherwise each driven coordinate's velocity carries its own rate.
pub fn driven_rates(model: &mut Model) -> (Vec<(crate::expr::SymId, ExprId)>, Option<ExprId>) {
    let omega = model.pool.symbol_expr(model.omega);
    let rates: Vec<_> = model
        .coords
        .iter()
        .filter(|c| c.driven)
        .map(|c| (c.sym, c.rate.expect("validated: every driven coordinate has a rate")))
        .collect();
    if rates.iter().all(|&(_, r)| r == omega) {
        let one = model.pool.num(1.0);
        (rates.into_iter().map(|(s, _)| (s, one)).collect(), Some(omega))
    } else {
        (rates, None)
    }
}

/// Poses of all bodies, indexed like `model.bodies`.
pub fn poses(model: &mut Model) -> Vec<Pose> {
    poses_with(model, None)
}

/// Poses with a virtual rigid displacement of the subtree below joint
/// `virtual_at.0`: `virtual_at.1` holds three translations along and three small
/// rotations about the axes of the joint's child frame, at the joint
/// origin (R ← R (I + \[θ\]×), exact to first order, which is all a
/// reaction, ∂L/∂u at u = 0, needs).
pub fn poses_with(model: &mut Model, virtual_at: Option<(usize, [ExprId; 6])>) -> Vec<Pose> {
    let pool = &mut model.pool;
    let id = identity(pool);
    let zero = pool.zero();
    let mut out: Vec<Option<Pose>> = vec![None; model.bodies.len()];
    let mut turns: Vec<Option<Turn>> = vec![None; model.bodies.len()];
    let ground = Pose { rotation: id, origin: [zero; 3], spin: [zero; 3] };
    let (driven, _) = driven_rates(model);
    let pool = &mut model.pool;
    for (ji, j) in model.joints.iter().enumerate() {
        let (parent, parent_turn) = match j.parent {
            Frame::Ground => (ground, None),
            Frame::Body(p) => (out[p].expect("joints are ordered parent first"), turns[p]),
        };
        // What the child inherits when the joint does not rotate it.
        turns[j.child] = parent_turn;
        let at = mat_vec(pool, &parent.rotation, &j.at);
        let origin = add3(pool, &parent.origin, &at);
        let axis_world = mat_vec(pool, &parent.rotation, &j.axis);
        let pose = match j.kind {
            JointKind::Fixed => Pose { rotation: parent.rotation, origin, spin: parent.spin },
            JointKind::Prismatic => {
                let shift: Vec3 = std::array::from_fn(|i| pool.mul(axis_world[i], j.displacement));
                Pose { rotation: parent.rotation, origin: add3(pool, &origin, &shift), spin: parent.spin }
            }
            JointKind::Revolute => {
                let axis = constant_axis(pool, &j.axis);
                let along = |t: &Turn, a: &[f64; 3]| -> Option<f64> {
                    if *a == t.axis {
                        Some(1.0)
                    } else if a.iter().zip(&t.axis).all(|(x, y)| *x == -*y) {
                        Some(-1.0)
                    } else {
                        None
                    }
                };
                let turn = match (parent_turn, axis) {
                    (Some(t), Some(a)) => match along(&t, &a) {
                        Some(sign) => {
                            let angle = pool.linear(0.0, &[(t.angle, 1.0), (j.displacement, sign)]);
                            Some(Turn { angle, ..t })
                        }
                        None => Some(Turn { base: parent.rotation, axis: a, angle: j.displacement }),
                    },
                    (None, Some(a)) => Some(Turn { base: parent.rotation, axis: a, angle: j.displacement }),
                    (_, None) => None,
                };
                turns[j.child] = turn;
                let rotation = match turn {
                    Some(t) => {
                        let a: Vec3 = std::array::from_fn(|i| pool.num(t.axis[i]));
                        let r = rodrigues(pool, &a, t.angle);
                        mat_mul(pool, &t.base, &r)
                    }
                    None => {
                        let r = rodrigues(pool, &j.axis, j.displacement);
                        mat_mul(pool, &parent.rotation, &r)
                    }
                };
                // φ̇ = Σ over driven coordinates of ∂φ/∂q_p q̇_p.
                let rate = rate_of(pool, j.displacement, &driven);
                let extra: Vec3 = std::array::from_fn(|i| pool.mul(axis_world[i], rate));
                Pose { rotation, origin, spin: add3(pool, &parent.spin, &extra) }
            }
        };
        let pose = match virtual_at {
            Some((k, u)) if k == ji => {
                turns[j.child] = None;
                displaced(pool, pose, &u)
            }
            _ => pose,
        };
        out[j.child] = Some(pose);
    }
    out.into_iter().map(|p| p.expect("validated tree reaches every body")).collect()
}

/// `pose` moved by the virtual displacement `u` of [`poses_with`].
fn displaced(pool: &mut ExprPool, pose: Pose, u: &[ExprId; 6]) -> Pose {
    let t = [u[0], u[1], u[2]];
    let shift = mat_vec(pool, &pose.rotation, &t);
    let origin = add3(pool, &pose.origin, &shift);
    let o = pool.one();
    let (n0, n1, n2) = (pool.neg(u[3]), pool.neg(u[4]), pool.neg(u[5]));
    let small = [[o, n2, u[4]], [u[5], o, n0], [n1, u[3], o]];
    let rotation = mat_mul(pool, &pose.rotation, &small);
    Pose { rotation, origin, spin: pose.spin }
}

/// World position of a point given in a body frame.
pub fn frame_point(model: &mut Model, poses: &[Pose], frame: Frame, at: &Vec3) -> Vec3 {
    match frame {
        Frame::Ground => *at,
        Frame::Body(b) => {
            let p = poses[b];
            let r = mat_vec(&mut model.pool, &p.rotation, at);
            add3(&mut model.pool, &p.origin, &r)
        }
    }
}

pub fn point_world(model: &mut Model, poses: &[Pose], point: usize) -> Vec3 {
    let p = model.points[point].clone();
    frame_point(model, poses, p.frame, &p.at)
}
