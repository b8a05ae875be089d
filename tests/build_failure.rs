//! Other crates using the generator: a bad model really fails `cargo build`
//! with its diagnostic, and a good one compiles against the runtime.

use std::path::Path;
use std::process::Command;

/// The build script another crate writes: every models/*.yaml through
/// spintol-codegen, diagnostics on standard error and exit 1.
const BUILD_RS: &str = r#"fn main() {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let files = spintol_codegen::model_files("models".as_ref()).unwrap();
    for f in &files { println!("cargo:rerun-if-changed={}", f.display()); }
    if let Err(d) = spintol_codegen::generate(&files, &out, &spintol_codegen::EmitOptions::default()) {
        eprintln!("{d}");
        std::process::exit(1);
    }
}
"#;

/// A scratch crate under the test target directory with `deps` as its
/// dependency sections, the build script above, one source file, and the
/// workspace's Cargo.lock (same resolution, so no registry is needed).
fn scratch_crate(name: &str, deps: &str, src: (&str, &str)) -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(dir.join("models"));
    std::fs::create_dir_all(dir.join("models")).unwrap();
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let toml =
        format!("[package]\nname = \"{name}\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n{deps}\n[workspace]\n");
    std::fs::write(dir.join("Cargo.toml"), toml).unwrap();
    std::fs::copy(root.join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    std::fs::write(dir.join("build.rs"), BUILD_RS).unwrap();
    std::fs::write(dir.join("src").join(src.0), src.1).unwrap();
    dir
}

/// `[build-dependencies]` on the generator, and optionally `[dependencies]` on the runtime.
fn deps(runtime: bool) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let codegen = format!(
        "[build-dependencies]\nspintol-codegen = {{ path = {:?} }}\n",
        root.join("codegen").display().to_string()
    );
    if runtime {
        format!(
            "[dependencies]\nspintol = {{ path = {:?}, default-features = false }}\n\n{codegen}",
            root.display().to_string()
        )
    } else {
        codegen
    }
}

/// Both scratch crates share one target directory, so the generator's
/// dependencies compile once.
fn scratch_target() -> std::path::PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join("scratch-target")
}

#[test]
fn cargo_build_shows_the_diagnostic_of_a_bad_model() {
    let tmp = scratch_crate("throwaway", &deps(false), ("lib.rs", ""));
    std::fs::write(tmp.join("models/bad.yaml"), "bodies:\n  bar: { mass: 1.0 }\njoints:\n  - { name: spin, type: revolute, parent: ground, child: barr, axis: [0, 0, 1], driven: true }\n").unwrap();

    let out = Command::new(env!("CARGO"))
        .args(["build", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", scratch_target())
        .output()
        .expect("run cargo");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a bad model must fail the build:\n{stderr}");
    assert!(
        stderr.contains("models/bad.yaml:4:58: error: unknown body `barr`"),
        "diagnostic missing from cargo's output:\n{stderr}"
    );
    assert!(stderr.contains("expected one of the bodies: bar"), "{stderr}");
    assert!(!stderr.contains("panicked"), "the build script must not panic:\n{stderr}");
}

/// Another crate compiles its own model with spintol-codegen in its build
/// script, links the runtime (without the command's dependencies) and gets
/// the same equilibrium as the compiled-in copy of that model.
#[test]
fn another_crate_compiles_a_model_against_the_runtime() {
    let main = r#"pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
fn main() {
    let eq = spintol::Study::new(models::hoop::Hoop, 6.0).equilibrium().unwrap();
    let by_name = with_model!("hoop", m => spintol::Study::new(m, 6.0).equilibrium().unwrap().z[0]).unwrap();
    println!("{:e} {:e}", eq.z[0], by_name);
}
"#;
    let tmp = scratch_crate("consumer", &deps(true), ("main.rs", main));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(root.join("models/bead_on_hoop.yaml"), tmp.join("models/hoop.yaml")).unwrap();
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", scratch_target())
        .output()
        .expect("run cargo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "consumer crate failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let ours = spintol::Study::new(spintol::models::bead_on_hoop::BeadOnHoop, 6.0).equilibrium().unwrap().z[0];
    let values: Vec<f64> = stdout.split_whitespace().map(|v| v.parse().unwrap()).collect();
    assert_eq!(values.len(), 2, "{stdout}");
    for v in values {
        assert!((v - ours).abs() <= 1e-14 * ours.abs(), "consumer {v} vs compiled-in {ours}");
    }
}
