//! The `constraints:` section: the cut joints of closed loops.

use super::context::{Ctx, Scope};
use super::points::resolve_pair;
use crate::schema::model::{Body, Constraint, Coord, Frame, Point};
use crate::schema::raw::{Axis, ConstraintKind, RawModel};
use std::collections::HashMap;

/// The constraints, each between two points on two frames, fewer equations
/// than free coordinates in all, with distinct names and multipliers.
pub(super) fn constraints(
    cx: &mut Ctx,
    raw: &RawModel,
    coords: &[Coord],
    bodies: &[Body],
    points_list: &[Point],
) -> Vec<Constraint> {
    let free = coords.iter().filter(|c| !c.driven).count();
    let mut constraints = Vec::new();
    let mut equations = 0usize;
    for (ci, c) in raw.constraints.iter().enumerate() {
        let path = format!("constraints[{ci}]");
        if !cx.check_name(&c.name, &format!("{path}.name"), "constraint", false) {
            continue;
        }
        if constraints.iter().any(|o: &Constraint| o.name == c.name) || cx.names.contains_key(&c.name) {
            cx.err(
                &format!("{path}.name"),
                format!(
                    "duplicate name `{}`, expected names of constraints, parameters and coordinates to be unique",
                    c.name
                ),
            );
            continue;
        }
        let pts = resolve_pair(cx, points_list, &c.between, &format!("{path}.between"));
        let (length, axes) = match c.kind {
            ConstraintKind::Distance => {
                if c.axes.is_some() {
                    cx.err_key(&format!("{path}.axes"), "a distance constraint has no `axes`, expected `length`");
                }
                let l = match &c.length {
                    Some(l) => cx.value(l, &format!("{path}.length"), Scope::Params),
                    None => {
                        cx.err(&path, "a distance constraint needs `length`");
                        None
                    }
                };
                if let Some(l) = l {
                    let what = format!("length of constraint `{}`", c.name);
                    cx.require(l, true, what, &format!("{path}.length"), "a positive length");
                }
                (l, vec![])
            }
            ConstraintKind::Coincident => {
                if c.length.is_some() {
                    cx.err_key(
                        &format!("{path}.length"),
                        "a coincidence constraint has no `length`, expected `axes` or nothing",
                    );
                }
                let axes = c.axes.clone().unwrap_or_else(|| vec![Axis::X, Axis::Y, Axis::Z]);
                check_axes(cx, &axes, &format!("{path}.axes"));
                (None, axes)
            }
        };
        let before = equations;
        // (A repeated axis is its own error; it does not count twice.)
        let distinct = axes.iter().enumerate().filter(|(i, a)| !axes[..*i].contains(a)).count();
        equations += if c.kind == ConstraintKind::Distance { 1 } else { distinct };
        if equations >= free && before < free {
            cx.err_key(&path, format!("constraint `{}` brings the constraint equations to {equations} for {free} free coordinate{}, expected fewer equations than free coordinates", c.name, if free == 1 { "" } else { "s" }))
                .hint = Some("each constraint equation removes one degree of freedom; with as many equations as coordinates nothing is left to settle".to_string());
        }
        if let Some(points) = pts {
            let frames = [points_list[points[0]].frame, points_list[points[1]].frame];
            let on = match frames[0] {
                Frame::Ground => "`ground`".to_string(),
                Frame::Body(b) => format!("body `{}`", bodies[b].name),
            };
            if points[0] == points[1] {
                cx.err(
                    &format!("{path}.between"),
                    format!(
                        "constraint `{}` joins point `{}` to itself, expected two different points",
                        c.name, c.between[0]
                    ),
                );
                continue;
            }
            if frames[0] == frames[1] {
                cx.err(&format!("{path}.between"), format!("both points of constraint `{}` are fixed to {on}, so it involves no coordinate, expected points on two different frames", c.name));
                continue;
            }
            if c.kind == ConstraintKind::Coincident || length.is_some() {
                constraints.push(Constraint {
                    name: c.name.clone(),
                    kind: c.kind,
                    points,
                    length,
                    axes,
                    path: path.clone(),
                });
            }
        }
    }
    check_multiplier_names(cx, &constraints);
    constraints
}

/// A coincidence's axes: at least one, each once.
fn check_axes(cx: &mut Ctx, axes: &[Axis], path: &str) {
    if axes.is_empty() {
        cx.err(path, "a coincidence constraint with no axes constrains nothing, expected one or more of x, y, z");
    }
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].contains(a) {
            cx.err(
                &format!("{path}[{i}]"),
                format!("axis `{}` is listed twice, expected each of x, y, z at most once", a.label()),
            );
        }
    }
}

/// Multipliers are named `lambda_NAME` (or `lambda_NAME_x` for a
/// coincidence): each such name must be unique and differ from every
/// parameter and coordinate name, so that names find one entry.
fn check_multiplier_names(cx: &mut Ctx, constraints: &[Constraint]) {
    let mut seen: HashMap<String, &str> = HashMap::new();
    for c in constraints {
        let mut own = c.multiplier_names();
        let mut once = std::collections::HashSet::new();
        own.retain(|m| once.insert(m.clone())); // a repeated axis is reported as such
        for m in own {
            let shown = format!("lambda_{m}");
            if let Some(first) = seen.get(&m) {
                cx.err(&format!("{}.name", c.path), format!("the multiplier `{shown}` of constraint `{}` is also a multiplier of constraint `{first}`, expected constraint names whose multipliers stay distinct", c.name));
            } else if cx.names.contains_key(&shown) {
                cx.err(&format!("{}.name", c.path), format!("the multiplier `{shown}` of constraint `{}` has the name of a parameter or coordinate, expected names that stay distinct", c.name));
            }
            seen.insert(m, &c.name);
        }
    }
}
