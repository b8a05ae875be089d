//! Trust, second round (issue 19): one test per wrong answer, misleading
//! result or message a hostile user found, each named for what it guards
//! and compared with a closed form where one exists. (Model-file problems
//! are fixtures in tests/fixtures/bad/, checked by bad_models.rs.)

use assert_cmd::Command;
use spintol::models::bead_on_hoop::BeadOnHoop;
use spintol::solve::{solve, Settings, Stability};
use spintol::test_models::porter::Porter;
use spintol::test_models::written_domain::WrittenDomain;
use spintol::{Error, Model};

fn spintol(args: &[&str]) -> std::process::Output {
    Command::cargo_bin("spintol").unwrap().args(args).output().unwrap()
}

fn stdout(args: &[&str]) -> String {
    let out = spintol(args);
    assert!(out.status.success(), "spintol {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

/// The one-arm Porter governor's closed forms (tests/models/porter.yaml):
/// cos θ = N/(L D), lift = 2L − 2N/D with N = (m + 2M) g + 2 k l0,
/// D = m Ω² + 4k; the lifted branch exists above
/// Ω_c² = ((m + 2M) g − 2k (2L − l0))/(m L).
fn porter_lifted(omega: f64, b: &[f64; 6]) -> (f64, f64) {
    let [l, m, big_m, k, l0, g] = *b;
    let n = (m + 2.0 * big_m) * g + 2.0 * k * l0;
    let d = m * omega * omega + 4.0 * k;
    ((n / (l * d)).acos(), 2.0 * l - 2.0 * n / d)
}

// ------------------------------------------------------------ wrong answers

/// Item 3: `-L/2 + sqrt(L-1)^2 - (L-1)` simplifies to -L/2, but is defined
/// only for L ≥ 1: that is a condition of the parameter domain (refused by
/// every solve), not silently widened. A rate `sqrt(omega)` makes Ω ≥ 0
/// the model's speed domain. Inside both, the conical pendulum's closed
/// form cos θ = 3g/(2LΩ²) holds (the bar is not affected by the rotor on
/// its own axis, nor by the part held at rate 0).
#[test]
fn a_formula_is_defined_where_it_is_written_not_where_it_simplifies() {
    let st = WrittenDomain::study(5.0);
    let eq = st.equilibrium().unwrap();
    let want = (3.0 * 9.81 / (2.0 * 1.2 * 25.0_f64)).acos();
    assert!((eq.value("theta").unwrap() - want).abs() < 1e-12, "{} vs {want}", eq.value("theta").unwrap());
    match st.clone().set("L", 0.9) {
        Err(Error::OutsideDomain { condition, value }) => {
            assert!(condition.contains("sqrt(L-1)"), "{condition}");
            assert!((value + 0.1).abs() < 1e-12);
        }
        other => panic!("L = 0.9 must be outside the domain: {other:?}"),
    }
    let mut b = WrittenDomain::NOMINAL;
    b[0] = 0.9;
    assert!(matches!(
        solve(&WrittenDomain, &WrittenDomain::INITIAL_GUESS, &b, 5.0, &Settings::default()),
        Err(Error::OutsideDomain { .. })
    ));
    match st.clone().at(-1.0).equilibrium() {
        Err(Error::OutsideDomain { condition, .. }) => assert!(condition.contains("sqrt(omega)"), "{condition}"),
        other => panic!("Ω = −1 is outside the rate's domain: {other:?}"),
    }
    assert!(WrittenDomain.speed_domain(&WrittenDomain::NOMINAL, 0.0).is_none());
}

// ---------------------------------------------------- results that mislead

/// Item 8: an unstable state is an answer of `equilibrium`, and
/// `stable_equilibrium` names where the mechanism settles: the Porter
/// governor at 30 rad/s from the file's guess reaches the rest state θ = 0
/// (unstable: Ω_c = 6.73 rad/s), and descending along its unstable mode
/// reaches the lifted state of the closed form.
#[test]
fn an_unstable_equilibrium_leads_to_the_stable_one_it_settles_in() {
    let st = Porter::study(30.0);
    let eq = st.equilibrium().unwrap();
    assert!(eq.value("theta").unwrap().abs() < 1e-9, "{:?}", eq.z);
    assert_eq!(eq.stability().verdict, Stability::Unstable { negative: 1 });
    let settled = st.stable_equilibrium().unwrap();
    assert_eq!(settled.stability().verdict, Stability::Stable);
    let (theta, lift) = porter_lifted(30.0, &Porter::NOMINAL);
    assert!((settled.value("theta").unwrap().abs() - theta).abs() < 1e-10, "{:?} vs {theta}", settled.z);
    assert!((settled.value("lift").unwrap() - lift).abs() < 1e-10);
    // A stable state is its own answer.
    let low = Porter::study(3.0);
    assert_eq!(low.stable_equilibrium().unwrap().z, low.equilibrium().unwrap().z);
    // The command says so.
    let out = stdout(&["solve", "double_pendulum", "--omega", "4", "--guess", "theta1=0", "--guess", "theta2=0"]);
    assert!(
        out.contains("stability: unstable") && out.contains("settles at the stable equilibrium theta1 = 1.055"),
        "{out}"
    );
    let json: serde_json::Value = serde_json::from_str(&stdout(&[
        "solve",
        "double_pendulum",
        "--omega",
        "4",
        "--guess",
        "theta1=0",
        "--guess",
        "theta2=0",
        "--json",
    ]))
    .unwrap();
    let settles = &json["settles_at"]["values"];
    assert!(settles[0]["value"].as_f64().unwrap().abs() > 0.5, "{json}");
}

/// Item 10: a far angle guess that converges is an answer, with the angle
/// reduced to (−π, π] where the model is periodic in it (bead on a hoop:
/// from 10⁶ rad, the state found is an equilibrium of the hoop there).
#[test]
fn a_far_angle_guess_is_solved_with_the_angle_reduced() {
    let e = BeadOnHoop::study(6.0).guess("theta", 1e6).unwrap().equilibrium().unwrap();
    let theta = e.value("theta").unwrap();
    assert!(theta.abs() <= std::f64::consts::PI, "{theta}");
    let near = BeadOnHoop::study(6.0).guess("theta", theta).unwrap().equilibrium().unwrap();
    assert!((near.value("theta").unwrap() - theta).abs() < 1e-12);
    let mut f = [0.0; 1];
    BeadOnHoop.residual(&e.z, &BeadOnHoop::NOMINAL, 6.0, &mut f);
    assert!(f[0].abs() < 1e-12, "{f:?}");
}

/// Item 5: a placement stays on the branch it starts from. At 15 rad/s the
/// lifted branch of the Porter governor has its zero of ∂lift/∂k at
/// l0 = 2 (m + 2M) g/(m Ω²) = 0.436 m, but there Ω_c = 17.8 rad/s > 15: the
/// lifted state does not exist, and the rest state θ = 0 (where lift ≡ 0,
/// so ∂lift/∂k vanishes trivially) is no design. Without and with a range:
/// no placement, with the reason. At 20 rad/s the zero is on the branch:
/// l0 = 0.24525 m, found to the closed form.
#[test]
fn a_placement_stays_on_the_branch_it_started_from() {
    let st = Porter::study(15.0);
    assert!(st.equilibrium().unwrap().value("theta").unwrap() > 0.3, "starts lifted");
    for range in [None, Some(0.2..=0.5)] {
        match st.place("lift", "k", &["l0"], range.clone()) {
            Err(Error::NoPlacement { reason, .. }) => {
                let on_branch = matches!(
                    reason,
                    spintol::PlacementFailure::BranchEnds { .. } | spintol::PlacementFailure::NoZeroInScan { .. }
                );
                assert!(on_branch && reason.to_string().contains("branch"), "{range:?}: {reason}");
            }
            other => panic!("{range:?}: expected no placement, got {other:?}"),
        }
    }
    let at = 20.0;
    let p = Porter::study(at).place("lift", "k", &["l0"], None).unwrap();
    let b = Porter::NOMINAL;
    let want = 2.0 * (b[1] + 2.0 * b[2]) * b[5] / (b[1] * at * at);
    assert!((p.adjusted[0].after - want).abs() < 1e-9 * want, "{} vs {want}", p.adjusted[0].after);
    let mut after = b;
    after[4] = p.adjusted[0].after;
    let (theta, lift) = porter_lifted(at, &after);
    assert!((p.z[0] - theta).abs() < 1e-9 && (p.z[1] - lift).abs() < 1e-9, "{:?}", p.z);
    // A sensitivity that vanishes identically (the double pendulum hanging
    // below its first critical speed: every ∂θ/∂b is 0) has nothing to place.
    let dp = spintol::models::double_pendulum::DoublePendulum::study(2.0).guess("theta1", 0.0).unwrap();
    let dp = dp.guess("theta2", 0.0).unwrap();
    match dp.place("theta1", "L1", &["m2"], None) {
        Err(Error::NoPlacement { reason, .. }) => {
            assert!(matches!(reason, spintol::PlacementFailure::VanishesIdentically { .. }), "{reason}")
        }
        other => panic!("expected no placement, got {other:?}"),
    }
}

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_str(&stdout(args)).unwrap()
}

/// The gyroscope's critical speed at θ = π in closed form: the steady
/// precession condition linearized about the hanging rotor,
/// (A − C) Ω² + C s Ω − m g l = 0 with A = m r²/4 + m l², C = m r²/2.
fn gyroscope_critical(p: &[f64; 5]) -> f64 {
    let [m, r, l, s, g] = *p;
    let (a, c) = (m * r * r / 4.0 + m * l * l, m * r * r / 2.0);
    (-c * s + ((c * s).powi(2) + 4.0 * (a - c) * m * g * l).sqrt()) / (2.0 * (a - c))
}

/// Item 1: a model whose rates are not proportional to Ω (the gyroscope's
/// rotor spins at s) has no critical speeds of K φ = Ω² G φ; the scatter is
/// that of the traced pitchfork: its speed and exact gradient against the
/// closed form (∂Ω_c/∂m = 0), σ under the tolerances against Monte Carlo of
/// recomputed speeds. (It listed a speed of 4.711 rad/s that does not exist.)
#[test]
fn the_scatter_of_a_critical_speed_is_that_of_the_traced_pitchfork() {
    use spintol::models::gyroscope::Gyroscope;
    let rest = [std::f64::consts::PI];
    assert!(matches!(
        spintol::sweep::critical::critical_speeds(&Gyroscope, &rest, &Gyroscope::NOMINAL),
        Err(Error::NotARestState { .. })
    ));
    let doc = json(&[
        "critical",
        "gyroscope",
        "--omega",
        "1:30",
        "--guess",
        "theta=3.14159",
        "--tol",
        "m=1%",
        "--tol",
        "r=0.5%",
        "--tol",
        "l=1%",
        "--tol",
        "s=2%",
        "--mc",
        "2000",
        "--json",
    ]);
    assert!(doc["from_linearized_problem"].is_null(), "{doc}");
    let rows = doc["scatter"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{doc}");
    let b = Gyroscope::NOMINAL;
    let wc = gyroscope_critical(&b);
    assert!((rows[0]["omega_rad_s"].as_f64().unwrap() - wc).abs() < 1e-8 * wc, "{} vs {wc}", rows[0]["omega_rad_s"]);
    for (k, g) in rows[0]["gradient"].as_array().unwrap().iter().enumerate() {
        let h = 1e-4 * b[k];
        let (mut p, mut q) = (b, b);
        p[k] += h;
        q[k] -= h;
        let fd = (gyroscope_critical(&p) - gyroscope_critical(&q)) / (2.0 * h);
        let got = g["domega_dparam"].as_f64().unwrap();
        assert!((got - fd).abs() <= 1e-6 * fd.abs().max(1e-6 * wc / b[k]), "∂Ω_c/∂{}: {got} vs {fd}", g["parameter"]);
    }
    let sigma = rows[0]["sigma_first_order_rad_s"].as_f64().unwrap();
    let mc = &rows[0]["monte_carlo"];
    assert_eq!(mc["valid"].as_u64(), Some(2000), "{mc}");
    let (s, se) = (mc["sigma_rad_s"].as_f64().unwrap(), mc["sigma_standard_error_rad_s"].as_f64().unwrap());
    assert!((s - sigma).abs() < 4.0 * se, "Monte Carlo σ {s} ± {se} against {sigma}");
}

/// Item 2: J depends on Ω², so the linearized critical speeds are ±Ω_c, and
/// a negative range finds them as the traced branch does (it reported none,
/// then a disagreement). Each with its scatter: the gradient changes sign.
#[test]
fn negative_speeds_have_the_mirrored_critical_speeds() {
    let doc = json(&["critical", "double_pendulum", "--omega", "-10:-1", "--json"]);
    let lin: Vec<f64> =
        doc["from_linearized_problem"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(lin.len(), 2, "{doc}");
    assert!((lin[0] + 7.188670870).abs() < 1e-8 && (lin[1] + 2.680114012).abs() < 1e-8, "{lin:?}");
    assert!(doc["disagreements"].as_array().unwrap().is_empty(), "{doc}");
    let doc = json(&["critical", "double_pendulum", "--omega", "-10:10", "--tol", "L1=0.3%", "--json"]);
    let rows = doc["scatter"].as_array().unwrap();
    let speeds: Vec<f64> = rows.iter().map(|r| r["omega_rad_s"].as_f64().unwrap()).collect();
    assert_eq!(speeds.len(), 4, "{speeds:?}");
    let grad = |i: usize| rows[i]["gradient"][0]["domega_dparam"].as_f64().unwrap();
    assert!((speeds[0] + speeds[3]).abs() < 1e-9 && (speeds[1] + speeds[2]).abs() < 1e-9, "{speeds:?}");
    assert!((grad(0) + grad(3)).abs() < 1e-9 * grad(0).abs() && (grad(1) + grad(2)).abs() < 1e-9 * grad(1).abs());
    // A placement at a negative speed is the mirror of the positive one.
    let p = |w: &str| {
        json(&["place", "governor", "--output", "d", "--param", "m_ball", "--at", w, "--adjust", "L", "--json"])
    };
    let (neg, pos) = (p("-10"), p("10"));
    let after = |d: &serde_json::Value| d["adjusted"][0]["after"].as_f64().unwrap();
    assert!((after(&neg) - after(&pos)).abs() < 1e-12, "{neg} {pos}");
}

/// Item 11: a tolerance far below the output's resolution gives the same
/// first- and second-order σ, computed on scaled values, and no warning
/// that second-order terms are large (they were reported as σ₂ = 0).
#[test]
fn a_tiny_tolerance_has_consistent_first_and_second_order_sigma() {
    use spintol::models::governor::Governor;
    for t in [1e-300, 1e-100, 1e-20] {
        let p = Governor::study(4.0).tolerance("k", spintol::stats::Tolerance::normal(t)).unwrap().propagate().unwrap();
        for r in &p.responses {
            let s2 = r.sigma_second_order.unwrap();
            assert!(r.sigma_first_order > 0.0, "{t}: {r:?}");
            assert!((s2 / r.sigma_first_order - 1.0).abs() < 1e-9, "{t}: {} vs {s2}", r.sigma_first_order);
            assert!(r.nonlinearity < 1e-9, "{t}: {}", r.nonlinearity);
        }
    }
    let out = spintol(&["tolerance", "governor", "--omega", "4", "--tol", "k=1e-300"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && !err.contains("second-order terms"), "{err}");
}

/// Item 13: a Monte Carlo at every grid point of a sweep runs the points
/// in parallel, each without starting threads, with the same numbers as a
/// Monte Carlo of the study at each point's equilibrium.
#[test]
fn a_sweep_monte_carlo_matches_the_monte_carlo_at_each_point() {
    use spintol::models::governor::Governor;
    use spintol::stats::monte_carlo::{McSettings, Sampler};
    let st = Governor::study(2.0).model_tolerances();
    let mc = McSettings::new(50, 7, Sampler::Plain);
    let sw = st.sweep(6.0, &spintol::sweep::SweepOptions::grid(1.0).with_monte_carlo(mc.clone())).unwrap();
    assert_eq!(sw.monte_carlo.len(), sw.points.len());
    for (p, r) in sw.points.iter().zip(&sw.monte_carlo) {
        let at = st.clone().at(p.omega).guess("d", p.z[0]).unwrap().monte_carlo(&mc).unwrap();
        let r = r.as_ref().unwrap();
        assert_eq!(r.valid, at.valid);
        assert!((r.outputs[0].sigma - at.outputs[0].sigma).abs() <= 1e-12 * at.outputs[0].sigma, "Ω = {}", p.omega);
    }
}

// ------------------------------------------------------------------ messages

/// Item 15: every output path creates its missing directories (the sweep's
/// CSV and figure failed with "No such file or directory").
#[test]
fn every_output_path_creates_its_directory() {
    let dir = std::env::temp_dir().join(format!("spintol-paths-{}", std::process::id()));
    let csv = dir.join("missing dir/a b.csv");
    let svg = dir.join("missing/a.svg");
    let out = spintol(&[
        "sweep",
        "governor",
        "--omega",
        "1:3:1",
        "--csv",
        csv.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(csv.exists() && svg.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Item 16: a closed standard output is an error (exit 1, like a full
/// disk); a pipe closed by its reader stays quiet (exit 0).
#[cfg(target_os = "linux")]
#[test]
fn a_closed_standard_output_is_an_error() {
    let bin = assert_cmd::cargo::cargo_bin("spintol");
    let closed =
        std::process::Command::new("sh").arg("-c").arg(format!("'{}' models >&-", bin.display())).output().unwrap();
    assert_eq!(closed.status.code(), Some(1), "{}", String::from_utf8_lossy(&closed.stderr));
    assert!(String::from_utf8_lossy(&closed.stderr).contains("standard output is closed"));
    let null = std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("'{}' models > /dev/null", bin.display()))
        .output()
        .unwrap();
    assert_eq!(null.status.code(), Some(0));
}

/// Items 17 and 18: the exact number of grid points; a spec below the
/// output's resolution says so.
#[test]
fn limits_are_stated_exactly() {
    let out = spintol(&["sweep", "governor", "--omega", "1:8:7e-5"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("gives 100001 points"), "{err}");
    let out = spintol(&["allocate", "governor", "--omega", "4", "--output", "d", "--spec", "1e-300"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("below the resolution of the output"), "{err}");
}

// ------------------------------------------------- found by the hostile pass

/// A trace over a range far wider than its features, or across Ω = 0, finds
/// every critical point: steps are at most a quarter of |Ω| there, and the
/// last step ends at the range instead of overshooting it (the gyroscope
/// over [−10⁴, −1] stepped from −475 to +25 across −27.5 and, outside the
/// range, +8.48: two crossings that cancel, and neither was reported).
#[test]
fn a_wide_range_or_one_across_zero_misses_no_critical_point() {
    use spintol::models::gyroscope::Gyroscope;
    let [m, r, l, s, g] = Gyroscope::NOMINAL;
    let (a, c) = (m * r * r / 4.0 + m * l * l, m * r * r / 2.0);
    let negative = (-c * s - ((c * s).powi(2) + 4.0 * (a - c) * m * g * l).sqrt()) / (2.0 * (a - c));
    let speeds = |args: &[&str]| -> Vec<f64> {
        json(args)["on_traced_branch"].as_array().unwrap().iter().map(|p| p["omega_rad_s"].as_f64().unwrap()).collect()
    };
    let found = speeds(&["critical", "gyroscope", "--guess", "theta=3.14159", "--omega=-1e4:-1", "--json"]);
    assert_eq!(found.len(), 1, "{found:?}");
    assert!((found[0] - negative).abs() < 1e-8 * negative.abs(), "{found:?} vs {negative}");
    let found = speeds(&["critical", "gyroscope", "--guess", "theta=3.14159", "--omega=-30:3000", "--json"]);
    assert_eq!(found.len(), 2, "{found:?}");
    let doc = json(&["critical", "double_pendulum", "--omega=-10:1e4", "--json"]);
    assert_eq!(doc["on_traced_branch"].as_array().unwrap().len(), 4, "{doc}");
    assert!(doc["disagreements"].as_array().unwrap().is_empty(), "{doc}");
}

/// A spec so loose that the tolerances meeting it reach beyond the
/// second-order expansion (±10¹⁰ m on the collar: a ±10⁵ m attachment
/// distance) is no allocation, with the reason.
#[test]
fn an_allocation_beyond_the_expansion_is_refused() {
    for spec in ["1e10", "1"] {
        let out = spintol(&["allocate", "governor", "--omega", "4", "--output", "d", "--spec", spec]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{spec}: {err}");
        assert!(err.contains("beyond the second-order expansion"), "{spec}: {err}");
    }
}

/// A Monte Carlo sample whose rates are no longer proportional to Ω (the
/// gyroscope's rotor rate toleranced about s = 0) moves the critical speed
/// by Newton on its critical eigenvalue instead of failing.
#[test]
fn critical_speed_samples_off_the_linearized_form_are_recomputed() {
    let doc = json(&[
        "critical",
        "gyroscope",
        "--guess",
        "theta=3.141592653589793",
        "--set",
        "s=0",
        "--omega",
        "1:30",
        "--tol",
        "s=1",
        "--mc",
        "400",
        "--json",
    ]);
    let row = &doc["scatter"][0];
    let mc = &row["monte_carlo"];
    assert_eq!(mc["valid"].as_u64(), Some(400), "{doc}");
    let (sigma, s_mc, se) = (
        row["sigma_first_order_rad_s"].as_f64().unwrap(),
        mc["sigma_rad_s"].as_f64().unwrap(),
        mc["sigma_standard_error_rad_s"].as_f64().unwrap(),
    );
    assert!((s_mc - sigma).abs() < 4.0 * se, "{s_mc} ± {se} against {sigma}");
}

/// The descent reports angles in (−π, π] (from θ = π the bead settles at
/// −0.9944, not 5.2888), and an even number of negative modes is "not a
/// minimum", not "unstable" beside an "undecided" verdict.
#[test]
fn the_settled_state_is_reported_plainly() {
    let out = stdout(&["solve", "bead_on_hoop", "--omega", "6", "--guess", "theta=3.14159"]);
    let want = (9.81_f64 / (BeadOnHoop::NOMINAL[0] * 36.0)).acos();
    let line = out.lines().last().unwrap();
    let theta: f64 = line.rsplit("theta = ").next().unwrap().trim().parse().unwrap();
    assert!((theta.abs() - want).abs() < 1e-8 && theta.abs() <= std::f64::consts::PI, "{line}");
    let out = stdout(&["solve", "double_pendulum", "--omega", "8", "--guess", "theta1=0", "--guess", "theta2=0"]);
    assert!(out.contains("not a minimum of the amended potential") && !out.contains("is unstable"), "{out}");
}
