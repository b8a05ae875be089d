//! The arena: node kinds, ids and the pool that hash-conses them (its
//! constructors are in `build.rs`, differentiation in `diff.rs`).

use std::collections::HashMap;

/// Largest sum (in terms) flattened into an enclosing sum. Flattening finds
/// like terms across levels (x + y − x = y); past this size it would copy a
/// shared subexpression into every user, which is how expression size grows
/// by a power of the mechanism's size.
pub const FLATTEN_MAX: usize = 1;

/// Largest product (in factors) flattened into an enclosing product, for the
/// same reason; products stay short in practice, and flattening them is what
/// makes equal monomials equal nodes (so that their terms combine).
pub const PRODUCT_FLATTEN_MAX: usize = 16;

/// Index of a node in an [`ExprPool`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ExprId(pub(crate) u32);

/// Index of a symbol (a free variable) in an [`ExprPool`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SymId(pub(crate) u32);

/// A numeric constant stored by its bits, so that nodes can be hashed.
/// `-0.0` is normalised to `0.0` on the way in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Num(pub(super) u64);

impl Num {
    pub fn new(v: f64) -> Num {
        let v = if v == 0.0 { 0.0 } else { v };
        Num(v.to_bits())
    }
    pub fn get(self) -> f64 {
        f64::from_bits(self.0)
    }
}

/// Unary functions the engine knows how to differentiate and emit.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    Sin,
    Cos,
    Sqrt,
    /// |x|: in magnitude bounds, and from √(x²) (a spring along one
    /// coordinate); its derivative x/|x| is defined away from zero.
    Abs,
}

/// One node of the DAG. Children are ids of earlier nodes.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    Const(Num),
    Sym(SymId),
    /// `constant + Σ coefficient · term`
    Add(Num, Vec<(ExprId, Num)>),
    /// `Π base ^ exponent`, integer exponents, never zero
    Mul(Vec<(ExprId, i32)>),
    Call(Func, ExprId),
}

/// The default limit on the number of nodes of one model's pool (see
/// [`ExprPool::with_limit`]).
pub const DEFAULT_NODE_LIMIT: usize = 2_000_000;

/// The default limit on the simplifier's work: terms and factors handled by
/// the constructors, summed over a model. The reference models take about
/// 10⁴, a 24-segment chain 3·10⁶; the limit is of the order of the node
/// limit's worth of work (a few minutes at most).
pub const DEFAULT_WORK_LIMIT: u64 = 500_000_000;

/// The arena of expression nodes, with the hash-consing table and the
/// derivative memo.
#[derive(Clone)]
pub struct ExprPool {
    pub(super) nodes: Vec<Node>,
    pub(super) table: HashMap<Node, ExprId>,
    pub(super) symbols: Vec<String>,
    pub(super) symbol_nodes: Vec<ExprId>,
    pub(super) diff_memo: HashMap<(ExprId, SymId), ExprId>,
    /// Most nodes the pool may hold.
    pub(super) limit: usize,
    /// Terms and factors the constructors have handled, and the most they may.
    pub(super) work: u64,
    pub(super) work_limit: u64,
    /// Set once a constructor was refused for lack of room.
    pub(super) exceeded: bool,
    /// Largest inner sum flattened into a sum, and largest inner product
    /// into a product (see [`FLATTEN_MAX`]).
    pub(super) flatten_sums: usize,
    pub(super) flatten_products: usize,
}

impl Default for ExprPool {
    fn default() -> Self {
        ExprPool::new()
    }
}

impl ExprPool {
    /// An empty pool (holding only the constant 0, node 0) with the default
    /// node limit.
    pub fn new() -> ExprPool {
        ExprPool::with_limit(DEFAULT_NODE_LIMIT)
    }

    /// An empty pool that holds at most `limit` nodes. Past the limit every
    /// constructor returns the constant 0 and [`ExprPool::exceeded`] turns
    /// true: the caller checks it after each stage and reports the model as
    /// too large, so that memory and time stay bounded whatever the input.
    pub fn with_limit(limit: usize) -> ExprPool {
        let mut pool = ExprPool {
            nodes: Vec::new(),
            table: HashMap::new(),
            symbols: Vec::new(),
            symbol_nodes: Vec::new(),
            diff_memo: HashMap::new(),
            limit: limit.clamp(1, u32::MAX as usize),
            work: 0,
            work_limit: DEFAULT_WORK_LIMIT,
            exceeded: false,
            flatten_sums: FLATTEN_MAX,
            flatten_products: PRODUCT_FLATTEN_MAX,
        };
        pool.intern(Node::Const(Num::new(0.0)));
        pool
    }

    /// Whether some constructor ran out of room or work (results since are
    /// garbage).
    pub fn exceeded(&self) -> bool {
        self.exceeded
    }

    /// Terms and factors handled so far (a measure of generation time).
    pub fn work(&self) -> u64 {
        self.work
    }

    /// The work limit.
    pub fn work_limit(&self) -> u64 {
        self.work_limit
    }

    /// Sets the work limit (see [`DEFAULT_WORK_LIMIT`]).
    pub fn set_work_limit(&mut self, limit: u64) {
        self.work_limit = limit;
    }

    /// Sets the largest inner sum (in terms) and product (in factors) that
    /// the constructors flatten into an enclosing one; `usize::MAX` flattens
    /// everything (best for small models, quadratic for long chains).
    pub fn set_flattening(&mut self, sums: usize, products: usize) {
        self.flatten_sums = sums;
        self.flatten_products = products;
    }

    /// Charges `n` units of work (a traversal outside the constructors);
    /// false (and the pool marked exceeded) past the limit.
    pub(crate) fn charge_work(&mut self, n: usize) -> bool {
        self.charge(n)
    }

    /// Charges `n` units of work; false (and the pool marked exceeded) past
    /// the limit.
    pub(super) fn charge(&mut self, n: usize) -> bool {
        self.work += n as u64 + 1;
        if self.work > self.work_limit {
            self.exceeded = true;
        }
        !self.exceeded
    }

    /// The node limit.
    pub fn limit(&self) -> usize {
        self.limit
    }

    /// Interns `node`, returning the id of an equal node if one exists.
    pub(super) fn intern(&mut self, node: Node) -> ExprId {
        if let Some(&id) = self.table.get(&node) {
            return id;
        }
        if self.nodes.len() >= self.limit {
            self.exceeded = true;
            return ExprId(0);
        }
        let id = ExprId(self.nodes.len() as u32);
        self.nodes.push(node.clone());
        self.table.insert(node, id);
        id
    }

    pub fn node(&self, id: ExprId) -> &Node {
        &self.nodes[id.0 as usize]
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Declares a new symbol. Names are for display only; two symbols with the
    /// same name are still distinct.
    pub fn symbol(&mut self, name: &str) -> (SymId, ExprId) {
        let sym = SymId(self.symbols.len() as u32);
        self.symbols.push(name.to_string());
        let id = self.intern(Node::Sym(sym));
        self.symbol_nodes.push(id);
        (sym, id)
    }

    pub fn symbol_name(&self, sym: SymId) -> &str {
        &self.symbols[sym.0 as usize]
    }

    pub fn symbol_expr(&self, sym: SymId) -> ExprId {
        self.symbol_nodes[sym.0 as usize]
    }

    pub fn symbol_count(&self) -> usize {
        self.symbols.len()
    }

    /// The value of `id` if it is a constant.
    pub fn as_const(&self, id: ExprId) -> Option<f64> {
        match self.node(id) {
            Node::Const(c) => Some(c.get()),
            _ => None,
        }
    }

    pub fn is_zero(&self, id: ExprId) -> bool {
        self.as_const(id) == Some(0.0)
    }

    /// Whether `id` is ≥ 0 for every value of its symbols, by its form (a
    /// conservative test: constants ≥ 0, even powers, roots and absolute
    /// values, and sums and products of such with positive coefficients).
    pub fn is_nonnegative(&self, id: ExprId) -> bool {
        self.sign_known(id, false)
    }

    /// Whether `id` is > 0 for every value of its symbols, by its form (a
    /// constant > 0 plus terms ≥ 0, or a product of such).
    pub fn is_positive(&self, id: ExprId) -> bool {
        self.sign_known(id, true)
    }

    pub(super) fn sign_known(&self, id: ExprId, strict: bool) -> bool {
        // Bounded depth: the test is for user formulas, which are shallow.
        fn go(p: &ExprPool, id: ExprId, strict: bool, depth: u32) -> bool {
            if depth > 32 {
                return false;
            }
            match p.node(id) {
                Node::Const(c) => {
                    if strict {
                        c.get() > 0.0
                    } else {
                        c.get() >= 0.0
                    }
                }
                Node::Sym(_) => false,
                Node::Call(Func::Sqrt | Func::Abs, x) => !strict || go(p, *x, true, depth + 1),
                Node::Call(..) => false,
                Node::Mul(fs) => fs.iter().all(|&(b, e)| {
                    if e % 2 == 0 {
                        !strict || go(p, b, true, depth + 1)
                    } else {
                        go(p, b, strict, depth + 1)
                    }
                }),
                Node::Add(c, terms) => {
                    let c = c.get();
                    (if strict { c > 0.0 } else { c >= 0.0 })
                        && terms.iter().all(|&(t, a)| a.get() > 0.0 && go(p, t, false, depth + 1))
                }
            }
        }
        go(self, id, strict, 0)
    }

    /// Whether `id` holds a non-finite constant (`1/0`, an overflow, the
    /// root of a negative constant), anywhere in it.
    pub fn has_non_finite_constant(&self, id: ExprId) -> bool {
        self.reachable(id).into_iter().any(|e| match self.node(e) {
            Node::Const(c) => !c.get().is_finite(),
            Node::Add(c, terms) => !c.get().is_finite() || terms.iter().any(|(_, a)| !a.get().is_finite()),
            _ => false,
        })
    }

    /// The symbols `id` depends on (structurally), in id order.
    pub fn symbols_of(&self, id: ExprId) -> Vec<SymId> {
        self.reachable(id)
            .into_iter()
            .filter_map(|e| match self.node(e) {
                Node::Sym(s) => Some(*s),
                _ => None,
            })
            .collect()
    }

    /// Does `id` depend on symbol `sym`? (Structural: a dependence that
    /// cancels numerically but not symbolically still counts.)
    pub fn depends_on(&self, id: ExprId, sym: SymId) -> bool {
        let target = self.symbol_expr(sym);
        if id < target {
            return false;
        }
        let mut seen = vec![false; id.0 as usize + 1];
        let mut stack = vec![id];
        while let Some(e) = stack.pop() {
            if e == target {
                return true;
            }
            if e < target || seen[e.0 as usize] {
                continue;
            }
            seen[e.0 as usize] = true;
            self.for_each_child(e, |c| stack.push(c));
        }
        false
    }

    pub fn for_each_child(&self, id: ExprId, mut f: impl FnMut(ExprId)) {
        match self.node(id) {
            Node::Const(_) | Node::Sym(_) => {}
            Node::Add(_, terms) => terms.iter().for_each(|&(t, _)| f(t)),
            Node::Mul(factors) => factors.iter().for_each(|&(b, _)| f(b)),
            Node::Call(_, a) => f(*a),
        }
    }

    /// A compact prefix rendering, used in tests and diagnostics:
    /// `(+ 1 (* 2 x) y)`, `(* x (^ y -1))`, `(sin x)`.
    pub fn display(&self, id: ExprId) -> String {
        let mut s = String::new();
        self.display_into(id, &mut s);
        s
    }

    pub(super) fn display_into(&self, id: ExprId, s: &mut String) {
        use std::fmt::Write;
        match self.node(id) {
            Node::Const(c) => {
                let _ = write!(s, "{}", c.get());
            }
            Node::Sym(v) => s.push_str(self.symbol_name(*v)),
            Node::Add(c, terms) => {
                s.push_str("(+");
                if c.get() != 0.0 {
                    let _ = write!(s, " {}", c.get());
                }
                for &(t, a) in terms {
                    s.push(' ');
                    if a.get() == 1.0 {
                        self.display_into(t, s);
                    } else {
                        let _ = write!(s, "(* {} ", a.get());
                        self.display_into(t, s);
                        s.push(')');
                    }
                }
                s.push(')');
            }
            Node::Mul(factors) => {
                s.push_str("(*");
                for &(b, e) in factors {
                    s.push(' ');
                    if e == 1 {
                        self.display_into(b, s);
                    } else {
                        s.push_str("(^ ");
                        self.display_into(b, s);
                        let _ = write!(s, " {e})");
                    }
                }
                s.push(')');
            }
            Node::Call(f, a) => {
                s.push_str(match f {
                    Func::Sin => "(sin ",
                    Func::Cos => "(cos ",
                    Func::Sqrt => "(sqrt ",
                    Func::Abs => "(abs ",
                });
                self.display_into(*a, s);
                s.push(')');
            }
        }
    }
}
