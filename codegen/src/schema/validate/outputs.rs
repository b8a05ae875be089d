//! The `outputs:` section: named response formulas. Names, syntax and the
//! arguments of the functions of names are checked here; each function
//! call becomes a placeholder symbol with the [`Quantity`] it stands for,
//! which the mechanics builds and substitutes (it needs the poses).

use super::context::Ctx;
use crate::diag::Diagnostic;
use crate::expr::{ExprId, ExprPool, SymId};
use crate::schema::formula;
use crate::schema::model::{Body, Constraint, Coord, Force, Joint, Output, Point, Quantity, Target};
use crate::schema::raw::{ConstraintKind, JointKind, RawModel, RawValue};
use std::collections::HashMap;

/// Most outputs a model may declare (each adds rows to ten generated
/// functions).
pub const MAX_OUTPUTS: usize = 1000;

/// What an output formula can see.
pub(super) struct Scope<'s> {
    pub coords: &'s [Coord],
    pub bodies: &'s [Body],
    pub joints: &'s [Joint],
    pub points: &'s [Point],
    pub constraints: &'s [Constraint],
    pub forces: &'s [Force],
    pub force_names: &'s [Option<String>],
}

/// The outputs in file order, with the placeholders their formulas use.
pub(super) fn outputs(cx: &mut Ctx, raw: &RawModel, scope: &Scope) -> (Vec<Output>, Vec<(SymId, Quantity)>) {
    let mut outputs: Vec<Output> = Vec::new();
    let mut quantities: Vec<(SymId, Quantity)> = Vec::new();
    if raw.outputs.0.is_empty() {
        // No placeholder symbols either: a model without outputs generates
        // exactly the code it did before outputs existed.
        return (outputs, quantities);
    }
    if raw.outputs.0.len() > MAX_OUTPUTS {
        cx.err("outputs", format!("{} outputs, expected at most {MAX_OUTPUTS}", raw.outputs.0.len()));
        return (outputs, quantities);
    }
    // Multipliers by name (`link2` and `lambda_link2`), as placeholders.
    let mult_names: Vec<String> = scope.constraints.iter().flat_map(Constraint::multiplier_names).collect();
    let mut fixed: HashMap<String, ExprId> = cx.param_map.clone();
    for c in scope.coords.iter().filter(|c| !c.driven) {
        fixed.insert(c.name.clone(), cx.pool.symbol_expr(c.sym));
    }
    if let Some(w) = cx.omega {
        fixed.insert("omega".to_string(), w);
    }
    for (k, m) in mult_names.iter().enumerate() {
        let (sym, e) = cx.pool.symbol(&format!("__multiplier_{m}"));
        quantities.push((sym, Quantity::Multiplier(k)));
        fixed.insert(m.clone(), e);
        fixed.insert(format!("lambda_{m}"), e);
    }
    for (name, o) in &raw.outputs.0 {
        let path = format!("outputs.{name}");
        if !cx.check_name(name, &path, "output", true) {
            // Reported once: later formulas that use the name parse.
            fixed.entry(name.clone()).or_insert_with(|| cx.pool.zero());
            continue;
        }
        if fixed.contains_key(name) || scope.coords.iter().any(|c| c.name == *name) {
            cx.err_key(&path, format!("output name `{name}` is already the name of a parameter, coordinate, multiplier or output, expected a new name"));
            fixed.entry(name.clone()).or_insert_with(|| cx.pool.zero());
            continue;
        }
        let vpath = if o.bare { path.clone() } else { format!("{path}.value") };
        let src = match &o.value {
            RawValue::Text(s) => s.clone(),
            RawValue::Num(v) if v.is_finite() => format!("{v:?}"),
            RawValue::Num(v) => {
                cx.err(&vpath, format!("value {v} is not finite, expected a finite number or a formula"));
                fixed.entry(name.clone()).or_insert_with(|| cx.pool.zero());
                continue;
            }
        };
        let lookup = |n: &str| fixed.get(n).copied();
        let mut call = |pool: &mut ExprPool, f: &str, args: &[String]| -> Option<Result<ExprId, String>> {
            let q = match quantity(scope, f, args)? {
                Ok(q) => q,
                Err(e) => return Some(Err(e)),
            };
            let found = quantities.iter().find(|(_, x)| *x == q).map(|(s, _)| pool.symbol_expr(*s));
            Some(Ok(found.unwrap_or_else(|| {
                let (sym, e) = pool.symbol(&format!("__quantity_{}", quantities.len()));
                quantities.push((sym, q));
                e
            })))
        };
        let parsed = formula::parse_with_calls(&src, &mut cx.pool, &lookup, &mut call);
        let spec = spec_of(cx, o, &path);
        let parsed = match parsed {
            Ok((expr, reqs)) => match defined(cx, &src, &vpath, expr, &reqs) {
                Ok(()) => Ok((expr, reqs)),
                Err(()) => {
                    fixed.insert(name.clone(), cx.pool.zero());
                    continue;
                }
            },
            Err(e) => Err(e),
        };
        match parsed {
            Ok((expr, _)) => {
                let out = Output {
                    name: name.clone(),
                    expr,
                    unit: o.unit.clone().unwrap_or_default(),
                    description: o.description.clone().unwrap_or_default(),
                    path: path.clone(),
                    spec,
                };
                fixed.insert(name.clone(), expr);
                outputs.push(out);
            }
            Err(fe) => {
                let (line, column) = cx.formula_position(&src, &vpath, fe.offset);
                let mut d = Diagnostic::new(cx.file, line, column, fe.message.clone());
                let later = raw.outputs.0.iter().find(|(n, _)| fe.message == format!("unknown name `{n}`"));
                if let Some((later, lo)) = later {
                    let uses_back = match &lo.value {
                        RawValue::Text(t) => t.split(|c: char| !(c.is_alphanumeric() || c == '_')).any(|w| w == name),
                        RawValue::Num(_) => false,
                    };
                    d = d.with_hint(if later == name {
                        format!("an output cannot use itself, expected a formula of other names for `{name}`")
                    } else if uses_back {
                        format!("`{name}` and `{later}` use each other, expected outputs that are not circular")
                    } else {
                        format!(
                            "an output sees only the outputs above it: move `{later}` above `{name}`, or write its formula out"
                        )
                    });
                } else if fe.message.starts_with("unknown name") {
                    let mut known: Vec<&str> = fixed.keys().map(String::as_str).collect();
                    known.sort_unstable();
                    d = d.with_hint(format!(
                        "expected a parameter, a free coordinate, a multiplier, `omega`, an earlier output or a function of names ({}): {}",
                        formula::OUTPUT_FUNCTIONS.join(", "),
                        known.join(", ")
                    ));
                }
                cx.diags.push(d);
                // Reported once: later formulas that use this output are
                // parsed as if it were known.
                fixed.insert(name.clone(), cx.pool.zero());
            }
        }
    }
    (outputs, quantities)
}

/// Whether an output formula is defined as written where that can be told
/// at build time: a divisor or a root's argument that depends on the
/// parameters alone must be valid at the nominal parameters (as in every
/// other formula), and no constant may be infinite or NaN (`1/0`,
/// `1e308*1e308`). What depends on the state (a division by a coordinate or
/// a reaction) is left to the runtime, where an output that is not finite at
/// an equilibrium is a typed error for that output.
fn defined(cx: &mut Ctx, src: &str, vpath: &str, expr: ExprId, reqs: &[formula::Requirement]) -> Result<(), ()> {
    let params: Vec<ExprId> = cx.param_map.values().copied().collect();
    let mut ok = true;
    for r in reqs {
        let met = if r.nonzero { cx.pool.is_positive(r.expr) } else { cx.pool.is_nonnegative(r.expr) };
        let on_params = cx.pool.symbols_of(r.expr).iter().all(|s| params.contains(&cx.pool.symbol_expr(*s)));
        if met || !on_params {
            continue;
        }
        let v = cx.nominal(r.expr);
        let holds = if r.nonzero { v != 0.0 && v.is_finite() } else { v >= 0.0 };
        if !holds {
            let (line, column) = cx.formula_position(src, vpath, r.offset);
            let (found, need) = if r.nonzero {
                ("divides by 0".to_string(), "a non-zero divisor")
            } else {
                (format!("takes the root of {v}"), "an argument ≥ 0")
            };
            cx.diags.push(Diagnostic::new(
                cx.file,
                line,
                column,
                format!("`{}` {found} at the nominal parameters, expected {need}", r.text),
            ));
            ok = false;
        }
    }
    if ok && cx.pool.has_non_finite_constant(expr) {
        cx.err(vpath, format!("`{src}` holds a constant that is not finite (a division by zero, an overflow or the root of a negative number), expected a formula with finite constants"));
        ok = false;
    }
    if ok {
        Ok(())
    } else {
        Err(())
    }
}

/// An output's spec: a positive, finite half-width and a reliability in
/// [0.01, 1) (default 0.9973); a reliability without a spec is an error.
fn spec_of(cx: &mut Ctx, o: &crate::schema::raw::RawOutput, path: &str) -> Option<(f64, f64)> {
    let reliability = match o.reliability {
        None => 0.9973,
        Some(r) if (0.01..1.0).contains(&r.0) => r.0,
        Some(r) => {
            cx.err(&format!("{path}.reliability"), format!("reliability {} is outside [0.01, 1), expected the fraction of parts the spec must hold for, e.g. 0.9973", r.0));
            return None;
        }
    };
    match o.spec {
        None => {
            if o.reliability.is_some() {
                cx.err_key(&format!("{path}.reliability"), "a reliability without a spec, expected `spec: T` (the half-width ±T in the output's unit) beside it");
            }
            None
        }
        Some(t) if t.0 > 0.0 && t.0.is_finite() => Some((t.0, reliability)),
        Some(t) => {
            cx.err(&format!("{path}.spec"), format!("spec {} is not a positive finite half-width, expected T > 0 in the output's unit (Y within ±T of its nominal value)", t.0));
            None
        }
    }
}

/// The quantity `f(args)` stands for; `None` if `f` is not a function of
/// names.
fn quantity(s: &Scope, f: &str, args: &[String]) -> Option<Result<Quantity, String>> {
    let axis = |c: char| "xyz".find(c).unwrap_or(0);
    let one = |args: &[String]| -> Result<Target, String> {
        match args {
            [a] => target(s, a),
            _ => Err(format!("`{f}` takes one point or body, found {}", arguments(args.len()))),
        }
    };
    Some(match f {
        "x" | "y" | "z" => one(args).map(|t| Quantity::Position(t, axis(f.chars().next().unwrap_or('x')))),
        "distance" => match args {
            [a, b] => target(s, a).and_then(|a| target(s, b).map(|b| Quantity::Distance(a, b))),
            _ => Err(format!("`distance` takes two points or bodies, found {}", arguments(args.len()))),
        },
        "radius" => match args {
            [a] => target(s, a).and_then(|t| only_driven(s).map(|j| Quantity::Radius(t, j))),
            [a, j] => target(s, a).and_then(|t| driven(s, j).map(|j| Quantity::Radius(t, j))),
            _ => Err(format!(
                "`radius` takes a point or body and optionally a driven joint, found {}",
                arguments(args.len())
            )),
        },
        "vx" | "vy" | "vz" => one(args).map(|t| Quantity::Velocity(t, Some(axis(f.chars().nth(1).unwrap_or('x'))))),
        "speed" => one(args).map(|t| Quantity::Velocity(t, None)),
        "ax" | "ay" | "az" => one(args).map(|t| Quantity::Acceleration(t, Some(axis(f.chars().nth(1).unwrap_or('x'))))),
        "accel" => one(args).map(|t| Quantity::Acceleration(t, None)),
        "length" | "force" => match args {
            [n] => spring_or_link(s, f, n),
            _ => Err(format!("`{f}` takes one name, found {}", arguments(args.len()))),
        },
        "fx" | "fy" | "fz" | "mx" | "my" | "mz" => match args {
            [j] => tree_joint(s, j).map(|j| {
                let c = axis(f.chars().nth(1).unwrap_or('x'));
                Quantity::Reaction(j, if f.starts_with('m') { 3 + c } else { c })
            }),
            _ => Err(format!("`{f}` takes one joint, found {}", arguments(args.len()))),
        },
        _ => return None,
    })
}

fn target(s: &Scope, name: &str) -> Result<Target, String> {
    let point = s.points.iter().position(|p| p.name == name);
    let body = s.bodies.iter().position(|b| b.name == name);
    match (point, body) {
        (Some(_), Some(_)) => {
            Err(format!("`{name}` is both a point and a body, expected a name that is only one of them"))
        }
        (Some(p), None) => Ok(Target::Point(p)),
        (None, Some(b)) => Ok(Target::BodyCom(b)),
        (None, None) => {
            let names: Vec<&str> =
                s.points.iter().map(|p| p.name.as_str()).chain(s.bodies.iter().map(|b| b.name.as_str())).collect();
            Err(format!("unknown point or body `{name}`, expected one of: {}", names.join(", ")))
        }
    }
}

fn driven_list(s: &Scope) -> String {
    s.joints.iter().filter(|j| j.driven).map(|j| j.name.as_str()).collect::<Vec<_>>().join(", ")
}

fn only_driven(s: &Scope) -> Result<usize, String> {
    let driven: Vec<usize> = (0..s.joints.len()).filter(|&j| s.joints[j].driven).collect();
    match driven.as_slice() {
        [j] => Ok(*j),
        [] => Err("`radius` needs a driven joint, and the model has none".to_string()),
        _ => Err(format!(
            "the model has several driven joints, expected `radius(point, joint)` naming one of: {}",
            driven_list(s)
        )),
    }
}

fn driven(s: &Scope, name: &str) -> Result<usize, String> {
    match s.joints.iter().position(|j| j.name == name) {
        Some(j) if s.joints[j].driven && s.joints[j].kind == JointKind::Revolute => Ok(j),
        Some(_) => Err(format!("`{name}` is not a driven revolute joint, expected one of: {}", driven_list(s))),
        None => Err(format!("unknown joint `{name}`, expected a driven joint: {}", driven_list(s))),
    }
}

fn tree_joint(s: &Scope, name: &str) -> Result<usize, String> {
    s.joints.iter().position(|j| j.name == name).ok_or_else(|| {
        let names: Vec<&str> = s.joints.iter().map(|j| j.name.as_str()).collect();
        format!("unknown joint `{name}`, expected one of the joints: {}", names.join(", "))
    })
}

fn spring_or_link(s: &Scope, f: &str, name: &str) -> Result<Quantity, String> {
    let spring = (0..s.forces.len()).find(|&i| {
        s.force_names.get(i).and_then(|n| n.as_deref()) == Some(name) && matches!(s.forces[i], Force::Spring { .. })
    });
    if let Some(i) = spring {
        return Ok(if f == "length" { Quantity::SpringLength(i) } else { Quantity::SpringForce(i) });
    }
    if f == "force" {
        let mut k = 0;
        for c in s.constraints {
            let n = c.multiplier_names().len();
            if c.name == name {
                return if c.kind == ConstraintKind::Distance {
                    Ok(Quantity::Multiplier(k))
                } else {
                    Err(format!("`{name}` is a coincidence constraint with one force per axis, expected its multipliers by name: {}", c.multiplier_names().join(", ")))
                };
            }
            k += n;
        }
    }
    let springs: Vec<&str> = (0..s.forces.len())
        .filter(|&i| matches!(s.forces[i], Force::Spring { .. }))
        .filter_map(|i| s.force_names.get(i).and_then(|n| n.as_deref()))
        .collect();
    let links: Vec<&str> =
        s.constraints.iter().filter(|c| c.kind == ConstraintKind::Distance).map(|c| c.name.as_str()).collect();
    let list = |v: Vec<&str>| if v.is_empty() { "(the model has none)".to_string() } else { v.join(", ") };
    Err(if f == "length" {
        format!("unknown spring `{name}`, expected a named spring: {}", list(springs))
    } else {
        format!(
            "unknown spring or distance constraint `{name}`, expected one of: {}",
            list(springs.iter().chain(&links).copied().collect())
        )
    })
}

/// "1 argument", "3 arguments".
fn arguments(n: usize) -> String {
    if n == 1 {
        "1 argument".to_string()
    } else {
        format!("{n} arguments")
    }
}
