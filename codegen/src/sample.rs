//! The generator's one source of pseudo-random numbers: the configurations
//! at which its numeric checks (moving displacements, forces that act,
//! degenerate Jacobians) judge a model. Fixed seeds, so that a model gives
//! the same diagnostics on every build.

/// Uniform numbers in [0, 1) from a xorshift generator started at `seed`
/// (53 bits of each state).
pub fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
    move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    }
}
