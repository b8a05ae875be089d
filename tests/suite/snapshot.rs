//! A snapshot of one generated source file (the governor's, generated with
//! the options of spintol's own build script), so that any change of the
//! generator's output shows in review as a diff of
//! tests/snapshots/governor.rs. Regenerate it deliberately with
//! `SPINTOL_BLESS=1 cargo test --test suite snapshot`.

#[test]
fn governor_source_matches_its_snapshot() {
    let root = env!("CARGO_MANIFEST_DIR");
    let yaml = std::fs::read_to_string(format!("{root}/models/governor.yaml")).expect("models/governor.yaml");
    let opts = spintol_codegen::EmitOptions::new().runtime_path("crate").expect("a valid path");
    let m = spintol_codegen::generate_model("models/governor.yaml", &yaml, &opts).expect("the governor generates");
    let path = format!("{root}/tests/snapshots/governor.rs");
    if std::env::var_os("SPINTOL_BLESS").is_some() {
        std::fs::write(&path, &m.source).expect("write the snapshot");
        return;
    }
    let snap = std::fs::read_to_string(&path).expect("tests/snapshots/governor.rs (SPINTOL_BLESS=1 creates it)");
    if snap != m.source {
        let (a, b): (Vec<&str>, Vec<&str>) = (snap.lines().collect(), m.source.lines().collect());
        let first = a.iter().zip(&b).position(|(x, y)| x != y).unwrap_or(a.len().min(b.len()));
        panic!(
            "the generated governor source differs from tests/snapshots/governor.rs from line {}:\n  snapshot: {}\n  now:      {}\n(review the change, then SPINTOL_BLESS=1 cargo test --test suite snapshot)",
            first + 1,
            a.get(first).unwrap_or(&"<end>"),
            b.get(first).unwrap_or(&"<end>")
        );
    }
}
