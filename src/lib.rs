//! spintol: dynamic equilibria of mechanisms spinning at a constant rate Ω,
//! their exact sensitivities to design parameters, and what manufacturing
//! tolerances do to them.
//!
//! The models in `models/*.yaml` are differentiated symbolically at build time
//! (see the `spintol-codegen` crate) into [`models`]; everything else here is
//! generic over the [`Model`] trait they implement.
//!
//! Invariant: the runtime never parses YAML.

pub mod model;

pub use model::{CoordKind, Coordinate, Model, OpCount, Parameter, ToleranceDistribution, ToleranceSpec};

/// The compiled-in models, one module per `models/NAME.yaml`.
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
