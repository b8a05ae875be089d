//! The pipeline: model files in, generated modules (or diagnostics) out.
//! Reads and checks each file, validates it, derives its equations and has
//! [`emit`] write the code.

use crate::diag::{Diagnostic, Diagnostics};
use crate::emit::{self, GeneratedModule};
use crate::options::EmitOptions;
use crate::{input, mechanics, schema};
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

/// Checks one model: every stage of [`generate_model`] that can refuse a
/// model, the code discarded (what the bad-model tests call). The code is
/// not assembled and formatted as text: that is a third of the generation
/// time, and it fails only on an internal error of the generator (which
/// [`generate_model`] reports).
pub fn check_model(file: &str, source: &str) -> Result<(), Vec<Diagnostic>> {
    let opts = EmitOptions { render: false, ..EmitOptions::default() };
    generate_model(file, source, &opts).map(|_| ())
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

impl EmitOptions {
    /// What a build script calls: generates every model file in `dir`
    /// (`*.yaml`, `*.yml`) into `$OUT_DIR`, printing the
    /// `cargo:rerun-if-changed` lines for the directory and each file. Any
    /// problem, including a missing `OUT_DIR`, is a diagnostic.
    pub fn compile_models(&self, dir: impl AsRef<std::path::Path>) -> Result<Report, Diagnostics> {
        let dir = dir.as_ref();
        let one = |msg: String| Diagnostics(vec![Diagnostic::new(&dir.display().to_string(), 1, 1, msg)]);
        let out = std::env::var_os("OUT_DIR")
            .map(std::path::PathBuf::from)
            .ok_or_else(|| one("OUT_DIR is not set: compile_models runs in a build script, through cargo".into()))?;
        println!("cargo:rerun-if-changed={}", dir.display());
        let files = model_files(dir).map_err(|e| one(format!("cannot list model files: {e}")))?;
        if files.is_empty() {
            println!("cargo:warning=no model files (*.yaml, *.yml) in {}: the models module is empty", dir.display());
        }
        for f in &files {
            println!("cargo:rerun-if-changed={}", f.display());
        }
        generate(&files, &out, self)
    }
}
