//! The operation count of a generated function. This one file defines
//! `OpCount` for both crates: the generator counts with it, and the runtime
//! (which cannot depend on its own build dependency) includes the same file
//! for the `Model::OPS` table of generated code.

/// Floating-point operations of a generated function, as emitted (a `powi(n)`
/// counts as n − 1 multiplications, a `sin_cos` as one trig call).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct OpCount {
    /// Additions and subtractions (a sum of n terms, its constant included,
    /// counts n − 1; a lone negation counts nothing), and `abs` calls.
    pub add: u32,
    /// Multiplications: by coefficients, between factors, and n − 1 for each
    /// `powi(n)`.
    pub mul: u32,
    /// Divisions (one per product with a denominator).
    pub div: u32,
    /// Square roots.
    pub sqrt: u32,
    /// Calls of `sin`, `cos` or `sin_cos` (one per `sin_cos`).
    pub trig: u32,
}

impl OpCount {
    /// All operations: `add + mul + div + sqrt + trig`.
    pub fn total(&self) -> u32 {
        self.add + self.mul + self.div + self.sqrt + self.trig
    }
}
