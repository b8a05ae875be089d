//! Simplifying constructors. Every node enters the pool through one of these,
//! so the canonical form described in the parent module always holds.

use super::pool::{ExprId, ExprPool, Func, Node, Num};

pub use super::pool::{FLATTEN_MAX, PRODUCT_FLATTEN_MAX};

/// Largest sum made monic inside a product (a copy of the sum is built).
const MONIC_MAX: usize = 4;

impl ExprPool {
    pub fn num(&mut self, v: f64) -> ExprId {
        self.intern(Node::Const(Num::new(v)))
    }

    pub fn zero(&mut self) -> ExprId {
        self.num(0.0)
    }

    pub fn one(&mut self) -> ExprId {
        self.num(1.0)
    }

    /// `constant + Σ coefficient · term`, with like terms combined. A term
    /// that is itself a sum is flattened into this one only if it is small
    /// (at most [`FLATTEN_MAX`] terms): a large inner sum stays one shared
    /// term, so that a chain of sums (the origin of each body of a long
    /// chain) stays linear in size instead of quadratic.
    pub fn linear(&mut self, constant: f64, terms: &[(ExprId, f64)]) -> ExprId {
        if !self.charge(terms.len()) {
            return ExprId(0);
        }
        let mut c = constant;
        let mut flat: Vec<(ExprId, f64)> = Vec::with_capacity(terms.len());
        for &(t, a) in terms {
            if a == 0.0 {
                continue;
            }
            match self.node(t) {
                Node::Const(v) => c += a * v.get(),
                Node::Add(c2, inner) if inner.len() <= self.flatten_sums || (c2.get() == 0.0 && inner.len() == 1) => {
                    c += a * c2.get();
                    flat.extend(inner.iter().map(|&(t2, a2)| (t2, a * a2.get())));
                }
                _ => flat.push((t, a)),
            }
        }
        flat.sort_by_key(|&(t, _)| t);
        let mut merged: Vec<(ExprId, Num)> = Vec::with_capacity(flat.len());
        let mut i = 0;
        while i < flat.len() {
            let (t, mut a) = flat[i];
            i += 1;
            while i < flat.len() && flat[i].0 == t {
                a += flat[i].1;
                i += 1;
            }
            if a != 0.0 {
                merged.push((t, Num::new(a)));
            }
        }
        self.pythagoras(&mut c, &mut merged);
        match merged.as_slice() {
            [] => self.num(c),
            [(t, a)] if c == 0.0 && a.get() == 1.0 => *t,
            _ => self.intern(Node::Add(Num::new(c), merged)),
        }
    }

    /// a·sin²x + b·cos²x → b + (a − b)·sin²x: every pair of such terms
    /// loses its cos² term, so an isotropic inertia or a unit vector's length
    /// folds to a constant.
    fn pythagoras(&mut self, c: &mut f64, terms: &mut Vec<(ExprId, Num)>) {
        let square_of = |pool: &ExprPool, t: ExprId, f: Func| -> Option<ExprId> {
            match pool.node(t) {
                Node::Mul(fs) if fs.len() == 1 && fs[0].1 == 2 => match pool.node(fs[0].0) {
                    Node::Call(g, x) if *g == f => Some(*x),
                    _ => None,
                },
                _ => None,
            }
        };
        let mut changed = false;
        let mut k = 0;
        while k < terms.len() {
            let (t, b) = terms[k];
            if let Some(x) = square_of(self, t, Func::Cos) {
                let sin_x = self.intern(Node::Call(Func::Sin, x));
                let sin2 = self.intern(Node::Mul(vec![(sin_x, 2)]));
                if let Some(j) = terms.iter().position(|&(u, _)| u == sin2) {
                    let a = terms[j].1.get();
                    *c += b.get();
                    terms[j].1 = Num::new(a - b.get());
                    terms.remove(k);
                    changed = true;
                    continue;
                }
            }
            k += 1;
        }
        if changed {
            terms.retain(|&(_, a)| a.get() != 0.0);
        }
    }

    pub fn add(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.linear(0.0, &[(a, 1.0), (b, 1.0)])
    }

    pub fn sub(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.linear(0.0, &[(a, 1.0), (b, -1.0)])
    }

    pub fn neg(&mut self, a: ExprId) -> ExprId {
        self.linear(0.0, &[(a, -1.0)])
    }

    pub fn scale(&mut self, c: f64, a: ExprId) -> ExprId {
        self.linear(0.0, &[(a, c)])
    }

    pub fn sum(&mut self, items: impl IntoIterator<Item = ExprId>) -> ExprId {
        let terms: Vec<(ExprId, f64)> = items.into_iter().map(|t| (t, 1.0)).collect();
        self.linear(0.0, &terms)
    }

    /// `Π base ^ exponent`, flattened, with exponents of equal bases merged and
    /// numeric factors pulled out into a coefficient.
    pub fn product(&mut self, factors: &[(ExprId, i32)]) -> ExprId {
        if !self.charge(factors.len()) {
            return ExprId(0);
        }
        let mut coeff = 1.0_f64;
        let mut flat: Vec<(ExprId, i32)> = Vec::with_capacity(factors.len());
        for &(f, e) in factors {
            if e == 0 {
                continue;
            }
            match self.node(f) {
                Node::Const(v) => coeff *= v.get().powi(e),
                Node::Mul(inner) if inner.len() <= self.flatten_products => {
                    flat.extend(inner.iter().map(|&(b, e2)| (b, e2 * e)))
                }
                Node::Add(c, terms) if c.get() == 0.0 && terms.len() == 1 => {
                    let (t, a) = terms[0];
                    coeff *= a.get().powi(e);
                    match self.node(t) {
                        Node::Mul(inner) if inner.len() <= self.flatten_products => {
                            flat.extend(inner.iter().map(|&(b, e2)| (b, e2 * e)))
                        }
                        _ => flat.push((t, e)),
                    }
                }
                Node::Add(c, terms) if terms.len() <= MONIC_MAX.max(self.flatten_sums) && terms[0].1.get() != 1.0 => {
                    // Inside a product a sum is made monic in its first term,
                    // (2x − 2y)·z = 2·(x − y)·z, so that equal factors share.
                    let kappa = terms[0].1.get();
                    let c = c.get() / kappa;
                    let scaled: Vec<(ExprId, f64)> = terms.iter().map(|&(t, a)| (t, a.get() / kappa)).collect();
                    let monic = self.linear(c, &scaled);
                    coeff *= kappa.powi(e);
                    flat.push((monic, e));
                }
                _ => flat.push((f, e)),
            }
        }
        if coeff == 0.0 {
            return self.zero();
        }
        flat.sort_by_key(|&(b, _)| b);
        let mut merged: Vec<(ExprId, i32)> = Vec::with_capacity(flat.len());
        let mut i = 0;
        while i < flat.len() {
            let (b, mut e) = flat[i];
            i += 1;
            while i < flat.len() && flat[i].0 == b {
                e += flat[i].1;
                i += 1;
            }
            if e != 0 {
                merged.push((b, e));
            }
        }
        // u^(2k)·|u|^m = |u|^(2k+m) for odd m (x²/|x|³ = 1/|x|).
        let abs_odd: Vec<(usize, ExprId)> = merged
            .iter()
            .enumerate()
            .filter_map(|(k, &(b, e))| match self.node(b) {
                Node::Call(Func::Abs, u) if e % 2 != 0 => Some((k, *u)),
                _ => None,
            })
            .collect();
        for (ka, u) in abs_odd {
            if let Some(ku) = merged.iter().position(|&(b, e)| b == u && e % 2 == 0) {
                merged[ka].1 += merged[ku].1;
                merged[ku].1 = 0;
            }
        }
        merged.retain(|&(_, e)| e != 0);
        if merged.is_empty() {
            return self.num(coeff);
        }
        // |u|^(2k) = u^(2k).
        if let Some(k) =
            merged.iter().position(|&(b, e)| e % 2 == 0 && matches!(self.node(b), Node::Call(Func::Abs, _)))
        {
            let Node::Call(_, u) = *self.node(merged[k].0) else { unreachable!() };
            merged[k].0 = u;
            let core = self.product(&merged);
            return self.scale(coeff, core);
        }
        // √u² = u: even powers of a square root become powers of u, and odd
        // ones keep a single √u.
        if let Some(k) =
            merged.iter().position(|&(b, e)| e.abs() >= 2 && matches!(self.node(b), Node::Call(Func::Sqrt, _)))
        {
            let (b, e) = merged[k];
            let Node::Call(_, u) = *self.node(b) else { unreachable!() };
            let r = e % 2;
            merged[k] = (b, r);
            merged.push((u, (e - r) / 2));
            let core = self.product(&merged);
            return self.scale(coeff, core);
        }
        let core = match merged.as_slice() {
            [] => return self.num(coeff),
            [(b, 1)] => *b,
            _ => self.intern(Node::Mul(merged)),
        };
        if coeff == 1.0 {
            core
        } else {
            self.linear(0.0, &[(core, coeff)])
        }
    }

    pub fn mul(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.product(&[(a, 1), (b, 1)])
    }

    pub fn div(&mut self, a: ExprId, b: ExprId) -> ExprId {
        self.product(&[(a, 1), (b, -1)])
    }

    pub fn powi(&mut self, a: ExprId, n: i32) -> ExprId {
        if n == 0 {
            return self.one();
        }
        self.product(&[(a, n)])
    }

    /// Splits `a·t` with a negative numeric `a` into `(-1, -a·t)` so that
    /// odd and even functions see one canonical argument.
    fn odd_split(&mut self, x: ExprId) -> (f64, ExprId) {
        if let Node::Add(c, terms) = self.node(x) {
            let all_negative_lead = c.get() <= 0.0 && terms.first().is_some_and(|&(_, a)| a.get() < 0.0);
            if all_negative_lead {
                let neg = self.neg(x);
                return (-1.0, neg);
            }
        }
        (1.0, x)
    }

    pub fn sin(&mut self, x: ExprId) -> ExprId {
        if let Some(v) = self.as_const(x) {
            return self.num(v.sin());
        }
        let (sign, arg) = self.odd_split(x);
        let s = self.intern(Node::Call(Func::Sin, arg));
        self.scale(sign, s)
    }

    pub fn cos(&mut self, x: ExprId) -> ExprId {
        if let Some(v) = self.as_const(x) {
            return self.num(v.cos());
        }
        let (_, arg) = self.odd_split(x);
        self.intern(Node::Call(Func::Cos, arg))
    }

    pub fn sqrt(&mut self, x: ExprId) -> ExprId {
        if let Some(v) = self.as_const(x) {
            return self.num(v.sqrt());
        }
        // √(Π bᵢ^(2kᵢ)) = Π |bᵢ|^kᵢ (a spring along one coordinate: |d|).
        if let Node::Mul(fs) = self.node(x) {
            if fs.iter().all(|&(_, e)| e % 2 == 0) {
                let fs = fs.clone();
                let halves: Vec<(ExprId, i32)> = fs.iter().map(|&(b, e)| (self.abs(b), e / 2)).collect();
                return self.product(&halves);
            }
        }
        self.intern(Node::Call(Func::Sqrt, x))
    }

    pub fn call(&mut self, f: Func, x: ExprId) -> ExprId {
        match f {
            Func::Sin => self.sin(x),
            Func::Cos => self.cos(x),
            Func::Sqrt => self.sqrt(x),
            Func::Abs => self.abs(x),
        }
    }

    pub fn abs(&mut self, x: ExprId) -> ExprId {
        match self.node(x) {
            Node::Const(c) => {
                let v = c.get().abs();
                self.num(v)
            }
            Node::Call(Func::Abs | Func::Sqrt, _) => x,
            _ => {
                let (_, arg) = self.odd_split(x);
                self.intern(Node::Call(Func::Abs, arg))
            }
        }
    }

    /// An upper bound on the magnitudes met while evaluating `x`: every sum
    /// becomes the sum of its terms' magnitudes. A value small against its
    /// magnitude is zero to working precision (cancellation), which is how
    /// the runtime tells a singular Jacobian from a small one.
    pub fn magnitude(&mut self, x: ExprId) -> ExprId {
        self.magnitudes(&[x])[0]
    }

    /// [`ExprPool::magnitude`] of several roots, with one memo (shared
    /// subexpressions are bounded once).
    pub fn magnitudes(&mut self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut memo = std::collections::HashMap::new();
        for id in self.reachable_from(roots) {
            let m = match self.node(id).clone() {
                Node::Const(c) => self.num(c.get().abs()),
                Node::Sym(_) => self.abs(id),
                Node::Add(c, terms) => {
                    let mut parts = vec![(self.num(c.get().abs()), 1.0)];
                    parts.extend(terms.iter().map(|&(t, a)| (memo[&t], a.get().abs())));
                    self.linear(0.0, &parts)
                }
                Node::Mul(factors) => {
                    let fs: Vec<(ExprId, i32)> = factors.iter().map(|&(b, e)| (memo[&b], e)).collect();
                    self.product(&fs)
                }
                Node::Call(Func::Sqrt, _) | Node::Call(Func::Abs, _) => id,
                Node::Call(_, _) => self.abs(id),
            };
            memo.insert(id, m);
        }
        roots.iter().map(|r| memo[r]).collect()
    }

    /// The nodes reachable from `root`, in increasing id order (children
    /// before parents), found without recursion.
    pub fn reachable(&self, root: ExprId) -> Vec<ExprId> {
        self.reachable_from(&[root])
    }

    /// The nodes reachable from any of `roots`, in increasing id order.
    pub fn reachable_from(&self, roots: &[ExprId]) -> Vec<ExprId> {
        let mut seen = std::collections::HashSet::new();
        let mut stack = roots.to_vec();
        let mut out = Vec::new();
        while let Some(e) = stack.pop() {
            if !seen.insert(e) {
                continue;
            }
            out.push(e);
            self.for_each_child(e, |c| stack.push(c));
        }
        out.sort_unstable();
        out
    }

    /// Rebuilds `id` with some symbols replaced by expressions. The result is
    /// simplified again, so substituting constants folds what it can.
    pub fn substitute(&mut self, id: ExprId, map: &[(super::pool::SymId, ExprId)]) -> ExprId {
        let mut memo: std::collections::HashMap<ExprId, ExprId> = std::collections::HashMap::new();
        for e in self.reachable(id) {
            let r = match self.node(e).clone() {
                Node::Const(_) => e,
                Node::Sym(s) => map.iter().find(|(k, _)| *k == s).map_or(e, |&(_, v)| v),
                Node::Add(c, terms) => {
                    let new: Vec<(ExprId, f64)> = terms.iter().map(|&(t, a)| (memo[&t], a.get())).collect();
                    self.linear(c.get(), &new)
                }
                Node::Mul(factors) => {
                    let new: Vec<(ExprId, i32)> = factors.iter().map(|&(b, e)| (memo[&b], e)).collect();
                    self.product(&new)
                }
                Node::Call(f, a) => {
                    let a = memo[&a];
                    self.call(f, a)
                }
            };
            memo.insert(e, r);
        }
        memo[&id]
    }
}
