//! The `bodies:` section: masses, centres of mass and inertias, and the
//! lookup of a frame (`ground` or a body) by name for the later sections.

use super::context::{short, Ctx, Scope};
use crate::expr::ExprId;
use crate::schema::model::{Body, Condition, Frame, Relation};
use crate::schema::raw::{RawModel, RawValue};

/// The bodies in file order (a body with an error keeps its place with zero
/// terms, so that later lookups by index work).
pub(super) fn bodies(cx: &mut Ctx, raw: &RawModel) -> Vec<Body> {
    let mut bodies = Vec::new();
    for (bname, b) in &raw.bodies.0 {
        let path = format!("bodies.{bname}");
        if bname == "ground" {
            cx.err_key(&path, "`ground` is the fixed frame and cannot be declared as a body, expected another name");
            continue;
        }
        let mass = cx.value(&b.mass, &format!("{path}.mass"), Scope::Params);
        // A mass of exactly 0 (a massless intermediate body of a joint
        // recipe) is allowed, and its terms vanish; a mass formula must be
        // positive.
        if let Some(m) = mass.filter(|&m| !cx.pool.is_zero(m)) {
            cx.require(
                m,
                true,
                format!("mass of body `{bname}`"),
                &format!("{path}.mass"),
                "a positive mass (or exactly 0 for a massless body)",
            );
        }
        if mass.is_some_and(|m| cx.pool.is_zero(m)) && b.inertia.is_some() {
            cx.err_key(
                &format!("{path}.inertia"),
                format!("body `{bname}` is massless (mass 0) but has an inertia, expected no inertia on a massless body (or a positive mass)"),
            );
        }
        let com = cx.vec3(&b.com, &format!("{path}.com"), [0.0; 3], Scope::Params);
        let inertia = inertia_tensor(cx, &b.inertia, &format!("{path}.inertia"), bname);
        if let (Some(mass), Some(com), Some(inertia)) = (mass, com, inertia) {
            bodies.push(Body { name: bname.clone(), mass, com, inertia });
        } else {
            // Keep indices aligned with the file so that later lookups work.
            let z = cx.pool.zero();
            bodies.push(Body { name: bname.clone(), mass: z, com: [z; 3], inertia: [[z; 3]; 3] });
        }
    }
    // A mass that is not zero but negligible against the others holds its
    // coordinates only at round-off level: numerically singular.
    let masses: Vec<f64> = bodies.iter().map(|b| cx.nominal(b.mass)).collect();
    let largest = masses.iter().fold(0.0_f64, |a, m| a.max(m.abs()));
    for (b, &m) in bodies.iter().zip(&masses) {
        if m > 0.0 && m < 1e-15 * largest {
            cx.err(
                &format!("bodies.{}.mass", b.name),
                format!("mass of body `{}` is {}, below 1e-15 of the largest mass {}: numerically zero, expected exactly 0 for a massless body or a mass of a comparable size", b.name, short(m), short(largest)),
            );
        }
    }
    bodies
}

/// The index of body `name`.
pub(super) fn body_index(bodies: &[Body], name: &str) -> Option<usize> {
    bodies.iter().position(|b| b.name == name)
}

/// The frame `name`: `ground` or a body.
pub(super) fn frame_of(bodies: &[Body], name: &str) -> Option<Frame> {
    if name == "ground" {
        Some(Frame::Ground)
    } else {
        body_index(bodies, name).map(Frame::Body)
    }
}

/// The body names, for a hint.
pub(super) fn body_list(bodies: &[Body]) -> String {
    bodies.iter().map(|b| b.name.as_str()).collect::<Vec<_>>().join(", ")
}

fn inertia_tensor(cx: &mut Ctx, v: &Option<Vec<RawValue>>, path: &str, body: &str) -> Option<[[ExprId; 3]; 3]> {
    let z = cx.pool.zero();
    let Some(items) = v else {
        return Some([[z; 3]; 3]);
    };
    if items.len() != 3 && items.len() != 6 {
        cx.err(
            path,
            format!("inertia has {} entries, expected [Ixx, Iyy, Izz] or [Ixx, Iyy, Izz, Ixy, Ixz, Iyz]", items.len()),
        );
        return None;
    }
    let mut e = Vec::new();
    for (i, item) in items.iter().enumerate() {
        e.push(cx.value(item, &format!("{path}[{i}]"), Scope::Params)?);
    }
    let (ixy, ixz, iyz) = if e.len() == 6 { (e[3], e[4], e[5]) } else { (z, z, z) };
    let t = [[e[0], ixy, ixz], [ixy, e[1], iyz], [ixz, iyz, e[2]]];
    for (k, axis) in ["Ixx", "Iyy", "Izz"].iter().enumerate() {
        cx.conditions.push(Condition {
            expr: e[k],
            relation: Relation::NonNegative,
            what: format!("moment {axis} of body `{body}` ≥ 0"),
            speed: false,
        });
    }
    let n: Vec<f64> = [e[0], e[1], e[2], ixy, ixz, iyz].iter().map(|&x| cx.nominal(x)).collect();
    let (a, b, c) = (n[0], n[1], n[2]);
    let tol = 1e-12 * (a.abs() + b.abs() + c.abs());
    if a < 0.0 || b < 0.0 || c < 0.0 {
        cx.err(path, format!("inertia of body `{body}` has a negative moment, expected moments ≥ 0"));
        return None;
    }
    if a + b < c - tol || b + c < a - tol || a + c < b - tol {
        cx.err(path, format!("inertia of body `{body}` violates the triangle inequality (Ixx = {a}, Iyy = {b}, Izz = {c}), expected each moment ≤ the sum of the other two")).hint =
            Some("no rigid body has such moments; check the order and the units".to_string());
        return None;
    }
    // Positive semi-definiteness by the leading principal minors of the full tensor.
    let (xy, xz, yz) = (n[3], n[4], n[5]);
    let m2 = a * b - xy * xy;
    let m3 = a * (b * c - yz * yz) - xy * (xy * c - yz * xz) + xz * (xy * yz - b * xz);
    if m2 < -tol * tol.max(1.0) || m3 < -tol * tol.max(1.0) * (a + b + c) {
        cx.err(
            path,
            format!(
                "inertia tensor of body `{body}` is not positive semi-definite, expected a physical inertia tensor"
            ),
        );
        return None;
    }
    Some(t)
}
