//! The one configuration of every property test (tests/suite/properties.rs,
//! codegen/tests/suite/fuzz.rs, codegen/tests/suite/random_mechanisms.rs), included by
//! path.

use proptest::test_runner::{Config as ProptestConfig, RngSeed};

/// The number of cases: the environment variable `var` if set to a number,
/// else `default`.
pub fn cases(var: &str, default: u32) -> u32 {
    std::env::var(var).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// `cases` cases with a fixed seed, so that `cargo test` is reproducible
/// (or `SPINTOL_PROPTEST_SEED`: a number, or `random` for a fresh one; the
/// seed used is printed, and shown with a failure), without failure files.
pub fn config(cases: u32) -> ProptestConfig {
    let seed = match std::env::var("SPINTOL_PROPTEST_SEED").as_deref() {
        Err(_) => 20261214,
        Ok("random") => {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(1, |d| d.as_nanos() as u64)
        }
        Ok(v) => v.parse().expect("SPINTOL_PROPTEST_SEED is a number or `random`"),
    };
    eprintln!("SPINTOL_PROPTEST_SEED={seed}");
    ProptestConfig { cases, rng_seed: RngSeed::Fixed(seed), failure_persistence: None, ..ProptestConfig::default() }
}
