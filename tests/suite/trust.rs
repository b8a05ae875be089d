//! One test per problem a hostile user found (the trust issue): each is
//! named after what it guards, and each now gives a correct answer or a
//! one-line typed error with the right exit code. Bad model files that
//! belong here as fixtures are in tests/fixtures/bad/ (checked by
//! bad_models.rs); these tests name the ones of the list.

use assert_cmd::Command;
use spintol::models::{bead_on_hoop::BeadOnHoop, double_pendulum::DoublePendulum, governor::Governor};
use spintol::solve::{solve, Settings};
use spintol::stats::monte_carlo::{monte_carlo, McSettings, Sampler, MAX_DESIGNED_DRAWS, MAX_SAMPLES};
use spintol::sweep::{sweep, BifurcationKind, ContinuationSettings, StopReason};
use spintol::{Error, Model, Study};

fn spintol(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("spintol").unwrap().args(args).output().unwrap()
}

/// Exit code and the one line of standard error.
fn fails(args: &[&str], code: i32, message: &str) {
    let out = spintol(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "spintol {args:?}: {stderr}");
    assert!(stderr.contains(message), "spintol {args:?}: expected `{message}` in\n{stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

fn stdout(args: &[&str]) -> String {
    let out = spintol(args);
    assert!(out.status.success(), "spintol {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The message of a model file's first diagnostic.
fn rejects(file: &str, source: &str) -> spintol_codegen::Diagnostic {
    let d = spintol_codegen::check_model(file, source).expect_err("must be rejected");
    d.into_iter().next().unwrap()
}

fn fixture(name: &str) -> String {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad").join(name);
    String::from_utf8_lossy(&std::fs::read(p).unwrap()).to_string()
}

const GOVERNOR: &str = include_str!("../../models/governor.yaml");

// ------------------------------------------------------------ wrong answers

/// A guess far out is never returned as its own answer: from an angle of
/// 10¹⁴ or 10³⁰⁰ rad (where sin and cos resolve nothing) the solve either
/// fails or, with the angle reduced to (−π, π], finds a genuine equilibrium
/// there (checked by its residual, independently).
#[test]
fn a_guess_far_out_is_not_returned_as_the_equilibrium() {
    let mut z = Governor::INITIAL_GUESS;
    for far in [1e14, 1e300] {
        z[1] = far;
        if let Ok(e) = solve(&Governor, &z, &Governor::NOMINAL, 4.0, &Settings::default()) {
            assert!(e.z[1].abs() <= std::f64::consts::PI, "guess {far}: {:?}", e.z);
            let mut f = [0.0; 5];
            Governor.residual(&e.z, &Governor::NOMINAL, 4.0, &mut f);
            assert!(f.iter().all(|x| x.abs() < 1e-9), "guess {far}: residual {f:?}");
        }
    }
}

#[test]
fn a_downward_sweep_through_a_pitchfork_stays_on_its_branch_and_reports_it() {
    let b = BeadOnHoop::NOMINAL;
    let wc = (b[2] / b[0]).sqrt();
    let s = sweep(&BeadOnHoop, &[1.3], &b, (10.0, 1.0), ContinuationSettings::new(1.0, 10.0).grid(0.5), false).unwrap();
    // Every grid point is on the branch cos θ = g/(R Ω²) above Ω_c.
    assert!(!s.points.is_empty());
    for p in &s.points {
        let want = (b[2] / (b[0] * p.omega * p.omega)).acos();
        assert!(p.omega > wc && (p.z[0] - want).abs() < 1e-10, "Ω = {}: θ = {} vs {want}", p.omega, p.z[0]);
    }
    assert_eq!(s.bifurcations.len(), 1);
    assert_eq!(s.bifurcations[0].kind, BifurcationKind::Pitchfork);
    assert!((s.bifurcations[0].omega - wc).abs() < 1e-9 * wc, "{} vs {wc}", s.bifurcations[0].omega);
    assert!(matches!(s.stop, StopReason::TurnedAtPitchfork { .. }), "{}", s.stop);
    // With the switch the sweep carries on below Ω_c on the hanging branch.
    let s = sweep(&BeadOnHoop, &[1.3], &b, (10.0, 1.0), ContinuationSettings::new(1.0, 10.0).grid(0.5), true).unwrap();
    let below: Vec<_> = s.points.iter().filter(|p| p.omega < wc).collect();
    assert_eq!(below.len(), 7, "Ω = 4.0, 3.5, ..., 1.0");
    assert!(below.iter().all(|p| p.z[0].abs() < 1e-9));
    // The double pendulum turning back at its first critical speed.
    let out = stdout(&["sweep", "double_pendulum", "--omega", "8:1:1"]);
    assert!(out.contains("pitchfork at Ω = 2.680114012 rad/s"), "{out}");
}

#[test]
fn critical_speeds_are_found_however_wide_the_range() {
    let out = stdout(&["critical", "double_pendulum", "--omega", "0.5:1000"]);
    assert!(out.contains("2.680114012  pitchfork") && out.contains("7.188670870  pitchfork"), "{out}");
    assert!(!out.contains("disagreement"), "{out}");
}

#[test]
fn zero_speeds_do_not_depend_on_the_sampling() {
    for n in ["1", "2", "3", "200"] {
        let out = stdout(&["zero", "governor", "--output", "d", "--param", "a", "--omega", "0.5:30", "--samples", n]);
        assert!(out.contains("7.578354194") && out.contains("22.16068295"), "--samples {n}: {out}");
    }
    fails(
        &["zero", "governor", "--output", "d", "--param", "a", "--omega", "0.5:30", "--samples", "0"],
        2,
        "from 1 to 1000000",
    );
}

#[test]
fn a_joint_axis_of_any_size_is_normalised_exactly() {
    let base = spintol_codegen::generate_model("models/g.yaml", GOVERNOR, &Default::default()).unwrap();
    for axis in ["[0, 1e200, 0]", "[0, 1e-200, 0]"] {
        let src = GOVERNOR.replacen("axis: [0, 1, 0], driven: true", &format!("axis: {axis}, driven: true"), 1);
        assert_ne!(src, GOVERNOR);
        let m = spintol_codegen::generate_model("models/g.yaml", &src, &Default::default()).unwrap();
        assert_eq!(m.source, base.source, "axis {axis} gives other code than [0, 1, 0]");
    }
    // A parameter-dependent axis that overflows is rejected at its node.
    let src = GOVERNOR.replace("parameters:\n", "parameters:\n  s: 1e200\n").replacen(
        "axis: [0, 0, 1], initial: 0.7854",
        "axis: [0, 0, \"s\"], initial: 0.7854",
        1,
    );
    let d = spintol_codegen::check_model("models/g.yaml", &src).expect_err("must be rejected");
    assert!(d.iter().any(|d| d.message.contains("cannot be normalised")), "{:?}", d[0].message);
}

#[test]
fn a_driven_joint_that_ignores_the_spin_is_rejected() {
    let d = rejects("models/x.yaml", &fixture("driven_displacement_ignores_spin.yaml"));
    assert!(d.message.contains("would not turn with the spin rate"), "{}", d.message);
}

#[test]
fn a_coordinate_named_like_a_multiplier_is_rejected() {
    let d = rejects("models/x.yaml", &fixture("multiplier_clash.yaml"));
    assert!(d.message.contains("the multiplier `lambda_c`"), "{}", d.message);
}

#[test]
fn the_tolerance_header_states_the_distribution_and_reliability_used() {
    let out =
        stdout(&["tolerance", "governor", "--omega", "4", "--tol", "k=1%:normal@95%", "--tol", "a=0.001:uniform"]);
    let header = out.lines().next().unwrap();
    assert!(header.contains("k ±10.00 (normal, ±T at 95.00 %, σ = T/1.960)"), "{header}");
    assert!(header.contains("a ±0.001000 (uniform on ±T, σ = T/√3)"), "{header}");
}

#[test]
fn absurd_tolerances_give_finite_first_order_results_and_a_warning() {
    let out = stdout(&["tolerance", "governor", "--omega", "4", "--tol", "k=1e300", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let d = &v["responses"][0];
    assert!(d["sigma_first_order"].as_f64().unwrap().is_finite());
    assert!(d["worst_case"].as_f64().unwrap().is_finite());
    assert!(d["sigma_second_order"].is_null() && d["mean_second_order"].is_null(), "{d}");
    assert!(v["warnings"][0].as_str().unwrap().contains("outside the model's domain"));
}

// ----------------------------------------------------------------- crashes

#[test]
fn deeply_nested_expressions_are_errors_not_stack_overflows() {
    for (open, close) in [("(", ")"), ("-", ""), ("g^", ""), ("sin(", ")")] {
        let deep = format!("{}g{}", open.repeat(30_000), close.repeat(30_000));
        let src = GOVERNOR.replace("gravity: [0, \"-g\", 0]", &format!("gravity: [0, \"{deep}\", 0]"));
        let d = rejects("models/g.yaml", &src);
        assert_eq!(d.line, 6, "{}", d.message);
    }
    assert!(rejects("models/g.yaml", &fixture("deep_flow.yaml")).message.contains("flow collections nest deeper"));
}

#[test]
fn model_file_names_that_cannot_name_a_module_fail_at_1_1() {
    for stem in ["_", "__", "_1", "self", "type", "fn", "async", "std", "n_z"] {
        let d = rejects(&format!("models/{stem}.yaml"), GOVERNOR);
        assert_eq!((d.line, d.column), (1, 1), "{stem}: {}", d.message);
    }
}

#[test]
fn hundreds_of_parameters_stay_off_the_stack() {
    // On a thread with a 256 kB stack: the NP² correlation and covariance
    // and an NZ·NP² tensor of a 700-parameter model live on the heap.
    std::thread::Builder::new()
        .stack_size(256 * 1024)
        .spawn(|| {
            let t = spintol::stats::Tolerances::<700>::none();
            let c = t.covariance();
            assert_eq!(c[699][699], 0.0);
        })
        .unwrap()
        .join()
        .unwrap();
}

#[test]
fn sample_counts_are_checked_before_anything_is_allocated() {
    fails(&["tolerance", "governor", "--omega", "4", "--mc", "18446744073709551615"], 2, "from 20 to 1e10");
    let eq = Study::new(Governor, 4.0).equilibrium().unwrap();
    let s = spintol::sensitivity::sensitivities(&Governor, &eq);
    let tol = spintol::stats::Tolerances::from_model(&Governor);
    let run = |n: usize, sampler| monte_carlo(&Governor, &eq, &s, &tol, &McSettings::new(n, 1, sampler), None);
    assert!(matches!(run(MAX_SAMPLES + 1, Sampler::Plain), Err(Error::InvalidInput(_))));
    assert!(
        matches!(run(MAX_DESIGNED_DRAWS, Sampler::LatinHypercube), Err(Error::InvalidInput(m)) if m.contains("up front"))
    );
}

#[test]
fn a_grid_too_fine_is_refused() {
    fails(&["sweep", "governor", "--omega", "1:8:1e-300"], 2, "expected at most 100000");
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    use std::io::Read;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_spintol"))
        .args(["sweep", "governor", "--omega", "0.5:20:0.001"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 64];
    child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
    drop(child.stdout.take()); // the reader goes away, like `head`
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked") && !stderr.contains("Broken pipe"), "{stderr}");
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}

// ----------------------------------------------------------------- runaway

#[test]
fn nested_functions_are_bounded() {
    let nested = format!("{}theta2{}", "sin(".repeat(50), ")".repeat(50));
    let src = GOVERNOR.replacen(
        "axis: [0, 0, 1], initial: 0.7854",
        &format!("axis: [0, 0, 1], displacement: \"{nested}\", initial: 0.7854"),
        1,
    );
    assert!(rejects("models/g.yaml", &src).message.contains("functions nest deeper than 8 levels"));
}

#[test]
#[ignore = "30 000 points, 14 s unoptimised: run with `cargo test -- --ignored`"]
fn many_names_are_checked_in_linear_time() {
    // 30 000 points (the duplicate-name check was quadratic); no time is
    // asserted, a quadratic check would only make this test slow.
    let mut src = GOVERNOR.replace("points:\n", "points:\n  P0: { body: spindle, at: [0, 0, 0] }\n");
    let extra: String = (1..30_000).map(|i| format!("  P{i}: {{ body: spindle, at: [0, 0, {i}] }}\n")).collect();
    src = src.replace("  O1: { body: spindle", &format!("{extra}  O1: {{ body: spindle"));
    spintol_codegen::check_model("models/g.yaml", &src).unwrap();
    let dup = src.replace("  P7: {", "  P3: {");
    assert!(rejects("models/g.yaml", &dup).message.contains("duplicate name `P3`"));
}

// ---------------------------------------------------------------- messages

#[test]
fn encoding_problems_have_positions() {
    assert_eq!(rejects("models/x.yaml", &fixture("nul_byte.yaml")).line, 4);
    let bytes =
        std::fs::read(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bad/invalid_utf8.yaml"))
            .unwrap();
    let d = spintol_codegen::input::text("models/x.yaml", &bytes).unwrap_err();
    assert_eq!((d.line, d.column), (4, 11));
    // A byte-order mark is not content.
    spintol_codegen::check_model("models/g.yaml", &format!("\u{feff}{GOVERNOR}")).unwrap();
}

#[test]
fn a_duplicate_key_is_located_at_the_duplicate() {
    let d = rejects("models/x.yaml", &fixture("duplicate_field.yaml"));
    assert_eq!((d.line, d.column), (5, 21), "{}", d.message);
}

#[test]
fn numbers_out_of_range_and_in_other_bases() {
    let d = rejects("models/x.yaml", &fixture("number_too_large.yaml"));
    assert!(d.message.contains("number `1e400` is too large"), "{}", d.message);
    let hex = GOVERNOR.replace("k: { value: 1000.0,", "k: { value: 0x3e8,");
    let m = spintol_codegen::generate_model("models/g.yaml", &hex, &Default::default()).unwrap();
    let base = spintol_codegen::generate_model("models/g.yaml", GOVERNOR, &Default::default()).unwrap();
    assert_eq!(m.source, base.source, "0x3e8 is 1000");
}

#[test]
fn a_long_source_line_is_cut_around_the_error() {
    let src = GOVERNOR.replace("gravity: [0, \"-g\", 0]", &format!("gravity: [0, \"-g{}+zz\", 0]", "+0".repeat(2_000)));
    let d = rejects("models/g.yaml", &src);
    let shown = d.to_string();
    assert!(shown.lines().all(|l| l.chars().count() < 300), "{shown}");
    assert!(shown.contains("zz"));
}

#[test]
fn negative_numbers_after_flags_reach_their_parsers() {
    let out = stdout(&["zero", "governor", "--output", "d", "--param", "k", "--omega", "-30:30"]);
    assert!(out.contains("11.02190648"), "{out}");
    fails(&["tolerance", "governor", "--omega", "4", "--mc", "-5"], 2, "expected a whole number of samples");
}

#[test]
fn argument_errors_are_one_line() {
    fails(&["--bogus"], 2, "unexpected argument '--bogus' found; see `spintol --help`");
    fails(
        &["solve", "governor"],
        2,
        "the following required arguments were not provided: --omega <RAD_S>; see `spintol solve --help`",
    );
    fails(&["solve", "governor", "--omega", "nan"], 2, "expected a finite spin rate");
}

#[test]
fn correlations_are_checked_and_echoed_by_name() {
    fails(&["tolerance", "governor", "--omega", "4", "--corr", "k,k=0.5"], 2, "a correlation of `k` with itself");
    fails(&["tolerance", "governor", "--omega", "4", "--corr", "k,L=0.5"], 2, "`L` has no tolerance");
    fails(&["tolerance", "governor", "--omega", "4", "--corr", "k,m_ball=1"], 2, "−1 < RHO < 1");
    fails(&["tolerance", "governor", "--omega", "4", "--tol", "k=1%", "--tol", "k=2%"], 2, "`k` is toleranced twice");
    let out = stdout(&["tolerance", "governor", "--omega", "4", "--corr", "k,m_ball=0.5"]);
    assert!(out.lines().nth(1).unwrap().contains("correlations: ρ(k, m_ball) = 0.5"), "{out}");
}

#[test]
fn degenerate_models_fail_at_build_time_at_their_node() {
    for (file, message) in [
        ("redundant_constraint.yaml", "repeats conditions of the constraints before it"),
        ("constraint_to_itself.yaml", "joins point `A` to itself"),
        ("constraint_between_ground_points.yaml", "are fixed to `ground`"),
        ("repeated_axis.yaml", "axis `z` is listed twice"),
        ("prismatic_on_spin_axis.yaml", "nothing holds coordinate `lift`"),
        ("displacement_ignores_coordinate.yaml", "does not depend on its coordinate `theta`"),
        ("negative_stiffness.yaml", "stiffness of `twist` is -5"),
    ] {
        let d = rejects("models/x.yaml", &fixture(file));
        assert!(d.message.contains(message), "{file}: {}", d.message);
    }
}

#[test]
fn parameter_values_are_checked_against_the_model() {
    fails(
        &["solve", "governor", "--omega", "4", "--set", "m_ball=-1"],
        2,
        "mass of body `pendulum2` > 0 does not hold",
    );
    // A percent tolerance follows the value it is of.
    let out = stdout(&["tolerance", "governor", "--omega", "4", "--set", "k=2000"]);
    assert!(out.lines().next().unwrap().contains("k ±6.000"), "{out}");
}

#[test]
fn monte_carlo_says_when_it_left_samples_out() {
    let out = stdout(&["tolerance", "governor", "--omega", "4", "--tol", "k=90%", "--mc", "2000"]);
    assert!(out.contains("warning: Monte Carlo left out"), "{out}");
}

#[test]
fn a_critical_point_is_named_as_such() {
    let b = BeadOnHoop::NOMINAL;
    let wc = (b[2] / b[0]).sqrt();
    fails(
        &["solve", "bead_on_hoop", "--omega", &format!("{wc:?}"), "--guess", "theta=0"],
        1,
        "is a critical point of this equilibrium",
    );
    // And where the guess is the exact pitchfork of the double pendulum, too.
    let r = solve(&DoublePendulum, &[0.0, 0.0], &DoublePendulum::NOMINAL, 2.680114012253391, &Settings::default());
    assert!(matches!(r, Err(Error::CriticalPoint { .. })), "{r:?}");
}

#[test]
fn a_linkage_that_straightens_out_is_reported_as_a_singular_configuration() {
    // A softer spring lets the governor's links straighten (θ → 0, d → a + ℓ)
    // as the speed falls: the trace ends there, with the event named.
    for k in [760.0, 800.0] {
        let mut b = Governor::NOMINAL;
        b[3] = k;
        let s = sweep(
            &Governor,
            &Governor::INITIAL_GUESS,
            &b,
            (3.0, 0.2),
            ContinuationSettings::new(0.2, 3.0).grid(0.2),
            false,
        )
        .unwrap();
        assert!(matches!(s.stop, StopReason::SingularConfiguration { .. }), "k = {k}: {}", s.stop);
        let e = s.bifurcations.last().unwrap();
        assert_eq!(e.kind, BifurcationKind::SingularConfiguration);
        let (a, ell) = (b[1], b[2]);
        assert!((e.z[0] - (a + ell)).abs() < 1e-6 && e.z[1].abs() < 1e-3, "k = {k}: event at {:?}", e.z);
        assert!(s.points.iter().all(|p| p.z[1] > 0.0), "no grid point past the singular configuration");
    }
}

// ------------------------------------------ found by a hostile test run

#[test]
fn every_grid_value_of_a_sweep_is_reported_once() {
    for (from, to, step, n) in [(4.4294, 4.43, 1e-5, 61), (1.4294, 1.43, 1e-5, 61), (10.0, 1.0, 0.3, 31)] {
        let (lo, hi) = (f64::min(from, to), f64::max(from, to));
        // Through the pitchfork at √(g/R) the sweep switches to the branch
        // that carries on, without losing the grid values at the switch.
        let b = BeadOnHoop::NOMINAL;
        let wc = (b[2] / b[0]).sqrt();
        let switch = lo < wc && wc < hi;
        let s =
            sweep(&BeadOnHoop, &[1.3], &b, (from, to), ContinuationSettings::new(lo, hi).grid(step), switch).unwrap();
        let w: Vec<f64> = s.points.iter().map(|p| p.omega).collect();
        assert_eq!(w.len(), n, "{from}:{to}:{step}: {w:?}");
        for (k, wk) in w.iter().enumerate() {
            let want = from + (to - from).signum() * k as f64 * step;
            assert!((wk - want).abs() <= 1e-9 * step, "point {k}: {wk} vs {want}");
        }
        assert_eq!(w[0], from);
    }
}

#[test]
fn symmetric_pitchforks_are_not_called_transcritical() {
    let cases: [(&str, f64, f64, f64); 2] = [("bead_on_hoop", 4.4, 4.5, 0.001), ("double_pendulum", 2.5, 3.0, 0.01)];
    for (model, lo, hi, step) in cases {
        let out = stdout(&[
            "sweep",
            model,
            "--omega",
            &format!("{lo}:{hi}:{step}"),
            "--guess",
            if model == "bead_on_hoop" { "theta=0" } else { "theta1=0" },
        ]);
        assert!(out.contains("pitchfork at") && !out.contains("transcritical"), "{model}: {out}");
    }
}

#[test]
#[ignore = "60 000 solves, 40 s unoptimised: run with `cargo test -- --ignored`"]
fn a_zero_search_keeps_its_roots_however_many_samples() {
    let k = Governor::INFO.param_index("k").unwrap();
    let z = spintol::sweep::zero::zero_sensitivity_speeds(
        &Governor,
        &Governor::INITIAL_GUESS,
        &Governor::NOMINAL,
        (10.0, 12.0),
        spintol::Response::Z(0),
        k,
        60_000,
        &Settings::default(),
    )
    .unwrap();
    assert!(matches!(z.stop, StopReason::LeftRange { .. }), "{}", z.stop);
    assert_eq!(z.speeds.len(), 1);
    assert!((z.speeds[0].omega - 11.02190648).abs() < 1e-8);
}

#[test]
fn a_sensitivity_that_vanishes_along_the_branch_is_said_to() {
    let out = stdout(&["zero", "bead_on_hoop", "--output", "theta", "--param", "R", "--omega", "0:10"]);
    assert!(out.contains("vanishes all along the branch"), "{out}");
    assert_eq!(out.lines().count(), 1, "no list of samples: {out}");
}

#[test]
fn monte_carlo_needs_enough_samples_to_estimate_its_error() {
    fails(&["tolerance", "governor", "--omega", "4", "--mc", "2"], 2, "from 20 to 1e10");
    let eq = Study::new(Governor, 4.0).equilibrium().unwrap();
    let s = spintol::sensitivity::sensitivities(&Governor, &eq);
    let tol = spintol::stats::Tolerances::from_model(&Governor);
    let r = monte_carlo(&Governor, &eq, &s, &tol, &McSettings::new(19, 1, Sampler::Plain), None);
    assert!(matches!(r, Err(Error::InvalidInput(m)) if m.contains("20 to")));
}

#[test]
fn spreads_below_the_resolution_of_the_value_are_flagged() {
    let st = Study::new(BeadOnHoop, 1e8).model_tolerances();
    let p = st.propagate().unwrap();
    assert!(p.responses[0].below_resolution(), "{:?}", p.responses[0]);
    let out = stdout(&["tolerance", "bead_on_hoop", "--omega", "1e8"]);
    assert!(out.contains("below the resolution of its value"), "{out}");
    // Where the spread is resolved, it is not flagged.
    assert!(!Study::new(BeadOnHoop, 8.0).model_tolerances().propagate().unwrap().responses[0].below_resolution());
}

#[test]
fn second_order_terms_as_large_as_first_order_ones_are_warned_about() {
    let out = stdout(&["tolerance", "bead_on_hoop", "--omega", "4.43"]);
    assert!(out.contains("second-order terms of `theta` are not small"), "{out}");
    let out = stdout(&["tolerance", "governor", "--omega", "4"]);
    assert!(!out.contains("second-order terms"), "{out}");
    // Second-order terms that overflow are said to, not printed as `inf σ`.
    let out = stdout(&["tolerance", "governor", "--omega", "4", "--tol", "k=1e300%"]);
    assert!(out.contains("σ change beyond f64") && !out.contains("inf"), "{out}");
}

#[test]
fn thousands_of_parameters_are_refused_before_any_work() {
    let extra: String = (0..1001).map(|i| format!("  p{i}: {i}.5\n")).collect();
    let d = rejects("models/g.yaml", &GOVERNOR.replace("parameters:\n", &format!("parameters:\n{extra}")));
    assert!(d.message.contains("parameters, expected at most 1000"), "{}", d.message);
}

#[test]
fn errors_inside_strings_point_at_their_character() {
    let bead = include_str!("../../models/bead_on_hoop.yaml");
    for (replacement, line, column) in [
        ("com: [0, 0, \"R +\\tQ\"]", 14, 38),
        ("com: &c [0, 0, \"-Q\"]", 14, 37),
        ("com: [0, 0, \"R +\n      Q\"]", 15, 7),
    ] {
        let src = bead.replace("com: [0, 0, \"-R\"]", replacement);
        let d = rejects("models/b.yaml", &src);
        assert_eq!((d.line, d.column), (line, column), "{replacement}: {}", d.message);
    }
}

// ---- Found by a hostile review of the library API (use from other crates) ----

/// A coarse trace of a very wide range hides no zero speed: the samples
/// are refined where an interval is wide against the speeds it spans.
#[test]
fn zero_speeds_survive_a_very_wide_range() {
    for range in ["0.5:1e5", "0.5:1e6", "0:1e9"] {
        let out = stdout(&["zero", "governor", "--output", "d", "--param", "a", "--omega", range]);
        assert!(out.contains("7.578354194") && out.contains("22.16068295"), "{range}: {out}");
        assert!(!out.contains("without vanishing"), "{range}: {out}");
    }
}

#[test]
fn least_sigma_survives_a_very_wide_range_and_reaches_the_end() {
    for range in ["0.5:1e6", "0.5:1e9"] {
        let out = stdout(&["least-sigma", "governor", "--output", "d", "--omega", range]);
        assert!(out.contains("Ω = 7.960195783 rad/s"), "{range}: {out}");
    }
    let out = stdout(&["least-sigma", "bead_on_hoop", "--output", "theta", "--omega", "5:20", "--guess", "theta=1"]);
    assert!(out.contains("Ω = 20.00000000 rad/s"), "{out}");
}

#[test]
fn least_sigma_says_when_sigma_vanishes_everywhere_or_there_are_no_tolerances() {
    let out = stdout(&["least-sigma", "double_pendulum", "--output", "theta1", "--omega", "0.5:9"]);
    assert!(out.contains("is zero all along the branch"), "{out}");
    assert!(matches!(
        Study::new(Governor, 1.0).min_sigma_speed("d", 1.0..=10.0, 50),
        Err(Error::InvalidInput(m)) if m.contains("toleranced")
    ));
}

#[test]
fn critical_speeds_refuse_a_rest_state_whose_residual_is_not_finite() {
    // z = 0 puts the governor's collar on its pivot: the residual is not
    // finite there, so z = 0 is no rest state.
    let r = spintol::sweep::critical::critical_speeds(&Governor, &[0.0; 5], &Governor::NOMINAL);
    assert!(matches!(r, Err(Error::NotARestState { .. })), "{r:?}");
}

#[test]
fn a_guess_that_is_a_rest_state_gets_the_linearized_cross_check() {
    // The double pendulum's hanging state given as the guess.
    let st = Study::new(DoublePendulum, 0.5).guess("theta1", 0.0).unwrap().guess("theta2", 0.0).unwrap();
    let found = st.critical_speeds(0.5..=9.0).unwrap();
    let lin = found.linearized.expect("the guess is an equilibrium at every Ω");
    assert_eq!(lin.len(), 2);
    assert!(found.disagreements.is_empty());
}

#[test]
fn percent_of_a_zero_parameter_is_an_error_not_zero() {
    let st = Study::new(BeadOnHoop, 6.0).set("g", 0.0).unwrap();
    assert!(matches!(st.tolerance_percent("g", 5.0), Err(Error::InvalidInput(m)) if m.contains("absolute")));
}

#[test]
fn an_uncorrelated_uniform_tolerance_allows_correlations_elsewhere() {
    use spintol::stats::Tolerance;
    let st = Study::new(Governor, 4.0)
        .tolerance("k", Tolerance::normal(3.0))
        .unwrap()
        .tolerance("m_ball", Tolerance::normal(0.03))
        .unwrap()
        .tolerance("a", Tolerance::uniform(0.001))
        .unwrap()
        .correlate("k", "m_ball", 0.5)
        .unwrap();
    assert!(st.propagate().is_ok());
    // Correlating the uniform one is refused where it is asked for (issue
    // 20; it used to be accepted and fail in propagate).
    assert!(matches!(st.correlate("k", "a", 0.5), Err(Error::InvalidInput(m)) if m.contains("normal")));
}

#[test]
fn sweep_options_default_grid_and_monte_carlo_checked_up_front() {
    use spintol::sweep::SweepOptions;
    let st = Study::new(Governor, 1.0);
    let s = st.sweep(6.0, &SweepOptions::default()).unwrap();
    assert_eq!(s.points.len(), 21, "20 intervals by default");
    let mc = SweepOptions::grid(1.0).with_monte_carlo(McSettings::new(5, 1, Sampler::Plain));
    assert!(matches!(st.clone().tolerance_percent("k", 1.0).unwrap().sweep(6.0, &mc), Err(Error::InvalidInput(_))));
    let mc = SweepOptions::grid(1.0).with_monte_carlo(McSettings::new(100, 1, Sampler::Plain));
    assert!(matches!(st.sweep(6.0, &mc), Err(Error::InvalidInput(m)) if m.contains("toleranced")));
}

#[test]
fn global_options_are_rejected_with_a_subcommand() {
    let out = spintol(&["--out", "figs", "verify", "bead_on_hoop"]);
    assert_eq!(out.status.code(), Some(2));
    for (range, msg) in [("4:4:1", "equal ends"), ("4:5:0", "step ≤ 0")] {
        let out = spintol(&["sweep", "governor", "--omega", range]);
        assert_eq!(out.status.code(), Some(2));
        assert!(String::from_utf8_lossy(&out.stderr).contains(msg), "{range}");
    }
    let out = spintol(&["least-sigma", "governor", "--output", "d", "--omega", "30:0.5"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs A < B"));
}

#[test]
fn verify_settings_are_checked_and_infinite_golden_values_never_match() {
    use spintol::verify::{check, compare_golden, VerifySettings};
    let none = VerifySettings::default().with_equilibrium_speeds(Vec::new()).unwrap();
    assert!(none.with_random_points(0).is_err(), "no points at all");
    assert!(VerifySettings::default().with_omega_range(f64::NAN, 1.0).is_err());
    assert!(VerifySettings::default().with_tolerance(1.5).is_err());
    assert!(check(&Governor, &VerifySettings::default().with_seed(3)).is_ok());
    assert!(!compare_golden("x f 0 inf\n", "x f 0 1.0\n", 1e-13).passed());
    assert!(compare_golden("x f 0 1.0  \n", "x f 0 1.0\n", 1e-13).passed());
}

/// F(q; b, Ω) = q³ − q − (Ω − b): an S-shaped branch over Ω with folds at
/// Ω − b = ±2/(3√3). From q = −1.2 at Ω = 0 (b = 4) the lower part rises to
/// the fold at Ω = 4 + 2/(3√3) = 4.385 and turns back; the upper part
/// (q > 1) exists beyond it.
#[derive(Clone, Copy)]
struct SCurve;

impl Model<1, 1> for SCurve {
    const NAME: &'static str = "s_curve";
    const FILE: &'static str = "tests/trust.rs";
    const DESCRIPTION: &'static str = "an S-shaped branch over Ω";
    const NQ: usize = 1;
    const COORDINATES: &'static [spintol::Coordinate] =
        &[spintol::Coordinate { name: "q", kind: spintol::CoordKind::Length, initial: -1.2 }];
    const MULTIPLIERS: &'static [&'static str] = &[];
    const PARAMETERS: &'static [spintol::Parameter] =
        &[spintol::Parameter { name: "b", nominal: 4.0, unit: "rad/s", description: "", tolerance: None }];
    const NOMINAL: [f64; 1] = [4.0];
    const INITIAL_GUESS: [f64; 1] = [-1.2];
    const OPS: &'static [(&'static str, spintol::OpCount)] = &[];
    fn parameter_domain(&self, _: &[f64; 1]) -> Option<spintol::model::DomainViolation> {
        None
    }
    fn v_eff(&self, z: &[f64; 1], b: &[f64; 1], w: f64) -> f64 {
        z[0].powi(4) / 4.0 - z[0] * z[0] / 2.0 - (w - b[0]) * z[0]
    }
    fn residual(&self, z: &[f64; 1], b: &[f64; 1], w: f64, out: &mut [f64; 1]) {
        out[0] = z[0].powi(3) - z[0] - (w - b[0]);
    }
    fn jacobian(&self, z: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [[f64; 1]; 1]) {
        out[0][0] = 3.0 * z[0] * z[0] - 1.0;
    }
    fn jacobian_magnitude(&self, z: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [[f64; 1]; 1]) {
        out[0][0] = 3.0 * z[0] * z[0] + 1.0;
    }
    fn d_params(&self, _: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [[f64; 1]; 1]) {
        out[0][0] = 1.0;
    }
    fn d_omega(&self, _: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [f64; 1]) {
        out[0] = -1.0;
    }
    fn d2_zz(&self, z: &[f64; 1], _: &[f64; 1], _: f64, u: &[f64; 1], v: &[f64; 1], out: &mut [f64; 1]) {
        out[0] = 6.0 * z[0] * u[0] * v[0];
    }
    fn d2_zp(&self, _: &[f64; 1], _: &[f64; 1], _: f64, _: &[f64; 1], out: &mut [[f64; 1]; 1]) {
        out[0][0] = 0.0;
    }
    fn d2_pp(&self, _: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [[[f64; 1]; 1]; 1]) {
        out[0][0][0] = 0.0;
    }
    fn d2_zw(&self, _: &[f64; 1], _: &[f64; 1], _: f64, _: &[f64; 1], out: &mut [f64; 1]) {
        out[0] = 0.0;
    }
    fn d2_pw(&self, _: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [[f64; 1]; 1]) {
        out[0][0] = 0.0;
    }
    fn d2_ww(&self, _: &[f64; 1], _: &[f64; 1], _: f64, out: &mut [f64; 1]) {
        out[0] = 0.0;
    }
}

impl spintol::model::ScalarResidual<1, 1> for SCurve {
    fn residual_generic<T: spintol::scalar::Scalar>(&self, z: &[T; 1], b: &[T; 1], w: T, out: &mut [T; 1]) {
        out[0] = z[0].powi(3) - z[0] - (w - b[0]);
    }
}

/// The least-σ search covers the part of the branch up to its first turn:
/// past the fold, the range's end lies on another part of the branch and
/// must not be reported (it was, as Ω = 10 with q ≈ 2).
#[test]
fn least_sigma_stays_on_the_part_of_the_branch_before_a_fold() {
    // The hand-written model is exact: check it first.
    let r = spintol::verify::check(&SCurve, &spintol::verify::VerifySettings::default()).unwrap();
    assert!(r.passed(), "{r}");
    let st = Study::new(SCurve, 0.0).tolerance("b", spintol::stats::Tolerance::normal(0.03)).unwrap();
    let fold = 4.0 + 2.0 / (3.0 * 3f64.sqrt());
    let m = st.min_sigma_speed("q", 0.0..=10.0, 200).unwrap();
    assert!(m.omega < fold, "least σ at Ω = {} beyond the fold at {fold}", m.omega);
    // On the lower part σ(q) = σ_b / |3q² − 1| is least at Ω = 0, the end
    // farthest from the fold.
    assert!(m.omega.abs() < 1e-9, "{m:?}");
    let turn = m.turned_at.expect("the trace turned at the fold");
    assert!((turn - fold).abs() < 0.05, "turned at {turn}, fold at {fold}");
}

/// A range narrower than the corrector resolves (here 1e-10 rad/s at
/// 4 rad/s) gives its grid values by direct solves instead of failing with
/// "could not be followed ... with the smallest step".
#[test]
fn a_range_below_the_correctors_resolution_is_solved_directly() {
    let cs = ContinuationSettings::new(4.0, 4.0 + 1e-10).grid(2e-11);
    let s = sweep(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, (4.0, 4.0 + 1e-10), cs, false).unwrap();
    assert_eq!(s.points.len(), 6, "{:?}", s.points.iter().map(|p| p.omega).collect::<Vec<_>>());
    assert!(matches!(s.stop, StopReason::LeftRange { .. }), "{:?}", s.stop);
    let direct =
        solve(&Governor, &Governor::INITIAL_GUESS, &Governor::NOMINAL, 4.0 + 1e-10, &Settings::default()).unwrap();
    assert!((s.points[5].z[0] - direct.z[0]).abs() < 1e-12);
}
