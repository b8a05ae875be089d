//! Continuation, bifurcations, critical and zero-sensitivity speeds.

use spintol::models::{bead_on_hoop::BeadOnHoop, double_pendulum::DoublePendulum, governor::Governor};
use spintol::sensitivity::sensitivities;
use spintol::solve::{solve, Settings, Stability};
use spintol::stats::{Tolerance, Tolerances};
use spintol::sweep::bifurcation::{solve_on_emerging_branch, switch_branch};
use spintol::sweep::continuation::{continuation, trace};
use spintol::sweep::critical::critical_speeds;
use spintol::sweep::zero::{min_sigma_speed, zero_sensitivity_speeds};
use spintol::sweep::{BifurcationKind, ContinuationSettings};
use spintol::test_models::offset_hoop::OffsetHoop;
use spintol::Model;

/// The double pendulum's critical speeds from the linearized eigenproblem
/// and from bifurcation detection on the traced hanging branch agree.
#[test]
fn critical_speeds_two_ways() {
    let b = DoublePendulum::NOMINAL;
    let linear = critical_speeds(&DoublePendulum, &[0.0, 0.0], &b).unwrap();
    assert_eq!(linear.len(), 2);
    let br = continuation(&DoublePendulum, &[0.0, 0.0], &b, 0.5, &ContinuationSettings::new(0.5, 9.0)).unwrap();
    assert_eq!(br.bifurcations.len(), 2, "{:?}", br.bifurcations);
    for (bif, w) in br.bifurcations.iter().zip(&linear) {
        assert_eq!(bif.kind, BifurcationKind::Pitchfork);
        assert!((bif.omega - w).abs() <= 1e-9 * w, "detected {} vs linear {w}", bif.omega);
    }
    // Hand check of the first one: det(K − Ω² G) = 0 with K = g diag(4.5, 1.5), G = [[4, 1.5], [1.5, 1]].
    let (k1, k2) = (9.81 * 4.5, 9.81 * 1.5);
    let (qa, qb, qc) = (4.0 - 2.25, -(k1 + 4.0 * k2), k1 * k2);
    let w2 = (-qb - f64::sqrt(qb * qb - 4.0 * qa * qc)) / (2.0 * qa);
    assert!((linear[0] - w2.sqrt()).abs() < 1e-12 * linear[0]);
    // The bead on its hoop: Ω_c = √(g/R).
    let hb = BeadOnHoop::NOMINAL;
    let c = critical_speeds(&BeadOnHoop, &[0.0], &hb).unwrap();
    assert!((c[0] - (hb[2] / hb[0]).sqrt()).abs() < 1e-12 * c[0]);
}

/// Switching onto the branch that emerges at the first critical speed and
/// tracing it reproduces the equilibria solved directly from the model's guess.
#[test]
fn branch_switching_reaches_the_nontrivial_branch() {
    let b = DoublePendulum::NOMINAL;
    let br = continuation(&DoublePendulum, &[0.0, 0.0], &b, 0.5, &ContinuationSettings::new(0.5, 3.0)).unwrap();
    let bif = &br.bifurcations[0];
    let (z, w) = switch_branch(&DoublePendulum, &b, bif, 1e-3).unwrap();
    assert!(w > bif.omega, "the pendulum's pitchfork is supercritical");
    let orient = [bif.null_vector[0], bif.null_vector[1], 0.0];
    let mut set = ContinuationSettings::new(0.5, 8.0).grid(0.5);
    set.tolerances = Some(Tolerances::single(0, Tolerance::normal(0.003)));
    let branch = trace(&DoublePendulum, &z, &b, w, &orient, &set).unwrap();
    let grid: Vec<_> = branch.grid().collect();
    assert!(grid.len() >= 10, "{} grid points", grid.len());
    for p in grid {
        let direct = solve(&DoublePendulum, &DoublePendulum::INITIAL_GUESS, &b, p.omega, &Settings::default()).unwrap();
        for i in 0..2 {
            assert!((p.z[i] - direct.z[i]).abs() < 1e-10, "Ω = {}: traced {:?}, direct {:?}", p.omega, p.z, direct.z);
        }
        assert_eq!(p.stability, Stability::Stable);
        assert!(p.sigma.unwrap()[0] > 0.0);
    }
}

/// The bead's emerging branch against the closed form cos θ = g / (R Ω²).
#[test]
fn bead_branch_matches_closed_form() {
    let hb = BeadOnHoop::NOMINAL;
    let br = continuation(&BeadOnHoop, &[0.0], &hb, 2.0, &ContinuationSettings::new(2.0, 6.0)).unwrap();
    let bif = &br.bifurcations[0];
    for w in [4.5, 5.0, 8.0, 20.0] {
        let eq = solve_on_emerging_branch(&BeadOnHoop, &hb, bif, w, 1.0, &Settings::default()).unwrap();
        let want = (hb[2] / (hb[0] * w * w)).acos();
        // Newton stops at a scaled residual of 1e-12, i.e. about 1e-12 rad.
        assert!((eq.z[0].abs() - want).abs() < 1e-11, "Ω = {w}: {} vs {want}", eq.z[0]);
    }
    // Below the critical speed there is no emerging branch: a clear error.
    assert!(solve_on_emerging_branch(&BeadOnHoop, &hb, bif, 3.0, 1.0, &Settings::default()).is_err());
}

/// An imperfect pitchfork: the disconnected branch turns at a fold, which
/// continuation goes around (pseudo-arclength) and classifies.
#[test]
fn folds_are_traced_and_classified() {
    let b = OffsetHoop::NOMINAL;
    let br = continuation(&OffsetHoop, &[-2.0], &b, 12.0, &ContinuationSettings::new(1.0, 12.0).grid(1.0).decreasing())
        .unwrap();
    assert_eq!(br.bifurcations.len(), 1);
    let fold = &br.bifurcations[0];
    assert_eq!(fold.kind, BifurcationKind::Fold);
    // At the fold J = ∂Π/∂θ vanishes.
    let mut j = [[0.0; 1]; 1];
    OffsetHoop.jacobian(&fold.z, &b, fold.omega, &mut j);
    let mut mag = [[0.0; 1]; 1];
    OffsetHoop.jacobian_magnitude(&fold.z, &b, fold.omega, &mut mag);
    assert!(j[0][0].abs() < 1e-10 * mag[0][0]);
    // Both halves of the branch appear at Ω = 6: stable outer, unstable inner.
    let at6: Vec<_> = br.grid().filter(|p| p.omega == 6.0).collect();
    assert_eq!(at6.len(), 2);
    assert!(
        at6.iter().any(|p| p.stability == Stability::Stable)
            && at6.iter().any(|p| matches!(p.stability, Stability::Unstable { .. }))
    );
}

/// SPEC study B2: the speeds at which σ(d) vanishes for k, the ball mass and
/// the attachment distance, checked independently by differences of re-solves.
#[test]
fn governor_zero_sensitivity_speeds() {
    let b = Governor::NOMINAL;
    let mut found = Vec::new();
    for name in ["k", "m_ball", "a"] {
        let k = Governor::PARAMETERS.iter().position(|p| p.name == name).unwrap();
        let zs = zero_sensitivity_speeds(
            &Governor,
            &Governor::INITIAL_GUESS,
            &b,
            (0.5, 30.0),
            spintol::Response::Z(0),
            k,
            200,
            &Settings::default(),
        )
        .unwrap()
        .speeds;
        assert!(!zs.is_empty(), "no zero-sensitivity speed for {name}");
        for z in &zs {
            let e = solve(&Governor, &z.z, &b, z.omega, &Settings::default()).unwrap();
            let h = 1e-6 * b[k];
            let mut bp = b;
            bp[k] += h;
            let mut bm = b;
            bm[k] -= h;
            let dp = solve(&Governor, &e.z, &bp, z.omega, &Settings::default()).unwrap().z[0];
            let dm = solve(&Governor, &e.z, &bm, z.omega, &Settings::default()).unwrap().z[0];
            let fd = (dp - dm) / (2.0 * h);
            // Compare with the sensitivity well away from the zero.
            let away =
                sensitivities(&Governor, &solve(&Governor, &e.z, &b, z.omega + 1.0, &Settings::default()).unwrap())
                    .dz_db[0][k];
            assert!(
                fd.abs() < 1e-6 * away.abs(),
                "{name} at Ω = {}: finite difference {fd:e} vs {away:e} nearby",
                z.omega
            );
            assert!(z.slope != 0.0);
            found.push((name, z.omega));
        }
    }
    assert!(found.len() >= 3, "{found:?}");
}

/// The speed of least combined σ(d) is a local minimum.
#[test]
fn speed_of_least_sigma() {
    let b = Governor::NOMINAL;
    let tol = Tolerances::from_model(&Governor);
    let best = min_sigma_speed(
        &Governor,
        &Governor::INITIAL_GUESS,
        &b,
        (0.5, 30.0),
        spintol::Response::Z(0),
        &tol,
        200,
        &Settings::default(),
    )
    .unwrap();
    let (w, s) = (best.omega, best.sigma);
    let sigma_at = |w: f64| {
        let e = solve(&Governor, &Governor::INITIAL_GUESS, &b, w, &Settings::default()).unwrap();
        spintol::stats::propagate::first_order_sigma(&sensitivities(&Governor, &e).dz_db, &tol.covariance())[0]
    };
    // Two solves at the same speed from different guesses agree to the
    // Newton tolerance (scaled residual 1e-12); σ, a derivative, inherits
    // that times the condition of J (about 1e2 here).
    assert!((sigma_at(w) - s).abs() < 1e-10 * s.max(1e-300), "{} vs {s}", sigma_at(w));
    assert!(sigma_at(w - 0.05) > s && sigma_at(w + 0.05) > s);
}

/// The sweeps' stability verdict from the KKT matrix's inertia (LDLᵀ)
/// agrees with the constrained Hessian's eigenvalues at every point of
/// every model's sweep, where the inertia route gives one.
#[test]
fn inertia_verdicts_agree_with_eigenvalues_along_sweeps() {
    use spintol::solve::{stability_fast_verdict, stability_report};
    fn along<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, lo: f64, hi: f64) -> usize {
        let br = continuation(&m, &M::INITIAL_GUESS, &M::NOMINAL, lo, &ContinuationSettings::new(lo, hi).grid(0.05))
            .unwrap();
        let mut compared = 0;
        for p in &br.points {
            let mut j = [[0.0; NZ]; NZ];
            m.jacobian(&p.z, &M::NOMINAL, p.omega, &mut j);
            let slow = stability_report(&j, M::NQ);
            if let Some((v, n)) = stability_fast_verdict(&j, M::NQ) {
                assert_eq!(v, slow.verdict, "{} at Ω = {}: eigenvalues {:?}", M::NAME, p.omega, slow.eigenvalues);
                assert_eq!(n, slow.eigenvalues.iter().filter(|&&e| e < 0.0).count());
                compared += 1;
            }
        }
        compared
    }
    assert!(along(DoublePendulum, 0.5, 9.0) > 100);
    assert!(along(Governor, 0.5, 30.0) > 100);
    assert!(along(BeadOnHoop, 1.0, 10.0) > 100);
}
