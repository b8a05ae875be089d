//! Compiles every models/*.yaml into `$OUT_DIR/models.rs` (included by
//! src/lib.rs). A bad model file fails the build with
//! `models/NAME.yaml:LINE:COL: error: ...`.
fn main() {
    if let Err(diagnostics) = spintol_codegen::EmitOptions::new().compile_models("models") {
        eprintln!("{diagnostics}");
        std::process::exit(1);
    }
}
