//! The exact-derivative check and golden values of this crate's model, as
//! any downstream crate writes them: spintol's own library calls.

use spintol::verify::{check, compare_golden, golden_values, VerifySettings};
use spintol_consumer::models::torsion_pendulum::TorsionPendulum;

#[test]
fn generated_derivatives_are_exact() {
    let report = check(&TorsionPendulum, &VerifySettings::default()).unwrap();
    assert!(report.passed(), "{report}");
}

#[test]
fn generated_values_match_golden() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/torsion_pendulum.txt");
    let now = golden_values(&TorsionPendulum);
    if std::env::var_os("SPINTOL_BLESS").is_some() {
        std::fs::write(path, &now).unwrap();
    }
    let c = compare_golden(&std::fs::read_to_string(path).unwrap(), &now, 1e-13);
    assert!(c.passed(), "{:?}", c.mismatches);
}
