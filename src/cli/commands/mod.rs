//! The subcommands, one file each, each generic over the generated models
//! (dispatched by name with `with_model!`). Each calls the library, builds
//! one typed result ([`super::json`]) and prints it as JSON or as tables.

pub mod allocate;
pub mod campbell;
pub mod critical;
pub mod defects;
pub mod least_sigma;
pub mod models;
pub mod modes;
pub mod place;
pub mod scatter;
pub mod sobol;
pub mod solve;
pub mod sweep;
pub mod tolerance;
pub mod verify;
pub mod zero;
