//! Numeric evaluation of pool nodes, used by the generator's own checks
//! (cyclic coordinates, nominal-value validation) and by tests.

use super::pool::{ExprId, ExprPool, Func, Node};

/// Evaluates every node up to and including the largest of `roots` with the
/// given symbol values (indexed by symbol id) and returns the roots' values.
pub fn eval_all(pool: &ExprPool, roots: &[ExprId], symbols: &[f64]) -> Vec<f64> {
    let Some(max) = roots.iter().max() else {
        return Vec::new();
    };
    let mut vals = vec![0.0_f64; max.0 as usize + 1];
    for i in 0..vals.len() {
        vals[i] = match pool.node(ExprId(i as u32)) {
            Node::Const(c) => c.get(),
            Node::Sym(s) => symbols.get(s.0 as usize).copied().unwrap_or(f64::NAN),
            Node::Add(c, terms) => terms.iter().fold(c.get(), |acc, &(t, a)| acc + a.get() * vals[t.0 as usize]),
            Node::Mul(factors) => factors.iter().fold(1.0, |acc, &(b, e)| acc * vals[b.0 as usize].powi(e)),
            Node::Call(f, a) => {
                let x = vals[a.0 as usize];
                match f {
                    Func::Sin => x.sin(),
                    Func::Cos => x.cos(),
                    Func::Sqrt => x.sqrt(),
                    Func::Abs => x.abs(),
                }
            }
        };
    }
    roots.iter().map(|r| vals[r.0 as usize]).collect()
}

impl ExprPool {
    /// Value of one expression.
    pub fn eval(&self, id: ExprId, symbols: &[f64]) -> f64 {
        eval_all(self, &[id], symbols)[0]
    }
}
