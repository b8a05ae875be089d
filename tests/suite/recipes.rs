//! Joint recipes (massless intermediate bodies) and applied loads against
//! closed forms (tests/models/cylindrical_collar.yaml and
//! tests/models/universal_pendulum.yaml; docs/models.md).
//!
//! Cylindrical collar: the collar (mass m, centre of mass at c from the rod)
//! at travel x and angle φ on a rod spinning about the vertical has
//! V_eff = ½ k (x − x0)² − F0 x − (m g + T) c cos φ − ½ m Ω² (x² + c² sin²φ)
//! (its inertia is isotropic, so turning it about the rod changes nothing
//! else): ∂/∂x = 0 gives x = (k x0 + F0)/(k − m Ω²), ∂/∂φ = 0 holds at φ = 0,
//! which loses stability where (m g + T) c = m Ω² c², Ω_c = √((m g + T)/(m c)).
//!
//! Universal pendulum: the bob at (e + L sin β', L sin α …) hangs in the
//! radial plane (α = 0) at the outward angle β' = −β with g tan β' = Ω² (e + L sin β').

use spintol::test_models::cylindrical_collar::CylindricalCollar;
use spintol::test_models::universal_pendulum::UniversalPendulum;
use spintol::Model;

#[test]
fn the_collar_settles_where_spring_preload_and_centrifugal_force_balance() {
    assert_eq!(CylindricalCollar::INFO.param_names(), ["m", "c", "k", "x0", "F0", "T", "g"]);
    let b = CylindricalCollar::NOMINAL;
    let (m, c, k, x0, f0, t, g) = (b[0], b[1], b[2], b[3], b[4], b[5], b[6]);
    for w in [0.0, 2.0, 5.0, 10.0] {
        let eq = CylindricalCollar::study(w).equilibrium().expect("solve");
        let x = (k * x0 + f0) / (k - m * w * w);
        assert!(
            (eq.value("x").unwrap() - x).abs() <= 1e-12 * x,
            "Ω = {w}: x = {}, closed form {x}",
            eq.value("x").unwrap()
        );
        assert!(eq.value("phi").unwrap().abs() <= 1e-12);
        // The loads act: without them the collar sits elsewhere.
        let bare = CylindricalCollar::study(w).set("F0", 0.0).unwrap().equilibrium().unwrap();
        assert!((bare.value("x").unwrap() - k * x0 / (k - m * w * w)).abs() <= 1e-12);
    }
    // The thrust raises the critical speed of φ as extra weight would.
    let wc = ((m * g + t) / (m * c)).sqrt();
    let found = CylindricalCollar::study(0.0).critical_speeds(1.0..=20.0).expect("critical speeds");
    let on_branch: Vec<f64> = found.on_branch.iter().map(|e| e.omega).collect();
    assert!(on_branch.iter().any(|w| (w - wc).abs() <= 1e-8 * wc), "critical speeds {on_branch:?}, closed form {wc}");
    // And the sensitivity of x to the preload is 1/(k − m Ω²).
    let w = 5.0;
    let s = CylindricalCollar::study(w).sensitivities().expect("sensitivities");
    let exact = 1.0 / (k - m * w * w);
    assert!((s.d("x", "F0").unwrap() - exact).abs() <= 1e-12 * exact);
}

#[test]
fn the_universal_joint_pendulum_swings_outward_in_the_radial_plane() {
    assert_eq!(UniversalPendulum::INFO.param_names(), ["m", "L", "e", "g"]);
    let b = UniversalPendulum::NOMINAL;
    let (l, e, g) = (b[1], b[2], b[3]);
    for w in [1.0, 2.0, 3.0, 4.0] {
        let eq = UniversalPendulum::study(w).equilibrium().expect("solve");
        let (alpha, beta) = (eq.value("alpha").unwrap(), eq.value("beta").unwrap());
        assert!(alpha.abs() <= 1e-12, "Ω = {w}: α = {alpha}");
        let bo = -beta;
        assert!(bo > 0.0, "swings outward");
        let residual = g * bo.tan() - w * w * (e + l * bo.sin());
        assert!(residual.abs() <= 1e-12 * g, "Ω = {w}: g tan β' − Ω²(e + L sin β') = {residual}");
    }
}

#[test]
fn massless_bodies_cost_nothing() {
    // The universal pendulum's massless cross adds no operations: its
    // residual is as cheap as one would write it by hand for two angles
    // (a handful of trigonometric terms), and no term of the cross's zero
    // mass or inertia survives.
    let ops = UniversalPendulum::OPS.iter().find(|(n, _)| *n == "residual").expect("residual ops").1;
    assert!(ops.total() <= 40, "residual of the universal pendulum: {} operations", ops.total());
    let src = include_str!(concat!(env!("OUT_DIR"), "/test_universal_pendulum.rs"));
    // A factor 0.0 (not 0.005, the shaft's ½ Izz in the kinetic energy).
    let zero_factor = |s: &str| {
        s.match_indices("* 0.0").any(|(i, m)| !s[i + m.len()..].starts_with(|c: char| c.is_ascii_digit()))
            || s.match_indices("0.0 *")
                .any(|(i, _)| i == 0 || !s[..i].ends_with(|c: char| c.is_ascii_digit() || c == '.'))
    };
    assert!(!zero_factor(src), "a zero-mass term reached the code");
}
