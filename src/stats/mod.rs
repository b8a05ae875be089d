//! Tolerances and their statistics: tolerance specifications, the
//! covariance of the parameters, first- and second-order propagation
//! ([`propagate`]) and Monte Carlo ([`monte_carlo`]).
//!
//! A tolerance ±T on a parameter b_k with nominal b̄_k is a distribution
//! around b̄_k: normal with ±T covering a stated fraction of the parts
//! (σ = T/3 at the conventional 99.73 %, so Var = T²/9), or uniform on
//! [b̄_k − T, b̄_k + T] (Var = T²/3). Correlated parameters have
//! Cov(b_k, b_l) = ρ_kl σ_k σ_l.

pub mod defects;
pub mod global;
pub mod monte_carlo;
pub mod propagate;
pub mod reliability;
pub(crate) mod sobol;
pub(crate) mod streaming;
pub(crate) mod tolerances;

pub use tolerances::{normal_coverage, probit, sigmas_for, NormalMap, Standardized, Tolerance, Tolerances};
