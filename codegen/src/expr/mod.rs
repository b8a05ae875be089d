//! The expression pool: a hash-consed DAG of scalar expressions in an arena.
//!
//! Every node lives in [`ExprPool`] and is named by an [`ExprId`]; a node's
//! children always have smaller ids than the node itself (as in egg's
//! `RecExpr`), so a forward pass over ids is a topological order. Because
//! constructors hash-cons, structurally equal subexpressions share one id:
//! common subexpressions are shared by construction.
//!
//! The canonical form, kept by the constructors in `build.rs`:
//! - a sum is `c + Σ aᵢ·tᵢ` with distinct, non-constant terms tᵢ sorted by id
//!   and non-zero coefficients aᵢ (like terms combined, `x − x = 0`); a term
//!   is a sum only if that sum has more terms than the pool flattens
//!   (`ExprPool::set_flattening`; by default every sum of two or more terms
//!   stays one shared term of its users);
//! - a product is `Π fᵢ^eᵢ` with distinct, non-constant bases sorted by id
//!   and non-zero integer exponents (`x/x = 1`, `x·x = x²`), a base being a
//!   product only if it has more than 16 factors (by default); a numeric
//!   factor never sits inside a product, it becomes the coefficient of a
//!   one-term sum;
//! - `sin`, `cos`, `sqrt` and `abs` of one argument (`√(x²) = |x|`).

pub mod build;
mod diff;
mod eval;
mod pool;

pub use eval::eval_all;
pub use pool::{ExprId, ExprPool, Func, Node, Num, SymId, DEFAULT_NODE_LIMIT, DEFAULT_WORK_LIMIT};

#[cfg(test)]
mod tests;
