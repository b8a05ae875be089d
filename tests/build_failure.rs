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
