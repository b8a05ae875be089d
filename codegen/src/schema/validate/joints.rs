//! The `joints:` section: the coordinates the joints introduce, the driven
//! joints' rates, the joints themselves, the tree they must form, and its
//! parent-first order.

use super::bodies::{body_index, body_list, frame_of};
use super::context::{short, Ctx, Scope, MAX_COORDINATES};
use crate::expr::{ExprId, SymId};
use crate::schema::model::{Body, Condition, Coord, CoordKind, Frame, Joint, Relation};
use crate::schema::raw::{JointKind, RawModel};

/// For each body, the joint it hangs from and that joint's parent frame.
pub(super) type ParentOf = Vec<Option<(usize, Frame)>>;

/// The joints' coordinates, first of everything in the joints, so that
/// displacement formulas may refer to any of them; `None` (with an error)
/// for more than [`MAX_COORDINATES`].
pub(super) fn coordinates(cx: &mut Ctx, raw: &RawModel) -> Option<Vec<Coord>> {
    let mut coords = Vec::new();
    let mut joint_names: Vec<String> = Vec::new();
    for (ji, j) in raw.joints.iter().enumerate() {
        let path = format!("joints[{ji}]");
        if joint_names.contains(&j.name) {
            cx.err(
                &format!("{path}.name"),
                format!("duplicate joint name `{}`, expected each joint name once", j.name),
            );
        }
        joint_names.push(j.name.clone());
        if j.kind == JointKind::Fixed {
            for (field, present) in [
                ("axis", j.axis.is_some()),
                ("driven", j.driven.is_some()),
                ("rate", j.rate.is_some()),
                ("coordinate", j.coordinate.is_some()),
                ("displacement", j.displacement.is_some()),
                ("initial", j.initial.is_some()),
            ] {
                if present {
                    cx.err_key(
                        &format!("{path}.{field}"),
                        format!("a fixed joint has no `{field}`, expected only name, type, parent, child and at"),
                    );
                }
            }
            continue;
        }
        if j.driven == Some(false) && j.rate.is_some() {
            cx.err_key(
                &format!("{path}.driven"),
                "`driven: false` with a `rate`: a joint with a rate is driven, expected `driven: true` or no `driven`",
            );
        }
        let driven = j.driven == Some(true) || j.rate.is_some();
        if driven && j.kind == JointKind::Prismatic {
            let field = if j.driven == Some(true) { "driven" } else { "rate" };
            cx.err(
                &format!("{path}.{field}"),
                "only revolute joints can be driven at a constant rate, expected `driven` or `rate` on a revolute joint",
            );
        }
        let cname = j.coordinate.clone().unwrap_or_else(|| j.name.clone());
        let cpath = if j.coordinate.is_some() { format!("{path}.coordinate") } else { format!("{path}.name") };
        if !cx.check_name(&cname, &cpath, "coordinate", false) {
            continue;
        }
        if let Some(first) = cx.names.get(&cname) {
            let first_pos = cx.index.key(first);
            cx.err(&cpath, format!("duplicate name `{cname}`: already used at line {}, expected names of parameters and coordinates to be unique", first_pos.line));
            continue;
        }
        cx.names.insert(cname.clone(), cpath);
        let (sym, e) = cx.pool.symbol(&cname);
        cx.coords.push((cname.clone(), e));
        cx.coord_map.insert(cname.clone(), e);
        let kind = if j.kind == JointKind::Revolute { CoordKind::Angle } else { CoordKind::Length };
        coords.push(Coord { name: cname, initial: 0.0, driven, rate: None, kind, sym, joint: ji });
    }
    if coords.len() > MAX_COORDINATES {
        cx.err_key("joints", format!("{} joint coordinates, expected at most {MAX_COORDINATES}", coords.len()));
        return None;
    }
    Some(coords)
}

/// The spin rate's symbol, and each driven coordinate's rate (Ω unless the
/// file writes one) and each coordinate's initial value.
pub(super) fn rates(cx: &mut Ctx, raw: &RawModel, coords: &mut [Coord]) -> SymId {
    let omega = cx.pool.symbol("omega").0;
    let omega_e = cx.pool.symbol_expr(omega);
    cx.omega = Some(omega_e);
    for c in coords.iter_mut() {
        let j = &raw.joints[c.joint];
        if c.driven {
            let rpath = format!("joints[{}].rate", c.joint);
            let first_condition = cx.conditions.len();
            c.rate = match &j.rate {
                Some(r) => cx.value(r, &rpath, Scope::ParamsAndOmega),
                None => Some(omega_e),
            };
            // A rate must be finite and of a physical size at the speeds of
            // its domain (`sqrt(omega)`: Ω ≥ 0), not only at Ω = 0.
            if let (Some(rate), Some(_)) = (c.rate, &j.rate) {
                check_rate(cx, rate, omega, first_condition, &rpath);
            }
        }
        if let Some(init) = &j.initial {
            if let Some(e) = cx.value(init, &format!("joints[{}].initial", c.joint), Scope::Params) {
                c.initial = cx.nominal(e);
            }
        }
    }
    omega
}

/// The joints with their frames, placements, axes and displacements, and
/// the parent of each body (a second parent is an error: it closes a loop).
pub(super) fn joints(cx: &mut Ctx, raw: &RawModel, bodies: &[Body], coords: &[Coord]) -> (Vec<Joint>, ParentOf) {
    let mut joints = Vec::new();
    let mut parent_of: ParentOf = vec![None; bodies.len()];
    for (ji, j) in raw.joints.iter().enumerate() {
        let path = format!("joints[{ji}]");
        let parent = frame_of(bodies, &j.parent);
        if parent.is_none() {
            let list = body_list(bodies);
            cx.err(&format!("{path}.parent"), format!("unknown body `{}`", j.parent)).hint =
                Some(format!("expected `ground` or one of the bodies: {list}"));
        }
        let child = if j.child == "ground" {
            cx.err(&format!("{path}.child"), "`ground` cannot be a child, expected a body");
            None
        } else {
            let c = body_index(bodies, &j.child);
            if c.is_none() {
                let list = body_list(bodies);
                cx.err(&format!("{path}.child"), format!("unknown body `{}`", j.child)).hint =
                    Some(format!("expected one of the bodies: {list}"));
            }
            c
        };
        let at = cx.vec3(&j.at, &format!("{path}.at"), [0.0; 3], Scope::Params);
        let (axis, displacement) = if j.kind == JointKind::Fixed {
            let z = cx.pool.zero();
            (Some([z; 3]), Some(z))
        } else {
            let axis = match &j.axis {
                None => {
                    cx.err(
                        &path,
                        format!(
                            "joint `{}` has no `axis`, expected a direction [x, y, z] for a {:?} joint",
                            j.name, j.kind
                        )
                        .to_lowercase(),
                    );
                    None
                }
                Some(_) => cx
                    .vec3(&j.axis, &format!("{path}.axis"), [0.0; 3], Scope::Params)
                    .and_then(|a| joint_axis(cx, a, &format!("{path}.axis"), &j.name)),
            };
            let own = coords.iter().find(|c| c.joint == ji).map(|c| cx.pool.symbol_expr(c.sym));
            let displacement = match (&j.displacement, own) {
                (Some(d), _) => cx.value(d, &format!("{path}.displacement"), Scope::ParamsAndCoords),
                (None, own) => own,
            };
            (axis, displacement)
        };
        if let (Some(parent), Some(child)) = (parent, child) {
            if let Some((other, _)) = parent_of[child] {
                cx.err(
                    &format!("{path}.child"),
                    format!(
                        "body `{}` already hangs from joint `{}`; a second parent closes a loop",
                        j.child, raw.joints[other].name
                    ),
                )
                .hint = Some("keep one joint in the spanning tree and model the other as a constraint".to_string());
            } else {
                parent_of[child] = Some((ji, parent));
            }
            if let (Some(at), Some(axis), Some(displacement)) = (at, axis, displacement) {
                joints.push(Joint {
                    name: j.name.clone(),
                    kind: j.kind,
                    parent,
                    child,
                    at,
                    axis,
                    displacement,
                    driven: j.driven == Some(true) || j.rate.is_some(),
                    path,
                });
            }
        }
    }
    (joints, parent_of)
}

/// Tree checks: every body hangs from exactly one joint and the chain of
/// parents of every body ends at ground; one joint at least is driven, one
/// at least is not.
pub(super) fn tree(cx: &mut Ctx, raw: &RawModel, bodies: &[Body], coords: &[Coord], parent_of: &ParentOf) {
    let unknown_child = raw.joints.iter().any(|j| j.child != "ground" && body_index(bodies, &j.child).is_none());
    for (bi, b) in bodies.iter().enumerate() {
        // A joint naming an unknown child has already been reported; the
        // body it meant would only show up again here as unattached.
        if parent_of[bi].is_none() && unknown_child {
            continue;
        }
        if parent_of[bi].is_none() {
            cx.err_key(
                &format!("bodies.{}", b.name),
                format!("body `{}` is not attached: no joint has it as child, so it would be a second root", b.name),
            )
            .hint = Some("every body needs one joint to its parent; the tree's only root is `ground`".to_string());
            continue;
        }
        let mut chain = vec![bi];
        let mut cur = bi;
        while let Some((ji, Frame::Body(p))) = parent_of[cur] {
            if chain.contains(&p) {
                let names: Vec<&str> =
                    chain.iter().chain(std::iter::once(&p)).map(|&k| bodies[k].name.as_str()).collect();
                if chain[0] == *chain.iter().min().unwrap_or(&bi) {
                    cx.err(&format!("joints[{ji}].parent"), format!("joints form a cycle: {}", names.join(" → ")))
                        .hint =
                        Some("the joints must form a tree rooted at `ground`; cut loops with constraints".to_string());
                }
                break;
            }
            chain.push(p);
            cur = p;
        }
    }
    if coords.iter().any(|c| c.driven) && coords.iter().all(|c| c.driven) && cx.diags.is_empty() {
        cx.err_key("joints", "no free coordinate: every joint is driven or fixed, expected at least one revolute or prismatic joint that is not driven").hint =
            Some("a mechanism whose parts all turn with the spin rate has no equilibrium to find".to_string());
    }
    if !coords.iter().any(|c| c.driven) && cx.diags.is_empty() {
        cx.err_key(
            "joints",
            "no joint is driven, expected one revolute joint with `driven: true` turning at the spin rate",
        )
        .hint = Some("mark the shaft's joint to ground with `driven: true`".to_string());
    }
}

/// The joints ordered parent-first, so that poses can be computed in one
/// pass.
pub(super) fn parent_first(joints: &[Joint], bodies: usize) -> Vec<Joint> {
    let mut ordered: Vec<Joint> = Vec::new();
    let mut placed = vec![false; bodies];
    let mut progress = true;
    while progress {
        progress = false;
        for j in joints {
            if placed[j.child] {
                continue;
            }
            let ready = match j.parent {
                Frame::Ground => true,
                Frame::Body(p) => placed[p],
            };
            if ready && ordered.iter().all(|o| o.child != j.child) {
                placed[j.child] = true;
                ordered.push(j.clone());
                progress = true;
            }
        }
    }
    ordered
}

/// A driven joint's rate at the speeds −1, 1 and 10 rad/s that its domain
/// (the conditions from `first` on, `sqrt(omega)`: Ω ≥ 0) admits at the
/// nominal parameters: each finite and at most 1e100 in size.
fn check_rate(cx: &mut Ctx, rate: ExprId, omega: SymId, first: usize, path: &str) {
    let speeds: Vec<f64> = [-1.0, 1.0, 10.0]
        .into_iter()
        .filter(|&w| cx.conditions[first..].iter().all(|c| c.relation.holds(cx.nominal_at(c.expr, omega, w))))
        .collect();
    if speeds.is_empty() {
        cx.err(path, "the rate is not defined at any of the speeds −1, 1 and 10 rad/s (nominal parameters), expected a rate defined over a range of speeds");
        return;
    }
    for w in speeds {
        let v = cx.nominal_at(rate, omega, w);
        if !(v.abs() <= 1e100) {
            cx.err(path, format!("the rate is {} at Ω = {w} rad/s (nominal parameters), expected a finite rate of a physical size (|rate| ≤ 1e100) at the speeds where it is defined", short(v)));
            return;
        }
    }
}

/// A joint's unit axis from its stated direction `a`: constant directions
/// are normalised numerically, scaled by their largest component first so
/// that no size of component over- or underflows; a direction that depends
/// on parameters is normalised in the generated code, which needs |a|² to
/// be a normal, finite number (checked at the nominal values, and at any
/// other values through the model's parameter conditions).
fn joint_axis(cx: &mut Ctx, a: [ExprId; 3], path: &str, joint: &str) -> Option<[ExprId; 3]> {
    let n: Vec<f64> = a.iter().map(|&e| cx.nominal(e)).collect();
    let largest = n.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    if !(largest > 0.0) {
        cx.err(path, format!("axis of joint `{joint}` has zero length, expected a non-zero direction"));
        return None;
    }
    let pool = &mut cx.pool;
    if let (Some(x), Some(y), Some(z)) = (pool.as_const(a[0]), pool.as_const(a[1]), pool.as_const(a[2])) {
        let (x, y, z) = (x / largest, y / largest, z / largest);
        let len = (x * x + y * y + z * z).sqrt();
        return Some([pool.num(x / len), pool.num(y / len), pool.num(z / len)]);
    }
    let sq: Vec<ExprId> = a.iter().map(|&e| pool.powi(e, 2)).collect();
    let len2 = pool.sum(sq);
    let v = cx.nominal(len2);
    if !(v.is_normal() && v.is_finite()) {
        cx.err(path, format!("axis of joint `{joint}` cannot be normalised at the nominal parameters (|axis|² = {v:e} over- or underflows), expected components between 1e-150 and 1e150 in size"));
        return None;
    }
    cx.conditions.push(Condition {
        expr: len2,
        relation: Relation::Positive,
        what: format!("squared length of the axis of joint `{joint}` > 0"),
        speed: false,
    });
    let pool = &mut cx.pool;
    let len = pool.sqrt(len2);
    Some(a.map(|e| pool.div(e, len)))
}
