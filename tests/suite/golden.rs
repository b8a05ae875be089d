//! Golden values: every generated function of every generated model
//! (models/ and tests/models/, through the generated name lists) at fixed
//! points, to 1e-13 relative, one file per model in tests/golden/. Any
//! generator change that alters a value fails here; regenerating the files
//! (`SPINTOL_BLESS=1 cargo test --test suite golden`) is a deliberate, reviewed
//! act. The values come from the library's `spintol::verify::golden_values`.

use spintol::verify::{compare_golden, golden_values};

fn check(name: &str, now: String) {
    let path = format!("{}/tests/golden/{name}.txt", env!("CARGO_MANIFEST_DIR"));
    if std::env::var_os("SPINTOL_BLESS").is_some() {
        std::fs::write(&path, &now).expect("write golden file");
        return;
    }
    let golden = std::fs::read_to_string(&path).unwrap_or_else(|_| {
        panic!("{path} is missing: a new model? bless it with SPINTOL_BLESS=1 cargo test --test suite golden")
    });
    let c = compare_golden(&golden, &now, 1e-13);
    assert!(c.passed(), "{name}: {} of {} values differ:\n{}", c.mismatches.len(), c.compared, c.mismatches.join("\n"));
    assert!(c.compared > 0);
}

#[test]
fn generated_functions_match_golden_values() {
    for name in spintol::models::NAMES {
        check(name, spintol::with_model!(*name, m => golden_values(&m)).expect("a listed model"));
    }
    for name in spintol::test_models::NAMES {
        check(&format!("test_{name}"), spintol::with_test_model!(*name, m => golden_values(&m)).expect("listed"));
    }
}
