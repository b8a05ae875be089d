//! A generated function as a tape: its straight-line code ([`super::code`])
//! compiled into instructions the runtime interprets, for functions too
//! large for rustc to compile in reasonable time (the Jacobians of long
//! chains).
//!
//! The tape is compiled from the very statements the straight-line code
//! consists of, parsed back with syn: each binary operator, negation and
//! method call becomes one instruction, evaluated in Rust's order (left
//! operand, right operand, operation), so a tape computes the same bits as
//! the code it replaces (tested on every test model). A sum's
//! `x + k * y` is one instruction (`MULADD`: the product, then the sum, as
//! Rust evaluates it). Temporaries reuse slots as soon as their value is
//! consumed, a `let` binding's slot is freed after the last statement that
//! names it, and each output is stored as soon as it is computed.

use crate::tape_format as op;
use proc_macro2::{TokenStream, TokenTree};
use quote::ToTokens;
use std::collections::HashMap;
use syn::{BinOp, Expr, Lit, Pat, Stmt, UnOp};

/// A compiled tape.
pub struct Taped {
    /// The instructions as base-64 digits ([`crate::tape_format`]).
    pub digits: String,
    /// The constants, in slot order after the inputs.
    pub consts: Vec<f64>,
    /// Slots in all: inputs, constants and temporaries.
    pub slots: usize,
    /// Input slots (the input arrays' lengths summed).
    pub inputs: usize,
    /// Instructions (four words each).
    pub instructions: usize,
}

/// One input array of the function: its name in the generated code and
/// its length (`("z", nz)`, `("omega", 1)`; a scalar is an array of one).
pub type Array<'a> = (&'a str, usize);

/// One output array: its name and its dimensions, outermost first
/// (`("out", vec![nz, nz])`).
pub type OutArray<'a> = (&'a str, Vec<usize>);

/// Compiles the statements of a generated function (`body`, as
/// [`super::code::emit`] wrote them) into a tape reading `arrays` and
/// writing `out_arrays`, or says which construct it cannot compile.
pub fn compile(body: &TokenStream, arrays: &[Array], out_arrays: &[OutArray]) -> Result<Taped, String> {
    let block: syn::Block =
        syn::parse2(quote::quote! { { #body } }).map_err(|e| format!("the function's code does not parse: {e}"))?;
    let n_in: usize = arrays.iter().map(|a| a.1).sum();
    let mut c = Compiler { arrays, out_arrays, n_in: n_in as u32, ..Compiler::default() };
    let dying = dying_names(&block.stmts);
    for (i, stmt) in block.stmts.iter().enumerate() {
        c.statement(stmt)?;
        for name in &dying[i] {
            if let Some(slot) = c.names.remove(name) {
                c.release(slot);
            }
        }
    }
    // Temporaries were numbered apart; they follow the constants.
    let base = c.n_in + c.consts.len() as u32;
    let renumber = |x: u32| if x & TEMP_TAG != 0 { base + (x & !TEMP_TAG) } else { x };
    let slots = base as usize + c.temps as usize;
    if slots > op::MAX_SLOTS as usize {
        return Err(format!("the function needs {slots} slots, more than a tape's {}", op::MAX_SLOTS));
    }
    let mut words = Vec::with_capacity(4 * c.ins.len());
    for &[code, d, a, b, third] in &c.ins {
        let (d, b) = match code {
            op::OUT => (d, b),
            op::POWI => (renumber(d), b),
            _ => (renumber(d), renumber(b)),
        };
        let first = match code {
            op::MULADD | op::MULSUB => code | renumber(third) << op::OP_BITS,
            _ => code,
        };
        words.extend([first, d, renumber(a), b]);
    }
    let mut digits = String::new();
    op::encode(&words, &mut digits);
    Ok(Taped {
        digits,
        slots,
        inputs: n_in,
        consts: c.consts.iter().map(|&b| f64::from_bits(b)).collect(),
        instructions: c.ins.len(),
    })
}

/// For each statement, the names it is the last to mention (a binding
/// never used again dies at its own statement).
fn dying_names(stmts: &[Stmt]) -> Vec<Vec<String>> {
    let mut last: HashMap<String, usize> = HashMap::new();
    for (i, s) in stmts.iter().enumerate() {
        idents(s.to_token_stream(), &mut |name| {
            last.insert(name, i);
        });
    }
    let mut dying = vec![Vec::new(); stmts.len()];
    for (name, i) in last {
        dying[i].push(name);
    }
    for d in &mut dying {
        d.sort();
    }
    dying
}

fn idents(ts: TokenStream, f: &mut dyn FnMut(String)) {
    for t in ts {
        match t {
            TokenTree::Ident(i) => f(i.to_string()),
            TokenTree::Group(g) => idents(g.stream(), f),
            _ => {}
        }
    }
}

/// A temporary's slot before the constants are counted: temporaries are
/// numbered with this tag and renumbered past the constants at the end.
const TEMP_TAG: u32 = 1 << 31;

/// A computed value: its slot, and whether it is a temporary of the
/// expression being compiled (which the next operation may overwrite).
#[derive(Clone, Copy)]
struct Val {
    slot: u32,
    owned: bool,
}

#[derive(Default)]
struct Compiler<'a> {
    arrays: &'a [Array<'a>],
    out_arrays: &'a [OutArray<'a>],
    n_in: u32,
    /// Slot of each `let` binding (inputs bound by name included).
    names: HashMap<String, u32>,
    /// Constants by bit pattern, in slot order.
    consts: Vec<u64>,
    const_slot: HashMap<u64, u32>,
    /// Temporaries ever used, and the free ones.
    temps: u32,
    free: Vec<u32>,
    /// Instructions as `[op, d, a, b, c]`, temporaries still tagged.
    ins: Vec<[u32; 5]>,
}

impl Compiler<'_> {
    fn constant(&mut self, v: f64) -> Val {
        let bits = v.to_bits();
        let slot = match self.const_slot.get(&bits) {
            Some(&s) => s,
            None => {
                let s = self.n_in + self.consts.len() as u32;
                self.consts.push(bits);
                self.const_slot.insert(bits, s);
                s
            }
        };
        Val { slot, owned: false }
    }

    fn temp(&mut self) -> u32 {
        self.free.pop().unwrap_or_else(|| {
            self.temps += 1;
            TEMP_TAG | (self.temps - 1)
        })
    }

    fn release(&mut self, slot: u32) {
        if slot & TEMP_TAG != 0 {
            self.free.push(slot);
        }
    }

    fn drop_val(&mut self, v: Val) {
        if v.owned {
            self.release(v.slot);
        }
    }

    fn push(&mut self, code: u32, d: u32, a: u32, b: u32) {
        self.ins.push([code, d, a, b, 0]);
    }

    /// A slot for the result of an operation on `vals`: the first owned
    /// one's (the others are dropped), else a new temporary.
    fn result_of(&mut self, vals: &[Val]) -> u32 {
        let d = match vals.iter().find(|v| v.owned) {
            Some(v) => v.slot,
            None => self.temp(),
        };
        for v in vals {
            if v.owned && v.slot != d {
                self.release(v.slot);
            }
        }
        d
    }

    fn statement(&mut self, stmt: &Stmt) -> Result<(), String> {
        match stmt {
            Stmt::Local(local) => {
                let init = local.init.as_ref().ok_or("a `let` without a value")?;
                match &local.pat {
                    Pat::Ident(p) => {
                        let mut v = self.expr(&init.expr)?;
                        if !v.owned && v.slot & TEMP_TAG != 0 {
                            // Another binding's temporary: a copy of its own,
                            // since each binding frees its slot.
                            let d = self.temp();
                            self.push(op::MOV, d, v.slot, 0);
                            v.slot = d;
                        }
                        self.names.insert(p.ident.to_string(), v.slot);
                        Ok(())
                    }
                    Pat::Tuple(t) => self.sin_cos(t, &init.expr),
                    other => Err(format!("a `let` pattern `{}`", other.to_token_stream())),
                }
            }
            Stmt::Expr(Expr::Assign(a), _) => {
                let v = self.expr(&a.right)?;
                let (array, flat) = place_output(&a.left.to_token_stream(), self.out_arrays)?;
                self.push(op::OUT, flat, v.slot, array);
                self.drop_val(v);
                Ok(())
            }
            other => Err(format!("a statement `{}`", other.to_token_stream())),
        }
    }

    /// `let (s, c) = x.sin_cos();`
    fn sin_cos(&mut self, t: &syn::PatTuple, init: &Expr) -> Result<(), String> {
        let names: Vec<String> = t
            .elems
            .iter()
            .map(|p| match p {
                Pat::Ident(i) => Ok(i.ident.to_string()),
                other => Err(format!("a tuple element `{}`", other.to_token_stream())),
            })
            .collect::<Result<_, _>>()?;
        let Expr::MethodCall(m) = init else {
            return Err(format!("a tuple `let` of `{}`", init.to_token_stream()));
        };
        if names.len() != 2 || m.method != "sin_cos" {
            return Err(format!("a tuple `let` of `{}`", init.to_token_stream()));
        }
        let x = self.expr(&m.receiver)?;
        let s = self.result_of(&[x]);
        let c = self.temp();
        self.push(op::SINCOS, s, x.slot, c);
        self.names.insert(names[0].clone(), s);
        self.names.insert(names[1].clone(), c);
        Ok(())
    }

    fn expr(&mut self, e: &Expr) -> Result<Val, String> {
        match e {
            Expr::Paren(p) => self.expr(&p.expr),
            Expr::Lit(l) => Ok(self.constant(literal(&l.lit)?)),
            Expr::Unary(u) if matches!(u.op, UnOp::Neg(_)) => {
                // `-0.5` is the constant, as rustc folds it.
                if let Expr::Lit(l) = &*u.expr {
                    return Ok(self.constant(-literal(&l.lit)?));
                }
                let x = self.expr(&u.expr)?;
                let d = self.result_of(&[x]);
                self.push(op::NEG, d, x.slot, 0);
                Ok(Val { slot: d, owned: true })
            }
            Expr::Path(p) => self.path(&p.to_token_stream().to_string()),
            Expr::Index(_) => self.input(&e.to_token_stream()),
            Expr::Binary(b) => self.binary(b),
            Expr::MethodCall(m) => self.method(m),
            other => Err(format!("an expression `{}`", other.to_token_stream())),
        }
    }

    /// A named value: a binding, an input used in place (`omega`), or a
    /// non-finite constant (`f64::NAN`).
    fn path(&mut self, name: &str) -> Result<Val, String> {
        if let Some(&slot) = self.names.get(name) {
            return Ok(Val { slot, owned: false });
        }
        let special = match name.replace(' ', "").as_str() {
            "f64::NAN" => Some(f64::NAN),
            "f64::INFINITY" => Some(f64::INFINITY),
            "f64::NEG_INFINITY" => Some(f64::NEG_INFINITY),
            _ => None,
        };
        match special {
            Some(v) => Ok(self.constant(v)),
            None => self.input(&name.parse::<TokenStream>().map_err(|e| e.to_string())?),
        }
    }

    /// An input element (`z[0]`, `u[2]`, `omega`).
    fn input(&mut self, source: &TokenStream) -> Result<Val, String> {
        let mut tokens = source.clone().into_iter();
        let name = match tokens.next() {
            Some(TokenTree::Ident(i)) => i.to_string(),
            _ => return Err(format!("input `{source}` does not start with an array name")),
        };
        let index = match tokens.next() {
            None => 0,
            Some(t) => index_of(&t).ok_or_else(|| format!("input `{source}` has an index that is not a literal"))?,
        };
        let mut offset = 0;
        for (a, len) in self.arrays {
            if *a == name && index < *len {
                return Ok(Val { slot: (offset + index) as u32, owned: false });
            }
            offset += len;
        }
        Err(format!("`{source}` is neither a binding nor among the function's inputs"))
    }

    fn binary(&mut self, b: &syn::ExprBinary) -> Result<Val, String> {
        let code = match b.op {
            BinOp::Add(_) => op::ADD,
            BinOp::Sub(_) => op::SUB,
            BinOp::Mul(_) => op::MUL,
            BinOp::Div(_) => op::DIV,
            _ => return Err(format!("an operator `{}`", b.op.to_token_stream())),
        };
        let l = self.expr(&b.left)?;
        // `l ± k * y`: the product, then the sum, in one instruction.
        if let (op::ADD | op::SUB, Expr::Binary(r)) = (code, strip_parens(&b.right)) {
            if matches!(r.op, BinOp::Mul(_)) {
                let ra = self.expr(&r.left)?;
                let rb = self.expr(&r.right)?;
                let d = self.result_of(&[l, ra, rb]);
                let code = if code == op::ADD { op::MULADD } else { op::MULSUB };
                self.ins.push([code, d, ra.slot, rb.slot, l.slot]);
                return Ok(Val { slot: d, owned: true });
            }
        }
        let r = self.expr(&b.right)?;
        let d = self.result_of(&[l, r]);
        self.push(code, d, l.slot, r.slot);
        Ok(Val { slot: d, owned: true })
    }

    fn method(&mut self, m: &syn::ExprMethodCall) -> Result<Val, String> {
        let x = self.expr(&m.receiver)?;
        let name = m.method.to_string();
        let code = match name.as_str() {
            "sin" => op::SIN,
            "cos" => op::COS,
            "sqrt" => op::SQRT,
            "abs" => op::ABS,
            "powi" => {
                let n = match m.args.first() {
                    Some(Expr::Lit(l)) => literal(&l.lit)?,
                    _ => return Err(format!("a power `{}`", m.to_token_stream())),
                };
                let d = self.result_of(&[x]);
                self.push(op::POWI, d, x.slot, n as u32);
                return Ok(Val { slot: d, owned: true });
            }
            other => return Err(format!("a method `{other}`")),
        };
        let d = self.result_of(&[x]);
        self.push(code, d, x.slot, 0);
        Ok(Val { slot: d, owned: true })
    }
}

fn strip_parens(e: &Expr) -> &Expr {
    match e {
        Expr::Paren(p) => strip_parens(&p.expr),
        other => other,
    }
}

/// The value of a numeric literal.
fn literal(l: &Lit) -> Result<f64, String> {
    match l {
        Lit::Float(f) => f.base10_parse::<f64>().map_err(|e| e.to_string()),
        Lit::Int(i) => i.base10_parse::<f64>().map_err(|e| e.to_string()),
        other => Err(format!("a literal `{}`", other.to_token_stream())),
    }
}

/// The (array, flat index) an lvalue such as `out[3][4]` or `f[2]` names.
fn place_output(lvalue: &TokenStream, out_arrays: &[OutArray]) -> Result<(u32, u32), String> {
    let mut tokens = lvalue.clone().into_iter();
    let name = match tokens.next() {
        Some(TokenTree::Ident(i)) => i.to_string(),
        _ => return Err(format!("output `{lvalue}` does not start with an array name")),
    };
    let (k, (_, dims)) = out_arrays
        .iter()
        .enumerate()
        .find(|(_, a)| a.0 == name)
        .ok_or_else(|| format!("output `{lvalue}` names no output array"))?;
    let idx: Vec<usize> = tokens
        .map(|t| index_of(&t))
        .collect::<Option<_>>()
        .ok_or_else(|| format!("output `{lvalue}` has an index that is not a literal"))?;
    if idx.len() != dims.len() || idx.iter().zip(dims).any(|(i, d)| i >= d) {
        return Err(format!("output `{lvalue}` does not fit its array's dimensions {dims:?}"));
    }
    let flat = idx.iter().zip(dims).fold(0, |acc, (i, d)| acc * d + i);
    Ok((k as u32, flat as u32))
}

/// The literal inside a `[i]` group.
fn index_of(t: &TokenTree) -> Option<usize> {
    match t {
        TokenTree::Group(g) if g.delimiter() == proc_macro2::Delimiter::Bracket => {
            g.stream().to_string().trim().parse().ok()
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use quote::quote;

    fn words(t: &Taped) -> Vec<u32> {
        op::decode(&t.digits).expect("digits")
    }

    #[test]
    fn statements_become_instructions_in_evaluation_order() {
        let body = quote! {
            let q_x = z[0];
            let t1 = q_x * b[1];
            out[1][0] = t1 - 2.5 * omega;
            out[0][1] = -t1;
        };
        let t = compile(&body, &[("z", 2), ("b", 2), ("omega", 1)], &[("out", vec![2, 2])]).expect("compiles");
        // Slots: z 0..2, b 2..4, omega 4, the constant 2.5 at 5, then
        // temporaries from 6.
        assert_eq!(t.consts, vec![2.5]);
        assert_eq!(t.inputs, 5);
        let w = words(&t);
        assert_eq!(
            w,
            vec![
                op::MUL,
                6,
                0,
                3, // t1 = z[0] * b[1]
                op::MULSUB | 6 << op::OP_BITS,
                7,
                5,
                4, // t1 - 2.5 * omega
                op::OUT,
                2,
                7,
                0, // out[1][0]
                op::NEG,
                7,
                6,
                0, // -t1, in the slot freed by the output
                op::OUT,
                1,
                7,
                0, // out[0][1]
            ]
        );
        assert_eq!(t.slots, 8);
    }

    #[test]
    fn what_it_cannot_place_is_an_error_not_a_wrong_tape() {
        let arrays = [("z", 1), ("b", 1), ("omega", 1)];
        let outs = [("out", vec![2])];
        let err = |body: TokenStream| compile(&body, &arrays, &outs).err().expect("refused");
        assert!(err(quote! { out[2] = z[0]; }).contains("does not fit"));
        assert!(err(quote! { other[0] = z[0]; }).contains("names no output array"));
        assert!(err(quote! { out[0] = u[0]; }).contains("neither a binding nor among"));
        assert!(err(quote! { out[0] = z[0].tan(); }).contains("a method `tan`"));
        assert!(err(quote! { out[0] = z[0] % b[0]; }).contains("an operator"));
        assert!(err(quote! { out[0] = z[3]; }).contains("neither a binding nor among"));
    }
}
