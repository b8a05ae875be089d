//! The cut-joint constraints Φᶜ(q) as expressions, from the poses.

use super::pose::{self, Pose};
use crate::expr::ExprId;
use crate::schema::{ConstraintKind, Model};

/// Φᶜ: distance constraints as (|r_A − r_B|² − ℓ²)/(2ℓ), which to first
/// order is |r_A − r_B| − ℓ, so that its multiplier is the link force in
/// newtons, without a square root; coincidence as world components of
/// r_A − r_B.
pub fn constraint_equations(model: &mut Model, poses: &[Pose]) -> Vec<ExprId> {
    let mut out = Vec::new();
    for ci in 0..model.constraints.len() {
        let c = model.constraints[ci].clone();
        let a = pose::point_world(model, poses, c.points[0]);
        let b = pose::point_world(model, poses, c.points[1]);
        let pool = &mut model.pool;
        let d: Vec<ExprId> = (0..3).map(|i| pool.sub(a[i], b[i])).collect();
        match c.kind {
            ConstraintKind::Distance => {
                let l = c.length.expect("validated distance constraints have a length");
                let sq: Vec<ExprId> = d.iter().map(|&x| pool.powi(x, 2)).collect();
                let s = pool.sum(sq);
                let l2 = pool.powi(l, 2);
                let num = pool.sub(s, l2);
                let den = pool.scale(2.0, l);
                out.push(pool.div(num, den));
            }
            ConstraintKind::Coincident => {
                for axis in &c.axes {
                    out.push(d[*axis as usize]);
                }
            }
        }
    }
    out
}
