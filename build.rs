//! Generates `spintol::models::*` from every models/*.yaml at build time
//! (feature `models`), and the hard-case models of tests/models/ as the
//! hidden module `spintol::test_models` (feature `test-models`, which
//! spintol's own tests turn on).
use spintol_codegen::EmitOptions;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    let models = EmitOptions::new().runtime_path("crate");
    let tests = models.clone().and_then(|o| {
        o.index_file("test_models.rs")?
            .file_prefix("test_")?
            .module_path("test_models")?
            .dispatch_macro(Some("with_test_model"))
            .map(|o| o.hidden(true))
    });
    let (models, tests) = match (models, tests) {
        (Ok(m), Ok(t)) => (m, t),
        (Err(d), _) | (_, Err(d)) => {
            eprintln!("{d}");
            std::process::exit(1);
        }
    };
    // Only what the features ask for: a crate that uses the library with
    // `default-features = false` compiles neither set.
    let wanted = |feature: &str| std::env::var_os(format!("CARGO_FEATURE_{feature}")).is_some();
    for (opts, dir, feature) in [(models, "models", "MODELS"), (tests, "tests/models", "TEST_MODELS")] {
        if !wanted(feature) {
            continue;
        }
        // Cargo shows a failing build script's stderr; the first line of
        // each diagnostic is `models/x.yaml:LINE:COL: error: ...`.
        if let Err(diags) = opts.compile_models(dir) {
            eprintln!("{diags}");
            std::process::exit(1);
        }
    }
}
