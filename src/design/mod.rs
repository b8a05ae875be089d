//! Robust design: choosing the design so that tolerances matter less.
//!
//! - `place`: the value of design parameters P at which ∂Y/∂B = 0 at a
//!   given speed, so that the tolerance on B does not act on the output Y
//!   to first order where the machine runs (Newton on ∂Y/∂B with the exact
//!   ∂²Y/∂B∂P; bracketing over a range when one is given; for several
//!   adjusted parameters the least relative change).
//! - `allocate`: the loosest tolerances that keep Y within ±T_Y at a
//!   reliability, minimising a cost model Σ (A_i + B_i / T_i^k_i), by
//!   Lagrange multipliers in closed form for given multiplier (statistical,
//!   root-sum-square, or worst case), with bounds per parameter, and
//!   iterated on the second-order σ when the first order misses the spec.
//! - [`zero_speed_gradient`] and [`critical_speed_gradient`]: how the
//!   derived speeds move with every parameter (implicit function theorem
//!   on ∂Y/∂B(Ω₀; b) = 0; the derivative of the crossing of a simple zero
//!   eigenvalue of the KKT matrix for a critical speed), hence their σ under
//!   the tolerances ([`speed_sigma`]).
//!
//! All derivatives come from the generated functions, none from differences.

mod allocate;
mod place;
mod speeds;

pub use allocate::*;
pub use place::*;
pub use speeds::*;
