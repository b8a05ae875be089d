//! Generates `spintol::models::*` from every models/*.yaml at build time
//! (feature `models`), and the hard-case models of tests/models/ as the
//! hidden module `spintol::test_models` (feature `test-models`, which
//! spintol's own tests turn on), and the same hard-case models with every
//! function that can be a tape written as one (`spintol::taped_models`,
//! same feature), which the tests compare with the straight-line code.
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
    let taped = models.clone().and_then(|o| {
        o.index_file("taped_models.rs")?
            .file_prefix("taped_")?
            .module_path("taped_models")?
            .dispatch_macro(Some("with_taped_model"))
            .map(|o| o.hidden(true).tape_above(Some(0)))
    });
    let (models, tests, taped) = match (models, tests, taped) {
        (Ok(m), Ok(t), Ok(p)) => (m, t, p),
        (Err(d), _, _) | (_, Err(d), _) | (_, _, Err(d)) => {
            eprintln!("{d}");
            std::process::exit(1);
        }
    };
    // Only what the features ask for: a crate that uses the library with
    // `default-features = false` compiles neither set.
    let wanted = |feature: &str| std::env::var_os(format!("CARGO_FEATURE_{feature}")).is_some();
    let sets =
        [(models, "models", "MODELS"), (tests, "tests/models", "TEST_MODELS"), (taped, "tests/models", "TEST_MODELS")];
    for (opts, dir, feature) in sets {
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
