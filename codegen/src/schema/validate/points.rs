//! The `points:` section, and the lookup of a pair of points by name.

use super::bodies::{body_list, frame_of};
use super::context::{Ctx, Scope};
use crate::schema::model::{Body, Frame, Point};
use crate::schema::raw::RawModel;

/// The points in file order (a point with an error keeps its place, on
/// `ground`, so that later lookups by index work).
pub(super) fn points(cx: &mut Ctx, raw: &RawModel, bodies: &[Body]) -> Vec<Point> {
    let mut points = Vec::new();
    for (pname, p) in &raw.points.0 {
        let path = format!("points.{pname}");
        let frame = frame_of(bodies, &p.body);
        if frame.is_none() {
            let list = body_list(bodies);
            cx.err(&format!("{path}.body"), format!("unknown body `{}`", p.body)).hint =
                Some(format!("expected `ground` or one of the bodies: {list}"));
        }
        let at = cx.vec3(&Some(p.at.clone()), &format!("{path}.at"), [0.0; 3], Scope::Params);
        if let (Some(frame), Some(at)) = (frame, at) {
            points.push(Point { name: pname.clone(), frame, at });
        } else {
            let z = cx.pool.zero();
            points.push(Point { name: pname.clone(), frame: Frame::Ground, at: [z; 3] });
        }
    }
    points
}

/// The indices of the two points `names` (at `path`).
pub(super) fn resolve_pair(cx: &mut Ctx, points: &[Point], names: &[String], path: &str) -> Option<[usize; 2]> {
    if names.len() != 2 {
        cx.err(path, format!("expected two point names, found {}", names.len()));
        return None;
    }
    let mut out = [0usize; 2];
    for (k, n) in names.iter().enumerate() {
        match points.iter().position(|p| p.name == *n) {
            Some(i) => out[k] = i,
            None => {
                let list = points.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ");
                cx.err(&format!("{path}[{k}]"), format!("unknown point `{n}`")).hint = Some(if list.is_empty() {
                    "no points are declared; add them under `points:`".to_string()
                } else {
                    format!("expected one of the points: {list}")
                });
                return None;
            }
        }
    }
    Some(out)
}
