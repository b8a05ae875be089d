//! Exact symbolic differentiation, memoized per (node, symbol).
//!
//! Rules: linearity for sums; the product rule in the form
//! d(Π fᵢ^eᵢ) = Σᵢ eᵢ fᵢ^(eᵢ−1) fᵢ' Π_{j≠i} fⱼ^eⱼ; the chain rule for
//! sin, cos and sqrt. Results go back through the simplifying constructors,
//! so derivatives of any order stay in canonical form and share structure.

use super::{ExprId, ExprPool, Func, Node, SymId};

impl ExprPool {
    /// ∂id/∂sym.
    ///
    /// Iterative: the nodes below `id` whose derivative is not yet memoized
    /// are differentiated in increasing id order (children first), so the
    /// depth of the expression never reaches the call stack.
    pub fn diff(&mut self, id: ExprId, sym: SymId) -> ExprId {
        if let Some(&d) = self.diff_memo.get(&(id, sym)) {
            return d;
        }
        if self.exceeded() {
            return self.zero();
        }
        let target = self.symbol_expr(sym);
        // Nodes older than the symbol cannot contain it.
        if id < target {
            return self.zero();
        }
        let mut todo = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let mut stack = vec![id];
        while let Some(e) = stack.pop() {
            if e < target || self.diff_memo.contains_key(&(e, sym)) || !seen.insert(e) {
                continue;
            }
            todo.push(e);
            self.for_each_child(e, |c| stack.push(c));
        }
        todo.sort_unstable();
        if !self.charge_work(todo.len()) {
            return self.zero();
        }
        for e in todo {
            let d = self.diff_node(e, sym);
            self.diff_memo.insert((e, sym), d);
        }
        self.diff_memo[&(id, sym)]
    }

    /// The memoized derivative of a child (always present, or zero for a
    /// node older than the symbol, when called from [`ExprPool::diff`]).
    fn diff_child(&mut self, id: ExprId, sym: SymId) -> ExprId {
        match self.diff_memo.get(&(id, sym)) {
            Some(&d) => d,
            None => self.diff(id, sym),
        }
    }

    fn diff_node(&mut self, id: ExprId, sym: SymId) -> ExprId {
        match self.node(id).clone() {
            Node::Const(_) => self.zero(),
            Node::Sym(s) => self.num(if s == sym { 1.0 } else { 0.0 }),
            Node::Add(_, terms) => {
                let mut parts = Vec::with_capacity(terms.len());
                for (t, a) in terms {
                    let dt = self.diff_child(t, sym);
                    if !self.is_zero(dt) {
                        parts.push((dt, a.get()));
                    }
                }
                self.linear(0.0, &parts)
            }
            Node::Mul(factors) => {
                let mut parts = Vec::new();
                for i in 0..factors.len() {
                    let (f, e) = factors[i];
                    let df = self.diff_child(f, sym);
                    if self.is_zero(df) {
                        continue;
                    }
                    let mut rest: Vec<(ExprId, i32)> = factors.clone();
                    rest[i].1 = e - 1;
                    rest.push((df, 1));
                    let term = self.product(&rest);
                    parts.push((term, f64::from(e)));
                }
                self.linear(0.0, &parts)
            }
            Node::Call(f, a) => {
                let da = self.diff_child(a, sym);
                if self.is_zero(da) {
                    return self.zero();
                }
                let outer = match f {
                    Func::Sin => self.cos(a),
                    Func::Cos => {
                        let s = self.sin(a);
                        self.neg(s)
                    }
                    Func::Sqrt => {
                        let r = self.sqrt(a);
                        let inv = self.powi(r, -1);
                        self.scale(0.5, inv)
                    }
                    Func::Abs => {
                        let r = self.abs(a);
                        self.div(a, r)
                    }
                };
                self.mul(outer, da)
            }
        }
    }

    /// Directional derivative Σⱼ ∂id/∂symⱼ · dirⱼ.
    pub fn directional(&mut self, id: ExprId, syms: &[SymId], dir: &[ExprId]) -> ExprId {
        let mut parts = Vec::with_capacity(syms.len());
        for (&s, &d) in syms.iter().zip(dir) {
            let di = self.diff(id, s);
            if !self.is_zero(di) {
                parts.push(self.mul(di, d));
            }
        }
        self.sum(parts)
    }
}
