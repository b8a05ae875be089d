#![warn(missing_docs)]
//! spintol: dynamic equilibria of mechanisms spinning at a constant rate Ω,
//! their exact sensitivities to design parameters, and what manufacturing
//! tolerances do to them.
//!
//! The models in `models/*.yaml` are differentiated symbolically at build time
//! (see the `spintol-codegen` crate) into [`models`]; everything else here is
//! generic over the [`Model`] trait they implement.
//!
//! ```
//! use spintol::models::governor::Governor;
//! use spintol::stats::{Tolerance, Tolerances, monte_carlo::{McSettings, Sampler}};
//! use spintol::{Study, Model};
//!
//! // The governor at Ω = 4 rad/s with the spring stiffness k ± 0.3 % (normal, 3σ).
//! let study = Study::new(Governor, 4.0)
//!     .tolerance("k", Tolerance::normal(0.003 * 1000.0))
//!     .unwrap();
//! let eq = study.equilibrium().unwrap();
//! let d = eq.z[0];                       // collar position, m
//! assert!(d > 0.1 && d < 0.2);
//! let stats = study.propagate().unwrap();
//! let sigma_d = stats.responses[0].sigma_first_order;
//! let mc = study.monte_carlo(&McSettings::new(2_000, 1, Sampler::Plain)).unwrap();
//! let mc_sigma = mc.outputs[0].sigma;
//! assert!((mc_sigma - sigma_d).abs() < 4.0 * mc.outputs[0].sigma_standard_error);
//! ```
//!
//! Invariant: the runtime never parses YAML.

pub mod error;
pub mod linalg;
pub mod model;
pub mod sensitivity;
pub mod solve;
pub mod stats;
mod study;
pub mod sweep;
pub mod verify;

pub use error::{Error, Result};
pub use model::{CoordKind, Coordinate, Model, OpCount, Parameter, ToleranceDistribution, ToleranceSpec};
pub use study::Study;

/// The compiled-in models, one module per `models/NAME.yaml`.
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}

/// Hard-case models for the test suite (`tests/models/*.yaml`): badly scaled,
/// imperfect bifurcations. Not part of the public API.
#[doc(hidden)]
pub mod test_models {
    include!(concat!(env!("OUT_DIR"), "/test_models.rs"));
}
