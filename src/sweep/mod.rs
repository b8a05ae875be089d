//! Sweeps over the spin rate Ω: branch continuation ([`continuation`]),
//! bifurcation location, classification and branch switching
//! ([`bifurcation`]), critical speeds from the linearized problem
//! ([`critical`]), and zero-sensitivity speeds ([`zero`]).

mod arclength;
pub mod bifurcation;
pub mod continuation;
pub mod critical;
pub mod follow;
pub mod natural;
pub mod zero;

pub use bifurcation::{Bifurcation, BifurcationKind};
pub use continuation::{Branch, BranchPoint, ContinuationSettings, Direction, GridSkip, StopReason};
pub use follow::{sweep, Sweep, SweepOptions};
