#![warn(missing_docs)]
//! spintol: dynamic equilibria of mechanisms spinning at a constant rate Ω,
//! their exact sensitivities to design parameters, and what manufacturing
//! tolerances do to them.
//!
//! A mechanism is a YAML file. At build time the `spintol-codegen` crate
//! differentiates it symbolically into straight-line Rust: a unit struct per
//! model implementing [`Model`], whose functions are the residual
//! F(z; b, Ω) = [Π; Φᶜ] of the dynamic equilibrium (Π = ∂V_eff/∂q + Φ_qᵀλ with
//! the amended potential V_eff = V − T₀, Φᶜ the cut-joint constraints, z =
//! [q; λ]), its Jacobian and its first and second derivatives in the design
//! parameters b and in Ω. This crate solves F = 0, differentiates the
//! solution exactly, propagates tolerances and sweeps over Ω. The models of
//! `models/*.yaml` are compiled in as `spintol::models` (feature `models`,
//! on by default).
//!
//! # A study, by name
//!
//! ```
//! use spintol::models::governor::Governor;
//! use spintol::stats::monte_carlo::{McSettings, Sampler};
//! use spintol::sweep::SweepOptions;
//!
//! // The governor at Ω = 4 rad/s with the spring stiffness k ± 0.3 % (normal, T = 3σ).
//! let study = Governor::study(4.0).tolerance_percent("k", 0.3)?;
//! let eq = study.equilibrium()?;               // converged, or a typed error
//! let d = eq.value("d")?;                      // collar position, m
//! assert!(d > 0.1 && d < 0.2);
//! let dd_dk = study.sensitivities()?.d("d", "k")?; // exact ∂d/∂k, m/(N/m)
//! assert!(dd_dk < 0.0);
//! let sigma_d = study.propagate()?.response("d")?.sigma_first_order;
//! let mc = study.monte_carlo(&McSettings::new(2_000, 1, Sampler::Plain))?;
//! let m = mc.output("d")?;
//! assert!((m.sigma - sigma_d).abs() < 4.0 * m.sigma_standard_error);
//! // σ(d) along the branch from 1 to 12 rad/s.
//! let sweep = study.clone().at(1.0).sweep(12.0, &SweepOptions::grid(1.0).with_sigma())?;
//! assert_eq!(sweep.points.len(), 12);
//! # Ok::<(), spintol::Error>(())
//! ```
//!
//! Each generated module also names its sizes (`governor::Study`,
//! `governor::Equilibrium`, `governor::Sweep`, ...), so user code does not
//! write the const generic sizes `NZ`, `NP` of [`Model`]; results are read
//! by name (`eq.value`, `sens.d`, `stats.response`, `sweep.values`, ...).
//! Only the lower layers (a `Model` implemented by hand, generic functions
//! over models) name them.
//!
//! # Models in your own crate
//!
//! A crate with its own `models/*.yaml` depends on this crate with
//! `default-features = false` (the default `cli` feature only builds the
//! `spintol` command) and on `spintol-codegen` as a build dependency, and
//! compiles its models in `build.rs`:
//!
//! ```text
//! // build.rs
//! fn main() {
//!     if let Err(d) = spintol_codegen::EmitOptions::new().compile_models("models") {
//!         eprintln!("{d}"); // models/x.yaml:LINE:COL: error: ...
//!         std::process::exit(1);
//!     }
//! }
//!
//! // src/lib.rs: models/pendulum.yaml becomes models::pendulum::{Pendulum, Study, ...}
//! pub mod models {
//!     include!(concat!(env!("OUT_DIR"), "/models.rs"));
//! }
//! ```
//!
//! and checks each new model's generated derivatives with [`verify::check`]
//! in a test. `examples/consumer/` in the repository is such a crate; the
//! README has the Cargo.toml lines (including the build-script profile that
//! keeps generation fast).
//!
//! Invariant: the runtime never parses YAML.

// The front door: the modules below are the layers under it, hidden from
// the documentation; what a user touches is re-exported here (and the
// `bench`, `scalar`, `verify` and `models` modules are documented).
pub mod bench;
#[doc(hidden)]
pub mod design;
mod error;
mod kinds;
mod linalg;
#[doc(hidden)]
pub mod model;
pub mod scalar;
#[doc(hidden)]
pub mod sensitivity;
#[doc(hidden)]
pub mod solve;
#[doc(hidden)]
pub mod stats;
mod study;
#[doc(hidden)]
pub mod sweep;
#[doc(hidden)]
pub mod tape;
pub mod verify;
#[doc(hidden)]
pub mod vibration;

pub use design::{
    Adjusted, AllocateOptions, Allocated, Allocation, Cost, CurrentTolerances, Histogram, LeastSigma, PlaceOptions,
    Placement, Recomputed, SpecReport, SpeedKind, SpeedMoments, SpeedSamples, SpeedScatter, SpeedWindows,
    UnstableInWindow, MAX_SPEED_SAMPLES,
};
pub use error::{
    BranchLostReason, DesignPointFailure, Error, Infeasibility, NoDerivativeReason, NoModesReason, NonFiniteAt,
    NotRestReason, PlacementFailure, Result, ScanFailure, SpreadMeasure, ZeroSpeedFailure,
};
pub use kinds::StateClass;
pub use model::{
    CoordKind, Coordinate, DomainViolation, Model, ModelInfo, OpCount, Output, OutputSpec, Parameter, Response,
    ScalarResidual, ToleranceDistribution, ToleranceSpec,
};
pub use sensitivity::{SecondOrder, Sensitivities};
pub use solve::{Equilibrium, Settings, Stability, StabilityReport};
pub use stats::defects::{DefectRate, DesignParameter, Limit, SpecDefects};
pub use stats::global::{GlobalSensitivity, SobolIndex, SobolIndices, MAX_SOBOL_SAMPLES};
pub use stats::monte_carlo::{McOutput, McResult, McSettings, Progress, Sampler, SpecLimit};
pub use stats::propagate::{
    wilson_interval, Capability, Contribution, Propagation, ResponseStats, SpecCapability, SpecOutside,
};
pub use stats::reliability::{DesignPoint, ImportanceSampling, Sorm, MAX_IMPORTANCE_SAMPLES};
pub use stats::{sigmas_for, Tolerance, Tolerances};
pub use study::Study;
pub use sweep::critical::CriticalSearch;
pub use sweep::zero::{MinSigma, ZeroSearch, ZeroSpeed};
pub use sweep::{Bifurcation, BifurcationKind, Branch, BranchPoint, GridSkip, StopReason, Sweep, SweepOptions};
pub use vibration::{
    Campbell, CampbellPoint, Crossing, FrequencyMonteCarlo, LeastSigmaFrequency, ModalAnalysis, Mode, ModeKind,
    ModeSensitivity, Modes, UnlocatedCrossing, Whirl, C64,
};

/// The compiled-in models, one module per `models/NAME.yaml` (feature
/// `models`, on by default).
#[cfg(feature = "models")]
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}

/// Hard-case models for the test suite (`tests/models/*.yaml`): badly scaled,
/// imperfect bifurcations. Not part of the public API.
#[doc(hidden)]
#[cfg(feature = "test-models")]
pub mod test_models {
    include!(concat!(env!("OUT_DIR"), "/test_models.rs"));
}

/// The models of [`test_models`] with every function that can be a tape
/// generated as one (`tape_above = 0`), for the tests that compare tapes
/// with straight-line code. Not part of the public API.
#[doc(hidden)]
#[cfg(feature = "test-models")]
pub mod taped_models {
    include!(concat!(env!("OUT_DIR"), "/taped_models.rs"));
}
