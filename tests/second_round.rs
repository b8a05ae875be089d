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
        out.contains("stability: unstable") && out.contains("settles at the stable equilibrium theta1 = "),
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
    for range in [None, Some((0.2, 0.5))] {
        match st.place("lift", "k", &["l0"], range) {
            Err(Error::NoPlacement { reason, .. }) => {
                assert!(reason.contains("branch"), "{range:?}: {reason}");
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
        Err(Error::NoPlacement { reason, .. }) => assert!(reason.contains("identically"), "{reason}"),
        other => panic!("expected no placement, got {other:?}"),
    }
}
