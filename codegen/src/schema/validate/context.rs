//! The shared context of one model file's validation: the file and its
//! position index, the expression pool, the names in scope, the nominal
//! parameters, the conditions collected so far and the diagnostics. Each
//! section of the file (parameters, bodies, joints, points, constraints,
//! forces) is read by a function of its own over this context.

use crate::diag::Diagnostic;
use crate::expr::{ExprId, ExprPool, SymId};
use crate::schema::formula;
use crate::schema::model::{Condition, Relation};
use crate::schema::position::{self, PositionIndex};
use crate::schema::raw::RawValue;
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

pub(super) struct Ctx<'a> {
    pub(super) file: &'a str,
    pub(super) source: &'a str,
    pub(super) index: PositionIndex,
    pub(super) pool: ExprPool,
    pub(super) diags: Vec<Diagnostic>,
    /// Every parameter and coordinate name, with the path that declares it.
    pub(super) names: HashMap<String, String>,
    /// (name, expression) of names visible in parameter-only formulas.
    pub(super) params: Vec<(String, ExprId)>,
    /// Coordinates, visible in joint displacement formulas.
    pub(super) coords: Vec<(String, ExprId)>,
    /// The same two, by name, for the formula parser's lookups.
    pub(super) param_map: HashMap<String, ExprId>,
    pub(super) coord_map: HashMap<String, ExprId>,
    /// Nominal value of each parameter symbol.
    pub(super) param_nominals: Vec<(SymId, f64)>,
    /// Parameter conditions collected on the way (see [`Condition`]).
    pub(super) conditions: Vec<Condition>,
    /// Ω as an expression, visible in driven joints' rate formulas.
    pub(super) omega: Option<ExprId>,
    /// The largest |nominal value| of any value in the file, with its path
    /// (where an overflow of the equations is reported).
    pub(super) largest: Option<(String, f64)>,
}

#[derive(Clone, Copy)]
pub(super) enum Scope {
    Params,
    ParamsAndCoords,
    /// Parameters and `omega` (driven joints' rates).
    ParamsAndOmega,
}

impl<'a> Ctx<'a> {
    pub(super) fn new(file: &'a str, source: &'a str, index: PositionIndex) -> Self {
        Ctx {
            file,
            source,
            index,
            pool: ExprPool::new(),
            diags: Vec::new(),
            names: HashMap::new(),
            params: Vec::new(),
            coords: Vec::new(),
            param_map: HashMap::new(),
            coord_map: HashMap::new(),
            param_nominals: Vec::new(),
            conditions: Vec::new(),
            omega: None,
            largest: None,
        }
    }

    pub(super) fn err(&mut self, path: &str, message: impl Into<String>) -> &mut Diagnostic {
        let pos = self.index.value(path);
        self.diags.push(Diagnostic::new(self.file, pos.line, pos.column, message));
        self.diags.last_mut().expect("just pushed")
    }

    pub(super) fn err_key(&mut self, path: &str, message: impl Into<String>) -> &mut Diagnostic {
        let pos = self.index.key(path);
        self.diags.push(Diagnostic::new(self.file, pos.line, pos.column, message));
        self.diags.last_mut().expect("just pushed")
    }

    /// Records `v` at `path` as a candidate for the largest value.
    pub(super) fn note_size(&mut self, path: &str, v: f64) {
        if v.is_finite() && self.largest.as_ref().is_none_or(|(_, m)| v.abs() > *m) {
            self.largest = Some((path.to_string(), v.abs()));
        }
    }

    pub(super) fn value(&mut self, v: &RawValue, path: &str, scope: Scope) -> Option<ExprId> {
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

    pub(super) fn value_unsized(&mut self, v: &RawValue, path: &str, scope: Scope) -> Option<ExprId> {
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
    pub(super) fn formula_position(&self, src: &str, path: &str, offset: usize) -> (usize, usize) {
        let pos = self.index.value(path);
        let chars = src[..offset.min(src.len())].chars().count();
        position::scalar_offset(self.source, pos, chars)
    }

    /// Where the formula `src` at `path` is defined, as written (square
    /// roots of values ≥ 0, divisors ≠ 0), before simplification could
    /// widen it: each requirement must hold at the nominal parameters and
    /// becomes a condition of the model's domain, so that no parameter
    /// values where the written formula is undefined reach the generated
    /// code (a rate's requirements on Ω become the model's speed domain).
    /// A displacement must be defined at every value of the coordinates.
    pub(super) fn written_domain(&mut self, src: &str, path: &str, reqs: &[formula::Requirement]) -> bool {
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

    pub(super) fn vec3(
        &mut self,
        v: &Option<Vec<RawValue>>,
        path: &str,
        default: [f64; 3],
        scope: Scope,
    ) -> Option<[ExprId; 3]> {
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
    pub(super) fn nominal_at(&self, e: ExprId, omega: SymId, w: f64) -> f64 {
        let mut vals = vec![0.0; self.pool.symbol_count()];
        for &(s, v) in &self.param_nominals {
            vals[s.0 as usize] = v;
        }
        vals[omega.0 as usize] = w;
        self.pool.eval(e, &vals)
    }

    pub(super) fn nominal(&self, e: ExprId) -> f64 {
        let mut vals = vec![0.0; self.pool.symbol_count()];
        for &(s, v) in &self.param_nominals {
            vals[s.0 as usize] = v;
        }
        self.pool.eval(e, &vals)
    }

    /// Records the condition `e > 0` (strict) or `e ≥ 0` and checks it at the
    /// nominal parameters; an error at `path` if it fails there.
    pub(super) fn require(&mut self, e: ExprId, strict: bool, what: String, path: &str, expected: &str) -> bool {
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

    pub(super) fn check_name(&mut self, name: &str, path: &str, what: &str, key: bool) -> bool {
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

/// A number for a message: as written for ordinary sizes, in exponent form
/// (`5e-324`, not 324 digits) for extreme ones.
pub(super) fn short(v: f64) -> String {
    // Twelve significant digits: `-0.2`, not `-0.19999999999999996`.
    let v = format!("{v:.11e}").parse::<f64>().unwrap_or(v);
    if v == 0.0 || !v.is_finite() || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}
