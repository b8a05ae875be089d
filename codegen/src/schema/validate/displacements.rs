//! Every joint's displacement must move with its own coordinate, one way.

use super::context::{short, Ctx};
use crate::expr::ExprId;
use crate::schema::model::{Coord, CoordKind, Joint};

/// Every joint's displacement must move with its own coordinate (checked
/// numerically at a few configurations, since a dependence such as
/// `0*theta` or `sin(theta)^2 + cos(theta)^2` need not simplify away): a
/// joint that does not is fixed in disguise, and a driven joint that does not
/// would ignore the spin rate.
pub(super) fn check_displacements(cx: &mut Ctx, joints: &[Joint], coords: &[Coord]) {
    let mut rand = crate::sample::uniform(0x2545_F491_4F6C_DD1D);
    let mut points: Vec<Vec<f64>> = Vec::new();
    for _ in 0..4 {
        let mut vals = vec![0.0; cx.pool.symbol_count()];
        for &(s, v) in &cx.param_nominals {
            vals[s.0 as usize] = v;
        }
        for c in coords {
            vals[c.sym.0 as usize] = match c.kind {
                CoordKind::Angle => (2.0 * rand() - 1.0) * 3.0,
                CoordKind::Length => c.initial + (2.0 * rand() - 1.0) * (0.5 * c.initial.abs() + 0.1),
            };
        }
        points.push(vals);
    }
    for j in joints {
        let Some(c) = coords.iter().find(|c| format!("joints[{}]", c.joint) == j.path) else {
            continue;
        };
        let d = cx.pool.diff(j.displacement, c.sym);
        // A NaN derivative cannot tell; it counts as moving (the equations'
        // own checks see the NaN).
        let moves = points.iter().any(|p| !(cx.pool.eval(d, p).abs() <= 1e-12));
        if moves {
            if let Some((at, why)) = turning_point(cx, d, c, &configurations(cx, coords)) {
                let unit = if c.kind == CoordKind::Angle { " rad" } else { " m" };
                cx.err(
                    &format!("{}.displacement", j.path),
                    format!("the displacement of joint `{}` is not monotonic in its coordinate `{}` (its derivative {why} at {} = {}{unit}), expected a formula that moves the joint one way as `{}` grows in every configuration", j.name, c.name, c.name, short(at), c.name),
                )
                .hint = Some(format!("Newton's method needs ∂displacement/∂{} ≠ 0 at every configuration: where it vanishes the equations are singular", c.name));
            }
        }
        if !moves {
            let what = if j.driven {
                "so the driven joint would not turn with the spin rate"
            } else {
                "so the joint cannot move"
            };
            cx.err(
                &format!("{}.displacement", j.path),
                format!("the displacement of joint `{}` does not depend on its coordinate `{}`, {what}, expected a formula in `{}`", j.name, c.name, c.name),
            );
        }
    }
}

/// Configurations at which a displacement's monotonicity is judged: the
/// coordinates at their initial values, all at zero (a state at rest) and
/// at four pseudo-random values, each at the nominal parameters and with
/// every parameter moved by up to ±10 % (±0.05 if it is zero).
fn configurations(cx: &Ctx, coords: &[Coord]) -> Vec<Vec<f64>> {
    let mut rand = crate::sample::uniform(0x9E6C_63D0_676A_9A99);
    let mut out = Vec::new();
    for perturbed in [false, true] {
        for kind in 0..6 {
            let mut vals = vec![0.0; cx.pool.symbol_count()];
            for &(s, v) in &cx.param_nominals {
                vals[s.0 as usize] = match (perturbed, v != 0.0) {
                    (false, _) => v,
                    (true, true) => v * (1.0 + 0.2 * (rand() - 0.5)),
                    (true, false) => 0.1 * (rand() - 0.5),
                };
            }
            for c in coords {
                vals[c.sym.0 as usize] = match (kind, c.kind) {
                    (0, _) => c.initial,
                    (1, _) => 0.0,
                    (_, CoordKind::Angle) => (2.0 * rand() - 1.0) * 3.0,
                    (_, CoordKind::Length) => c.initial + (2.0 * rand() - 1.0) * (0.5 * c.initial.abs() + 0.1),
                };
            }
            out.push(vals);
        }
    }
    out
}

/// Where the derivative `d` of a displacement in its own coordinate `c`
/// vanishes or takes both signs, over `configs` (each with the coordinate
/// swept over four turns for an angle, the initial value ± (|initial| + 1)
/// for a length): the value of the coordinate (refined by bisection where
/// the sign changes within a sweep) and what happens there. NaN counts as
/// no evidence.
fn turning_point(cx: &Ctx, d: ExprId, c: &Coord, configs: &[Vec<f64>]) -> Option<(f64, String)> {
    // Which configuration of [`configurations`] it was.
    let where_ = |n: usize, what: &str| {
        let others = match n % 6 {
            0 => "the other coordinates at their initial values",
            1 => "every coordinate at 0",
            _ => "the other coordinates at sampled values",
        };
        let params = if n >= 6 { "parameters within ±10 % of nominal" } else { "nominal parameters" };
        format!("{what} with {others} and {params},")
    };
    let (lo, hi) = match c.kind {
        CoordKind::Angle => (-4.0 * std::f64::consts::PI, 4.0 * std::f64::consts::PI),
        CoordKind::Length => (c.initial - c.initial.abs() - 1.0, c.initial + c.initial.abs() + 1.0),
    };
    let i = c.sym.0 as usize;
    let mut sign = 0.0;
    for (n, config) in configs.iter().enumerate() {
        let mut vals = config.clone();
        let mut at = |x: f64| {
            vals[i] = x;
            cx.pool.eval(d, &vals)
        };
        let mut prev: Option<(f64, f64)> = None;
        for k in 0..=256 {
            let x = lo + (hi - lo) * k as f64 / 256.0;
            let v = at(x);
            if v.is_nan() {
                continue;
            }
            if v == 0.0 {
                return Some((x, where_(n, "vanishes")));
            }
            if let Some((xp, vp)) = prev.filter(|(_, vp)| vp.signum() != v.signum()) {
                // The zero between xp and x, by bisection.
                let (mut a, mut b, fa) = (xp, x, vp);
                for _ in 0..60 {
                    let m = 0.5 * (a + b);
                    if at(m).signum() == fa.signum() {
                        a = m;
                    } else {
                        b = m;
                    }
                }
                return Some((0.5 * (a + b), where_(n, "changes sign")));
            }
            if sign != 0.0 && v.signum() != sign {
                return Some((x, where_(n, "has the other sign")));
            }
            sign = v.signum();
            prev = Some((x, v));
        }
    }
    None
}
