#![warn(missing_docs)]
//! spintol-codegen: the build-time half of spintol.
//!
//! A YAML mechanism description goes in; straight-line Rust comes out (or a
//! list of diagnostics with file, line and column). With the free
//! coordinates q, one Lagrange multiplier λ per constraint equation,
//! z = [q; λ], the design parameters b and the spin rate Ω, the generated
//! code evaluates the dynamic equilibrium residual
//!
//! ```text
//! F(z; b, Ω) = [Π; Φᶜ],   Π = ∂V_eff/∂q + Φᶜ_qᵀ λ,   V_eff = V − T₀,
//! ```
//!
//! where V is the potential energy (gravity and springs), T₀ the kinetic
//! energy at q̇ = 0 with the driven coordinates turning at Ω, and Φᶜ(q; b)
//! the closure constraints. It also evaluates the Jacobian ∂F/∂z and the
//! first and second derivatives of F in z, b and Ω, all exact. Each model
//! becomes one module holding a unit struct that implements the runtime's
//! `spintol::Model` trait on fixed-size arrays.
//!
//! The stages are: parse the YAML into a tree that keeps every position,
//! validate it, build poses, energies, Π and Φᶜ as expressions in a
//! hash-consed arena, differentiate them symbolically, and [`emit`] the
//! result (quote! → syn → prettyplease). Model files and their limits are
//! described in the repository's docs/models.md.
//!
//! A build script uses it like this:
//!
//! ```no_run
//! // Generated code names the runtime `::spintol`; every `models/*.yaml`
//! // (and `*.yml`) becomes `$OUT_DIR/NAME.rs`, declared by `$OUT_DIR/models.rs`.
//! if let Err(diags) = spintol_codegen::EmitOptions::new().compile_models("models") {
//!     // One `models/x.yaml:LINE:COL: error: ...` line per problem, each
//!     // followed by its source line with a caret (and a hint where there is
//!     // one), then the count of errors.
//!     eprintln!("{diags}");
//!     std::process::exit(1);
//! }
//! ```
//!
//! and the crate includes the index with
//! `pub mod models { include!(concat!(env!("OUT_DIR"), "/models.rs")); }`.
//! [`generate`] and [`generate_model`] are the same without Cargo: files to a
//! directory, or one model's text to its source in memory.
//!
//! Invariant: this crate never depends on nalgebra or rand.

pub mod diag;
pub mod emit;
mod opcount;
mod options;
mod pipeline;
mod sample;
mod tape_format;
// Internals exposed for the generator's own tests and examples, not a stable API.
#[doc(hidden)]
pub mod expr;
// Internals exposed for the generator's own tests and examples, not a stable API.
#[doc(hidden)]
pub mod input;
// Internals exposed for the generator's own tests and examples, not a stable API.
#[doc(hidden)]
pub mod mechanics;
// Internals exposed for the generator's own tests and examples, not a stable API.
// Its module docs link to its own (hidden, so unrendered) items for readers of
// the source; rustdoc would report those links as broken.
#[doc(hidden)]
#[allow(rustdoc::broken_intra_doc_links)]
pub mod schema;

pub use diag::{Diagnostic, Diagnostics};
pub use emit::GeneratedModule;
pub use opcount::OpCount;
pub use options::{EmitOptions, DEFAULT_TAPE_ABOVE};
pub use pipeline::{check_model, generate, generate_model, model_files, read_model, Report};
