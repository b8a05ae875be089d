//! Generates `spintol::models::*` from every models/*.yaml at build time.
use std::path::{Path, PathBuf};

fn main() {
    let dir = Path::new("models");
    println!("cargo:rerun-if-changed=models");
    println!("cargo:rerun-if-changed=build.rs");
    let files = match spintol_codegen::model_files(dir) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot list models/: {e}");
            std::process::exit(1);
        }
    };
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let Some(out) = std::env::var_os("OUT_DIR").map(PathBuf::from) else {
        eprintln!("error: OUT_DIR is not set; run through cargo");
        std::process::exit(1);
    };
    let opts = spintol_codegen::EmitOptions { runtime_path: "crate".to_string() };
    if let Err(diags) = spintol_codegen::generate(&files, &out, &opts) {
        // Cargo shows a failing build script's stderr; the first line of each
        // diagnostic is `models/x.yaml:LINE:COL: error: ...`.
        eprintln!("{diags}");
        std::process::exit(1);
    }
}
