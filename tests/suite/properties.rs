//! Property tests of the runtime on every compiled model with random
//! speeds, parameters and guesses:
//!
//! - a solve returns an equilibrium only where, re-checked independently
//!   (nalgebra's LU, not the crate's), the scaled residual and the Newton
//!   correction meet the stated tolerances; otherwise a typed error with
//!   finite numbers;
//! - parameters outside the model's domain are refused as such;
//! - at a well-conditioned solution, the exact sensitivities match
//!   Richardson differences of re-solves.
//!
//! `SPINTOL_PROPTEST_CASES` sets the number of cases (default 64).

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use spintol::model::CoordKind;
use spintol::models::{bead_on_hoop::BeadOnHoop, double_pendulum::DoublePendulum, governor::Governor};
use spintol::sensitivity::sensitivities;
use spintol::solve::{solve, Settings};
use spintol::test_models::{offset_hoop::OffsetHoop, scaled_pendulum::ScaledPendulum};
use spintol::{Error, Model};

/// Cases that converged and cases whose sensitivities were compared, so that
/// a solver that always failed (or a check that never ran) is noticed.
static SOLVED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static COMPARED: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

#[path = "../support/proptest_config.rs"]
mod proptest_config;
use proptest_config::config;

fn cases() -> u32 {
    proptest_config::cases("SPINTOL_PROPTEST_CASES", 64)
}

/// Random inputs, as fractions in [−1, 1] scaled per model below.
#[derive(Debug, Clone)]
struct Inputs {
    omega: f64,
    params: Vec<f64>,
    guess: Vec<f64>,
    param: usize,
}

fn inputs() -> impl Strategy<Value = Inputs> {
    (0.05f64..20.0, prop::collection::vec(-1.0f64..1.0, 16), prop::collection::vec(-1.0f64..1.0, 16), 0usize..16)
        .prop_map(|(omega, params, guess, param)| Inputs { omega, params, guess, param })
}

fn check<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, x: &Inputs) -> Result<(), TestCaseError> {
    let settings = Settings::default();
    // Parameters within ±30 % (some draws leave the domain, e.g. a negative
    // spring free length is impossible, but a mass stays positive).
    let b: [f64; NP] = std::array::from_fn(|k| M::NOMINAL[k] * (1.0 + 0.3 * x.params[k % 16]));
    let z0: [f64; NZ] = std::array::from_fn(|i| {
        let g = M::INITIAL_GUESS[i];
        let r = x.guess[i % 16];
        if i >= M::NQ {
            g + 50.0 * r
        } else if M::COORDINATES[i].kind == CoordKind::Angle {
            g + 1.5 * r
        } else {
            g * (1.0 + 0.5 * r)
        }
    });
    let result = solve(&m, &z0, &b, x.omega, &settings);
    let eq = match result {
        Err(e) => {
            // Typed, with finite numbers where it gives numbers.
            match &e {
                Error::NoConvergence { residual, .. } | Error::LineSearchFailed { residual, .. } => {
                    prop_assert!(residual.is_finite(), "{}", e)
                }
                Error::Singular { pivot, .. } | Error::CriticalPoint { pivot, .. } => {
                    prop_assert!(pivot.is_finite(), "{}", e)
                }
                Error::OutsideDomain { .. } => prop_assert!(m.parameter_domain(&b).is_some()),
                _ => {}
            }
            prop_assert!(!e.to_string().is_empty());
            return Ok(());
        }
        Ok(eq) => eq,
    };
    SOLVED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    // Independent re-check at the returned point.
    let mut f = [0.0; NZ];
    m.residual(&eq.z, &b, x.omega, &mut f);
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(&eq.z, &b, x.omega, &mut j);
    let scaled: f64 = (0..NZ)
        .map(|i| {
            let row = j[i].iter().fold(0.0_f64, |s, v| s.max(v.abs()));
            if row > 0.0 {
                f[i].abs() / row
            } else {
                f[i].abs()
            }
        })
        .fold(0.0, f64::max);
    let lengths = (0..M::NQ).filter(|&i| M::COORDINATES[i].kind == CoordKind::Length);
    let zscale = lengths.clone().fold(1.0_f64, |s, i| s.max(eq.z[i].abs()));
    let lscale = lengths.fold(0.0_f64, |s, i| s.max(eq.z[i].abs()).max(M::INITIAL_GUESS[i].abs()));
    let lscale = if lscale > 0.0 { lscale } else { 1.0 };
    prop_assert!(
        scaled <= 1e4 * settings.residual_tolerance() * zscale,
        "{} at Ω = {}: scaled residual {:e}",
        M::NAME,
        x.omega,
        scaled
    );
    let jm = DMatrix::from_fn(NZ, NZ, |r, c| j[r][c]);
    let dz = jm.lu().solve(&DVector::from_iterator(NZ, f.iter().map(|v| -v)));
    let dz = dz.expect("a returned equilibrium has a regular KKT matrix");
    for i in 0..M::NQ {
        let s = if M::COORDINATES[i].kind == CoordKind::Length { lscale } else { 1.0 };
        prop_assert!(
            (dz[i] / s).abs() <= 1.01 * settings.correction_tolerance() + 1e-15,
            "{} at Ω = {}: Newton correction {:e} in coordinate {}",
            M::NAME,
            x.omega,
            dz[i],
            i
        );
    }
    // Sensitivities against differences of re-solves, where J is well
    // conditioned (near a critical point a difference step crosses it).
    if eq.condition() < 1e6 {
        let k = x.param % NP;
        let s = sensitivities(&m, &eq);
        let tight = Settings::default().with_residual_tolerance(1e-14).unwrap();
        // Richardson differences of re-solves with the largest step at which
        // they are self-consistent (the two central differences agree):
        // next to a singular configuration the solution is so curved that
        // a step of 1e-4 relative is already too long.
        for rel in [1e-4, 1e-5, 1e-6] {
            let h = rel * b[k].abs().max(1e-6);
            let at = |d: f64| -> Option<[f64; NZ]> {
                let mut bb = b;
                bb[k] += d;
                solve(&m, &eq.z, &bb, x.omega, &tight).ok().map(|e| e.z)
            };
            let (Some(p1), Some(m1), Some(p2), Some(m2)) = (at(h), at(-h), at(h / 2.0), at(-h / 2.0)) else { continue };
            let scale = (0..NZ).fold(0.0_f64, |a, i| a.max(s.dz_db[i][k].abs()));
            // Re-solves agree to about 1e-12 (times the entry's scale).
            let noise = |i: usize| 1e-11 * (1.0 + eq.z[i].abs()) / h;
            let d1: Vec<f64> = (0..NZ).map(|i| (p1[i] - m1[i]) / (2.0 * h)).collect();
            let d2: Vec<f64> = (0..NZ).map(|i| (p2[i] - m2[i]) / h).collect();
            let consistent = (0..NZ).all(|i| (d1[i] - d2[i]).abs() <= 1e-4 * d2[i].abs().max(1e-3 * scale) + noise(i));
            if !consistent {
                continue;
            }
            COMPARED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            for i in 0..NZ {
                let fd = (4.0 * d2[i] - d1[i]) / 3.0;
                prop_assert!(
                    (s.dz_db[i][k] - fd).abs() <= 1e-5 * s.dz_db[i][k].abs().max(1e-3 * scale) + noise(i),
                    "{} at Ω = {}: dz{}/db{} exact {:e} vs re-solves {:e}",
                    M::NAME,
                    x.omega,
                    i,
                    k,
                    s.dz_db[i][k],
                    fd
                );
            }
            break;
        }
    }
    Ok(())
}

/// The property over random models and inputs, then a check that it was
/// not vacuous (enough cases solved and compared).
#[test]
fn solves_meet_their_tolerances_or_fail_typed() {
    use std::sync::atomic::Ordering;
    let mut runner = proptest::test_runner::TestRunner::new(config(cases()));
    runner
        .run(&(0usize..5, inputs()), |(model, x)| match model {
            0 => check(Governor, &x),
            1 => check(DoublePendulum, &x),
            2 => check(BeadOnHoop, &x),
            3 => check(OffsetHoop, &x),
            _ => check(ScaledPendulum, &x),
        })
        .unwrap();
    let (n, solved, compared) = (cases() as usize, SOLVED.load(Ordering::Relaxed), COMPARED.load(Ordering::Relaxed));
    assert!(solved >= n / 2 && compared >= n / 3, "of {n} cases {solved} solved, {compared} compared");
}
