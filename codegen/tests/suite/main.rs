//! The generator's integration tests as one binary (each file of this
//! directory is a module: `cargo test -p spintol-codegen --test suite fuzz`
//! runs tests/suite/fuzz.rs): one link instead of four, and the long ones
//! (random mechanisms, fuzzing, scaling) share the two cores instead of
//! running one after another (issue 21).

#[path = "../../../examples/chain.rs"]
#[allow(dead_code)]
mod chain;
mod interp;
#[path = "../../../tests/support/proptest_config.rs"]
mod proptest_config;
#[path = "../../../tests/support/random_mechanism.rs"]
mod random_mechanism;

mod fuzz;
mod random_mechanisms;
mod rates;
mod scaling;
