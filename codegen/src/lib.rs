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
pub use emit::code::OpCount;
pub use emit::{EmitOptions, GeneratedModule};

use std::path::{Path, PathBuf};

/// The `*.yaml` and `*.yml` files of a directory, sorted by path.
pub fn model_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
        .collect();
    files.sort();
    Ok(files)
}

/// Checks and generates one model from its source text. `file` is the name
/// used in diagnostics and in the generated header.
///
/// Every input gives generated code or diagnostics, never a panic, in time
/// and memory bounded by the limits of docs/models.md, among them: 4 MiB of
/// source, 10 000 bytes and 64 levels of nesting per formula, and 2 000 000
/// expression nodes per model. A model past a limit is a diagnostic at its
/// place.
pub fn generate_model(file: &str, source: &str, opts: &EmitOptions) -> Result<GeneratedModule, Vec<Diagnostic>> {
    let stem = input::module_name(file).map_err(|d| vec![d])?;
    if source.len() > input::MAX_FILE_BYTES {
        return Err(vec![input::text(file, source.as_bytes()).expect_err("too large")]);
    }
    // Lines as YAML counts them first, so that every position agrees.
    let source = input::normalize_line_breaks(source.strip_prefix('\u{feff}').unwrap_or(source));
    input::check_text(file, &source).map_err(|d| vec![d])?;
    let clock = std::time::Instant::now();
    let mut model = schema::validate(file, &source, &stem)?;
    let validated = clock.elapsed();
    let clock = std::time::Instant::now();
    // The same model derived in forward mode with full flattening, within a
    // budget: on small models some of its functions are shorter.
    let alt_model = opts.alternative_forms.then(|| model.clone());
    let eqs = mechanics::equations(&mut model, mechanics::Mode::Reverse)?;
    let small = model.pool.len() <= emit::ALTERNATIVE_MAX_NODES;
    let alt = alt_model.filter(|_| small).and_then(|mut m| {
        m.pool.set_flattening(usize::MAX, usize::MAX);
        m.pool.set_work_limit(m.pool.work() + emit::FORWARD_BUDGET);
        mechanics::equations(&mut m, mechanics::Mode::Forward).ok().map(|e| (m, e))
    });
    let derived = clock.elapsed();
    let mut m = emit::module(&mut model, &eqs, alt, opts).map_err(|d| vec![d])?;
    m.timings.splice(0..0, [("validate", validated), ("equations", derived)]);
    Ok(m)
}

/// Reads a model file as text, with a diagnostic (at the offending line and
/// column) for a file that cannot be read, is too large, is not UTF-8 or
/// holds control characters.
pub fn read_model(path: &Path) -> Result<String, Diagnostic> {
    let display = display_path(path);
    let bytes =
        std::fs::read(path).map_err(|e| Diagnostic::new(&display, 1, 1, format!("cannot read model file: {e}")))?;
    input::text(&display, &bytes)
}

/// Checks one model without emitting code (what the bad-model tests call).
pub fn check_model(file: &str, source: &str) -> Result<(), Vec<Diagnostic>> {
    generate_model(file, source, &EmitOptions::default()).map(|_| ())
}

/// What [`generate`] did.
pub struct Report {
    /// Every generated model, in the order of the input files.
    pub modules: Vec<GeneratedModule>,
    /// Files whose content changed and were rewritten.
    pub written: Vec<PathBuf>,
}

/// Generates every model into `out_dir` (`PREFIXNAME.rs` per model and the
/// index file of the options), collecting the diagnostics of all files. A file is written
/// only when its content changes, so unchanged models do not recompile.
pub fn generate(files: &[PathBuf], out_dir: &Path, opts: &EmitOptions) -> Result<Report, Diagnostics> {
    let mut modules: Vec<GeneratedModule> = Vec::new();
    let mut diags = Vec::new();
    for path in files {
        let display = display_path(path);
        match read_model(path) {
            Ok(source) => match generate_model(&display, &source, opts) {
                Ok(m) => {
                    // `x.yaml` and `x.yml` would both be module `x`.
                    if let Some(first) = modules.iter().find(|o| o.name == m.name) {
                        diags.push(Diagnostic::new(
                            &display,
                            1,
                            1,
                            format!(
                                "model `{}` is also defined by {}, expected one file per model name",
                                m.name, first.file
                            ),
                        ));
                    } else {
                        modules.push(m);
                    }
                }
                Err(d) => diags.extend(d),
            },
            Err(d) => diags.push(d),
        }
    }
    // A model's generated file must not be the index file.
    for m in &modules {
        if format!("{}{}.rs", opts.file_prefix, m.name) == opts.index_file {
            diags.push(Diagnostic::new(
                &m.file,
                1,
                1,
                format!(
                    "model `{}` would be generated into `{}`, the index file; expected another model name, file prefix or index file",
                    m.name, opts.index_file
                ),
            ));
        }
    }
    if !diags.is_empty() {
        return Err(Diagnostics(diags).sorted());
    }
    let mut written = Vec::new();
    let mut write = |name: &str, content: &str| -> Result<(), Diagnostics> {
        let path = out_dir.join(name);
        if std::fs::read_to_string(&path).ok().as_deref() != Some(content) {
            std::fs::write(&path, content).map_err(|e| {
                Diagnostics(vec![Diagnostic::new(
                    &path.display().to_string(),
                    1,
                    1,
                    format!("cannot write generated file: {e}"),
                )])
            })?;
            written.push(path);
        }
        Ok(())
    };
    for m in &modules {
        write(&format!("{}{}.rs", opts.file_prefix, m.name), &m.source)?;
    }
    write(&opts.index_file, &emit::index(&modules, opts))?;
    Ok(Report { modules, written })
}

/// `models/x.yaml` relative to the current directory when possible.
fn display_path(path: &Path) -> String {
    let cwd = std::env::current_dir().ok();
    let rel = cwd.as_ref().and_then(|c| path.strip_prefix(c).ok()).unwrap_or(path);
    rel.display().to_string()
}
