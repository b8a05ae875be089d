//! The models of this crate, generated from models/*.yaml by build.rs:
//! `models::torsion_pendulum::TorsionPendulum` and its aliases
//! (`models::torsion_pendulum::Study`, `Equilibrium`, ...).

/// One module per models/NAME.yaml.
pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
