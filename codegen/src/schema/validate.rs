//! Raw parse tree → validated [`Model`]. Every check that can be made without
//! the mechanics lives here, and each error points at the node it is about.
//! Errors are collected, not returned at the first one, so one build shows
//! them all.

use super::formula;
use super::load::load;
use super::model::*;
use super::position::PositionIndex;
use super::raw::*;
use crate::diag::Diagnostic;
use crate::expr::{ExprId, ExprPool, SymId};
use std::collections::HashMap;

/// Most joint coordinates a model may have (the Jacobian has their square
/// of entries, each a derivative to generate).
pub const MAX_COORDINATES: usize = 500;

/// Largest size of any value of a model file (a parameter, a formula at
/// the nominal parameters): products of a few such values must stay
/// within f64.
pub const MAX_VALUE: f64 = 1e100;

/// Most parameters a model may declare (every parameter is an entry of the
/// runtime's fixed-size arrays and a column of every derivative).
pub const MAX_PARAMETERS: usize = 1000;

/// Names a model may not use: the formula language's built-ins, the fixed
/// frame and the spin rate. (Generated code prefixes every user name by its
/// kind, so Rust keywords and the generator's own locals are not reserved.)
const RESERVED: &[&str] = &["pi", "sin", "cos", "tan", "sqrt", "ground", "omega"];

struct Ctx<'a> {
    file: &'a str,
    source: &'a str,
    index: PositionIndex,
    pool: ExprPool,
    diags: Vec<Diagnostic>,
    /// (name, expression) of names visible in parameter-only formulas.
    params: Vec<(String, ExprId)>,
    /// Coordinates, visible in joint displacement formulas.
    coords: Vec<(String, ExprId)>,
    /// The same two, by name, for the formula parser's lookups.
    param_map: HashMap<String, ExprId>,
    coord_map: HashMap<String, ExprId>,
    /// Nominal value of each parameter symbol.
    param_nominals: Vec<(SymId, f64)>,
    /// Parameter conditions collected on the way (see [`Condition`]).
    conditions: Vec<Condition>,
    /// Ω as an expression, visible in driven joints' rate formulas.
    omega: Option<ExprId>,
    /// The largest |nominal value| of any value in the file, with its path
    /// (where an overflow of the equations is reported).
    largest: Option<(String, f64)>,
}

#[derive(Clone, Copy)]
enum Scope {
    Params,
    ParamsAndCoords,
    /// Parameters and `omega` (driven joints' rates).
    ParamsAndOmega,
}

impl Ctx<'_> {
    fn err(&mut self, path: &str, message: impl Into<String>) -> &mut Diagnostic {
        let pos = self.index.value(path);
        self.diags.push(Diagnostic::new(self.file, pos.line, pos.column, message));
        self.diags.last_mut().expect("just pushed")
    }

    fn err_key(&mut self, path: &str, message: impl Into<String>) -> &mut Diagnostic {
        let pos = self.index.key(path);
        self.diags.push(Diagnostic::new(self.file, pos.line, pos.column, message));
        self.diags.last_mut().expect("just pushed")
    }

    /// Records `v` at `path` as a candidate for the largest value.
    fn note_size(&mut self, path: &str, v: f64) {
        if v.is_finite() && self.largest.as_ref().is_none_or(|(_, m)| v.abs() > *m) {
            self.largest = Some((path.to_string(), v.abs()));
        }
    }

    fn value(&mut self, v: &RawValue, path: &str, scope: Scope) -> Option<ExprId> {
        let e = self.value_unsized(v, path, scope)?;
        if !matches!(scope, Scope::ParamsAndOmega) {
            let n = self.nominal(e);
            // (An axis is a direction: its size does not enter the equations.)
            let axis = path.contains(".axis[");
            if n.abs() > MAX_VALUE && !axis {
                self.err(path, format!("value {} is beyond {MAX_VALUE:e} in size at the nominal parameters, expected a value of a physical size (the equations multiply values together, and overflow f64)", short(n)));
                return None;
            }
            self.note_size(path, n);
        }
        Some(e)
    }

    fn value_unsized(&mut self, v: &RawValue, path: &str, scope: Scope) -> Option<ExprId> {
        match v {
            RawValue::Num(x) if x.is_finite() => Some(self.pool.num(*x)),
            RawValue::Num(_) => {
                self.err(path, "value is not finite, expected a finite number");
                None
            }
            RawValue::Text(s) => {
                let (param_map, coord_map, omega) = (&self.param_map, &self.coord_map, self.omega);
                let lookup = |name: &str| {
                    let found = param_map.get(name).copied();
                    match scope {
                        Scope::Params => found,
                        Scope::ParamsAndCoords => found.or_else(|| coord_map.get(name).copied()),
                        Scope::ParamsAndOmega => found.or_else(|| if name == "omega" { omega } else { None }),
                    }
                };
                match formula::parse_with_domain(s, &mut self.pool, &lookup) {
                    Ok((e, requirements)) => {
                        if !self.written_domain(s, path, &requirements) {
                            return None;
                        }
                        // A rate is judged at the speeds of its domain (see
                        // the driven joints), not at Ω = 0.
                        if matches!(scope, Scope::ParamsAndOmega) {
                            return Some(e);
                        }
                        // A formula must have a finite value at the nominal
                        // parameters (coordinates, where allowed, at zero).
                        let v = self.nominal(e);
                        if !v.is_finite() {
                            self.err(path, format!("`{s}` is {v} at the nominal parameters, expected a finite value (an overflow, a division by zero or a root of a negative number?)"));
                            return None;
                        }
                        Some(e)
                    }
                    Err(fe) => {
                        let (line, column) = self.formula_position(s, path, fe.offset);
                        let known: Vec<&str> = match scope {
                            Scope::Params => self.params.iter().map(|p| p.0.as_str()).collect(),
                            Scope::ParamsAndCoords => {
                                self.params.iter().chain(self.coords.iter()).map(|p| p.0.as_str()).collect()
                            }
                            Scope::ParamsAndOmega => {
                                std::iter::once("omega").chain(self.params.iter().map(|p| p.0.as_str())).collect()
                            }
                        };
                        let mut d = Diagnostic::new(self.file, line, column, fe.message.clone());
                        if fe.message.starts_with("unknown name") {
                            let what = match scope {
                                Scope::Params => "parameters",
                                Scope::ParamsAndCoords => "parameters and coordinates",
                                Scope::ParamsAndOmega => "parameters and `omega`",
                            };
                            d = d.with_hint(if known.is_empty() {
                                format!("no {what} are declared")
                            } else {
                                format!("expected one of the {what}: {}", known.join(", "))
                            });
                        }
                        self.diags.push(d);
                        None
                    }
                }
            }
        }
    }

    /// The line and column of byte `offset` of the formula at `path`.
    fn formula_position(&self, src: &str, path: &str, offset: usize) -> (usize, usize) {
        let pos = self.index.value(path);
        let chars = src[..offset.min(src.len())].chars().count();
        super::position::scalar_offset(self.source, pos, chars)
    }

    /// Where the formula `src` at `path` is defined, as written (square
    /// roots of values ≥ 0, divisors ≠ 0), before simplification could
    /// widen it: each requirement must hold at the nominal parameters and
    /// becomes a condition of the model's domain, so that no parameter
    /// values where the written formula is undefined reach the generated
    /// code (a rate's requirements on Ω become the model's speed domain).
    /// A displacement must be defined at every value of the coordinates.
    fn written_domain(&mut self, src: &str, path: &str, reqs: &[formula::Requirement]) -> bool {
        let mut ok = true;
        for r in reqs {
            // Met for every value by its form (`theta^2 + 1` ≠ 0): nothing to require.
            let met = if r.nonzero { self.pool.is_positive(r.expr) } else { self.pool.is_nonnegative(r.expr) };
            if met {
                continue;
            }
            let syms = self.pool.symbols_of(r.expr);
            let on_coords = syms.iter().any(|s| self.coords.iter().any(|(_, c)| self.pool.symbol_expr(*s) == *c));
            let on_omega = self.omega.is_some_and(|w| syms.iter().any(|s| self.pool.symbol_expr(*s) == w));
            let (relation, need) = if r.nonzero {
                (Relation::NonZero, "a non-zero divisor")
            } else {
                (Relation::NonNegative, "an argument ≥ 0")
            };
            let (line, column) = self.formula_position(src, path, r.offset);
            if on_coords {
                self.diags.push(
                    Diagnostic::new(self.file, line, column, format!("`{}` is not defined for every value of the coordinates it depends on, expected a displacement formula defined everywhere (it needs {need})", r.text))
                        .with_hint("Newton's iterates may take any coordinate value; write the displacement without roots or divisions of coordinates".to_string()),
                );
                ok = false;
                continue;
            }
            let what = format!("`{}` at {path} has {need}", r.text);
            if !on_omega {
                let v = self.nominal(r.expr);
                if !relation.holds(v) {
                    let found =
                        if r.nonzero { "divides by 0".to_string() } else { format!("takes the root of {}", short(v)) };
                    self.diags.push(Diagnostic::new(
                        self.file,
                        line,
                        column,
                        format!("`{}` {found} at the nominal parameters, expected {need} (where the formula is defined as written, before any simplification)", r.text),
                    ));
                    ok = false;
                    continue;
                }
            }
            self.conditions.push(Condition { expr: r.expr, relation, what, speed: on_omega });
        }
        ok
    }

    fn vec3(&mut self, v: &Option<Vec<RawValue>>, path: &str, default: [f64; 3], scope: Scope) -> Option<[ExprId; 3]> {
        let Some(items) = v else {
            return Some(default.map(|x| self.pool.num(x)));
        };
        if items.len() != 3 {
            self.err(path, format!("expected a list of 3 values [x, y, z], found {}", items.len()));
            return None;
        }
        let mut out = [ExprId(0); 3];
        let mut ok = true;
        for (i, item) in items.iter().enumerate() {
            match self.value(item, &format!("{path}[{i}]"), scope) {
                Some(e) => out[i] = e,
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    /// Value of a parameter-only expression at the nominal parameters.
    /// The value of `e` at the nominal parameters and Ω = `w`.
    fn nominal_at(&self, e: ExprId, omega: SymId, w: f64) -> f64 {
        let mut vals = vec![0.0; self.pool.symbol_count()];
        for &(s, v) in &self.param_nominals {
            vals[s.0 as usize] = v;
        }
        vals[omega.0 as usize] = w;
        self.pool.eval(e, &vals)
    }

    fn nominal(&self, e: ExprId) -> f64 {
        let mut vals = vec![0.0; self.pool.symbol_count()];
        for &(s, v) in &self.param_nominals {
            vals[s.0 as usize] = v;
        }
        self.pool.eval(e, &vals)
    }

    /// Records the condition `e > 0` (strict) or `e ≥ 0` and checks it at the
    /// nominal parameters; an error at `path` if it fails there.
    fn require(&mut self, e: ExprId, strict: bool, what: String, path: &str, expected: &str) -> bool {
        let v = self.nominal(e);
        let relation = if strict { Relation::Positive } else { Relation::NonNegative };
        let ok = relation.holds(v);
        if !ok {
            self.err(path, format!("{what} is {} at the nominal parameters, expected {expected}", short(v)));
        }
        let rel = relation.symbol();
        self.conditions.push(Condition { expr: e, relation, what: format!("{what} {rel} 0"), speed: false });
        ok
    }

    fn check_name(&mut self, name: &str, path: &str, what: &str, key: bool) -> bool {
        let valid = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        let reserved = RESERVED.contains(&name);
        if valid && !reserved {
            return true;
        }
        let msg = if valid {
            format!("{what} name `{name}` is reserved, expected another name")
        } else {
            format!(
                "{what} name `{name}` is not an identifier, expected letters, digits and `_`, starting with a letter"
            )
        };
        if key {
            self.err_key(path, msg);
        } else {
            self.err(path, msg);
        }
        false
    }
}

/// Reads, parses and checks one model file. `name` becomes the module name.
pub fn validate(file: &str, source: &str, name: &str) -> Result<Model, Vec<Diagnostic>> {
    let (raw, index) = load(file, source).map_err(|mut d| {
        d.attach_source(source);
        vec![d]
    })?;
    let mut cx = Ctx {
        file,
        source,
        index,
        pool: ExprPool::new(),
        diags: Vec::new(),
        params: Vec::new(),
        coords: Vec::new(),
        param_map: HashMap::new(),
        coord_map: HashMap::new(),
        param_nominals: Vec::new(),
        conditions: Vec::new(),
        omega: None,
        largest: None,
    };

    if raw.parameters.0.len() > MAX_PARAMETERS {
        let pos = cx.index.key("parameters");
        let d = Diagnostic::new(
            file,
            pos.line,
            pos.column,
            format!("{} parameters, expected at most {MAX_PARAMETERS}", raw.parameters.0.len()),
        );
        return Err(crate::diag::finish(vec![d], source));
    }
    // Parameters come first, so their symbols have the smallest ids.
    let mut params = Vec::new();
    // Every parameter and coordinate name, with the path that declares it.
    let mut seen_names: HashMap<String, String> = HashMap::new();
    for (pname, p) in &raw.parameters.0 {
        let path = format!("parameters.{pname}");
        if !cx.check_name(pname, &path, "parameter", true) {
            continue;
        }
        if !p.value.is_finite() {
            cx.err(&format!("{path}.value"), "parameter value is not finite, expected a finite number");
        } else if p.value.abs() > MAX_VALUE {
            cx.err(&format!("{path}.value"), format!("parameter value {} is beyond {MAX_VALUE:e} in size, expected a value of a physical size (the equations multiply values together, and overflow f64)", short(p.value)));
        }
        cx.note_size(&format!("{path}.value"), p.value);
        let (sym, e) = cx.pool.symbol(pname);
        cx.params.push((pname.clone(), e));
        cx.param_map.insert(pname.clone(), e);
        cx.param_nominals.push((sym, p.value));
        seen_names.insert(pname.clone(), path.clone());
        let tolerance = p.tolerance.as_ref().and_then(|t| parse_tolerance(&mut cx, t, p, &format!("{path}.tolerance")));
        if tolerance.is_none() && (p.distribution.is_some() || p.reliability.is_some()) && p.tolerance.is_none() {
            cx.err(&path, "`distribution` and `reliability` need a `tolerance`");
        }
        params.push(Param {
            name: pname.clone(),
            nominal: p.value,
            tolerance,
            unit: p.unit.clone(),
            description: p.description.clone(),
            sym,
        });
    }

    // Bodies.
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
        let inertia = inertia_tensor(&mut cx, &b.inertia, &format!("{path}.inertia"), bname);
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
    let body_index = |n: &str| bodies.iter().position(|b| b.name == n);
    let frame_of = |n: &str| if n == "ground" { Some(Frame::Ground) } else { body_index(n).map(Frame::Body) };
    let body_list = || bodies.iter().map(|b| b.name.as_str()).collect::<Vec<_>>().join(", ");

    // Joints: first the coordinates they introduce, so that displacement
    // formulas may refer to any of them.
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
        if let Some(first) = seen_names.get(&cname) {
            let first_pos = cx.index.key(first);
            cx.err(&cpath, format!("duplicate name `{cname}`: already used at line {}, expected names of parameters and coordinates to be unique", first_pos.line));
            continue;
        }
        seen_names.insert(cname.clone(), cpath);
        let (sym, e) = cx.pool.symbol(&cname);
        cx.coords.push((cname.clone(), e));
        cx.coord_map.insert(cname.clone(), e);
        let kind = if j.kind == JointKind::Revolute { CoordKind::Angle } else { CoordKind::Length };
        coords.push(Coord { name: cname, initial: 0.0, driven, rate: None, kind, sym, joint: ji });
    }
    if coords.len() > MAX_COORDINATES {
        cx.err_key("joints", format!("{} joint coordinates, expected at most {MAX_COORDINATES}", coords.len()));
        return Err(crate::diag::finish(cx.diags, source));
    }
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
                check_rate(&mut cx, rate, omega, first_condition, &rpath);
            }
        }
        if let Some(init) = &j.initial {
            if let Some(e) = cx.value(init, &format!("joints[{}].initial", c.joint), Scope::Params) {
                c.initial = cx.nominal(e);
            }
        }
    }

    let mut joints = Vec::new();
    let mut parent_of: Vec<Option<(usize, Frame)>> = vec![None; bodies.len()];
    for (ji, j) in raw.joints.iter().enumerate() {
        let path = format!("joints[{ji}]");
        let parent = frame_of(&j.parent);
        if parent.is_none() {
            let list = body_list();
            cx.err(&format!("{path}.parent"), format!("unknown body `{}`", j.parent)).hint =
                Some(format!("expected `ground` or one of the bodies: {list}"));
        }
        let child = if j.child == "ground" {
            cx.err(&format!("{path}.child"), "`ground` cannot be a child, expected a body");
            None
        } else {
            let c = body_index(&j.child);
            if c.is_none() {
                let list = body_list();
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
                    .and_then(|a| joint_axis(&mut cx, a, &format!("{path}.axis"), &j.name)),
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

    check_displacements(&mut cx, &joints, &coords);

    // Tree checks: every body hangs from exactly one joint and the chain of
    // parents of every body ends at ground.
    let unknown_child = raw.joints.iter().any(|j| j.child != "ground" && body_index(&j.child).is_none());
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

    // Order joints parent-first so that poses can be computed in one pass.
    let mut ordered: Vec<Joint> = Vec::new();
    let mut placed = vec![false; bodies.len()];
    let mut progress = true;
    while progress {
        progress = false;
        for j in &joints {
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

    // Points.
    let mut points = Vec::new();
    for (pname, p) in &raw.points.0 {
        let path = format!("points.{pname}");
        let frame = frame_of(&p.body);
        if frame.is_none() {
            let list = body_list();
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
    let point_list = || points.iter().map(|p| p.name.as_str()).collect::<Vec<_>>().join(", ");
    let resolve_pair = |cx: &mut Ctx, names: &[String], path: &str| -> Option<[usize; 2]> {
        if names.len() != 2 {
            cx.err(path, format!("expected two point names, found {}", names.len()));
            return None;
        }
        let mut out = [0usize; 2];
        for (k, n) in names.iter().enumerate() {
            match points.iter().position(|p| p.name == *n) {
                Some(i) => out[k] = i,
                None => {
                    let list = point_list();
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
    };

    // Constraints.
    let free = coords.iter().filter(|c| !c.driven).count();
    let points_list = &points;
    let mut constraints = Vec::new();
    let mut equations = 0usize;
    for (ci, c) in raw.constraints.iter().enumerate() {
        let path = format!("constraints[{ci}]");
        if !cx.check_name(&c.name, &format!("{path}.name"), "constraint", false) {
            continue;
        }
        if constraints.iter().any(|o: &Constraint| o.name == c.name) || seen_names.contains_key(&c.name) {
            cx.err(
                &format!("{path}.name"),
                format!(
                    "duplicate name `{}`, expected names of constraints, parameters and coordinates to be unique",
                    c.name
                ),
            );
            continue;
        }
        let pts = resolve_pair(&mut cx, &c.between, &format!("{path}.between"));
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
                check_axes(&mut cx, &axes, &format!("{path}.axes"));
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
    check_multiplier_names(&mut cx, &constraints, &seen_names);

    // Forces.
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
        match f.kind {
            ForceKind::Spring => {
                let pts = match &f.between {
                    Some(b) => resolve_pair(&mut cx, b, &format!("{path}.between")),
                    None => {
                        cx.err(&path, "a spring needs `between: [point, point]`");
                        None
                    }
                };
                if f.joint.is_some() || f.free_angle.is_some() {
                    cx.err(&path, "a linear spring takes `between` and `free_length`, not `joint` or `free_angle`");
                }
                let free_length = match &f.free_length {
                    Some(l) => cx.value(l, &format!("{path}.free_length"), Scope::Params),
                    None => Some(cx.pool.zero()),
                };
                if let (Some(l), Some(_)) = (free_length, &f.free_length) {
                    let what = format!("free length of {label}");
                    cx.require(l, false, what, &format!("{path}.free_length"), "a length ≥ 0");
                }
                let pts = pts.filter(|&p| spring_moves(&mut cx, &points, &bodies, p, &path, &label));
                if let (Some(points), Some(stiffness), Some(free_length)) = (pts, stiffness, free_length) {
                    forces.push(Force::Spring { points, stiffness, free_length });
                    force_paths.push(path.clone());
                }
            }
            ForceKind::TorsionSpring => {
                let joint = match &f.joint {
                    Some(name) => {
                        let found = ordered.iter().position(|j| j.name == *name && j.kind == JointKind::Revolute);
                        if found.is_none() {
                            let names: Vec<&str> = ordered
                                .iter()
                                .filter(|j| j.kind == JointKind::Revolute)
                                .map(|j| j.name.as_str())
                                .collect();
                            cx.err(&format!("{path}.joint"), format!("unknown revolute joint `{name}`")).hint =
                                Some(format!("expected one of: {}", names.join(", ")));
                        }
                        if let Some(k) = found.filter(|&k| ordered[k].driven) {
                            cx.err(&format!("{path}.joint"), format!("a torsion spring on the driven joint `{}`: its energy changes as the joint turns, so there is no steady equilibrium", ordered[k].name))
                                .hint = Some("expected a torsion spring on a free joint".to_string());
                        }
                        found.filter(|&k| !ordered[k].driven)
                    }
                    None => {
                        cx.err(&path, "a torsion spring needs `joint: NAME`");
                        None
                    }
                };
                if f.between.is_some() || f.free_length.is_some() {
                    cx.err(&path, "a torsion spring takes `joint` and `free_angle`, not `between` or `free_length`");
                }
                let free_angle = match &f.free_angle {
                    Some(a) => cx.value(a, &format!("{path}.free_angle"), Scope::Params),
                    None => Some(cx.pool.zero()),
                };
                if let (Some(joint), Some(stiffness), Some(free_angle)) = (joint, stiffness, free_angle) {
                    forces.push(Force::TorsionSpring { joint, stiffness, free_angle });
                    force_paths.push(path.clone());
                }
            }
            ForceKind::JointLoad => {
                if f.between.is_some() || f.free_length.is_some() || f.free_angle.is_some() {
                    cx.err(
                        &path,
                        "a joint load takes `joint` and `value`, not `between`, `free_length` or `free_angle`",
                    );
                }
                let joint = match &f.joint {
                    Some(name) => {
                        let found = ordered.iter().position(|j| j.name == *name && j.kind != JointKind::Fixed);
                        let fixed = ordered.iter().any(|j| j.name == *name && j.kind == JointKind::Fixed);
                        match found {
                            None if fixed => {
                                cx.err(&format!("{path}.joint"), format!("`{name}` is a fixed joint: it has no coordinate for a load to act on, expected a revolute or prismatic joint"));
                            }
                            None => {
                                let names: Vec<&str> = ordered
                                    .iter()
                                    .filter(|j| j.kind != JointKind::Fixed && !j.driven)
                                    .map(|j| j.name.as_str())
                                    .collect();
                                cx.err(
                                    &format!("{path}.joint"),
                                    format!("unknown revolute or prismatic joint `{name}`"),
                                )
                                .hint = Some(format!("expected one of: {}", names.join(", ")));
                            }
                            Some(k) if ordered[k].driven => {
                                cx.err(&format!("{path}.joint"), format!("a load on the driven joint `{name}` does work as it turns (Q·φ grows with the driven angle), so there is no steady equilibrium"))
                                    .hint = Some("expected a load on a free joint; the torque that keeps a driven joint at its rate is a reaction, not an input".to_string());
                            }
                            _ => {}
                        }
                        found.filter(|&k| !ordered[k].driven)
                    }
                    None => {
                        cx.err(&path, "a joint load needs `joint: NAME`");
                        None
                    }
                };
                let value = match &f.value {
                    Some(v) => cx.value(v, &format!("{path}.value"), Scope::Params),
                    None => {
                        cx.err(&path, "a joint load needs `value` (N on a prismatic joint, N·m on a revolute one)");
                        None
                    }
                };
                if let (Some(joint), Some(value)) = (joint, value) {
                    forces.push(Force::JointLoad { joint, value });
                    force_paths.push(path.clone());
                }
            }
            ForceKind::PointForce => {
                if f.between.is_some() || f.joint.is_some() || f.free_length.is_some() || f.free_angle.is_some() {
                    cx.err(&path, "a point force takes `point` and `force`, not `between`, `joint`, `free_length` or `free_angle`");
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
                        cx.err(&path, "a point force needs `point: NAME`");
                        None
                    }
                };
                let force = match &f.force {
                    Some(_) => cx.vec3(&f.force, &format!("{path}.force"), [0.0; 3], Scope::Params),
                    None => {
                        cx.err(&path, "a point force needs `force: [x, y, z]` (N, world axes)");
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
                if let (Some(point), Some(force)) = (point, force) {
                    forces.push(Force::PointForce { point, force });
                    force_paths.push(path.clone());
                }
            }
        }
    }

    let gravity_path = if raw.gravity.is_some() { "gravity".to_string() } else { String::new() };
    let gravity = cx.vec3(&raw.gravity, "gravity", [0.0; 3], Scope::Params);

    if !cx.diags.is_empty() {
        return Err(crate::diag::finish(cx.diags, source));
    }
    let gravity = gravity.expect("no diagnostics means gravity parsed");
    Ok(Model {
        name: name.to_string(),
        file: file.to_string(),
        description: raw.description.unwrap_or_default(),
        pool: cx.pool,
        params,
        coords,
        omega,
        bodies,
        joints: ordered,
        points,
        constraints,
        forces,
        force_paths,
        conditions: cx.conditions,
        largest_value: cx.largest,
        gravity,
        gravity_path,
        index: cx.index,
        source: source.to_string(),
    })
}

/// Configurations at which a displacement's monotonicity is judged: the
/// coordinates at their initial values, all at zero (a state at rest) and
/// at four pseudo-random values, each at the nominal parameters and with
/// every parameter moved by up to ±10 % (±0.05 if it is zero).
fn configurations(cx: &Ctx, coords: &[Coord]) -> Vec<Vec<f64>> {
    let mut seed: u64 = 0x9E6C_63D0_676A_9A99;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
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

/// Every joint's displacement must move with its own coordinate (checked
/// numerically at a few configurations, since a dependence such as
/// `0*theta` or `sin(theta)^2 + cos(theta)^2` need not simplify away): a
/// joint that does not is fixed in disguise, and a driven joint that does not
/// would ignore the spin rate.
fn check_displacements(cx: &mut Ctx, joints: &[Joint], coords: &[Coord]) {
    let mut seed: u64 = 0x2545_F491_4F6C_DD1D;
    let mut rand = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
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
fn check_multiplier_names(cx: &mut Ctx, constraints: &[Constraint], names: &HashMap<String, String>) {
    let mut seen: HashMap<String, &str> = HashMap::new();
    for c in constraints {
        let mut own = c.multiplier_names();
        let mut once = std::collections::HashSet::new();
        own.retain(|m| once.insert(m.clone())); // a repeated axis is reported as such
        for m in own {
            let shown = format!("lambda_{m}");
            if let Some(first) = seen.get(&m) {
                cx.err(&format!("{}.name", c.path), format!("the multiplier `{shown}` of constraint `{}` is also a multiplier of constraint `{first}`, expected constraint names whose multipliers stay distinct", c.name));
            } else if names.contains_key(&shown) {
                cx.err(&format!("{}.name", c.path), format!("the multiplier `{shown}` of constraint `{}` has the name of a parameter or coordinate, expected names that stay distinct", c.name));
            }
            seen.insert(m, &c.name);
        }
    }
}

fn parse_tolerance(cx: &mut Ctx, t: &RawValue, p: &RawParam, path: &str) -> Option<Tolerance> {
    let (amount, percent) = match t {
        RawValue::Num(x) => (*x, false),
        RawValue::Text(s) => {
            let s = s.trim();
            let (num, percent) = match s.strip_suffix('%') {
                Some(n) => (n.trim(), true),
                None => (s, false),
            };
            match num.parse::<f64>() {
                Ok(v) => (v, percent),
                Err(_) => {
                    cx.err(path, format!("malformed tolerance `{s}`, expected a number (absolute half-width) or a percentage such as `0.3%`"));
                    return None;
                }
            }
        }
    };
    if !(amount >= 0.0 && amount.is_finite()) {
        cx.err(path, format!("tolerance {amount} is negative or not finite, expected a half-width ≥ 0"));
        return None;
    }
    if percent && p.value == 0.0 && amount > 0.0 {
        cx.err(path, format!("a tolerance of {amount}% of a nominal value of 0 is zero, expected an absolute half-width (a number in the parameter's unit)"));
        return None;
    }
    if p.distribution == Some(Distribution::Uniform) && p.reliability.is_some() {
        cx.err(
            &path.replace(".tolerance", ".reliability"),
            "`reliability` applies to a normal tolerance only (a uniform one covers all parts within ±T), expected no `reliability` or `distribution: normal`",
        );
        return None;
    }
    let reliability = p.reliability.unwrap_or(0.9973);
    if !(0.01..1.0).contains(&reliability) {
        cx.err(
            &path.replace(".tolerance", ".reliability"),
            format!("reliability {reliability} is outside [0.01, 1), expected a probability such as 0.9973"),
        );
        return None;
    }
    Some(Tolerance { amount, percent, distribution: p.distribution.unwrap_or(Distribution::Normal), reliability })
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

fn kind_label(k: ForceKind) -> &'static str {
    match k {
        ForceKind::Spring => "spring",
        ForceKind::TorsionSpring => "torsion spring",
        ForceKind::JointLoad => "joint load",
        ForceKind::PointForce => "point force",
    }
}

/// A number for a message: as written for ordinary sizes, in exponent form
/// (`5e-324`, not 324 digits) for extreme ones.
fn short(v: f64) -> String {
    // Twelve significant digits: `-0.2`, not `-0.19999999999999996`.
    let v = format!("{v:.11e}").parse::<f64>().unwrap_or(v);
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
