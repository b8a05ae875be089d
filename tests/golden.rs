//! Golden values: every generated function of every reference model at fixed
//! points, to 1e-13 relative. Any generator change that alters a value fails
//! here; regenerating the file (`SPINTOL_BLESS=1 cargo test --test golden`)
//! is a deliberate, reviewed act.

mod common;

use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::Model;
use std::fmt::Write;

const PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/values.txt");

/// Fixed, non-special points: perturbed initial guesses, λ ≠ 0, Ω = 3.1.
fn values<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, out: &mut String) {
    let z: [f64; NZ] =
        std::array::from_fn(|i| M::INITIAL_GUESS[i] + 0.05 * (i as f64 + 1.0) + if i >= M::NQ { 7.0 } else { 0.0 });
    let b: [f64; NP] = std::array::from_fn(|k| M::NOMINAL[k] * (1.0 + 0.01 * k as f64));
    let w = 3.1;
    let u: [f64; NZ] = std::array::from_fn(|i| 0.3 - 0.1 * i as f64);
    let v: [f64; NZ] = std::array::from_fn(|i| 0.2 + 0.15 * i as f64);
    let mut emit = |f: &str, vals: &[f64]| {
        for (i, x) in vals.iter().enumerate() {
            let _ = writeln!(out, "{} {f} {i} {x:.17e}", M::NAME);
        }
    };
    emit("v_eff", &[m.v_eff(&z, &b, w)]);
    let mut r = [0.0; NZ];
    m.residual(&z, &b, w, &mut r);
    emit("residual", &r);
    let mut j = [[0.0; NZ]; NZ];
    m.jacobian(&z, &b, w, &mut j);
    emit("jacobian", &common::flat2(&j));
    let mut f2 = [0.0; NZ];
    m.residual_jacobian(&z, &b, w, &mut f2, &mut j);
    emit("residual_jacobian.f", &f2);
    emit("residual_jacobian.j", &common::flat2(&j));
    m.jacobian_magnitude(&z, &b, w, &mut j);
    emit("jacobian_magnitude", &common::flat2(&j));
    m.jacobian(&z, &b, w, &mut j);
    let mut fb = [[0.0; NP]; NZ];
    m.d_params(&z, &b, w, &mut fb);
    emit("d_params", &common::flat2(&fb));
    m.d_omega(&z, &b, w, &mut r);
    emit("d_omega", &r);
    m.d2_zz(&z, &b, w, &u, &v, &mut r);
    emit("d2_zz", &r);
    m.jacobian_dir(&z, &b, w, &v, &mut j);
    emit("jacobian_dir", &common::flat2(&j));
    m.d2_zp(&z, &b, w, &v, &mut fb);
    emit("d2_zp", &common::flat2(&fb));
    let mut pp = [[[0.0; NP]; NP]; NZ];
    m.d2_pp(&z, &b, w, &mut pp);
    emit("d2_pp", &pp.iter().flat_map(|a| a.iter().flat_map(|c| c.iter().copied())).collect::<Vec<_>>());
    m.d2_zw(&z, &b, w, &v, &mut r);
    emit("d2_zw", &r);
    m.d2_pw(&z, &b, w, &mut fb);
    emit("d2_pw", &common::flat2(&fb));
    m.d2_ww(&z, &b, w, &mut r);
    emit("d2_ww", &r);
    m.jacobian_dw(&z, &b, w, &mut j);
    emit("jacobian_dw", &common::flat2(&j));
}

#[test]
fn generated_functions_match_golden_values() {
    let mut now = String::new();
    values(DoublePendulum, &mut now);
    values(Governor, &mut now);
    if std::env::var_os("SPINTOL_BLESS").is_some() {
        std::fs::write(PATH, &now).expect("write golden file");
        return;
    }
    let golden = std::fs::read_to_string(PATH).expect("tests/golden/values.txt exists (SPINTOL_BLESS=1 creates it)");
    let parse = |s: &str| -> Vec<(String, f64)> {
        s.lines()
            .map(|l| {
                let (key, val) = l.rsplit_once(' ').expect("line has a value");
                (key.to_string(), val.parse().expect("value parses"))
            })
            .collect()
    };
    let (old, new) = (parse(&golden), parse(&now));
    assert_eq!(old.len(), new.len(), "number of golden values changed");
    for ((k_old, a), (k_new, b)) in old.iter().zip(&new) {
        assert_eq!(k_old, k_new, "golden entries out of order");
        assert!(b.is_finite(), "{k_new} is not finite");
        let tol = 1e-13 * a.abs().max(1e-300);
        assert!((a - b).abs() <= tol || a == b, "{k_new}: golden {a:e}, now {b:e}");
    }
}
