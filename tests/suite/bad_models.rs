//! Bad-model fixtures: each file in tests/fixtures/bad/ states on its first
//! line the diagnostic it must produce (`# expect: LINE:COL: message`), and
//! is checked through the same library call the build script makes.

use std::path::Path;

fn fixtures() -> Vec<std::path::PathBuf> {
    spintol_codegen::model_files(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/bad")))
        .expect("fixture directory")
}

#[test]
fn every_bad_model_reports_its_error_at_the_right_place() {
    let files = fixtures();
    assert!(files.len() >= 12, "expected at least 12 bad-model fixtures, found {}", files.len());
    let mut failures = Vec::new();
    for path in files {
        // The same reading as the build script: bytes, then checked text.
        let bytes = std::fs::read(&path).expect("read fixture");
        let head = String::from_utf8_lossy(&bytes[..bytes.iter().position(|&b| b == b'\n').unwrap_or(bytes.len())])
            .to_string();
        let expect = head
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("# expect: "))
            .unwrap_or_else(|| panic!("{} has no `# expect:` line", path.display()));
        let (line, rest) = expect.split_once(':').expect("LINE:");
        let (col, message) = rest.split_once(": ").expect("COL: message");
        let (line, col): (usize, usize) = (line.parse().expect("line"), col.parse().expect("column"));
        let name = format!("tests/fixtures/bad/{}", path.file_name().unwrap().to_string_lossy());
        let checked = spintol_codegen::input::text(&name, &bytes)
            .map_err(|d| vec![d])
            .and_then(|source| spintol_codegen::check_model(&name, &source));
        match checked {
            Ok(()) => failures.push(format!("{name}: accepted, expected `{expect}`")),
            Err(diags) => {
                let hit = diags.iter().any(|d| d.line == line && d.column == col && d.message.starts_with(message));
                if !hit {
                    let got: Vec<String> = diags.iter().map(|d| d.headline()).collect();
                    failures.push(format!(
                        "{name}: expected {line}:{col}: {message}\n    got: {}",
                        got.join("\n         ")
                    ));
                }
                // The rendered form starts with `file:line:col: error:` and
                // shows the source line with a caret.
                let rendered = diags[0].to_string();
                assert!(
                    rendered.starts_with(&format!("{name}:{}:{}: error: ", diags[0].line, diags[0].column)),
                    "{rendered}"
                );
                assert!(rendered.contains('^'), "{rendered}");
            }
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn the_reference_models_are_accepted() {
    for path in spintol_codegen::model_files(Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/models"))).unwrap() {
        let source = std::fs::read_to_string(&path).unwrap();
        let name = path.display().to_string();
        if let Err(d) = spintol_codegen::check_model(&name, &source) {
            panic!("{name} rejected: {d:?}");
        }
    }
}

/// Models that look hostile but mean something are accepted: a
/// displacement with a division that is never zero, a written root of a
/// value that is never negative, a driven joint at rate 0 holding an
/// asymmetric body, a rotor at `sqrt(omega)`, an axis of any size.
#[test]
fn meaningful_models_that_look_hostile_are_accepted() {
    let base = |disp: &str, extra: &str| {
        format!(
            "gravity: [0, 0, -9.81]\nparameters:\n  L: 1.2\nbodies:\n  shaft: {{ mass: 1.0 }}\n  bar: {{ mass: 1.0, com: [0, 0, \"-L/2\"] }}\n{extra}joints:\n  - {{ name: spin, type: revolute, parent: ground, child: shaft, axis: [0, 0, 1], driven: true }}\n  - {{ name: theta, type: revolute, parent: shaft, child: bar, axis: [0, 1e200, 0], initial: 0.5, displacement: \"{disp}\" }}\n"
        )
    };
    for disp in ["1/(theta^2+1) + 2*theta", "theta + sqrt(theta^2 + 1)", "theta + 0.1*sin(theta)"] {
        if let Err(d) = spintol_codegen::check_model("models/ok.yaml", &base(disp, "")) {
            panic!("`{disp}` rejected: {}", d[0]);
        }
    }
    let held = base("theta", "  lump: { mass: 0.3, com: [0.1, 0.05, 0], inertia: [0.001, 0.002, 0.003] }\n")
        + "  - { name: hold, type: revolute, parent: shaft, child: lump, at: [0, 0, 0.5], axis: [1, 0, 0], rate: 0 }\n";
    if let Err(d) = spintol_codegen::check_model("models/ok.yaml", &held) {
        panic!("a body held at rate 0 rejected: {}", d[0]);
    }
    let root = base("theta", "  rotor: { mass: 0.5, inertia: [0.01, 0.01, 0.02] }\n")
        + "  - { name: rotor_spin, type: revolute, parent: shaft, child: rotor, at: [0, 0, 0.3], axis: [0, 0, 1], rate: \"sqrt(omega)\" }\n";
    if let Err(d) = spintol_codegen::check_model("models/ok.yaml", &root) {
        panic!("a rotor at sqrt(omega) rejected: {}", d[0]);
    }
}
