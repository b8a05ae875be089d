//! Exact symbolic differentiation: per symbol (forward, memoized per
//! (node, symbol)), reverse mode for a gradient (one sweep, every adjoint
//! shared), and forward mode along a direction (tangents).
//!
//! Rules: linearity for sums; the product rule in the form
//! d(Π fᵢ^eᵢ) = Σᵢ eᵢ fᵢ^(eᵢ−1) fᵢ' Π_{j≠i} fⱼ^eⱼ; the chain rule for
//! sin, cos, sqrt and abs. Results go back through the simplifying
//! constructors, so derivatives of any order stay in canonical form and share
//! structure.

use super::pool::{ExprId, ExprPool, Func, Node, SymId};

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
        // Every child of a node in `todo` is older than the symbol (zero),
        // memoized, or in `todo` before it.
        let mut memo = std::mem::take(&mut self.diff_memo);
        for e in todo {
            let d = if e == target {
                self.one()
            } else {
                let m = &memo;
                self.chain_rule(e, &|c| if c < target { ExprId(0) } else { m[&(c, sym)] })
            };
            memo.insert((e, sym), d);
        }
        self.diff_memo = memo;
        self.diff_memo[&(id, sym)]
    }

    /// The derivative of node `id` from its children's derivatives `d`
    /// (a symbol's own derivative is the caller's business: zero here).
    ///
    /// Rules: linearity for sums; the product rule in the form
    /// d(Π fᵢ^eᵢ) = Σᵢ eᵢ fᵢ^(eᵢ−1) fᵢ' Π_{j≠i} fⱼ^eⱼ; the chain rule for
    /// sin, cos, sqrt and abs.
    fn chain_rule(&mut self, id: ExprId, d: &dyn Fn(ExprId) -> ExprId) -> ExprId {
        match self.node(id).clone() {
            Node::Const(_) | Node::Sym(_) => self.zero(),
            Node::Add(_, terms) => {
                let mut parts = Vec::with_capacity(terms.len());
                for (t, a) in terms {
                    let dt = d(t);
                    if !self.is_zero(dt) {
                        parts.push((dt, a.get()));
                    }
                }
                self.linear(0.0, &parts)
            }
            Node::Mul(factors) => {
                let mut parts = Vec::new();
                for i in 0..factors.len() {
                    let df = d(factors[i].0);
                    if self.is_zero(df) {
                        continue;
                    }
                    let (term, e) = self.partial_of_product(&factors, i, df);
                    parts.push((term, e));
                }
                self.linear(0.0, &parts)
            }
            Node::Call(f, a) => {
                let da = d(a);
                if self.is_zero(da) {
                    return self.zero();
                }
                let outer = self.outer_derivative(f, a);
                self.mul(outer, da)
            }
        }
    }

    /// `seed · ∂(Π fⱼ^eⱼ)/∂fᵢ` as (term, eᵢ): the term is
    /// `seed · fᵢ^(eᵢ−1) · Π_{j≠i} fⱼ^eⱼ`.
    fn partial_of_product(&mut self, factors: &[(ExprId, i32)], i: usize, seed: ExprId) -> (ExprId, f64) {
        let e = factors[i].1;
        let mut rest: Vec<(ExprId, i32)> = factors.to_vec();
        rest[i].1 = e - 1;
        rest.push((seed, 1));
        (self.product(&rest), f64::from(e))
    }

    /// f'(a) for a unary function.
    fn outer_derivative(&mut self, f: Func, a: ExprId) -> ExprId {
        match f {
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
        }
    }

    /// Reverse mode: ∂root/∂s for every symbol s of `wrt`, from one sweep
    /// over the DAG below `root` in decreasing id order (parents before
    /// children). Each node's adjoint ∂root/∂node is built once, as the sum
    /// of its parents' adjoints times the local partials, and shared by
    /// everything below it: the gradient costs a small multiple of the
    /// expression itself, whatever the number of symbols (forward mode,
    /// one [`ExprPool::diff`] per symbol, costs that per symbol).
    pub fn gradient(&mut self, root: ExprId, wrt: &[SymId]) -> Vec<ExprId> {
        let zero = self.zero();
        if self.exceeded() || wrt.is_empty() {
            return vec![zero; wrt.len()];
        }
        let targets: std::collections::HashSet<ExprId> = wrt.iter().map(|&s| self.symbol_expr(s)).collect();
        let oldest = *targets.iter().min().expect("wrt is not empty");
        let nodes = self.reachable(root);
        if !self.charge_work(nodes.len()) {
            return vec![zero; wrt.len()];
        }
        // Nodes that depend on a symbol of `wrt`.
        let mut active = std::collections::HashSet::new();
        for &n in &nodes {
            if n < oldest {
                continue;
            }
            let mut any = targets.contains(&n);
            self.for_each_child(n, |c| any |= active.contains(&c));
            if any {
                active.insert(n);
            }
        }
        let mut parts: std::collections::HashMap<ExprId, Vec<(ExprId, f64)>> = std::collections::HashMap::new();
        let one = self.one();
        parts.insert(root, vec![(one, 1.0)]);
        let mut adjoint = std::collections::HashMap::new();
        for &n in nodes.iter().rev() {
            if !active.contains(&n) {
                continue;
            }
            let Some(p) = parts.remove(&n) else { continue };
            let adj = self.linear(0.0, &p);
            if self.is_zero(adj) {
                continue;
            }
            match self.node(n).clone() {
                Node::Sym(_) => {
                    adjoint.insert(n, adj);
                }
                Node::Const(_) => {}
                Node::Add(_, terms) => {
                    for (t, a) in terms {
                        if active.contains(&t) {
                            parts.entry(t).or_default().push((adj, a.get()));
                        }
                    }
                }
                Node::Mul(factors) => {
                    for i in 0..factors.len() {
                        let f = factors[i].0;
                        if active.contains(&f) {
                            let contribution = self.partial_of_product(&factors, i, adj);
                            parts.entry(f).or_default().push(contribution);
                        }
                    }
                }
                Node::Call(f, a) => {
                    if active.contains(&a) {
                        let outer = self.outer_derivative(f, a);
                        let c = self.mul(adj, outer);
                        parts.entry(a).or_default().push((c, 1.0));
                    }
                }
            }
            if self.exceeded() {
                return vec![zero; wrt.len()];
            }
        }
        wrt.iter().map(|&s| adjoint.get(&self.symbol_expr(s)).copied().unwrap_or(zero)).collect()
    }

    /// Forward mode along a direction: Σⱼ ∂rootᵢ/∂sⱼ · seedⱼ for each root,
    /// with the seeds given as expressions per symbol, from one sweep over
    /// the DAG below the roots (each node's tangent built once).
    pub fn tangent(&mut self, roots: &[ExprId], seeds: &[(SymId, ExprId)]) -> Vec<ExprId> {
        let zero = self.zero();
        if self.exceeded() || seeds.is_empty() {
            return vec![zero; roots.len()];
        }
        let seed_of: std::collections::HashMap<ExprId, ExprId> =
            seeds.iter().map(|&(s, e)| (self.symbol_expr(s), e)).collect();
        let oldest = *seed_of.keys().min().expect("seeds are not empty");
        let nodes = self.reachable_from(roots);
        if !self.charge_work(nodes.len()) {
            return vec![zero; roots.len()];
        }
        let mut memo: std::collections::HashMap<ExprId, ExprId> = std::collections::HashMap::new();
        for &n in &nodes {
            if n < oldest {
                continue;
            }
            let t = match seed_of.get(&n) {
                Some(&s) => s,
                None => {
                    let m = &memo;
                    self.chain_rule(n, &|c| m.get(&c).copied().unwrap_or(ExprId(0)))
                }
            };
            if !self.is_zero(t) {
                memo.insert(n, t);
            }
        }
        roots.iter().map(|r| memo.get(r).copied().unwrap_or(zero)).collect()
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
