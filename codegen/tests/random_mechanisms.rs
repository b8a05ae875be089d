//! Property tests over random mechanisms (serial and branched trees of 1–8
//! bodies, revolute, prismatic and fixed joints with random axes and
//! offsets, full inertia tensors, springs, closed loops):
//!
//! - generation never panics: a model is generated or rejected with
//!   diagnostics that have positions;
//! - the emitted code, interpreted (tests/support/interp.rs), has V_eff equal
//!   to an independent numeric V − T₀ and constraints equal to an
//!   independent evaluation (tests/support/random_mechanism.rs);
//! - Π = ∂V_eff/∂q + Φ_qᵀλ, and every generated derivative matches
//!   Richardson-extrapolated central differences of the function below it;
//!   the KKT matrix is symmetric and bounded by its magnitudes.
//!
//! `SPINTOL_PROPTEST_CASES` sets the number of mechanisms (default 24).

#[path = "../../tests/support/random_mechanism.rs"]
mod random_mechanism;
mod support {
    pub mod interp;
}

use proptest::prelude::*;
use random_mechanism::{Mechanism, Rng};
use spintol_codegen::EmitOptions;
use support::interp::{Args, Generated};

fn cases() -> u32 {
    std::env::var("SPINTOL_PROPTEST_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(24)
}

/// The property tests' configuration: `cases` cases (or `SPINTOL_PROPTEST_CASES`), a
/// fixed seed so that `cargo test` is reproducible (or
/// `SPINTOL_PROPTEST_SEED`: a number, or `random` for a fresh one; the seed
/// used is printed, and shown with a failure).
fn config(cases: u32) -> ProptestConfig {
    use proptest::test_runner::RngSeed;
    let seed = match std::env::var("SPINTOL_PROPTEST_SEED").as_deref() {
        Err(_) => 20261214,
        Ok("random") => {
            std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(1, |d| d.as_nanos() as u64)
        }
        Ok(v) => v.parse().expect("SPINTOL_PROPTEST_SEED is a number or `random`"),
    };
    eprintln!("SPINTOL_PROPTEST_SEED={seed}");
    ProptestConfig { cases, rng_seed: RngSeed::Fixed(seed), failure_persistence: None, ..ProptestConfig::default() }
}

thread_local! {
    /// Round-off of the last Richardson differences: 1000 ε · max|f| / h
    /// (the Richardson combination triples the noise of a central
    /// difference, and the terms summed inside f can exceed f itself), the
    /// noise below which a difference cannot resolve anything.
    static NOISE: std::cell::Cell<f64> = const { std::cell::Cell::new(0.0) };
}

/// d/dt f(t) at t = 0 by central differences with one Richardson step.
fn richardson(mut f: impl FnMut(f64) -> Vec<f64>, h: f64) -> Vec<f64> {
    let mut fmax = 0.0_f64;
    let mut d = |h: f64| -> Vec<f64> {
        let (p, m) = (f(h), f(-h));
        fmax = p.iter().chain(&m).fold(fmax, |s, x| s.max(x.abs()));
        p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect()
    };
    let (d1, d2) = (d(h), d(h / 2.0));
    NOISE.with(|n| n.set(n.get().max(1000.0 * f64::EPSILON * fmax / h)));
    d1.iter().zip(&d2).map(|(a, b)| (4.0 * b - a) / 3.0).collect()
}

/// |got − want| ≤ rel · max(|want|, floor · max|want|) + the round-off of
/// the difference that gave `want`, entrywise.
fn close(what: &str, got: &[f64], want: &[f64], rel: f64, floor: f64) -> Result<(), TestCaseError> {
    prop_assert_eq!(got.len(), want.len(), "{}: length", what);
    let scale = want.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    let noise = NOISE.with(|n| n.replace(0.0));
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        let tol = rel * w.abs().max(floor * scale).max(1e-300) + noise;
        prop_assert!(g.is_finite(), "{}[{}] is not finite: {}", what, i, g);
        prop_assert!((g - w).abs() <= tol, "{}[{}]: got {:e}, want {:e}", what, i, g, w);
    }
    Ok(())
}

fn step(x: f64) -> f64 {
    1e-3 * (x.abs() + 1e-2)
}

/// Relative tolerance of derivatives against Richardson differences, and the
/// floor relative to the array's largest entry.
const REL: f64 = 1e-6;
const FLOOR: f64 = 1e-4;

fn check_module(m: &Mechanism, source: &str, seed: u64) -> Result<(), TestCaseError> {
    let g = Generated::parse(source);
    let nq = m.nq();
    prop_assert_eq!(g.nq, nq);
    prop_assert_eq!(g.nz, nq + m.links.len());
    prop_assert_eq!(g.np, m.params.len() + 1, "parameters and g");
    let (nz, np) = (g.nz, g.np);
    let mut r = Rng::new(seed ^ 0xABCD);
    for trial in 0..3 {
        let q0 = m.q0();
        let mut z: Vec<f64> = q0.iter().map(|q| q + r.range(-0.3, 0.3)).collect();
        z.extend((0..m.links.len()).map(|_| r.range(-20.0, 20.0)));
        let mut b: Vec<f64> = m.nominal().iter().map(|x| x * (1.0 + r.range(-0.1, 0.1))).collect();
        b.push(9.81 * (1.0 + r.range(-0.1, 0.1)));
        let w = r.range(0.5, 3.0);
        let u: Vec<f64> = (0..nz).map(|_| r.range(-1.0, 1.0)).collect();
        let v: Vec<f64> = (0..nz).map(|_| r.range(-1.0, 1.0)).collect();
        let call = |name: &str, z: &[f64], b: &[f64], w: f64| g.call(name, &Args { z, b, omega: w, u: &u, v: &v });
        let tag = |f: &str| format!("seed {seed} trial {trial}: {f}");

        // V_eff and Φ against the independent numeric mechanism.
        let veff = call("v_eff", &z, &b, w)[0];
        let want = m.v_eff(&z[..nq], &b, w);
        prop_assert!(
            (veff - want).abs() <= 1e-10 * want.abs().max(1.0),
            "{}: V_eff {} vs V − T₀ {}",
            tag("v_eff"),
            veff,
            want
        );
        let f = call("residual", &z, &b, w);
        // Φ = (|d|² − ℓ²)/(2ℓ) cancels to round-off of |d|², ℓ ~ 1 m.
        NOISE.with(|n| n.set(1e-13));
        close(&tag("Φ"), &f[nq..], &m.phi(&z[..nq], &b), 1e-10, 1e-6)?;
        // Π = ∂V_eff/∂q + Φ_qᵀ λ.
        let grad: Vec<f64> = (0..nq)
            .map(|i| {
                let h = step(z[i]);
                richardson(
                    |t| {
                        let mut zz = z.clone();
                        zz[i] += t;
                        let mut pi = m.v_eff(&zz[..nq], &b, w);
                        for (k, p) in m.phi(&zz[..nq], &b).iter().enumerate() {
                            pi += z[nq + k] * p;
                        }
                        vec![pi]
                    },
                    h,
                )[0]
            })
            .collect();
        close(&tag("Π"), &f[..nq], &grad, REL, FLOOR)?;

        // Every derivative against differences of the function below it.
        let along = |name: &str, x: &[f64], dir: usize, which: char| -> Vec<f64> {
            let (mut zz, mut bb, mut ww) = (z.clone(), b.clone(), w);
            let h = match which {
                'z' => step(x[dir]),
                'b' => step(x[dir]),
                _ => step(w),
            };
            richardson(
                |t| {
                    match which {
                        'z' => zz[dir] = z[dir] + t,
                        'b' => bb[dir] = b[dir] + t,
                        _ => ww = w + t,
                    }
                    call(name, &zz, &bb, ww)
                },
                h,
            )
        };
        let cols = |name: &str, which: char, n: usize| -> Vec<Vec<f64>> {
            (0..n).map(|k| along(name, if which == 'z' { &z } else { &b }, k, which)).collect()
        };
        // J[i][j] = ∂F_i/∂z_j.
        let jac = call("jacobian", &z, &b, w);
        let fd = cols("residual", 'z', nz);
        let fd_j: Vec<f64> = (0..nz * nz).map(|e| fd[e % nz][e / nz]).collect();
        close(&tag("jacobian"), &jac, &fd_j, REL, FLOOR)?;
        let mag = call("jacobian_magnitude", &z, &b, w);
        for e in 0..nz * nz {
            prop_assert!(mag[e] >= jac[e].abs() * (1.0 - 1e-12), "{}: magnitude below |J|", tag("jacobian_magnitude"));
            let t = (e % nz) * nz + e / nz;
            prop_assert!(
                (jac[e] - jac[t]).abs() <= 1e-12 * mag[e].max(mag[t]).max(1e-300),
                "{}: KKT not symmetric",
                tag("jacobian")
            );
        }
        let fb = call("d_params", &z, &b, w);
        let fd = cols("residual", 'b', np);
        close(&tag("d_params"), &fb, &(0..nz * np).map(|e| fd[e % np][e / np]).collect::<Vec<_>>(), REL, FLOOR)?;
        close(&tag("d_omega"), &call("d_omega", &z, &b, w), &along("residual", &z, 0, 'w'), REL, FLOOR)?;
        // Directional second derivatives.
        let jv = |zz: &[f64], bb: &[f64], ww: f64| -> Vec<f64> {
            let j = call("jacobian", zz, bb, ww);
            (0..nz).map(|i| (0..nz).map(|k| j[i * nz + k] * v[k]).sum()).collect()
        };
        let hu = step(1.0);
        let d2zz = richardson(
            |t| {
                let zz: Vec<f64> = z.iter().zip(&u).map(|(a, d)| a + t * d).collect();
                jv(&zz, &b, w)
            },
            hu,
        );
        close(&tag("d2_zz"), &call("d2_zz", &z, &b, w), &d2zz, REL, FLOOR)?;
        let jdir = richardson(
            |t| {
                let zz: Vec<f64> = z.iter().zip(&v).map(|(a, d)| a + t * d).collect();
                call("jacobian", &zz, &b, w)
            },
            hu,
        );
        close(&tag("jacobian_dir"), &call("jacobian_dir", &z, &b, w), &jdir, REL, FLOOR)?;
        let zp: Vec<Vec<f64>> = (0..np)
            .map(|k| {
                richardson(
                    |t| {
                        let mut bb = b.clone();
                        bb[k] += t;
                        jv(&z, &bb, w)
                    },
                    step(b[k]),
                )
            })
            .collect();
        close(
            &tag("d2_zp"),
            &call("d2_zp", &z, &b, w),
            &(0..nz * np).map(|e| zp[e % np][e / np]).collect::<Vec<_>>(),
            REL,
            FLOOR,
        )?;
        let pp = cols("d_params", 'b', np);
        let want_pp: Vec<f64> = (0..nz * np * np).map(|e| pp[e % np][e / np]).collect();
        close(&tag("d2_pp"), &call("d2_pp", &z, &b, w), &want_pp, REL, FLOOR)?;
        let zw = richardson(|t| jv(&z, &b, w + t), step(w));
        close(&tag("d2_zw"), &call("d2_zw", &z, &b, w), &zw, REL, FLOOR)?;
        close(&tag("d2_pw"), &call("d2_pw", &z, &b, w), &along("d_params", &z, 0, 'w'), REL, FLOOR)?;
        close(&tag("d2_ww"), &call("d2_ww", &z, &b, w), &along("d_omega", &z, 0, 'w'), REL, FLOOR)?;
        close(&tag("jacobian_dw"), &call("jacobian_dw", &z, &b, w), &along("jacobian", &z, 0, 'w'), REL, FLOOR)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(cases()))]

    #[test]
    fn random_mechanisms_generate_exact_code(seed in any::<u64>(), size in 1usize..=8) {
        let m = Mechanism::random(seed, size);
        match spintol_codegen::generate_model("models/random.yaml", &m.yaml, &EmitOptions::default()) {
            Ok(module) => check_module(&m, &module.source, seed)?,
            Err(diags) => {
                // A rejection is a diagnostic with a position, never a panic.
                for d in &diags {
                    prop_assert!(d.line >= 1 && d.column >= 1 && !d.message.is_empty());
                }
            }
        }
    }
}

/// Most random mechanisms are accepted (the property test above would
/// otherwise test rejections only), and the accepted ones cover closed
/// loops, prismatic and fixed joints.
#[test]
fn the_random_mechanisms_are_mostly_valid() {
    let (mut ok, mut loops, mut prismatic, mut fixed) = (0, 0, 0, 0);
    let mut rejected = Vec::new();
    for seed in 0..60u64 {
        let m = Mechanism::random(seed, 8);
        match spintol_codegen::check_model("models/random.yaml", &m.yaml) {
            Ok(()) => {
                ok += 1;
                loops += usize::from(!m.links.is_empty());
                prismatic += usize::from(m.joints.iter().any(|j| j.kind == random_mechanism::Kind::Prismatic));
                fixed += usize::from(m.joints.iter().any(|j| j.kind == random_mechanism::Kind::Fixed));
            }
            Err(d) => rejected.push(format!("seed {seed}: {}", d[0].headline())),
        }
    }
    assert!(ok >= 40, "only {ok} of 60 accepted:\n{}", rejected.join("\n"));
    assert!(loops >= 10 && prismatic >= 10 && fixed >= 5, "loops {loops}, prismatic {prismatic}, fixed {fixed}");
}
