//! An interpreter for the straight-line Rust that spintol-codegen emits, so
//! that tests can evaluate the generated functions of any model in-process,
//! independently of the expression pool they came from: the text is parsed
//! with syn and every `let`, assignment and arithmetic operation is carried
//! out on f64, as rustc would.
#![allow(dead_code)]

use std::collections::HashMap;
use syn::{BinOp, Expr, ImplItem, Item, Lit, Pat, Stmt, Type, UnOp};

/// The generated module of one model, parsed.
pub struct Generated {
    pub nz: usize,
    pub np: usize,
    pub nq: usize,
    /// Number of outputs (0 for a model without).
    pub ny: usize,
    file: syn::File,
    /// Function name → (item index, impl item index) in `file`.
    fns: HashMap<String, (usize, usize)>,
}

/// Arguments of a generated function.
pub struct Args<'a> {
    pub z: &'a [f64],
    pub b: &'a [f64],
    pub omega: f64,
    pub u: &'a [f64],
    pub v: &'a [f64],
}

#[derive(Clone, Copy, Debug)]
enum Val {
    Num(f64),
    Pair(f64, f64),
}

impl Val {
    fn num(self) -> f64 {
        match self {
            Val::Num(x) => x,
            Val::Pair(..) => panic!("a pair where a number was expected"),
        }
    }
}

fn usize_const(e: &Expr) -> Option<usize> {
    match e {
        Expr::Lit(l) => match &l.lit {
            Lit::Int(i) => i.base10_parse().ok(),
            _ => None,
        },
        _ => None,
    }
}

impl Generated {
    pub fn parse(source: &str) -> Generated {
        let file: syn::File = syn::parse_file(source).expect("generated code parses");
        let mut consts: HashMap<String, usize> = HashMap::new();
        let mut fns = HashMap::new();
        for (i, item) in file.items.iter().enumerate() {
            match item {
                Item::Const(c) => {
                    if let Some(v) = usize_const(&c.expr) {
                        consts.insert(c.ident.to_string(), v);
                    }
                }
                Item::Impl(imp) => {
                    for (k, it) in imp.items.iter().enumerate() {
                        if let ImplItem::Fn(f) = it {
                            fns.insert(f.sig.ident.to_string(), (i, k));
                        }
                    }
                }
                _ => {}
            }
        }
        // `residual` delegates to the generic `residual_generic` (the
        // same body for every number type): interpret that.
        if let Some(&g) = fns.get("residual_generic") {
            fns.insert("residual".to_string(), g);
        }
        // `outputs` likewise delegates to `outputs_generic`.
        if let Some(&g) = fns.get("outputs_generic") {
            fns.insert("outputs".to_string(), g);
        }
        let ny = consts.get("NY").copied().unwrap_or(0);
        Generated { nz: consts["NZ"], np: consts["NP"], nq: consts["NQ"], ny, file, fns }
    }

    fn function(&self, name: &str) -> &syn::ImplItemFn {
        let &(i, k) = self.fns.get(name).unwrap_or_else(|| panic!("no generated function {name}"));
        let Item::Impl(imp) = &self.file.items[i] else { unreachable!() };
        let ImplItem::Fn(f) = &imp.items[k] else { unreachable!() };
        f
    }

    /// The output dimensions of function `name` (from its `out` parameter).
    pub fn shape(&self, name: &str) -> Vec<usize> {
        self.shapes(name).into_iter().find(|(n, _)| n == "out").map_or(vec![], |(_, d)| d)
        // v_eff returns a scalar
    }

    /// Every `&mut` array parameter of function `name` with its dimensions.
    fn shapes(&self, name: &str) -> Vec<(String, Vec<usize>)> {
        let f = self.function(name);
        let mut out = Vec::new();
        for input in &f.sig.inputs {
            if let syn::FnArg::Typed(t) = input {
                let (Pat::Ident(p), Type::Reference(r)) = (&*t.pat, &*t.ty) else { continue };
                if r.mutability.is_none() {
                    continue;
                }
                let mut dims = Vec::new();
                let mut ty = &*r.elem;
                // `[[f64; NP]; NZ]` is out[i][k] with i < NZ: the outermost
                // length is the first index's.
                // A slice (`&mut [f64]`, `&mut [[f64; NZ]]`) holds one row
                // per output.
                // The kinetic terms' `m` and `g` hold NQ² entries each.
                if let Type::Slice(sl) = ty {
                    let name = p.ident.to_string();
                    dims.push(if name == "m" || name == "g" { self.nq * self.nq } else { self.ny });
                    ty = &sl.elem;
                }
                while let Type::Array(a) = ty {
                    dims.push(self.dim(&a.len));
                    ty = &a.elem;
                }
                out.push((p.ident.to_string(), dims));
            }
        }
        out
    }

    fn dim(&self, e: &Expr) -> usize {
        match e {
            Expr::Path(p) => match p.path.segments.last().expect("path").ident.to_string().as_str() {
                "NZ" => self.nz,
                "NP" => self.np,
                other => panic!("unknown size {other}"),
            },
            _ => usize_const(e).expect("array length"),
        }
    }

    /// Calls generated function `name`; the output flattened row-major.
    pub fn call(&self, name: &str, a: &Args) -> Vec<f64> {
        let mut outs = self.call_outputs(name, a);
        outs.remove("out").or_else(|| outs.remove("")).expect("an output")
    }

    /// Calls generated function `name`; every output by parameter name,
    /// flattened row-major (a returned scalar under "").
    pub fn call_outputs(&self, name: &str, a: &Args) -> HashMap<String, Vec<f64>> {
        let f = self.function(name);
        let outputs: HashMap<String, (Vec<usize>, Vec<f64>)> = self
            .shapes(name)
            .into_iter()
            .map(|(n, d)| {
                let size = d.iter().product::<usize>().max(1);
                (n, (d, vec![f64::NAN; size]))
            })
            .collect();
        let mut cx = Cx { a, outputs, locals: HashMap::new() };
        let mut tail = None;
        for stmt in &f.block.stmts {
            tail = cx.stmt(stmt);
        }
        let mut res: HashMap<String, Vec<f64>> = cx.outputs.into_iter().map(|(n, (_, v))| (n, v)).collect();
        if let Some(v) = tail {
            res.insert(String::new(), vec![v]);
        }
        res
    }
}

struct Cx<'a> {
    a: &'a Args<'a>,
    /// Output arrays by name: dimensions and values.
    outputs: HashMap<String, (Vec<usize>, Vec<f64>)>,
    locals: HashMap<String, Val>,
}

/// The name of the first path in an expression (`j` in `j.iter_mut()`).
fn receiver(e: &Expr) -> String {
    match e {
        Expr::Path(p) => p.path.segments.last().expect("name").ident.to_string(),
        Expr::MethodCall(m) => receiver(&m.receiver),
        Expr::Field(f) => receiver(&f.base),
        other => panic!("no receiver in {}", quote::quote!(#other)),
    }
}

impl Cx<'_> {
    fn zero_fill(&mut self, name: &str) {
        let (_, v) = self.outputs.get_mut(name).unwrap_or_else(|| panic!("fill of unknown output {name}"));
        v.iter_mut().for_each(|x| *x = 0.0);
    }

    /// Runs one statement; a trailing expression's value is returned.
    fn stmt(&mut self, s: &Stmt) -> Option<f64> {
        match s {
            Stmt::Local(l) => {
                let Some(init) = &l.init else { return None };
                let v = self.expr(&init.expr);
                match &l.pat {
                    Pat::Ident(p) => {
                        self.locals.insert(p.ident.to_string(), v);
                    }
                    Pat::Tuple(t) => {
                        let Val::Pair(x, y) = v else { panic!("a tuple binding of a number") };
                        let names: Vec<String> = t
                            .elems
                            .iter()
                            .map(|e| match e {
                                Pat::Ident(p) => p.ident.to_string(),
                                _ => panic!("tuple pattern"),
                            })
                            .collect();
                        self.locals.insert(names[0].clone(), Val::Num(x));
                        self.locals.insert(names[1].clone(), Val::Num(y));
                    }
                    Pat::Type(t) => {
                        if let Pat::Ident(p) = &*t.pat {
                            self.locals.insert(p.ident.to_string(), v);
                        }
                    }
                    other => panic!("unexpected pattern {}", quote::quote!(#other)),
                }
                None
            }
            Stmt::Expr(e, semi) => {
                match e {
                    Expr::Assign(asg) => {
                        let v = self.expr(&asg.right).num();
                        self.assign(&asg.left, v);
                        None
                    }
                    Expr::MethodCall(m) if m.method == "fill" => {
                        self.zero_fill(&receiver(&m.receiver));
                        None
                    }
                    Expr::ForLoop(l) => {
                        // The generated zero fill of a matrix or tensor.
                        self.zero_fill(&receiver(&l.expr));
                        None
                    }
                    _ if semi.is_none() => Some(self.expr(e).num()),
                    other => panic!("unexpected statement {}", quote::quote!(#other)),
                }
            }
            other => panic!("unexpected statement {}", quote::quote!(#other)),
        }
    }

    fn assign(&mut self, left: &Expr, v: f64) {
        let mut idx = Vec::new();
        let mut e = left;
        while let Expr::Index(i) = e {
            idx.push(usize_const(&i.index).expect("constant index"));
            e = &i.expr;
        }
        idx.reverse();
        let Expr::Path(p) = e else { panic!("assignment target") };
        let name = p.path.segments.last().expect("name").ident.to_string();
        if let (Some((shape, out)), false) = (self.outputs.get_mut(&name), idx.is_empty()) {
            let mut flat = 0;
            for (k, &i) in idx.iter().enumerate() {
                flat = flat * shape[k] + i;
            }
            out[flat] = v;
        } else {
            self.locals.insert(name, Val::Num(v));
        }
    }

    fn expr(&mut self, e: &Expr) -> Val {
        match e {
            Expr::Lit(l) => Val::Num(match &l.lit {
                Lit::Float(f) => f.base10_parse().expect("float"),
                Lit::Int(i) => i.base10_parse::<f64>().expect("int"),
                _ => panic!("literal"),
            }),
            Expr::Paren(p) => self.expr(&p.expr),
            Expr::Group(g) => self.expr(&g.expr),
            Expr::Path(p) => {
                let segs: Vec<String> = p.path.segments.iter().map(|s| s.ident.to_string()).collect();
                match segs.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
                    ["omega"] => Val::Num(self.a.omega),
                    ["f64", "NAN"] => Val::Num(f64::NAN),
                    ["f64", "INFINITY"] => Val::Num(f64::INFINITY),
                    ["f64", "NEG_INFINITY"] => Val::Num(f64::NEG_INFINITY),
                    [name] => *self.locals.get(*name).unwrap_or_else(|| panic!("unbound {name}")),
                    other => panic!("path {other:?}"),
                }
            }
            Expr::Index(i) => {
                let k = usize_const(&i.index).expect("constant index");
                let Expr::Path(p) = &*i.expr else { panic!("indexed expression") };
                let arr = match p.path.segments.last().expect("name").ident.to_string().as_str() {
                    "z" => self.a.z,
                    "b" => self.a.b,
                    "u" => self.a.u,
                    "v" => self.a.v,
                    other => panic!("indexing {other}"),
                };
                Val::Num(arr[k])
            }
            Expr::Unary(u) => match u.op {
                UnOp::Neg(_) => Val::Num(-self.expr(&u.expr).num()),
                _ => panic!("unary operator"),
            },
            Expr::Binary(bin) => {
                let (x, y) = (self.expr(&bin.left).num(), self.expr(&bin.right).num());
                Val::Num(match bin.op {
                    BinOp::Add(_) => x + y,
                    BinOp::Sub(_) => x - y,
                    BinOp::Mul(_) => x * y,
                    BinOp::Div(_) => x / y,
                    _ => panic!("binary operator"),
                })
            }
            // `T::c(v)`: the constant v in the generic residual's number type.
            Expr::Call(c) if matches!(&*c.func, Expr::Path(p) if p.path.segments.last().is_some_and(|s| s.ident == "c")) => {
                Val::Num(self.expr(&c.args[0]).num())
            }
            Expr::MethodCall(m) => {
                let x = self.expr(&m.receiver).num();
                match m.method.to_string().as_str() {
                    "sin" => Val::Num(x.sin()),
                    "cos" => Val::Num(x.cos()),
                    "sqrt" => Val::Num(x.sqrt()),
                    "abs" => Val::Num(x.abs()),
                    "sin_cos" => {
                        let (s, c) = x.sin_cos();
                        Val::Pair(s, c)
                    }
                    "powi" => {
                        let n = usize_const(&m.args[0]).expect("powi exponent") as i32;
                        Val::Num(x.powi(n))
                    }
                    other => panic!("method {other}"),
                }
            }
            other => panic!("unexpected expression {}", quote::quote!(#other)),
        }
    }
}
