//! End-to-end tests of the robust-design commands (`place`, `allocate`,
//! `critical --tol`, `zero --tol`, `sweep --spec`): their JSON against the
//! physics' closed forms and the library, their figures, and hostile
//! arguments with their exit codes.

use spintol::models::governor::Governor;
use spintol::Model;

use crate::cli_support;
use cli_support::{json, spintol};

fn tmp(name: &str) -> String {
    let dir = std::env::temp_dir().join(format!("spintol-cli-design-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir.join(name).to_string_lossy().into_owned()
}

/// L that puts the governor's ball-mass zero at Ω (tests/suite/design.rs derives it).
fn l_for(omega: f64) -> f64 {
    let b = Governor::NOMINAL;
    let d0 = b[4] + b[6] * b[7] / b[3];
    let cos0 = (d0 * d0 + b[1] * b[1] - b[2] * b[2]) / (2.0 * b[1] * d0);
    b[7] / (omega * omega * cos0)
}

#[test]
fn place_puts_the_ball_mass_zero_at_ten_rad_s_and_draws_both_sigmas() {
    let plot = tmp("place.svg");
    let v = json(&[
        "place", "governor", "--output", "d", "--param", "m_ball", "--at", "10", "--adjust", "L", "--plot", &plot,
        "--json",
    ]);
    let after = v["adjusted"][0]["after"].as_f64().unwrap();
    assert!((after - l_for(10.0)).abs() <= 1e-9 * after, "L = {after}, closed form {}", l_for(10.0));
    assert!(v["after"]["sensitivity"].as_f64().unwrap().abs() < 1e-10);
    // σ(d) drops: m_ball ± 3 % no longer acts on d at 10 rad/s.
    let (s0, s1) =
        (v["before"]["sigma_first_order"].as_f64().unwrap(), v["after"]["sigma_first_order"].as_f64().unwrap());
    assert!(s1 < s0, "σ before {s0}, after {s1}");
    let svg = std::fs::read_to_string(&plot).expect("figure written");
    assert!(svg.contains("before") && svg.contains("after (L)"));
}

#[test]
fn place_without_a_solution_in_the_range_fails_with_the_closest_value() {
    let out = spintol(&[
        "place",
        "governor",
        "--output",
        "d",
        "--param",
        "m_ball",
        "--at",
        "10",
        "--adjust",
        "L",
        "--range",
        "0.2:0.3",
        "--plot",
        &tmp("none.svg"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("closest found: 0.2"), "{err}");
    assert!(out.stdout.is_empty());
}

#[test]
fn allocate_meets_the_spec_to_first_order_and_in_monte_carlo() {
    let plot = tmp("allocate.svg");
    let v = json(&[
        "allocate", "governor", "--omega", "4", "--output", "d", "--spec", "50e-6", "--mc", "20000", "--plot", &plot,
        "--json",
    ]);
    let allowed = v["sigma_allowed"].as_f64().unwrap();
    assert!((allowed - 50e-6 / 3.0).abs() < 1e-18);
    assert!((v["sigma_first_order"].as_f64().unwrap() - allowed).abs() <= 1e-9 * allowed);
    let y = &v["yield_allocated"];
    let (p, se) = (y["within_spec"].as_f64().unwrap(), y["standard_error"].as_f64().unwrap());
    assert!((p - 0.9973).abs() <= 4.0 * se + 1e-3, "yield {p} ± {se}");
    // The model's own tolerances miss the spec by far.
    assert!(v["yield_current"]["within_spec"].as_f64().unwrap() < 0.5);
    let shares: f64 = v["parameters"].as_array().unwrap().iter().map(|p| p["allocated_share"].as_f64().unwrap()).sum();
    assert!((shares - 1.0).abs() < 1e-12);
    assert!(std::fs::read_to_string(&plot).expect("figure").contains("<rect"));
}

#[test]
fn the_critical_speed_of_the_hoop_scatters_as_omega_over_two_r() {
    let v = json(&["critical", "bead_on_hoop", "--omega", "0.5:10", "--tol", "R=1%", "--json"]);
    let s = &v["scatter"][0];
    let wc = s["omega_rad_s"].as_f64().unwrap();
    let names = spintol::models::bead_on_hoop::BeadOnHoop::INFO.param_names();
    let r = names.iter().position(|n| *n == "R").unwrap();
    let big_r = spintol::models::bead_on_hoop::BeadOnHoop::NOMINAL[r];
    let sigma = s["sigma_first_order_rad_s"].as_f64().unwrap();
    let exact = wc / (2.0 * big_r) * (0.01 * big_r / 3.0);
    assert!((sigma - exact).abs() <= 1e-9 * exact, "σ(Ω_c) = {sigma}, closed form {exact}");
}

#[test]
fn zero_speeds_get_their_scatter_and_a_histogram() {
    let plot = tmp("zero_hist.svg");
    let v = json(&[
        "zero", "governor", "--output", "d", "--param", "m_ball", "--omega", "1:14", "--tol", "a=3%", "--mc", "300",
        "--plot", &plot, "--json",
    ]);
    let s = &v["scatter"][0];
    let mc = &s["monte_carlo"];
    let (sd, se) = (mc["sigma_rad_s"].as_f64().unwrap(), mc["sigma_standard_error_rad_s"].as_f64().unwrap());
    let sigma = s["sigma_first_order_rad_s"].as_f64().unwrap();
    assert!((sd - sigma).abs() <= 4.0 * se, "MC {sd} ± {se}, analytic {sigma}");
    assert_eq!(mc["failed"].as_u64(), Some(0));
    assert!(std::fs::read_to_string(&plot).expect("histogram").contains("analytic σ"));
}

#[test]
fn sweep_spec_windows_end_where_sigma_meets_the_allowed_sigma() {
    let v = json(&["sweep", "governor", "--omega", "1:14:0.5", "--spec", "d=0.2e-3", "--json"]);
    let spec = &v["spec"];
    let allowed = spec["sigma_allowed"].as_f64().unwrap();
    let crossings: Vec<f64> = spec["crossings_rad_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(crossings.len(), 2, "{spec}");
    for w in crossings {
        let st = Governor::study(w).model_tolerances();
        let s = st.propagate().expect("propagate").response("d").expect("d").sigma_first_order;
        assert!((s - allowed).abs() <= 1e-6 * allowed, "σ({w}) = {s}, allowed {allowed}");
    }
    let least = spec["least_sigma_omega_rad_s"].as_f64().unwrap();
    let w = &spec["windows_rad_s"][0];
    assert!(least > w[0].as_f64().unwrap() && least < w[1].as_f64().unwrap());
}

#[test]
fn hostile_design_arguments_are_usage_errors() {
    let cases: &[&[&str]] = &[
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "0"],
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "nan"],
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e-5:1.5"],
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e-5", "--cost", "k=0,0,1"],
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e-5", "--min", "a=1", "--max", "a=0.5"],
        &["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e-5", "--params", "a,a"],
        &["allocate", "governor", "--omega", "4", "--output", "nope", "--spec", "1e-5"],
        &["place", "governor", "--output", "d", "--param", "m_ball", "--at", "10", "--adjust", "L", "--adjust", "L"],
        &[
            "place", "governor", "--output", "d", "--param", "m_ball", "--at", "10", "--adjust", "L", "--range",
            "0.3:0.2",
        ],
        &[
            "place", "governor", "--output", "d", "--param", "m_ball", "--at", "10", "--adjust", "L", "--adjust", "a",
            "--range", "0.1:0.2",
        ],
        &["zero", "governor", "--output", "d", "--param", "m_ball", "--omega", "1:14", "--tol", "a=3%", "--mc", "1e6"],
        &["sweep", "governor", "--omega", "1:14:0.5", "--spec", "d=-1"],
        &["sweep", "governor", "--omega", "1:14:0.5", "--spec", "zz=1"],
    ];
    for args in cases {
        let out = spintol(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{args:?}: one line, got {err}");
        assert!(!err.contains("panicked") && !err.contains("NaN"), "{args:?}: {err}");
    }
}

/// What a hostile tester found, each now right or a typed error.
#[test]
fn placement_never_returns_a_trivial_or_noise_design() {
    // Newton from L = 0.16 at 3 rad/s heads for L = 0, where ∂d/∂m_ball
    // vanishes trivially: an error, not a pendulum of length 0.
    let out = spintol(&[
        "place",
        "governor",
        "--output",
        "d",
        "--param",
        "m_ball",
        "--at",
        "3",
        "--adjust",
        "L",
        "--plot",
        &tmp("t.svg"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("trivial zero"));
    // Bracketing finds the real one whatever the range's extent.
    for range in ["0.01:2", "0.01:3", "0.01:10", "-1:2"] {
        let v = json(&[
            "place",
            "governor",
            "--output",
            "d",
            "--param",
            "m_ball",
            "--at",
            "3",
            "--adjust",
            "L",
            "--range",
            range,
            "--plot",
            &tmp("r.svg"),
            "--json",
        ]);
        let after = v["adjusted"][0]["after"].as_f64().unwrap();
        assert!((after - l_for(3.0)).abs() <= 1e-8 * after, "--range {range}: L = {after}, closed form {}", l_for(3.0));
    }
    // Below the first critical speed ∂θ1/∂L1 vanishes identically (the
    // rest state): nothing to place, and said so.
    let out = spintol(&[
        "place",
        "double_pendulum",
        "--output",
        "theta1",
        "--param",
        "L1",
        "--at",
        "2",
        "--adjust",
        "L2",
        "--plot",
        &tmp("z.svg"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("vanishes identically"));
    // At the ball mass's zero-σ speed the sensitivity already vanishes
    // there (and only there): nothing to adjust.
    let v = json(&[
        "place",
        "governor",
        "--output",
        "d",
        "--param",
        "m_ball",
        "--at",
        "8.85040336014944",
        "--adjust",
        "L",
        "--plot",
        &tmp("z.svg"),
        "--json",
    ]);
    assert_eq!(v["already_zero"], true);
    assert_eq!(v["adjusted"][0]["after"], v["adjusted"][0]["before"]);
    // A negative speed is the mirror of the positive one.
    let (neg, pos) = (
        spintol(&["place", "governor", "--output", "d", "--param", "m_ball", "--at", "-1", "--adjust", "L"]),
        spintol(&["place", "governor", "--output", "d", "--param", "m_ball", "--at", "1", "--adjust", "L"]),
    );
    assert_eq!(neg.status.code(), pos.status.code());
}

#[test]
fn allocation_holds_the_other_tolerances_and_accepts_a_trivially_met_spec() {
    // Allocating a alone: k ± 0.3 % and m_ball ± 3 % are held and already
    // use up ±50 µm, so the spec cannot be met by a.
    let out = spintol(&[
        "allocate",
        "governor",
        "--omega",
        "4",
        "--output",
        "d",
        "--spec",
        "50e-6",
        "--params",
        "a",
        "--plot",
        &tmp("h.svg"),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("held (k, m_ball)"));
    // With a looser spec a gets what the held ones leave: σ² = σ_a² + σ_held² = allowed².
    let v = json(&[
        "allocate",
        "governor",
        "--omega",
        "4",
        "--output",
        "d",
        "--spec",
        "1e-3",
        "--params",
        "a",
        "--mc",
        "0",
        "--plot",
        &tmp("h2.svg"),
        "--json",
    ]);
    assert!((v["sigma_first_order"].as_f64().unwrap() - 1e-3 / 3.0).abs() <= 1e-9 * 1e-3);
    assert_eq!(v["held"], serde_json::json!(["k", "m_ball"]));
    // The bead at rest below its critical speed does not depend on R: any tolerance meets the spec.
    let v = json(&[
        "allocate",
        "bead_on_hoop",
        "--omega",
        "2",
        "--output",
        "theta",
        "--spec",
        "0.01",
        "--mc",
        "0",
        "--plot",
        &tmp("b.svg"),
        "--json",
    ]);
    assert_eq!(v["spec_not_binding"], true);
    assert_eq!(v["parameters"][0]["no_first_order_effect"], true);
    // A cost that overflows is a usage error, not an infinite cost.
    let out = spintol(&[
        "allocate",
        "governor",
        "--omega",
        "4",
        "--output",
        "d",
        "--spec",
        "50e-6",
        "--cost",
        "a=1e308,1,1",
        "--cost",
        "k=1e308,1,1",
        "--cost",
        "m_ball=1e308,1,1",
        "--mc",
        "0",
        "--plot",
        &tmp("c.svg"),
    ]);
    // Each cost is valid; their sum overflows: a failed computation (exit
    // 1), not a bad argument.
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cost model Σ (A + B/T^k) at the allocated tolerances overflows")
    );
}

#[test]
fn spec_windows_do_not_cross_a_branch_switch_and_critical_scatter_survives_a_guess() {
    let v = json(&[
        "sweep",
        "double_pendulum",
        "--omega",
        "1:8:0.5",
        "--spec",
        "theta1=1e-3",
        "--switch",
        "--tol",
        "L1=0.3%",
        "--json",
    ]);
    let allowed = v["spec"]["sigma_allowed"].as_f64().unwrap();
    // Every grid point inside a reported window meets the spec.
    for p in v["points"].as_array().unwrap() {
        let w = p["omega_rad_s"].as_f64().unwrap();
        let s = p["sigma_first_order"]["theta1"].as_f64().unwrap();
        for win in v["spec"]["windows_rad_s"].as_array().unwrap() {
            if w >= win[0].as_f64().unwrap() && w <= win[1].as_f64().unwrap() {
                assert!(s <= allowed, "Ω = {w}: σ = {s} above {allowed} inside window {win}");
            }
        }
    }
    let v = json(&[
        "critical",
        "double_pendulum",
        "--omega",
        "0.5:9",
        "--tol",
        "L1=0.3%",
        "--guess",
        "theta1=1",
        "--guess",
        "theta2=1.2",
        "--json",
    ]);
    assert_eq!(v["scatter"].as_array().unwrap().len(), 2);
}

#[test]
fn absurd_tolerances_and_specs_give_errors_not_infinities() {
    // A spec no tolerance of `a` can reach within f64: a failed computation
    // (exit 1, an overflow), with the flag that bounds it.
    let out =
        spintol(&["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e300", "--plot", &tmp("x.svg")]);
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("the tolerance of `a` overflows f64") && err.contains("hint: give a spec"), "{err}");
    // A tolerance of 1e300 m: the zero speed's σ is finite (computed in σ
    // units) or not given, never inf.
    let v = json(&[
        "zero", "governor", "--output", "d", "--param", "m_ball", "--omega", "1:14", "--tol", "a=1e300", "--json",
    ]);
    let s = &v["scatter"][0]["sigma_first_order_rad_s"];
    assert!(s.is_null() || s.as_f64().is_some_and(f64::is_finite), "{s}");
}
