//! Issue 20, the front door: results and options by name, one range
//! convention, the state at rest with its multipliers, typed reasons in
//! errors, and checks made at the call that used to fail later.

use spintol::models::double_pendulum::DoublePendulum;
use spintol::models::governor::Governor;
use spintol::test_models::porter::Porter;
use spintol::{AllocateOptions, Error, Model, SweepOptions, Tolerance};

/// The rest state of a loaded linkage: q = 0 with the multiplier that
/// carries the sleeve. z = 0 (λ = 0, what `from_rest` used to start from) is
/// no equilibrium of it; the rest guess is one, at every speed, and its
/// linearized critical speed is the closed form
/// Ω_c² = ((m + 2M) g − 2k (2L − l0))/(m L) of tests/models/porter.yaml.
#[test]
fn the_rest_state_of_a_loaded_linkage_has_its_multipliers() {
    let [l, m, big_m, k, l0, g] = Porter::NOMINAL;
    let st = Porter::study(1.0).with_rest_guess().expect("q = 0 is a rest state");
    let z = *st.guess_values();
    assert_eq!(&z[..Porter::NQ], &[0.0; 2][..]);
    // The link (a distance constraint, whose multiplier is its force)
    // carries the spring's pull k (2L − l0) less the sleeve's weight M g.
    let carried = k * (2.0 * l - l0) - big_m * g;
    assert!((z[Porter::NQ].abs() - carried.abs()).abs() < 1e-9, "λ = {} vs {carried}", z[Porter::NQ]);
    let mut f = [0.0; 3];
    Porter.residual(&[0.0; 3], &Porter::NOMINAL, 1.0, &mut f);
    assert!((f[1].abs() - carried.abs()).abs() < 1e-9, "z = 0 is no equilibrium: {f:?}");
    for w in [0.0, 1.0, 5.0] {
        Porter.residual(&z, &Porter::NOMINAL, w, &mut f);
        assert!(f.iter().all(|x| x.abs() < 1e-12), "Ω = {w}: {f:?}");
    }
    let wc = (((m + 2.0 * big_m) * g - 2.0 * k * (2.0 * l - l0)) / (m * l)).sqrt();
    let lin = st.linearized_critical_speeds().unwrap();
    assert_eq!(lin.len(), 1);
    assert!((lin[0] - wc).abs() < 1e-9 * wc, "{} vs {wc}", lin[0]);
    let found = st.critical_speeds(1.0..=10.0).unwrap();
    assert!(found.from_rest_state && found.disagreements.is_empty(), "{found:?}");
    assert_eq!(found.range, (1.0, 10.0));
    assert_eq!(found.start, z);
    assert!((found.linearized.as_ref().unwrap()[0] - wc).abs() < 1e-9 * wc);
}

/// Where q = 0 does not close the constraints, the rest guess says so
/// instead of tracing from somewhere else.
#[test]
fn a_rest_guess_that_is_no_rest_state_is_an_error() {
    match Governor::study(1.0).with_rest_guess() {
        Err(Error::NotARestState { reason: spintol::NotRestReason::NotAnEquilibrium { equation, .. } }) => {
            assert!(equation < 5)
        }
        other => panic!("expected no rest state, got {other:?}"),
    }
}

/// Allocation options by name, results by name; a name that is not a
/// parameter, not allocated or given twice is refused at the call.
#[test]
fn allocation_options_and_results_are_by_name() {
    let st = Governor::study(4.0);
    let opts = AllocateOptions::new().cost("k", 0.0, 2.0, 1.0).max("a", 8e-4);
    let al = st.allocate("d", 1e-3, 0.9973, &["a", "k"], &opts).unwrap();
    let names: Vec<&str> = al.allocated.iter().map(|a| a.name()).collect();
    assert_eq!(names, ["a", "k"]);
    assert!(al.allocated[0].half_width <= 8e-4 * (1.0 + 1e-12), "{:?}", al.allocated[0]);
    // Without bounds the cost acts: for costs B_i/T_i (k_i = 1) the Lagrange
    // conditions give one multiplier μ = B_i c_i² / (2 g_i² T_i³) for all i
    // (c_i = 3 for both normal tolerances), so B = 2 on k shows in its T.
    let al = st.allocate("d", 1e-3, 0.9973, &["a", "k"], &AllocateOptions::new().cost("k", 0.0, 2.0, 1.0)).unwrap();
    let mu = |x: &spintol::Allocated, b: f64| b / (x.gradient * x.gradient * x.half_width.powi(3));
    let (a, kk) = (&al.allocated[0], &al.allocated[1]);
    assert!(a.at_bound.is_none() && kk.at_bound.is_none(), "{al:?}");
    assert!((mu(a, 1.0) / mu(kk, 2.0) - 1.0).abs() < 1e-6, "{} vs {}", mu(a, 1.0), mu(kk, 2.0));
    let bad = |o: AllocateOptions| st.allocate("d", 1e-3, 0.9973, &["a", "k"], &o).unwrap_err();
    assert!(matches!(bad(AllocateOptions::new().cost("nope", 0.0, 1.0, 1.0)), Error::UnknownName { .. }));
    let e = bad(AllocateOptions::new().max("m_ball", 1e-3)).to_string();
    assert!(e.contains("`m_ball`: it is not allocated"), "{e}");
    let e = bad(AllocateOptions::new().min("a", 1e-5).min("a", 2e-5)).to_string();
    assert!(e.contains("twice"), "{e}");
}

/// A placement's adjusted parameters and a sweep's points read by name.
#[test]
fn placements_and_branch_points_read_by_name() {
    let p = Governor::study(10.0).place("d", "m_ball", &["L"], None).unwrap();
    assert_eq!(p.adjusted[0].name(), "L");
    let st = DoublePendulum::study(3.0).tolerance_percent("L1", 0.3).unwrap();
    let sw = st.sweep(5.0, &SweepOptions::grid(0.5).with_sigma()).unwrap();
    let pt = &sw.points[1];
    assert_eq!(pt.value("theta2").unwrap(), pt.z[1]);
    assert_eq!(pt.sigma_of("theta1").unwrap(), Some(pt.sigma.unwrap()[0]));
    assert!(matches!(pt.value("theta3"), Err(Error::UnknownName { .. })));
}

/// A correlation is checked where it is set: with a uniform tolerance, or
/// one that makes the correlations no correlation matrix.
#[test]
fn correlations_are_checked_at_the_call() {
    let st = Governor::study(4.0).tolerance("a", Tolerance::uniform(1e-3)).unwrap();
    let st = st.tolerance_percent("k", 1.0).unwrap().tolerance_percent("L", 1.0).unwrap();
    let e = st.clone().correlate("a", "k", 0.5).unwrap_err().to_string();
    assert!(e.contains("uniform"), "{e}");
    let st = st.tolerance_percent("a", 1.0).unwrap();
    let st = st.correlate("a", "k", 0.5).unwrap().correlate("k", "L", 0.5).unwrap();
    // det [[1, .5, −.9], [.5, 1, .5], [−.9, .5, 1]] = −0.76.
    let e = st.clone().correlate("a", "L", -0.9).unwrap_err().to_string();
    assert!(e.contains("positive definite"), "{e}");
    // And a uniform tolerance on a correlated parameter.
    let e = st.tolerance("k", Tolerance::uniform(1.0)).unwrap_err().to_string();
    assert!(e.contains("correlated with"), "{e}");
}

/// A spec far beyond the output's scale overflows: a numeric failure with
/// its own variant, not a bad argument, and no flag name in the message.
#[test]
fn an_overflow_is_its_own_error() {
    let e = Governor::study(4.0).allocate("d", 1e300, 0.9973, &["a", "k", "m_ball"], &AllocateOptions::new());
    match e {
        Err(Error::Overflow { parameter: Some(p), .. }) => assert!(["a", "k", "m_ball"].contains(&p)),
        other => panic!("expected an overflow, got {other:?}"),
    }
}
