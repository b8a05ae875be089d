//! A bad model really fails `cargo build`, and the diagnostic reaches the
//! user: builds a throwaway crate whose build script calls spintol-codegen
//! exactly as ours does.

use std::path::Path;
use std::process::Command;

#[test]
fn cargo_build_shows_the_diagnostic_of_a_bad_model() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("throwaway");
    let _ = std::fs::remove_dir_all(tmp.join("models"));
    std::fs::create_dir_all(tmp.join("models")).unwrap();
    std::fs::create_dir_all(tmp.join("src")).unwrap();
    let codegen = root.join("codegen");
    std::fs::write(
        tmp.join("Cargo.toml"),
        format!(
            "[package]\nname = \"throwaway\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n[build-dependencies]\nspintol-codegen = {{ path = {:?} }}\n\n[workspace]\n",
            codegen.display().to_string()
        ),
    )
    .unwrap();
    // Same resolution as the workspace, so that no registry is needed.
    std::fs::copy(root.join("Cargo.lock"), tmp.join("Cargo.lock")).unwrap();
    std::fs::write(tmp.join("src/lib.rs"), "").unwrap();
    std::fs::write(tmp.join("build.rs"), std::fs::read_to_string(root.join("build.rs")).unwrap()).unwrap();
    std::fs::write(tmp.join("models/bad.yaml"), "bodies:\n  bar: { mass: 1.0 }\njoints:\n  - { name: spin, type: revolute, parent: ground, child: barr, axis: [0, 0, 1], driven: true }\n").unwrap();

    let out = Command::new(env!("CARGO"))
        .args(["build", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", tmp.join("target"))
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
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR")).join("consumer");
    let _ = std::fs::remove_dir_all(tmp.join("models"));
    std::fs::create_dir_all(tmp.join("models")).unwrap();
    std::fs::create_dir_all(tmp.join("src")).unwrap();
    std::fs::write(
        tmp.join("Cargo.toml"),
        format!(
            "[package]\nname = \"consumer\"\nversion = \"0.0.0\"\nedition = \"2021\"\n\n[dependencies]\nspintol = {{ path = {:?}, default-features = false }}\n\n[build-dependencies]\nspintol-codegen = {{ path = {:?} }}\n\n[workspace]\n",
            root.display().to_string(),
            root.join("codegen").display().to_string()
        ),
    )
    .unwrap();
    std::fs::copy(root.join("Cargo.lock"), tmp.join("Cargo.lock")).unwrap();
    std::fs::copy(root.join("models/bead_on_hoop.yaml"), tmp.join("models/hoop.yaml")).unwrap();
    std::fs::write(
        tmp.join("build.rs"),
        r#"fn main() {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").unwrap());
    let files = spintol_codegen::model_files("models".as_ref()).unwrap();
    for f in &files { println!("cargo:rerun-if-changed={}", f.display()); }
    if let Err(d) = spintol_codegen::generate(&files, &out, &spintol_codegen::EmitOptions::default()) {
        eprintln!("{d}");
        std::process::exit(1);
    }
}
"#,
    )
    .unwrap();
    std::fs::write(
        tmp.join("src/main.rs"),
        r#"pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
fn main() {
    let eq = spintol::Study::new(models::hoop::Hoop, 6.0).equilibrium().unwrap();
    let by_name = with_model!("hoop", m => spintol::Study::new(m, 6.0).equilibrium().unwrap().z[0]).unwrap();
    println!("{:e} {:e}", eq.z[0], by_name);
}
"#,
    )
    .unwrap();
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", Path::new(env!("CARGO_TARGET_TMPDIR")).join("throwaway").join("target"))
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
