//! Straight-line code for a set of output expressions.
//!
//! Given the roots of one generated function, this copies the DAG below them
//! into a local graph, shares powers and factor pairs between its products
//! (and, on small functions, tries taking common factors out of sums,
//! keeping the cheaper result), binds every node used more than once (and
//! every transcendental call) to a `let`, inlines the rest, computes `sin`
//! and `cos` of one argument with one `sin_cos`, and counts the
//! floating-point operations of what it emits. Nodes outside the roots'
//! reach are never emitted, and zero outputs are not written (the caller
//! zero-fills the output once).

use crate::expr::{ExprId, ExprPool, Func, Node, SymId};
use crate::opcount::OpCount;
use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::{format_ident, quote};
use std::collections::{BTreeMap, HashMap};

/// How a symbol reaches the generated code: a named local (`let d = z[0];`)
/// or an indexed read used in place (`u[2]`).
pub enum Input {
    /// Bound once at the top of every function that uses it, as
    /// `let name = source;`.
    Local {
        /// The local's name.
        name: Ident,
        /// The expression it reads (`z[0]`, `b[3]`).
        source: TokenStream,
    },
    /// Written in place at every use (`omega`, `u[2]`).
    Inline(TokenStream),
}

#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Sum,
    Unary,
    Prod,
    Atom,
}

/// The statements of one generated function and what they cost.
pub struct Emitted {
    /// The statements: input bindings, shared `let`s, then one assignment
    /// per non-zero output.
    pub body: TokenStream,
    /// Floating-point operations of `body`.
    pub ops: OpCount,
    /// Number of non-zero outputs written.
    pub written: usize,
    /// A non-finite constant was emitted (the caller rejects the model).
    pub non_finite: bool,
}

/// Deepest expression emitted inline; a deeper node is bound to a `let`, so
/// that rustc, syn and prettyplease never see deeply nested expressions.
const MAX_INLINE_DEPTH: u32 = 12;

struct Emitter<'a> {
    pool: &'a Graph,
    inputs: &'a HashMap<SymId, Input>,
    bound: HashMap<ExprId, Ident>,
    ops: OpCount,
    generic: bool,
}

/// The number type of the emitted code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Numbers {
    /// `f64` throughout: literals as written (`0.5 * x`).
    F64,
    /// A type parameter `T: Scalar` (f64, dual numbers, SIMD lanes):
    /// coefficients multiply from the right (`x * 0.5`, `T: Mul<f64>`),
    /// constants added as `f64` (`x + 0.2`), and a standalone constant is
    /// `T::c(0.5)`. For `T = f64` the same operations as [`Numbers::F64`]
    /// up to where a coefficient is applied (`c * x / y` becomes
    /// `x / y * c`), each correctly rounded.
    Generic,
}

/// The size of the code for `roots` before emission: the operands of every
/// node below them (about the number of operations emitted, an upper bound
/// before factor sharing).
pub fn size(pool: &ExprPool, roots: &[ExprId]) -> usize {
    pool.reachable_from(roots)
        .iter()
        .map(|&id| match pool.node(id) {
            Node::Const(_) | Node::Sym(_) => 0,
            Node::Add(_, terms) => terms.len(),
            Node::Mul(factors) => factors.len(),
            Node::Call(..) => 1,
        })
        .sum()
}

/// Emits statements computing `outputs` (lvalue, expression); zero
/// expressions are skipped.
pub fn emit(pool: &ExprPool, inputs: &HashMap<SymId, Input>, outputs: &[(TokenStream, ExprId)]) -> Emitted {
    emit_in(pool, inputs, outputs, Numbers::F64)
}

/// [`emit`] for the given number type.
pub fn emit_in(
    pool: &ExprPool,
    inputs: &HashMap<SymId, Input>,
    outputs: &[(TokenStream, ExprId)],
    numbers: Numbers,
) -> Emitted {
    let pool_roots: Vec<ExprId> = outputs.iter().map(|o| o.1).filter(|&e| !pool.is_zero(e)).collect();
    let (graph, _) = Graph::below(pool, &pool_roots);
    let outputs: Vec<(TokenStream, ExprId)> =
        outputs.iter().filter(|o| !pool.is_zero(o.1)).map(|(l, e)| (l.clone(), graph.local(*e))).collect();
    // Shared factor pairs always; common factors taken out of sums as a
    // second candidate on small functions (it can also break pairs that
    // would have been shared, so the cheaper of the two is kept).
    let mut plain = graph.clone();
    plain.share_factors();
    let a = emit_graph(&plain, inputs, &outputs, numbers);
    if graph.nodes.len() > FACTOR_SUMS_MAX_NODES {
        return a;
    }
    let mut factored = graph;
    factored.factor_sums();
    factored.share_factors();
    let b = emit_graph(&factored, inputs, &outputs, numbers);
    if b.ops.total() < a.ops.total() {
        b
    } else {
        a
    }
}

/// Largest function (in nodes) emitted a second time with common factors
/// taken out of sums.
const FACTOR_SUMS_MAX_NODES: usize = 5000;

fn emit_graph(
    graph: &Graph,
    inputs: &HashMap<SymId, Input>,
    outputs: &[(TokenStream, ExprId)],
    numbers: Numbers,
) -> Emitted {
    let roots: Vec<ExprId> = outputs.iter().map(|o| o.1).collect();
    let (graph, roots) = graph.sorted(&roots);
    let outputs: Vec<(TokenStream, ExprId)> = outputs.iter().zip(&roots).map(|((l, _), &r)| (l.clone(), r)).collect();
    let pool = &graph;
    // Use counts over the reachable DAG; each node's children are counted once
    // per occurrence in that node.
    let mut uses: BTreeMap<ExprId, u32> = BTreeMap::new();
    let mut stack: Vec<ExprId> = Vec::new();
    for &r in &roots {
        *uses.entry(r).or_insert(0) += 1;
        stack.push(r);
    }
    let mut visited: std::collections::HashSet<ExprId> = std::collections::HashSet::new();
    while let Some(e) = stack.pop() {
        if !visited.insert(e) {
            continue;
        }
        pool.for_each_child(e, |c| {
            *uses.entry(c).or_insert(0) += 1;
            stack.push(c);
        });
    }
    let mut e =
        Emitter { pool, inputs, bound: HashMap::new(), ops: OpCount::default(), generic: numbers == Numbers::Generic };
    let mut stmts = Vec::new();

    // Inputs used, in symbol order.
    let mut used_syms: Vec<SymId> =
        uses.keys().filter_map(|&id| if let Node::Sym(s) = pool.node(id) { Some(*s) } else { None }).collect();
    used_syms.sort();
    for s in used_syms {
        if let Some(Input::Local { name, source }) = inputs.get(&s) {
            stmts.push(quote! { let #name = #source; });
        }
    }

    // Bind shared nodes, transcendental calls and nodes too deep to inline,
    // children first (id order).
    let mut next = 1u32;
    let ids: Vec<ExprId> = uses.keys().copied().collect();
    let mut depth: HashMap<ExprId, u32> = HashMap::new();
    let mut has_non_finite = false;
    // sin and cos of each argument, to pair them into one sin_cos.
    let calls: HashMap<(Func, ExprId), ExprId> = ids
        .iter()
        .filter_map(|&id| match pool.node(id) {
            Node::Call(f @ (Func::Sin | Func::Cos), a) => Some(((*f, *a), id)),
            _ => None,
        })
        .collect();
    for &id in &ids {
        let node = pool.node(id);
        match node {
            Node::Const(c) => has_non_finite |= !c.get().is_finite(),
            Node::Add(c, terms) => {
                has_non_finite |= !c.get().is_finite() || terms.iter().any(|(_, a)| !a.get().is_finite());
            }
            _ => {}
        }
        let heavy = matches!(node, Node::Call(Func::Sin | Func::Cos | Func::Sqrt, _));
        let leaf = matches!(node, Node::Const(_) | Node::Sym(_));
        let mut inline_depth = 0;
        pool.for_each_child(id, |c| inline_depth = inline_depth.max(depth.get(&c).copied().unwrap_or(0)));
        let too_deep = inline_depth + 1 > MAX_INLINE_DEPTH;
        if leaf || e.bound.contains_key(&id) || !(heavy || too_deep || uses[&id] >= 2) {
            if !leaf && !e.bound.contains_key(&id) {
                depth.insert(id, inline_depth + 1);
            }
            continue;
        }
        if let Node::Call(f @ (Func::Sin | Func::Cos), arg) = node {
            let other_f = if *f == Func::Sin { Func::Cos } else { Func::Sin };
            let other = calls.get(&(other_f, *arg)).copied();
            if let Some(other) = other {
                let (s_id, c_id) = if *f == Func::Sin { (id, other) } else { (other, id) };
                let s = format_ident!("t{}", next);
                let c = format_ident!("t{}", next + 1);
                next += 2;
                let a = e.operand(*arg, Prec::Atom);
                e.ops.trig += 1;
                stmts.push(quote! { let (#s, #c) = #a.sin_cos(); });
                e.bound.insert(s_id, s);
                e.bound.insert(c_id, c);
                continue;
            }
        }
        let rhs = e.render_node(id).0;
        let t = format_ident!("t{}", next);
        next += 1;
        stmts.push(quote! { let #t = #rhs; });
        e.bound.insert(id, t);
    }

    let mut written = 0;
    for (lvalue, id) in &outputs {
        written += 1;
        let rhs = e.render(*id).0;
        stmts.push(quote! { #lvalue = #rhs; });
    }
    Emitted { body: quote! { #(#stmts)* }, ops: e.ops, written, non_finite: has_non_finite }
}

/// The emission graph: the pool nodes below one function's outputs, copied
/// with local ids, where products may share factors and factor pairs (which
/// the pool's canonical, flat products cannot): `l_link2 / p_ell` computed
/// once for three products, `p_a²` once for four.
#[derive(Clone)]
struct Graph {
    nodes: Vec<Node>,
    /// Pool id → local id.
    map: HashMap<ExprId, ExprId>,
}

/// One factor of a product: (base, exponent).
type Factor = (ExprId, i32);

/// Longest product whose factor pairs are shared (so that a round costs at
/// most 120 pairs per product, whatever the model).
const PAIR_MAX_FACTORS: usize = 16;

impl Graph {
    /// The nodes below `roots`, in increasing pool id order (children
    /// first).
    fn below(pool: &ExprPool, roots: &[ExprId]) -> (Graph, Vec<ExprId>) {
        let ids = pool.reachable_from(roots);
        let mut g = Graph { nodes: Vec::with_capacity(ids.len()), map: HashMap::with_capacity(ids.len()) };
        for id in ids {
            let n = match pool.node(id).clone() {
                Node::Add(c, terms) => Node::Add(c, terms.iter().map(|&(t, a)| (g.map[&t], a)).collect()),
                Node::Mul(fs) => Node::Mul(fs.iter().map(|&(b, e)| (g.map[&b], e)).collect()),
                Node::Call(f, a) => Node::Call(f, g.map[&a]),
                other => other,
            };
            g.map.insert(id, ExprId(g.nodes.len() as u32));
            g.nodes.push(n);
        }
        let local = roots.iter().map(|r| g.map[r]).collect();
        (g, local)
    }

    fn local(&self, pool_id: ExprId) -> ExprId {
        self.map[&pool_id]
    }

    fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    fn for_each_child(&self, id: ExprId, mut f: impl FnMut(ExprId)) {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add(_, terms) => terms.iter().for_each(|&(t, _)| f(t)),
            Node::Mul(factors) => factors.iter().for_each(|&(b, _)| f(b)),
            Node::Call(_, a) => f(*a),
        }
    }

    fn push(&mut self, n: Node) -> ExprId {
        self.nodes.push(n);
        ExprId(self.nodes.len() as u32 - 1)
    }

    /// Takes a factor common to every term of a sum out of it:
    /// `a·x·y + b·x·z` becomes `x·(a·y + b·z)`, one multiplication instead
    /// of one per term. Only where each term's product is used by this sum
    /// alone (otherwise it is computed anyway), and not for sums with a
    /// constant.
    fn factor_sums(&mut self) {
        let mut parents = vec![0u32; self.nodes.len()];
        for i in 0..self.nodes.len() {
            self.for_each_child(ExprId(i as u32), |c| parents[c.0 as usize] += 1);
        }
        for i in 0..self.nodes.len() {
            let Node::Add(c, terms) = &self.nodes[i] else { continue };
            if c.get() != 0.0 || terms.len() < 2 {
                continue;
            }
            let factors_of = |t: ExprId| -> Option<&Vec<Factor>> {
                match &self.nodes[t.0 as usize] {
                    Node::Mul(fs) if parents[t.0 as usize] == 1 => Some(fs),
                    _ => None,
                }
            };
            let Some(first) = factors_of(terms[0].0) else { continue };
            let common: Vec<Factor> = first
                .iter()
                .copied()
                .filter(|f| terms[1..].iter().all(|&(t, _)| factors_of(t).is_some_and(|fs| fs.contains(f))))
                .collect();
            if common.is_empty() {
                continue;
            }
            let terms = terms.clone();
            let mut inner = Vec::with_capacity(terms.len());
            for (t, a) in terms {
                let Node::Mul(fs) = &self.nodes[t.0 as usize] else { unreachable!() };
                let rest: Vec<Factor> = fs.iter().copied().filter(|f| !common.contains(f)).collect();
                let r = match rest.as_slice() {
                    [] => self.push(Node::Const(crate::expr::Num::new(1.0))),
                    [(b, 1)] => *b,
                    _ => self.push(Node::Mul(rest)),
                };
                inner.push((r, a));
            }
            let sum = self.push(Node::Add(crate::expr::Num::new(0.0), inner));
            let mut fs = common;
            fs.push((sum, 1));
            fs.sort_unstable();
            self.nodes[i] = Node::Mul(fs);
        }
    }

    /// Shares powers and factor pairs between products. A power xⁿ (n ≥ 2)
    /// in two products becomes one node; then, for a few rounds, every pair
    /// of factors that two or more products hold becomes one node (the most
    /// frequent pairs first), which each of them multiplies. Every change
    /// saves operations: a pair in k products costs 1 instead of k.
    fn share_factors(&mut self) {
        let products: Vec<usize> =
            (0..self.nodes.len()).filter(|&i| matches!(&self.nodes[i], Node::Mul(f) if f.len() >= 2)).collect();
        // Existing single powers and products, by their factors.
        let mut existing: HashMap<Vec<Factor>, ExprId> = HashMap::new();
        for (i, n) in self.nodes.iter().enumerate() {
            if let Node::Mul(f) = n {
                existing.entry(f.clone()).or_insert(ExprId(i as u32));
            }
        }
        // Powers.
        let mut count: HashMap<Factor, u32> = HashMap::new();
        for &p in &products {
            if let Node::Mul(fs) = &self.nodes[p] {
                for &(b, e) in fs {
                    if e.abs() >= 2 {
                        *count.entry((b, e.abs())).or_insert(0) += 1;
                    }
                }
            }
        }
        for &p in &products {
            let Node::Mul(fs) = &self.nodes[p] else { continue };
            let mut fs = fs.clone();
            let mut changed = false;
            for f in fs.iter_mut() {
                let (b, e) = *f;
                let key = (b, e.abs());
                if e.abs() >= 2 && (count[&key] >= 2 || existing.contains_key(&vec![key])) {
                    let power = match existing.get(&vec![key]) {
                        Some(&id) => id,
                        None => {
                            let id = self.push(Node::Mul(vec![key]));
                            existing.insert(vec![key], id);
                            id
                        }
                    };
                    *f = (power, e.signum());
                    changed = true;
                }
            }
            if changed {
                fs.sort_unstable();
                self.nodes[p] = Node::Mul(fs);
            }
        }
        // Pairs.
        for _round in 0..6 {
            let mut holders: HashMap<(Factor, Factor), Vec<usize>> = HashMap::new();
            for &p in &products {
                let Node::Mul(fs) = &self.nodes[p] else { continue };
                // Pairs of products of 3 to PAIR_MAX_FACTORS factors only:
                // the pairs of a product are quadratic in its length.
                if fs.len() < 3 || fs.len() > PAIR_MAX_FACTORS {
                    continue;
                }
                for i in 0..fs.len() {
                    for j in i + 1..fs.len() {
                        holders.entry((fs[i], fs[j])).or_default().push(p);
                    }
                }
            }
            let mut pairs: Vec<((Factor, Factor), Vec<usize>)> =
                holders.into_iter().filter(|(k, v)| v.len() >= 2 || existing.contains_key(&vec![k.0, k.1])).collect();
            if pairs.is_empty() {
                break;
            }
            // Most holders first; ties in a fixed order (deterministic output).
            pairs.sort_by(|a, b| b.1.len().cmp(&a.1.len()).then(a.0.cmp(&b.0)));
            let mut changed = false;
            for ((f1, f2), ps) in pairs {
                // Holders that still have both factors (an earlier pair of
                // this round may have taken one).
                let still: Vec<usize> = ps
                    .into_iter()
                    .filter(|&p| matches!(&self.nodes[p], Node::Mul(fs) if fs.len() >= 3 && fs.contains(&f1) && fs.contains(&f2)))
                    .collect();
                let key = vec![f1, f2];
                if still.len() < 2 && !(still.len() == 1 && existing.contains_key(&key)) {
                    continue;
                }
                let pair = match existing.get(&key) {
                    Some(&id) => id,
                    None => {
                        let id = self.push(Node::Mul(key.clone()));
                        existing.insert(key, id);
                        id
                    }
                };
                for p in still {
                    let Node::Mul(fs) = &self.nodes[p] else { unreachable!() };
                    let mut rest: Vec<Factor> = fs.iter().copied().filter(|f| *f != f1 && *f != f2).collect();
                    rest.push((pair, 1));
                    rest.sort_unstable();
                    self.nodes[p] = Node::Mul(rest);
                    changed = true;
                }
            }
            if !changed {
                break;
            }
        }
    }

    /// The graph below `roots` renumbered so that children come before
    /// parents again (shared factors were appended at the end).
    fn sorted(&self, roots: &[ExprId]) -> (Graph, Vec<ExprId>) {
        let mut order: Vec<ExprId> = Vec::new();
        let mut state = vec![0u8; self.nodes.len()]; // 0 new, 1 open, 2 done
        for &r in roots {
            let mut stack = vec![(r, false)];
            while let Some((id, expanded)) = stack.pop() {
                let i = id.0 as usize;
                if expanded {
                    if state[i] != 2 {
                        state[i] = 2;
                        order.push(id);
                    }
                    continue;
                }
                if state[i] != 0 {
                    continue;
                }
                state[i] = 1;
                stack.push((id, true));
                self.for_each_child(id, |c| {
                    if state[c.0 as usize] == 0 {
                        stack.push((c, false));
                    }
                });
            }
        }
        let mut g = Graph { nodes: Vec::with_capacity(order.len()), map: HashMap::new() };
        let mut new_id: HashMap<ExprId, ExprId> = HashMap::with_capacity(order.len());
        for id in order {
            let n = match self.node(id).clone() {
                Node::Add(c, terms) => Node::Add(c, terms.iter().map(|&(t, a)| (new_id[&t], a)).collect()),
                Node::Mul(fs) => Node::Mul(fs.iter().map(|&(b, e)| (new_id[&b], e)).collect()),
                Node::Call(f, a) => Node::Call(f, new_id[&a]),
                other => other,
            };
            new_id.insert(id, ExprId(g.nodes.len() as u32));
            g.nodes.push(n);
        }
        let roots = roots.iter().map(|r| new_id[r]).collect();
        (g, roots)
    }
}

fn literal(v: f64) -> (TokenStream, Prec) {
    // Validation keeps non-finite constants out of models; should one arise
    // in a derivative anyway, emit it as such rather than fail the build.
    if !v.is_finite() {
        return (non_finite(v), Prec::Atom);
    }
    let lit = Literal::f64_unsuffixed(v.abs());
    if v < 0.0 {
        (quote! { -#lit }, Prec::Unary)
    } else {
        (quote! { #lit }, Prec::Atom)
    }
}

impl Emitter<'_> {
    /// A node as an operand: its binding if it has one, else inline.
    fn render(&mut self, id: ExprId) -> (TokenStream, Prec) {
        if let Some(t) = self.bound.get(&id) {
            return (quote! { #t }, Prec::Atom);
        }
        self.render_node(id)
    }

    /// Renders `id` and parenthesizes it if it binds looser than `min`.
    fn operand(&mut self, id: ExprId, min: Prec) -> TokenStream {
        let (t, p) = self.render(id);
        if p < min {
            quote! { (#t) }
        } else {
            t
        }
    }

    fn render_node(&mut self, id: ExprId) -> (TokenStream, Prec) {
        match self.pool.node(id).clone() {
            Node::Const(c) if self.generic => {
                let v = literal(c.get()).0;
                (quote! { T::c(#v) }, Prec::Atom)
            }
            Node::Const(c) => literal(c.get()),
            Node::Sym(s) => match self.inputs.get(&s) {
                Some(Input::Local { name, .. }) => (quote! { #name }, Prec::Atom),
                Some(Input::Inline(t)) => (t.clone(), Prec::Atom),
                None => {
                    let name = Ident::new(&format!("unbound_{}", s.0), Span::call_site());
                    (quote! { #name }, Prec::Atom)
                }
            },
            Node::Add(c, terms) => {
                let mut pos = Vec::new();
                let mut neg = Vec::new();
                for (t, a) in terms {
                    let a = a.get();
                    let body = if a.abs() == 1.0 {
                        self.operand(t, Prec::Prod)
                    } else {
                        self.ops.mul += 1;
                        let lit = coefficient(a.abs());
                        let x = self.operand(t, Prec::Prod);
                        if self.generic {
                            quote! { #x * #lit }
                        } else {
                            quote! { #lit * #x }
                        }
                    };
                    if a > 0.0 {
                        pos.push(body);
                    } else {
                        neg.push(body);
                    }
                }
                let c = c.get();
                let n_terms = pos.len() + neg.len() + usize::from(c != 0.0);
                self.ops.add += (n_terms - 1) as u32;
                let mut out = TokenStream::new();
                let mut first = true;
                let mut only_unary = false;
                for p in pos {
                    if first {
                        out = p;
                        first = false;
                    } else {
                        out = quote! { #out + #p };
                    }
                }
                for n in neg {
                    if first {
                        out = quote! { -#n };
                        first = false;
                        only_unary = true;
                    } else {
                        out = quote! { #out - #n };
                        only_unary = false;
                    }
                }
                if c != 0.0 {
                    let lit = coefficient(c.abs());
                    out = if c > 0.0 {
                        quote! { #out + #lit }
                    } else {
                        quote! { #out - #lit }
                    };
                    only_unary = false;
                }
                (out, if only_unary && n_terms == 1 { Prec::Unary } else { Prec::Sum })
            }
            Node::Mul(factors) => {
                let mut num = Vec::new();
                let mut den = Vec::new();
                for (b, e) in factors {
                    let n = e.unsigned_abs();
                    let t = if n == 1 {
                        self.operand(b, Prec::Prod)
                    } else {
                        self.ops.mul += n - 1;
                        let x = self.operand(b, Prec::Atom);
                        let n = Literal::u32_unsuffixed(n);
                        quote! { #x.powi(#n) }
                    };
                    if e > 0 {
                        num.push(t);
                    } else {
                        den.push(t);
                    }
                }
                if num.len() > 1 {
                    self.ops.mul += (num.len() - 1) as u32;
                }
                if den.len() > 1 {
                    self.ops.mul += (den.len() - 1) as u32;
                }
                let numerator = if num.is_empty() && self.generic {
                    quote! { T::c(1.0) }
                } else if num.is_empty() {
                    quote! { 1.0 }
                } else {
                    join(&num, quote! { * })
                };
                if den.is_empty() {
                    // A lone power `x.powi(n)` is a postfix expression.
                    let prec = if num.len() == 1 { Prec::Atom } else { Prec::Prod };
                    return (numerator, prec);
                }
                self.ops.div += 1;
                let denominator = if den.len() == 1 {
                    // `a / b * c` would divide by b only: a lone denominator
                    // must be an atom.
                    let d = &den[0];
                    let single = factors_single_atom(d);
                    if single {
                        d.clone()
                    } else {
                        quote! { (#d) }
                    }
                } else {
                    let j = join(&den, quote! { * });
                    quote! { (#j) }
                };
                (quote! { #numerator / #denominator }, Prec::Prod)
            }
            Node::Call(f, a) => {
                let x = self.operand(a, Prec::Atom);
                match f {
                    Func::Sin => {
                        self.ops.trig += 1;
                        (quote! { #x.sin() }, Prec::Atom)
                    }
                    Func::Cos => {
                        self.ops.trig += 1;
                        (quote! { #x.cos() }, Prec::Atom)
                    }
                    Func::Sqrt => {
                        self.ops.sqrt += 1;
                        (quote! { #x.sqrt() }, Prec::Atom)
                    }
                    Func::Abs => {
                        self.ops.add += 1;
                        (quote! { #x.abs() }, Prec::Atom)
                    }
                }
            }
        }
    }
}

/// `f64::NAN`, `f64::INFINITY` or `f64::NEG_INFINITY`.
pub fn non_finite(v: f64) -> TokenStream {
    if v.is_nan() {
        quote! { f64::NAN }
    } else if v > 0.0 {
        quote! { f64::INFINITY }
    } else {
        quote! { f64::NEG_INFINITY }
    }
}

/// A literal for any finite coefficient; non-finite ones as constants.
fn coefficient(v: f64) -> TokenStream {
    if v.is_finite() {
        let l = Literal::f64_unsuffixed(v);
        quote! { #l }
    } else {
        non_finite(v)
    }
}

fn join(items: &[TokenStream], sep: TokenStream) -> TokenStream {
    let mut out = TokenStream::new();
    for (i, t) in items.iter().enumerate() {
        if i > 0 {
            out.extend(sep.clone());
        }
        out.extend(t.clone());
    }
    out
}

/// Whether a rendered factor is a single atom (no top-level `*` or `/`).
fn factors_single_atom(t: &TokenStream) -> bool {
    !t.clone()
        .into_iter()
        .any(|tt| matches!(&tt, proc_macro2::TokenTree::Punct(p) if p.as_char() == '*' || p.as_char() == '/'))
}
