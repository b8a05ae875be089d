//! The small expression language of model files: numbers, parameter and
//! coordinate names, `+ - * / ^`, parentheses, `sin cos tan sqrt`, and `pi`.
//!
//! Grammar (precedence climbing, `^` binds tightest and is right-associative):
//!
//! ```text
//! expr  := term (('+' | '-') term)*
//! term  := unary (('*' | '/') unary)*
//! unary := ('-' | '+') unary | power
//! power := atom ('^' unary)?
//! atom  := number | name | name '(' expr ')' | '(' expr ')'
//! ```
//!
//! Exponents must be constant integers or one half (`x^0.5` is `sqrt(x)`).
//! Numbers are decimal (`2`, `0.5`, `2.5e-3`) or integers in hexadecimal,
//! octal or binary (`0x10`, `0o20`, `0b10000`), as YAML itself writes them.
//!
//! Where a formula is defined is recorded as written, before any
//! simplification can widen it: every square root's argument must be ≥ 0
//! and every divisor (and base of a negative power, and cosine under a
//! `tan`) ≠ 0 ([`Requirement`]). `sqrt(L-1)^2` simplifies to `L - 1`, but
//! its requirement `L - 1 ≥ 0` stays, and the caller turns it into a
//! condition of the model's domain.
//!
//! Limits, so that any input is parsed in bounded time and stack: a formula
//! has at most [`MAX_LENGTH`] characters and nests at most [`MAX_DEPTH`]
//! levels of parentheses, signs, powers and function calls.
//! The parser builds directly into the [`ExprPool`]; names are resolved by the
//! caller's lookup, so the same parser serves parameter values and joint
//! displacement formulas with different scopes.

use crate::expr::{ExprId, ExprPool};

/// A parse or name-resolution error at a byte offset of the source string.
#[derive(Debug, Clone, PartialEq)]
pub struct FormulaError {
    pub offset: usize,
    pub message: String,
}

/// Longest formula accepted, in bytes.
pub const MAX_LENGTH: usize = 10_000;
/// Deepest nesting of parentheses, signs, powers and calls accepted.
pub const MAX_DEPTH: usize = 64;
/// Deepest nesting of function calls accepted (`sin(cos(x))` is 2): each
/// level multiplies the size of the second and third derivatives.
pub const MAX_CALL_DEPTH: usize = 8;

/// What a formula needs of its values to be defined, as written: `expr ≥ 0`
/// (a square root's argument) or `expr ≠ 0` (a divisor).
#[derive(Debug, Clone, PartialEq)]
pub struct Requirement {
    /// The expression that must be ≥ 0 or ≠ 0 (simplified; its own
    /// requirements are recorded before it).
    pub expr: ExprId,
    /// `expr ≠ 0` if true, else `expr ≥ 0`.
    pub nonzero: bool,
    /// Byte offset in the formula of the construct that needs it.
    pub offset: usize,
    /// The written construct, e.g. `sqrt(L-1)` or `/(L-0.8)`.
    pub text: String,
}

pub fn parse(src: &str, pool: &mut ExprPool, lookup: &dyn Fn(&str) -> Option<ExprId>) -> Result<ExprId, FormulaError> {
    parse_with_domain(src, pool, lookup).map(|(e, _)| e)
}

/// [`parse`] with the formula's [`Requirement`]s as written (constant ones
/// that hold are left out).
pub fn parse_with_domain(
    src: &str,
    pool: &mut ExprPool,
    lookup: &dyn Fn(&str) -> Option<ExprId>,
) -> Result<(ExprId, Vec<Requirement>), FormulaError> {
    parse_inner(src, pool, lookup, None)
}

/// Resolves a call of a function that takes names, such as `distance(A, B)`:
/// `Some(Ok(e))` for a known function with valid names, `Some(Err(message))`
/// for a known function with bad arguments, `None` for an unknown function.
pub type CallLookup<'a> = dyn FnMut(&mut ExprPool, &str, &[String]) -> Option<Result<ExprId, String>> + 'a;

/// [`parse_with_domain`] where functions that are not `sin cos tan sqrt`
/// take comma-separated names as arguments and are resolved by `call`
/// (the output formulas of a model file: `radius(ball)`, `fx(pivot)`).
pub fn parse_with_calls(
    src: &str,
    pool: &mut ExprPool,
    lookup: &dyn Fn(&str) -> Option<ExprId>,
    call: &mut CallLookup,
) -> Result<(ExprId, Vec<Requirement>), FormulaError> {
    parse_inner(src, pool, lookup, Some(call))
}

fn parse_inner(
    src: &str,
    pool: &mut ExprPool,
    lookup: &dyn Fn(&str) -> Option<ExprId>,
    call: Option<&mut CallLookup>,
) -> Result<(ExprId, Vec<Requirement>), FormulaError> {
    if src.len() > MAX_LENGTH {
        return Err(FormulaError {
            offset: 0,
            message: format!(
                "expression is {} bytes long, expected at most {MAX_LENGTH} (split it into parameters)",
                src.len()
            ),
        });
    }
    let tokens = lex(src)?;
    let mut p = Parser { tokens, pos: 0, pool, lookup, call, src, depth: 0, calls: 0, requirements: Vec::new() };
    let e = p.expr()?;
    match p.peek() {
        None => Ok((e, p.requirements)),
        Some(t) => Err(FormulaError {
            offset: t.offset,
            message: format!("unexpected `{}`, expected an operator or the end of the expression", t.text),
        }),
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Kind {
    Num(f64),
    Name,
    Op(char),
}

#[derive(Debug, Clone)]
struct Token {
    kind: Kind,
    text: String,
    offset: usize,
}

fn lex(src: &str) -> Result<Vec<Token>, FormulaError> {
    let bytes = src.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i] as char;
        if c.is_ascii_whitespace() {
            i += 1;
        } else if let Some(radix) = radix_prefix(&bytes[i..]) {
            let start = i;
            i += 2;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            let text = &src[start..i];
            let digits: String = text[2..].chars().filter(|&c| c != '_').collect();
            let v = u64::from_str_radix(&digits, radix).ok().filter(|&v| v <= 1 << 53).ok_or_else(|| FormulaError {
                offset: start,
                message: format!("malformed integer `{text}`, expected base-{radix} digits of a value up to 2^53"),
            })?;
            out.push(Token { kind: Kind::Num(v as f64), text: text.to_string(), offset: start });
        } else if c.is_ascii_digit() || (c == '.' && bytes.get(i + 1).is_some_and(|b| b.is_ascii_digit())) {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_digit() || bytes[i] == b'.') {
                i += 1;
            }
            if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
                let mut j = i + 1;
                if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
                    j += 1;
                }
                if j < bytes.len() && bytes[j].is_ascii_digit() {
                    i = j;
                    while i < bytes.len() && bytes[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text = &src[start..i];
            let v: f64 = text
                .parse()
                .map_err(|_| FormulaError { offset: start, message: format!("malformed number `{text}`") })?;
            if !v.is_finite() {
                return Err(FormulaError {
                    offset: start,
                    message: format!("number `{text}` is too large, expected a magnitude below 1.8e308 (f64)"),
                });
            }
            out.push(Token { kind: Kind::Num(v), text: text.to_string(), offset: start });
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            out.push(Token { kind: Kind::Name, text: src[start..i].to_string(), offset: start });
        } else if "+-*/^(),".contains(c) {
            out.push(Token { kind: Kind::Op(c), text: c.to_string(), offset: i });
            i += 1;
        } else {
            let ch = src[i..].chars().next().unwrap_or('?');
            return Err(FormulaError { offset: i, message: format!("unexpected character `{ch}` in expression, expected a number, a name, an operator or a parenthesis") });
        }
    }
    Ok(out)
}

/// `0x`, `0o` or `0b` at the start of `b`: the radix.
fn radix_prefix(b: &[u8]) -> Option<u32> {
    match b {
        [b'0', b'x' | b'X', ..] => Some(16),
        [b'0', b'o' | b'O', ..] => Some(8),
        [b'0', b'b' | b'B', ..] => Some(2),
        _ => None,
    }
}

struct Parser<'a, 'c> {
    tokens: Vec<Token>,
    pos: usize,
    pool: &'a mut ExprPool,
    lookup: &'a dyn Fn(&str) -> Option<ExprId>,
    /// Functions of names (output formulas only).
    call: Option<&'a mut CallLookup<'c>>,
    src: &'a str,
    /// Current nesting (every recursion of the grammar passes `unary`).
    depth: usize,
    /// Current nesting of function calls.
    calls: usize,
    /// What the formula needs to be defined, in the order met.
    requirements: Vec<Requirement>,
}

impl Parser<'_, '_> {
    fn peek(&self) -> Option<&Token> {
        self.tokens.get(self.pos)
    }

    fn eat_op(&mut self, op: char) -> bool {
        if self.peek().is_some_and(|t| t.kind == Kind::Op(op)) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn end_offset(&self) -> usize {
        self.src.len()
    }

    /// The offset just past the last token consumed.
    fn consumed_end(&self) -> usize {
        self.pos.checked_sub(1).and_then(|i| self.tokens.get(i)).map_or(0, |t| t.offset + t.text.len())
    }

    /// Records that `expr` must be ≥ 0 (or ≠ 0) for the construct written
    /// in bytes `from..to`; a constant that holds needs nothing.
    fn require(&mut self, expr: ExprId, nonzero: bool, from: usize, to: usize) {
        if let Some(v) = self.pool.as_const(expr) {
            if (nonzero && v != 0.0) || (!nonzero && v >= 0.0) {
                return;
            }
        }
        let text = self.src.get(from..to.max(from)).unwrap_or("").trim().to_string();
        self.requirements.push(Requirement { expr, nonzero, offset: from, text });
    }

    /// A chain `a ± b ± c ...` becomes one sum (and `a * b / c ...` one
    /// product), so that its terms meet as like terms whatever the pool's
    /// flattening of nested sums.
    fn expr(&mut self) -> Result<ExprId, FormulaError> {
        let mut terms = vec![(self.term()?, 1.0)];
        loop {
            if self.eat_op('+') {
                terms.push((self.term()?, 1.0));
            } else if self.eat_op('-') {
                terms.push((self.term()?, -1.0));
            } else if terms.len() == 1 {
                return Ok(terms[0].0);
            } else {
                return Ok(self.pool.linear(0.0, &terms));
            }
        }
    }

    fn term(&mut self) -> Result<ExprId, FormulaError> {
        let mut factors = vec![(self.unary()?, 1)];
        loop {
            if self.eat_op('*') {
                factors.push((self.unary()?, 1));
            } else if self.eat_op('/') {
                let from = self.consumed_end() - 1;
                let d = self.unary()?;
                self.require(d, true, from, self.consumed_end());
                factors.push((d, -1));
            } else if factors.len() == 1 {
                return Ok(factors[0].0);
            } else {
                return Ok(self.pool.product(&factors));
            }
        }
    }

    fn unary(&mut self) -> Result<ExprId, FormulaError> {
        if self.depth >= MAX_DEPTH {
            return Err(FormulaError {
                offset: self.peek().map_or(self.end_offset(), |t| t.offset),
                message: format!("expression nests deeper than {MAX_DEPTH} levels (parentheses, signs, powers, function calls), expected a flatter formula"),
            });
        }
        self.depth += 1;
        let r = self.unary_inner();
        self.depth -= 1;
        r
    }

    fn unary_inner(&mut self) -> Result<ExprId, FormulaError> {
        if self.eat_op('-') {
            let e = self.unary()?;
            return Ok(self.pool.neg(e));
        }
        if self.eat_op('+') {
            return self.unary();
        }
        self.power()
    }

    fn power(&mut self) -> Result<ExprId, FormulaError> {
        let from = self.peek().map_or(self.end_offset(), |t| t.offset);
        let base = self.atom()?;
        if !self.eat_op('^') {
            return Ok(base);
        }
        let at = self.peek().map_or(self.end_offset(), |t| t.offset);
        let exp = self.unary()?;
        let to = self.consumed_end();
        match self.pool.as_const(exp) {
            Some(e) if e == e.round() && e.abs() <= 64.0 => {
                if e < 0.0 {
                    self.require(base, true, from, to);
                }
                Ok(self.pool.powi(base, e as i32))
            }
            Some(0.5) => {
                self.require(base, false, from, to);
                Ok(self.pool.sqrt(base))
            }
            _ => Err(FormulaError { offset: at, message: "exponent must be a constant integer or 0.5".to_string() }),
        }
    }

    fn atom(&mut self) -> Result<ExprId, FormulaError> {
        let Some(tok) = self.peek().cloned() else {
            return Err(FormulaError {
                offset: self.end_offset(),
                message: "expression ends early, expected a number, a name or `(`".to_string(),
            });
        };
        self.pos += 1;
        match tok.kind {
            Kind::Num(v) => Ok(self.pool.num(v)),
            Kind::Op('(') => {
                let e = self.expr()?;
                if !self.eat_op(')') {
                    let at = self.peek().map_or(self.end_offset(), |t| t.offset);
                    return Err(FormulaError { offset: at, message: "missing `)`".to_string() });
                }
                Ok(e)
            }
            Kind::Op(_) => Err(FormulaError {
                offset: tok.offset,
                message: format!("unexpected `{}`, expected a number, a name or `(`", tok.text),
            }),
            Kind::Name => {
                let builtin = matches!(tok.text.as_str(), "sin" | "cos" | "tan" | "sqrt");
                if !builtin && self.call.is_some() && self.eat_op('(') {
                    if (self.lookup)(&tok.text).is_some() {
                        return Err(FormulaError {
                            offset: tok.offset,
                            message: format!(
                                "`{}` is a value, not a function, expected an operator between `{}` and `(`",
                                tok.text, tok.text
                            ),
                        });
                    }
                    return self.name_call(&tok);
                }
                if self.eat_op('(') {
                    if self.calls >= MAX_CALL_DEPTH {
                        return Err(FormulaError {
                            offset: tok.offset,
                            message: format!("functions nest deeper than {MAX_CALL_DEPTH} levels, expected at most {MAX_CALL_DEPTH} (each level multiplies the size of the derivatives)"),
                        });
                    }
                    self.calls += 1;
                    let arg = self.expr();
                    self.calls -= 1;
                    let arg = arg?;
                    if !self.eat_op(')') {
                        let at = self.peek().map_or(self.end_offset(), |t| t.offset);
                        return Err(FormulaError {
                            offset: at,
                            message: "missing `)` after function argument".to_string(),
                        });
                    }
                    let to = self.consumed_end();
                    return match tok.text.as_str() {
                        "sin" => Ok(self.pool.sin(arg)),
                        "cos" => Ok(self.pool.cos(arg)),
                        "tan" => {
                            let s = self.pool.sin(arg);
                            let c = self.pool.cos(arg);
                            self.require(c, true, tok.offset, to);
                            Ok(self.pool.div(s, c))
                        }
                        "sqrt" => {
                            self.require(arg, false, tok.offset, to);
                            Ok(self.pool.sqrt(arg))
                        }
                        other => Err(FormulaError {
                            offset: tok.offset,
                            message: format!("unknown function `{other}`, expected one of sin, cos, tan, sqrt"),
                        }),
                    };
                }
                if tok.text == "pi" {
                    return Ok(self.pool.num(std::f64::consts::PI));
                }
                (self.lookup)(&tok.text)
                    .ok_or_else(|| FormulaError { offset: tok.offset, message: format!("unknown name `{}`", tok.text) })
            }
        }
    }
}

impl Parser<'_, '_> {
    /// `f(name, name, ...)` after its `(`: the names, then the caller's
    /// resolution.
    fn name_call(&mut self, tok: &Token) -> Result<ExprId, FormulaError> {
        let mut names = Vec::new();
        let mut offsets = Vec::new();
        loop {
            match self.peek().cloned() {
                Some(Token { kind: Kind::Name, text, offset }) => {
                    self.pos += 1;
                    names.push(text);
                    offsets.push(offset);
                }
                other => {
                    return Err(FormulaError {
                        offset: other.map_or(self.end_offset(), |t| t.offset),
                        message: format!(
                            "expected a name as an argument of `{}` (a point, body, joint, spring or constraint; arguments are names, not expressions)",
                            tok.text
                        ),
                    })
                }
            }
            if self.eat_op(')') {
                break;
            }
            if let Some(t) = self.peek().filter(|t| t.kind == Kind::Op('(')) {
                return Err(FormulaError {
                    offset: t.offset,
                    message: format!(
                        "a call inside the arguments of `{}`, expected names only (write `{}(P)` of a point P, not of an expression)",
                        tok.text, tok.text
                    ),
                });
            }
            if !self.eat_op(',') {
                let at = self.peek().map_or(self.end_offset(), |t| t.offset);
                return Err(FormulaError {
                    offset: at,
                    message: format!("expected `,` or `)` in the arguments of `{}`", tok.text),
                });
            }
        }
        let call = self.call.as_mut().expect("name calls are parsed only with a resolver");
        match call(self.pool, &tok.text, &names) {
            Some(Ok(e)) => Ok(e),
            Some(Err(message)) => {
                // The error points at the first argument its message
                // quotes (`unknown joint `ground``), else at the function.
                let quoted = names.iter().position(|n| message.contains(&format!("`{n}`")));
                Err(FormulaError { offset: quoted.map_or(tok.offset, |k| offsets[k]), message })
            }
            None => Err(FormulaError {
                offset: tok.offset,
                message: format!(
                    "unknown function `{}`, expected one of sin, cos, tan, sqrt, {}",
                    tok.text,
                    OUTPUT_FUNCTIONS.join(", ")
                ),
            }),
        }
    }
}

/// The functions of names that output formulas may call.
pub const OUTPUT_FUNCTIONS: &[&str] = &[
    "x", "y", "z", "distance", "radius", "vx", "vy", "vz", "speed", "ax", "ay", "az", "accel", "length", "force", "fx",
    "fy", "fz", "mx", "my", "mz",
];

#[cfg(test)]
mod tests {
    use super::*;

    fn err(src: &str) -> FormulaError {
        let mut pool = ExprPool::new();
        let (_, x) = pool.symbol("x");
        let lookup = move |n: &str| (n == "x").then_some(x);
        parse(src, &mut pool, &lookup).expect_err(src)
    }

    fn value(src: &str, x: f64) -> f64 {
        let mut pool = ExprPool::new();
        let (_, xe) = pool.symbol("x");
        let lookup = move |n: &str| (n == "x").then_some(xe);
        let e = parse(src, &mut pool, &lookup).unwrap();
        pool.eval(e, &[x])
    }

    #[test]
    fn precedence_and_associativity() {
        assert_eq!(value("1 + 2*3", 0.0), 7.0);
        assert_eq!(value("(1 + 2)*3", 0.0), 9.0);
        assert_eq!(value("2^3^2", 0.0), 512.0);
        assert_eq!(value("-x^2", 3.0), -9.0);
        assert_eq!(value("8/2/2", 0.0), 2.0);
        assert_eq!(value("1 - 2 - 3", 0.0), -4.0);
        assert_eq!(value("x/2", 0.5), 0.25);
        assert_eq!(value("2.5e-3*x", 2.0), 5e-3);
        assert!((value("-0.5*sin(pi/6)", 0.0) + 0.25).abs() < 1e-15);
        assert!((value("tan(x)", 0.3) - 0.3f64.tan()).abs() < 1e-15);
        assert_eq!(value("x^0.5", 9.0), 3.0);
    }

    #[test]
    fn errors_have_offsets() {
        assert_eq!(err("x + y"), FormulaError { offset: 4, message: "unknown name `y`".into() });
        assert_eq!(err("2 * (x + 1").offset, 10);
        assert_eq!(err("x $ 2").offset, 2);
        assert_eq!(err("foo(x)").message, "unknown function `foo`, expected one of sin, cos, tan, sqrt");
        assert_eq!(err("x^x").message, "exponent must be a constant integer or 0.5");
        assert_eq!(err("x + ").offset, 4);
        assert_eq!(err("x x").offset, 2);
        assert_eq!(err("").offset, 0);
        assert!(err("1e400").message.starts_with("number `1e400` is too large"));
        assert!(err("0xZZ").message.starts_with("malformed integer `0xZZ`"));
    }

    fn requirements(src: &str) -> Vec<(String, bool, f64)> {
        let mut pool = ExprPool::new();
        let (_, xe) = pool.symbol("x");
        let lookup = move |n: &str| (n == "x").then_some(xe);
        let (_, reqs) = parse_with_domain(src, &mut pool, &lookup).unwrap();
        // Each requirement's value at x = 0.8.
        reqs.into_iter().map(|r| (r.text, r.nonzero, pool.eval(r.expr, &[0.8]))).collect()
    }

    #[test]
    fn the_domain_is_recorded_as_written_before_simplification() {
        // sqrt(x - 1)^2 simplifies to x - 1, but x - 1 ≥ 0 is still required.
        let r = requirements("-x/2 + sqrt(x-1)^2 - (x-1)");
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, "sqrt(x-1)");
        assert!(!r[0].1 && (r[0].2 + 0.2).abs() < 1e-15);
        // (x - 0.8)/(x - 0.8) simplifies to 1, but x - 0.8 ≠ 0 is required.
        let r = requirements("-x/2 + (x-0.8)/(x-0.8) - 1");
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].0, "/(x-0.8)");
        assert!(r[0].1 && r[0].2.abs() < 1e-15);
        let r = requirements("x^-2 + (x - 1)^0.5 + tan(x)");
        let texts: Vec<&str> = r.iter().map(|t| t.0.as_str()).collect();
        assert_eq!(texts, ["x^-2", "(x - 1)^0.5", "tan(x)"]);
        // Constants that hold need nothing; polynomials need nothing.
        assert!(requirements("x/2 + sqrt(4) + x^3 - sin(x)").is_empty());
    }

    #[test]
    fn hexadecimal_octal_and_binary_integers() {
        assert_eq!(value("0x10 + 0o10 + 0b10", 0.0), 26.0);
    }

    #[test]
    fn deep_nesting_is_an_error_not_a_stack_overflow() {
        for (open, close) in [("(", ")"), ("-", ""), ("sin(", ")"), ("x^", "")] {
            let src = format!("{}x{}", open.repeat(30_000), close.repeat(30_000));
            let src = &src[..src.len().min(MAX_LENGTH)];
            let e = err(src);
            assert!(
                e.message.contains("nest") || e.message.contains("ends early") || e.message.contains("missing"),
                "{open}: {}",
                e.message
            );
        }
        let long = format!("({}x{})", "(".repeat(20_000), ")".repeat(20_000));
        assert!(err(&long).message.contains("bytes long"));
        let nested = format!("{}x{}", "sin(".repeat(9), ")".repeat(9));
        assert!(err(&nested).message.starts_with("functions nest deeper than 8 levels"));
        assert!(
            (value(&format!("{}x{}", "sin(".repeat(8), ")".repeat(8)), 0.5) - (0..8).fold(0.5_f64, |v, _| v.sin()))
                .abs()
                < 1e-15
        );
        // Sixty levels are fine.
        assert_eq!(value(&format!("{}x{}", "(".repeat(60), ")".repeat(60)), 2.0), 2.0);
    }
}
