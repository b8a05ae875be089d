//! Small vibrations about a dynamic equilibrium (SPEC §9): modes,
//! the complete stability verdict, and the exact derivatives of the
//! frequencies.

pub mod analysis;
pub mod campbell;
pub mod derivatives;
pub mod modes;

pub use analysis::{analyse, frequency_monte_carlo, FrequencyMonteCarlo, ModalAnalysis, MAX_FREQUENCY_SAMPLES};
pub use campbell::{campbell, Campbell, CampbellPoint, Crossing, LeastSigmaFrequency, UnlocatedCrossing};
pub use derivatives::{mode_sensitivities, ModeSensitivity};
pub use modes::{decide_at, kinetic_matrices, modes, modes_at, Mode, ModeKind, Modes, Whirl, C64};
