//! The `forces:` section: springs, torsion springs, joint loads and point
//! forces.

use super::context::{Ctx, Scope};
use super::points::resolve_pair;
use crate::expr::ExprId;
use crate::schema::model::{Body, Force, Frame, Joint, Point};
use crate::schema::raw::{ForceKind, JointKind, RawForce, RawModel};

/// The forces with the path of each (for messages about them later).
pub(super) fn forces(
    cx: &mut Ctx,
    raw: &RawModel,
    joints: &[Joint],
    points: &[Point],
    bodies: &[Body],
) -> (Vec<Force>, Vec<String>) {
    let mut forces = Vec::new();
    let mut force_paths = Vec::new();
    for (fi, f) in raw.forces.iter().enumerate() {
        let path = format!("forces[{fi}]");
        let label = f.name.as_ref().map_or_else(|| format!("force {fi}"), |n| format!("`{n}`"));
        if let Some(n) = &f.name {
            if let Some(first) = raw.forces[..fi].iter().position(|o| o.name.as_ref() == Some(n)) {
                cx.err(&format!("{path}.name"), format!("duplicate force name `{n}`: already the name of forces[{first}], expected each force name once"));
            }
        }
        let is_spring = matches!(f.kind, ForceKind::Spring | ForceKind::TorsionSpring);
        // Fields of the other kinds of force.
        for (field, present, takes) in [
            ("stiffness", f.stiffness.is_some(), is_spring),
            ("value", f.value.is_some(), f.kind == ForceKind::JointLoad),
            ("point", f.point.is_some(), f.kind == ForceKind::PointForce),
            ("force", f.force.is_some(), f.kind == ForceKind::PointForce),
            ("allow_negative_stiffness", f.allow_negative_stiffness, is_spring),
        ] {
            if present && !takes {
                cx.err_key(&format!("{path}.{field}"), format!("a {} takes no `{field}`", kind_label(f.kind)));
            }
        }
        let stiffness = match (&f.stiffness, is_spring) {
            (Some(k), true) => cx.value(k, &format!("{path}.stiffness"), Scope::Params),
            (None, true) => {
                cx.err(&path, format!("a {} needs `stiffness`", kind_label(f.kind)));
                None
            }
            _ => None,
        };
        if let Some(k) = stiffness {
            if !f.allow_negative_stiffness {
                let what = format!("stiffness of {label}");
                cx.require(
                    k,
                    false,
                    what,
                    &format!("{path}.stiffness"),
                    "a stiffness ≥ 0 (or `allow_negative_stiffness: true` for an unstable element on purpose)",
                );
            }
        }
        let force = match f.kind {
            ForceKind::Spring => spring(cx, f, &path, &label, stiffness, points, bodies),
            ForceKind::TorsionSpring => torsion_spring(cx, f, &path, stiffness, joints),
            ForceKind::JointLoad => joint_load(cx, f, &path, joints),
            ForceKind::PointForce => point_force(cx, f, &path, points),
        };
        if let Some(force) = force {
            forces.push(force);
            force_paths.push(path);
        }
    }
    (forces, force_paths)
}

/// A linear spring between two points that can move apart.
fn spring(
    cx: &mut Ctx,
    f: &RawForce,
    path: &str,
    label: &str,
    stiffness: Option<ExprId>,
    points: &[Point],
    bodies: &[Body],
) -> Option<Force> {
    let pts = match &f.between {
        Some(b) => resolve_pair(cx, points, b, &format!("{path}.between")),
        None => {
            cx.err(path, "a spring needs `between: [point, point]`");
            None
        }
    };
    if f.joint.is_some() || f.free_angle.is_some() {
        cx.err(path, "a linear spring takes `between` and `free_length`, not `joint` or `free_angle`");
    }
    let free_length = match &f.free_length {
        Some(l) => cx.value(l, &format!("{path}.free_length"), Scope::Params),
        None => Some(cx.pool.zero()),
    };
    if let (Some(l), Some(_)) = (free_length, &f.free_length) {
        let what = format!("free length of {label}");
        cx.require(l, false, what, &format!("{path}.free_length"), "a length ≥ 0");
    }
    let pts = pts.filter(|&p| spring_moves(cx, points, bodies, p, path, label));
    match (pts, stiffness, free_length) {
        (Some(points), Some(stiffness), Some(free_length)) => Some(Force::Spring { points, stiffness, free_length }),
        _ => None,
    }
}

/// A torsion spring on a free revolute joint.
fn torsion_spring(
    cx: &mut Ctx,
    f: &RawForce,
    path: &str,
    stiffness: Option<ExprId>,
    joints: &[Joint],
) -> Option<Force> {
    let joint = match &f.joint {
        Some(name) => {
            let found = joints.iter().position(|j| j.name == *name && j.kind == JointKind::Revolute);
            if found.is_none() {
                let names: Vec<&str> =
                    joints.iter().filter(|j| j.kind == JointKind::Revolute).map(|j| j.name.as_str()).collect();
                cx.err(&format!("{path}.joint"), format!("unknown revolute joint `{name}`")).hint =
                    Some(format!("expected one of: {}", names.join(", ")));
            }
            if let Some(k) = found.filter(|&k| joints[k].driven) {
                cx.err(&format!("{path}.joint"), format!("a torsion spring on the driven joint `{}`: its energy changes as the joint turns, so there is no steady equilibrium", joints[k].name))
                    .hint = Some("expected a torsion spring on a free joint".to_string());
            }
            found.filter(|&k| !joints[k].driven)
        }
        None => {
            cx.err(path, "a torsion spring needs `joint: NAME`");
            None
        }
    };
    if f.between.is_some() || f.free_length.is_some() {
        cx.err(path, "a torsion spring takes `joint` and `free_angle`, not `between` or `free_length`");
    }
    let free_angle = match &f.free_angle {
        Some(a) => cx.value(a, &format!("{path}.free_angle"), Scope::Params),
        None => Some(cx.pool.zero()),
    };
    match (joint, stiffness, free_angle) {
        (Some(joint), Some(stiffness), Some(free_angle)) => Some(Force::TorsionSpring { joint, stiffness, free_angle }),
        _ => None,
    }
}

/// A load on a free joint's coordinate.
fn joint_load(cx: &mut Ctx, f: &RawForce, path: &str, joints: &[Joint]) -> Option<Force> {
    if f.between.is_some() || f.free_length.is_some() || f.free_angle.is_some() {
        cx.err(path, "a joint load takes `joint` and `value`, not `between`, `free_length` or `free_angle`");
    }
    let joint = match &f.joint {
        Some(name) => {
            let found = joints.iter().position(|j| j.name == *name && j.kind != JointKind::Fixed);
            let fixed = joints.iter().any(|j| j.name == *name && j.kind == JointKind::Fixed);
            match found {
                None if fixed => {
                    cx.err(&format!("{path}.joint"), format!("`{name}` is a fixed joint: it has no coordinate for a load to act on, expected a revolute or prismatic joint"));
                }
                None => {
                    let names: Vec<&str> = joints
                        .iter()
                        .filter(|j| j.kind != JointKind::Fixed && !j.driven)
                        .map(|j| j.name.as_str())
                        .collect();
                    cx.err(&format!("{path}.joint"), format!("unknown revolute or prismatic joint `{name}`")).hint =
                        Some(format!("expected one of: {}", names.join(", ")));
                }
                Some(k) if joints[k].driven => {
                    cx.err(&format!("{path}.joint"), format!("a load on the driven joint `{name}` does work as it turns (Q·φ grows with the driven angle), so there is no steady equilibrium"))
                        .hint = Some("expected a load on a free joint; the torque that keeps a driven joint at its rate is a reaction, not an input".to_string());
                }
                _ => {}
            }
            found.filter(|&k| !joints[k].driven)
        }
        None => {
            cx.err(path, "a joint load needs `joint: NAME`");
            None
        }
    };
    let value = match &f.value {
        Some(v) => cx.value(v, &format!("{path}.value"), Scope::Params),
        None => {
            cx.err(path, "a joint load needs `value` (N on a prismatic joint, N·m on a revolute one)");
            None
        }
    };
    match (joint, value) {
        (Some(joint), Some(value)) => Some(Force::JointLoad { joint, value }),
        _ => None,
    }
}

/// A force of fixed direction on a point of a body.
fn point_force(cx: &mut Ctx, f: &RawForce, path: &str, points: &[Point]) -> Option<Force> {
    if f.between.is_some() || f.joint.is_some() || f.free_length.is_some() || f.free_angle.is_some() {
        cx.err(path, "a point force takes `point` and `force`, not `between`, `joint`, `free_length` or `free_angle`");
    }
    let point = match &f.point {
        Some(name) => {
            let found = points.iter().position(|p| p.name == *name);
            if found.is_none() {
                let names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
                cx.err(&format!("{path}.point"), format!("unknown point `{name}`")).hint =
                    Some(format!("expected one of the points: {}", names.join(", ")));
            }
            found
        }
        None => {
            cx.err(path, "a point force needs `point: NAME`");
            None
        }
    };
    let force = match &f.force {
        Some(_) => cx.vec3(&f.force, &format!("{path}.force"), [0.0; 3], Scope::Params),
        None => {
            cx.err(path, "a point force needs `force: [x, y, z]` (N, world axes)");
            None
        }
    };
    let point = point.filter(|&k| {
        let on_ground = points[k].frame == Frame::Ground;
        if on_ground {
            cx.err(&format!("{path}.point"), format!("point `{}` is fixed to `ground`, so the force on it does no work and acts on nothing, expected a point on a body", points[k].name));
        }
        !on_ground
    });
    match (point, force) {
        (Some(point), Some(force)) => Some(Force::PointForce { point, force }),
        _ => None,
    }
}

/// Whether a spring between `pair` can change its length: two different
/// points on two different frames (else an error at its `between`).
fn spring_moves(cx: &mut Ctx, points: &[Point], bodies: &[Body], pair: [usize; 2], path: &str, label: &str) -> bool {
    let [a, b] = pair;
    let why = if a == b {
        format!("spring {label} joins point `{}` to itself", points[a].name)
    } else if points[a].frame == points[b].frame {
        let on = match points[a].frame {
            Frame::Ground => "`ground`".to_string(),
            Frame::Body(k) => format!("body `{}`", bodies[k].name),
        };
        format!("both points of spring {label} are fixed to {on}")
    } else {
        return true;
    };
    cx.err(
        &format!("{path}.between"),
        format!("{why}, so its length never changes and it acts on nothing, expected points on two different frames"),
    );
    false
}

fn kind_label(k: ForceKind) -> &'static str {
    match k {
        ForceKind::Spring => "spring",
        ForceKind::TorsionSpring => "torsion spring",
        ForceKind::JointLoad => "joint load",
        ForceKind::PointForce => "point force",
    }
}
