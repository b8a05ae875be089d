//! Other crates using the generator: a bad model really fails `cargo build`
//! with its diagnostic, and a good one compiles against the runtime; user
//! names that are Rust keywords, prelude items or the generated items'
//! own names compile; random mechanisms solve through the runtime.
//!
//! Each builds scratch crates in a target directory of their own, so they
//! are `#[ignore]`d in the newcomer's `cargo test`; `cargo test -- --ignored`
//! runs them (CI does, as a step after the test command).

#[path = "../support/random_mechanism.rs"]
mod random_mechanism;

use std::path::Path;
use std::process::Command;

/// The build script another crate writes (the README's recipe): every
/// models/*.yaml through spintol-codegen, diagnostics on standard error and
/// exit 1.
const BUILD_RS: &str = r#"fn main() {
    if let Err(d) = spintol_codegen::EmitOptions::new().compile_models("models") {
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

/// A bead on a hoop whose parameter and coordinate names are Rust keywords,
/// prelude items, generated items and the model's own struct name.
const HOSTILE_NAMES: &str = r#"gravity: [0, 0, "-Some"]
parameters:
  None: 0.5
  Some: 9.81
  Ok: 0.1
  NZ: 1.0
  NP: 0.0
  _: 1.0
  self: 1.0
  fn: 1.0
  Hostile: 1.0
  t1: 1.0
  out: 1.0
bodies:
  hoop: { mass: "NZ*_*self*fn*Hostile*t1*out", inertia: [0.125, 0.125, 0.25] }
  bead: { mass: Ok, com: [0, 0, "-None - NP"] }
joints:
  - { name: spin, type: revolute, parent: ground, child: hoop, axis: [0, 0, 1], driven: true }
  - { name: Err, type: revolute, parent: hoop, child: bead, axis: [0, -1, 0], initial: 0.8 }
"#;

#[test]
#[ignore = "builds scratch crates from scratch (about a minute): run with `cargo test -- --ignored`"]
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
/// the same equilibrium as the compiled-in copy of that model, without a
/// warning.
#[test]
#[ignore = "builds scratch crates from scratch (about a minute): run with `cargo test -- --ignored`"]
fn another_crate_compiles_a_model_against_the_runtime() {
    // A binary crate's private module: what it leaves unused would be dead code.
    let main = r#"mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
fn main() {
    let eq = spintol::Study::new(models::hoop::Hoop, 6.0).equilibrium().unwrap();
    let by_name = with_model!("hoop", m => spintol::Study::new(m, 6.0).equilibrium().unwrap().z[0]).unwrap();
    let hostile = spintol::Study::new(models::hostile::Hostile, 6.0).equilibrium().unwrap().z[0];
    let some = spintol::Study::new(models::some::Some, 6.0).equilibrium().unwrap().z[0];
    println!("{:e} {:e} {:e} {:e}", eq.z[0], by_name, hostile, some);
}
"#;
    let tmp = scratch_crate("consumer", &deps(true), ("main.rs", main));
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::copy(root.join("models/bead_on_hoop.yaml"), tmp.join("models/hoop.yaml")).unwrap();
    // User names that are Rust keywords, prelude items, the generated
    // module's own items or the model's struct name become prefixed locals:
    // the model must compile (it used to give hundreds of rustc errors).
    std::fs::write(tmp.join("models/hostile.yaml"), HOSTILE_NAMES).unwrap();
    // A model whose struct shadows the prelude's `Some`.
    std::fs::copy(root.join("models/bead_on_hoop.yaml"), tmp.join("models/some.yaml")).unwrap();
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", scratch_target())
        .output()
        .expect("run cargo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "consumer crate failed:\n{stderr}");
    // A binary-only crate that uses a fraction of the generated items: no
    // dead-code (or any other) warnings from the generated modules.
    assert!(!stderr.contains("warning"), "the generated code warns in a binary-only crate:\n{stderr}");
    let ours = spintol::Study::new(spintol::models::bead_on_hoop::BeadOnHoop, 6.0).equilibrium().unwrap().z[0];
    let values: Vec<f64> = stdout.split_whitespace().map(|v| v.parse().unwrap()).collect();
    assert_eq!(values.len(), 4, "{stdout}");
    for v in values {
        assert!((v - ours).abs() <= 1e-14 * ours.abs(), "consumer {v} vs compiled-in {ours}");
    }
}

/// What the random-mechanism crate runs for each of its models: solves from
/// perturbed guesses at several speeds; each returned equilibrium is
/// re-checked (residual, and the Newton correction by its own Gaussian
/// elimination) and its sensitivities compared with differences of
/// re-solves. Prints `models solved checked` and one line per failure.
const RANDOM_MAIN: &str = r#"pub mod models {
    include!(concat!(env!("OUT_DIR"), "/models.rs"));
}
use spintol::solve::{solve, Settings};
use spintol::Model;

fn gauss(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))?;
        if a[p][k] == 0.0 { return None; }
        a.swap(k, p);
        b.swap(k, p);
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            for j in k..n { a[i][j] -= f * a[k][j]; }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i][j] * x[j]).sum();
        x[i] = (b[i] - s) / a[i][i];
    }
    Some(x)
}

fn check<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, fails: &mut Vec<String>) -> (usize, usize) {
    let (mut solved, mut checked) = (0, 0);
    let set = Settings::default();
    for w in [0.3, 1.0, 2.0, 4.0] {
        for trial in 0..3 {
            let z0: [f64; NZ] = std::array::from_fn(|i| M::INITIAL_GUESS[i] + 0.15 * trial as f64 * ((i + 1) as f64).sin());
            let Ok(eq) = solve(&m, &z0, &M::NOMINAL, w, &set) else { continue };
            solved += 1;
            let mut f = [0.0; NZ];
            m.residual(&eq.z, &eq.b, w, &mut f);
            let mut j = [[0.0; NZ]; NZ];
            m.jacobian(&eq.z, &eq.b, w, &mut j);
            let dz = gauss(j.iter().map(|r| r.to_vec()).collect(), f.iter().map(|v| -v).collect()).unwrap_or(vec![f64::NAN; NZ]);
            let lengths: Vec<usize> = (0..M::NQ).filter(|&i| M::COORDINATES[i].kind == spintol::CoordKind::Length).collect();
            let ls = lengths.iter().fold(0.0_f64, |s, &i| s.max(eq.z[i].abs()).max(M::INITIAL_GUESS[i].abs()));
            let ls = if ls > 0.0 { ls } else { 1.0 };
            for i in 0..M::NQ {
                let s = if lengths.contains(&i) { ls } else { 1.0 };
                if !((dz[i] / s).abs() <= 1.01 * set.correction_tolerance() + 1e-15) {
                    fails.push(format!("{} Ω = {w}: Newton correction {:e} in z{i}", M::NAME, dz[i]));
                }
            }
            if eq.condition() > 1e6 { continue; }
            let s = spintol::sensitivity::sensitivities(&m, &eq);
            for k in 0..NP {
                let h = 1e-4 * eq.b[k].abs().max(1e-6);
                let at = |d: f64| { let mut b = eq.b; b[k] += d; solve(&m, &eq.z, &b, w, &set).ok().map(|e| e.z) };
                let (Some(p), Some(q), Some(p2), Some(q2)) = (at(h), at(-h), at(h / 2.0), at(-h / 2.0)) else { continue };
                checked += 1;
                let scale = (0..NZ).fold(0.0_f64, |a, i| a.max(s.dz_db[i][k].abs()));
                for i in 0..NZ {
                    let fd = (4.0 * (p2[i] - q2[i]) / h - (p[i] - q[i]) / (2.0 * h)) / 3.0;
                    let tol = 1e-5 * s.dz_db[i][k].abs().max(1e-3 * scale) + 1e-9 * (1.0 + eq.z[i].abs()) / h;
                    if !((s.dz_db[i][k] - fd).abs() <= tol) {
                        fails.push(format!("{} Ω = {w}: dz{i}/db{k} {:e} vs re-solves {fd:e}", M::NAME, s.dz_db[i][k]));
                    }
                }
            }
        }
    }
    (solved, checked)
}

fn main() {
    let mut fails = Vec::new();
    let (mut solved, mut checked) = (0, 0);
    for name in models::NAMES {
        if let Some((s, c)) = with_model!(*name, m => check(m, &mut fails)) {
            solved += s;
            checked += c;
        }
    }
    println!("{} {solved} {checked}", models::NAMES.len());
    for f in &fails { println!("{f}"); }
}
"#;

/// Random mechanisms (tests/support/random_mechanism.rs) compiled by another
/// crate and solved by the runtime: every returned equilibrium meets its
/// tolerances when re-checked, and the exact sensitivities match re-solves.
#[test]
#[ignore = "builds scratch crates from scratch (about a minute): run with `cargo test -- --ignored`"]
fn random_mechanisms_solve_through_the_runtime() {
    let tmp = scratch_crate("random_runtime", &deps(true), ("main.rs", RANDOM_MAIN));
    let mut count = 0;
    let mut seed = 1000u64;
    while count < 6 {
        let m = random_mechanism::Mechanism::random(seed, 4);
        seed += 1;
        if spintol_codegen::check_model("models/r.yaml", &m.yaml).is_ok() {
            std::fs::write(tmp.join(format!("models/random{count}.yaml")), &m.yaml).unwrap();
            count += 1;
        }
    }
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&tmp)
        .env("CARGO_TARGET_DIR", scratch_target())
        .output()
        .expect("run cargo");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "random-mechanism crate failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let mut lines = stdout.lines();
    let counts: Vec<usize> = lines.next().unwrap().split_whitespace().map(|v| v.parse().unwrap()).collect();
    let failures: Vec<&str> = lines.collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(counts[0], 6);
    assert!(counts[1] >= 30 && counts[2] >= 20, "solved {} of 72, checked {} sensitivities", counts[1], counts[2]);
}
