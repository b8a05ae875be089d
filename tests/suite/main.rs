//! spintol's integration tests, as one test binary: each file of this
//! directory is a module (its tests are `suite::FILE::NAME`, so
//! `cargo test --test suite golden` runs tests/suite/golden.rs). One binary
//! links the library once and instantiates its generic code once per model,
//! where nineteen binaries did each (issue 21: build and test time).

#[path = "../support/cli.rs"]
mod cli_support;
#[path = "../common/mod.rs"]
mod common;

mod bad_models;
mod build_failure;
mod cli;
mod cli_design;
mod closed_form;
mod defects;
mod derivatives;
mod design;
mod dual;
mod front_door;
mod golden;
mod gyroscope;
mod hard_cases;
mod outputs;
mod properties;
mod recipes;
mod runtime;
mod second_round;
mod snapshot;
mod sweeps;
mod tape;
mod trust;
mod vibration;
