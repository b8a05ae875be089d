//! Generates `spintol::models::*` from every models/*.yaml at build time,
//! and the hard-case models of tests/models/ as the hidden module
//! `spintol::test_models`.
use spintol_codegen::EmitOptions;
use std::path::{Path, PathBuf};

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let Some(out) = std::env::var_os("OUT_DIR").map(PathBuf::from) else {
        eprintln!("error: OUT_DIR is not set; run through cargo");
        std::process::exit(1);
    };
    let models = EmitOptions { runtime_path: "crate".to_string(), ..EmitOptions::default() };
    generate(Path::new("models"), &out, &models);
    let tests = EmitOptions {
        runtime_path: "crate".to_string(),
        index_file: "test_models.rs".to_string(),
        file_prefix: "test_".to_string(),
        module_path: "test_models".to_string(),
        dispatch_macro: None,
        ..EmitOptions::default()
    };
    generate(Path::new("tests/models"), &out, &tests);
}

fn generate(dir: &Path, out: &Path, opts: &EmitOptions) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let files = match spintol_codegen::model_files(dir) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot list {}: {e}", dir.display());
            std::process::exit(1);
        }
    };
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    if let Err(diags) = spintol_codegen::generate(&files, out, opts) {
        // Cargo shows a failing build script's stderr; the first line of each
        // diagnostic is `models/x.yaml:LINE:COL: error: ...`.
        eprintln!("{diags}");
        std::process::exit(1);
    }
}
