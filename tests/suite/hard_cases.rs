//! Numerical stability on hard cases: just above and at critical speeds,
//! very high speed, the governor at its geometric limit, badly scaled
//! models, and Monte Carlo at tolerances where samples jump branch.

use crate::common;

use common::{assert_close, assert_close_abs, richardson};
use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::sensitivity::sensitivities;
use spintol::solve::{solve, Settings, Stability};
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::stats::Tolerance;
use spintol::sweep::bifurcation::solve_on_emerging_branch;
use spintol::sweep::continuation::continuation;
use spintol::sweep::ContinuationSettings;
use spintol::test_models::scaled_pendulum::ScaledPendulum;
use spintol::{Error, Model, Study};

/// Residual tolerance of the re-solves behind the finite differences: the
/// differences resolve nothing below about this divided by the step.
const RESOLVE_TOL: f64 = 1e-15;

/// dz/db by Richardson differences of re-solves with step h.
fn fd_sensitivity<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
    w: f64,
    b: &[f64; NP],
    z: &[f64; NZ],
    k: usize,
    h: f64,
) -> Vec<f64> {
    let tight = Settings::default().with_residual_tolerance(RESOLVE_TOL).unwrap();
    richardson(
        |t| {
            let mut bb = *b;
            bb[k] += t;
            solve(&m, z, &bb, w, &tight).expect("re-solve near the point").z.to_vec()
        },
        h,
    )
}

/// Ω = Ω_c (1 + δ) for δ = 1e-2, 1e-4, 1e-6 above the first critical speed:
/// the solver reaches the emerging branch, whose amplitude grows like √δ,
/// and dθ/dL1 grows like δ^(−1/2) (the critical speed depends on L1) and
/// matches differences of re-solves.
#[test]
fn just_above_a_critical_speed() {
    let b = DoublePendulum::NOMINAL;
    let br = continuation(&DoublePendulum, &[0.0, 0.0], &b, 2.0, &ContinuationSettings::new(2.0, 3.0)).unwrap();
    let bif = &br.bifurcations[0];
    let mut sens = Vec::new();
    for delta in [1e-2, 1e-4, 1e-6] {
        let w = bif.omega * (1.0 + delta);
        let eq = solve_on_emerging_branch(&DoublePendulum, &b, bif, w, 1.0, &Settings::default()).unwrap();
        assert!(eq.z[0] > 0.0 && eq.z[1] > 0.0);
        assert_eq!(eq.stability().verdict, Stability::Stable);
        let s = sensitivities(&DoublePendulum, &eq);
        // The step must stay well inside the distance to the bifurcation in L1.
        let fd = fd_sensitivity(DoublePendulum, w, &b, &eq.z, 0, 1e-3 * delta);
        assert_close(&format!("dz/dL1 at δ = {delta:e}"), &[s.dz_db[0][0], s.dz_db[1][0]], &fd, 1e-5, 1e-3);
        sens.push((delta, eq.z[0], s.dz_db[0][0]));
    }
    for pair in sens.windows(2) {
        let ((d0, a0, s0), (d1, a1, s1)) = (pair[0], pair[1]);
        let expect = (d0 / d1).sqrt();
        assert!((a0 / a1 / expect - 1.0).abs() < 0.05, "amplitude ratio {} vs √ ratio {expect}", a0 / a1);
        assert!((s1 / s0 / expect - 1.0).abs() < 0.05, "sensitivity ratio {} vs {expect}", s1 / s0);
    }
}

/// At Ω = 100 rad/s the bars are nearly horizontal; the solve is still
/// well conditioned and its sensitivities exact.
#[test]
fn very_high_speed() {
    let b = DoublePendulum::NOMINAL;
    let eq = solve(&DoublePendulum, &DoublePendulum::INITIAL_GUESS, &b, 100.0, &Settings::default()).unwrap();
    let half_pi = std::f64::consts::FRAC_PI_2;
    for i in 0..2 {
        assert!(eq.z[i] < half_pi && eq.z[i] > half_pi - 2e-3, "θ{} = {}", i + 1, eq.z[i]);
    }
    assert!(eq.condition() < 1e3);
    let s = sensitivities(&DoublePendulum, &eq);
    for k in 0..5 {
        let h = 1e-3 * b[k];
        let fd = fd_sensitivity(DoublePendulum, 100.0, &b, &eq.z, k, h);
        assert_close_abs(
            "dz/db at 100 rad/s",
            &[s.dz_db[0][k], s.dz_db[1][k]],
            &fd,
            1e-6,
            1e-4,
            10.0 * RESOLVE_TOL / h,
        );
    }
}

/// With a softer spring the governor's links and pendulums straighten out
/// (θ → 0, d → a + ℓ), where Φ_q loses rank. Every solve on the way gives a
/// correct answer (residual and sensitivities checked) or says the
/// constraints lost rank; none gives a wrong one.
#[test]
fn governor_at_its_geometric_limit() {
    let (mut ok, mut rank_loss) = (0, 0);
    let mut guess = Governor::INITIAL_GUESS;
    for step in 0..=20 {
        let mut b = Governor::NOMINAL;
        b[3] = 1000.0 - 12.5 * step as f64;
        match solve(&Governor, &guess, &b, 0.5, &Settings::default()) {
            Ok(eq) => {
                let mut f = [0.0; 5];
                Governor.residual(&eq.z, &b, 0.5, &mut f);
                assert!(f.iter().all(|x| x.abs() < 1e-9), "k = {}: residual {f:?}", b[3]);
                let s = sensitivities(&Governor, &eq);
                let fd = fd_sensitivity(Governor, 0.5, &b, &eq.z, 3, 1e-3);
                assert_close(
                    &format!("dz/dk at k = {}", b[3]),
                    &(0..5).map(|i| s.dz_db[i][3]).collect::<Vec<_>>(),
                    &fd,
                    1e-5,
                    1e-3,
                );
                assert!(eq.z[1] > 0.0, "pendulum angle must stay positive, got {}", eq.z[1]);
                guess = eq.z;
                ok += 1;
            }
            Err(Error::ConstraintRankLoss { smallest_singular_value, largest_singular_value, .. }) => {
                assert!(smallest_singular_value <= 1e-6 * largest_singular_value);
                rank_loss += 1;
            }
            Err(e) => panic!("k = {}: expected a correct answer or constraint rank loss, got {e}", b[3]),
        }
    }
    assert!(ok > 0 && rank_loss > 0, "ok {ok}, rank loss {rank_loss}");
}

/// Masses from 1e-4 kg to 1e3 kg and a 2 mm bar in one model: Newton still
/// converges in a few iterations and the sensitivities are exact.
#[test]
fn badly_scaled_model() {
    let m = ScaledPendulum;
    let b = ScaledPendulum::NOMINAL;
    let eq = solve(&m, &ScaledPendulum::INITIAL_GUESS, &b, 5.0, &Settings::default()).unwrap();
    assert!(eq.iterations <= 8, "{} iterations", eq.iterations);
    assert!(eq.z[0] > 0.1, "nontrivial branch expected, got {:?}", eq.z);
    let s = sensitivities(&m, &eq);
    for k in 0..ScaledPendulum::NOMINAL.len() {
        let h = 1e-3 * b[k];
        let fd = fd_sensitivity(m, 5.0, &b, &eq.z, k, h);
        let name = format!("scaled dz/d{}", ScaledPendulum::PARAMETERS[k].name);
        assert_close_abs(&name, &[s.dz_db[0][k], s.dz_db[1][k]], &fd, 1e-6, 1e-4, 10.0 * RESOLVE_TOL / h);
    }
}

/// 30 % tolerances on the attachment distance: some samples fail (links that
/// cannot close) or land on another branch; they are counted, reported with
/// messages, and kept out of the statistics.
#[test]
fn monte_carlo_counts_failures_and_branch_jumps() {
    let s = Study::new(Governor, 4.0).tolerance("a", Tolerance::normal(0.3 * 0.08)).unwrap();
    let n = 20_000;
    let r = s.monte_carlo(&McSettings::new(n, 5, Sampler::Plain)).unwrap();
    assert!(r.failed > 0 && r.branch_jumps > 0, "failed {} jumps {}", r.failed, r.branch_jumps);
    assert_eq!(r.valid + r.failed + r.branch_jumps, n);
    assert!(!r.failures.is_empty());
    // In sample order, each with the error its solve returned.
    assert!(r.failures.windows(2).all(|w| w[0].0 < w[1].0), "{:?}", r.failures);
    assert!(r.outputs.iter().all(|o| o.sigma.is_finite() && o.mean.is_finite()));
    // A small tolerance has none.
    let s = Study::new(Governor, 4.0).tolerance("a", Tolerance::normal(0.003 * 0.08)).unwrap();
    let r = s.monte_carlo(&McSettings::new(4096, 5, Sampler::Plain)).unwrap();
    assert_eq!((r.failed, r.branch_jumps), (0, 0));
}
