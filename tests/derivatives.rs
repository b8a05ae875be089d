//! Exact-derivative regression tests: every generated derivative function of
//! every compiled-in model against Richardson-extrapolated central
//! differences of the lower-order generated function, at random points.

mod common;

use common::{assert_close, flat2, richardson};
use rand::{rngs::StdRng, Rng, SeedableRng};
use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::Model;

/// Relative tolerance of the comparison (issue: ≤ 1e-7 relative).
const REL: f64 = 1e-7;
/// Entries below this fraction of the array's largest are judged against it.
const FLOOR: f64 = 1e-3;

struct Point<const NZ: usize, const NP: usize> {
    z: [f64; NZ],
    b: [f64; NP],
    w: f64,
    u: [f64; NZ],
    v: [f64; NZ],
}

fn random_point<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(rng: &mut StdRng) -> Point<NZ, NP> {
    let mut z = M::INITIAL_GUESS;
    for (i, zi) in z.iter_mut().enumerate() {
        *zi += if i < M::NQ { rng.gen_range(-0.2..0.2) * (zi.abs() + 0.1) } else { rng.gen_range(-50.0..50.0) };
    }
    let mut b = M::NOMINAL;
    for bi in b.iter_mut() {
        *bi *= 1.0 + rng.gen_range(-0.1..0.1);
    }
    Point {
        z,
        b,
        w: rng.gen_range(1.0..7.0),
        u: std::array::from_fn(|_| rng.gen_range(-1.0..1.0)),
        v: std::array::from_fn(|_| rng.gen_range(-1.0..1.0)),
    }
}

/// Step for a variable of magnitude x.
fn step(x: f64) -> f64 {
    1e-3 * (x.abs() + 1e-2)
}

fn check_model<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    for trial in 0..5 {
        let p = random_point::<M, NZ, NP>(&mut rng);
        let tag = |f: &str| format!("{} {f} (trial {trial})", M::NAME);
        let residual = |z: &[f64; NZ], b: &[f64; NP], w: f64| {
            let mut o = [0.0; NZ];
            m.residual(z, b, w, &mut o);
            o.to_vec()
        };
        let jacobian = |z: &[f64; NZ], b: &[f64; NP], w: f64| {
            let mut o = [[0.0; NZ]; NZ];
            m.jacobian(z, b, w, &mut o);
            o
        };
        let d_params = |z: &[f64; NZ], b: &[f64; NP], w: f64| {
            let mut o = [[0.0; NP]; NZ];
            m.d_params(z, b, w, &mut o);
            o
        };
        let d_omega = |z: &[f64; NZ], b: &[f64; NP], w: f64| {
            let mut o = [0.0; NZ];
            m.d_omega(z, b, w, &mut o);
            o.to_vec()
        };
        let along = |z: &[f64; NZ], d: &[f64; NZ], t: f64| -> [f64; NZ] { std::array::from_fn(|i| z[i] + t * d[i]) };
        let bump = |b: &[f64; NP], k: usize, t: f64| -> [f64; NP] {
            let mut c = *b;
            c[k] += t;
            c
        };
        let jv = |j: &[[f64; NZ]; NZ], v: &[f64; NZ]| -> Vec<f64> {
            j.iter().map(|r| r.iter().zip(v).map(|(a, b)| a * b).sum()).collect()
        };

        // Π at λ = 0 is the gradient of V_eff.
        let mut z0 = p.z;
        z0[M::NQ..].iter_mut().for_each(|x| *x = 0.0);
        let grad: Vec<f64> = (0..M::NQ)
            .map(|j| richardson(|t| vec![m.v_eff(&along(&z0, &unit::<NZ>(j), t), &p.b, p.w)], step(z0[j]))[0])
            .collect();
        assert_close(&tag("residual = ∇V_eff at λ = 0"), &residual(&z0, &p.b, p.w)[..M::NQ], &grad, REL, FLOOR);

        // ∂F/∂z column by column.
        let j_exact = jacobian(&p.z, &p.b, p.w);
        // The combined function agrees with the two separate ones.
        let (mut f2, mut j2) = ([0.0; NZ], [[0.0; NZ]; NZ]);
        m.residual_jacobian(&p.z, &p.b, p.w, &mut f2, &mut j2);
        assert_close(&tag("residual_jacobian: F"), &f2, &residual(&p.z, &p.b, p.w), 1e-13, 1e-10);
        assert_close(&tag("residual_jacobian: J"), &flat2(&j2), &flat2(&j_exact), 1e-13, 1e-10);
        for j in 0..NZ {
            let fd = richardson(|t| residual(&along(&p.z, &unit::<NZ>(j), t), &p.b, p.w), step(p.z[j]));
            let col: Vec<f64> = (0..NZ).map(|i| j_exact[i][j]).collect();
            assert_close(&tag(&format!("jacobian column {j}")), &col, &fd, REL, FLOOR);
        }
        // ∂F/∂b and ∂²F/∂b² column by column.
        let fb = d_params(&p.z, &p.b, p.w);
        let mut fbb = [[[0.0; NP]; NP]; NZ];
        m.d2_pp(&p.z, &p.b, p.w, &mut fbb);
        for k in 0..NP {
            let h = step(p.b[k]);
            let fd = richardson(|t| residual(&p.z, &bump(&p.b, k, t), p.w), h);
            let col: Vec<f64> = (0..NZ).map(|i| fb[i][k]).collect();
            assert_close(&tag(&format!("d_params column {k}")), &col, &fd, REL, FLOOR);
            let fd2 = richardson(|t| flat2(&d_params(&p.z, &bump(&p.b, k, t), p.w)), h);
            let exact: Vec<f64> =
                (0..NZ).flat_map(|i| (0..NP).map(move |l| (i, l))).map(|(i, l)| fbb[i][l][k]).collect();
            assert_close(&tag(&format!("d2_pp slice {k}")), &exact, &fd2, REL, FLOOR);
        }
        // ∂F/∂Ω.
        let fd = richardson(|t| residual(&p.z, &p.b, p.w + t), step(p.w));
        assert_close(&tag("d_omega"), &d_omega(&p.z, &p.b, p.w), &fd, REL, FLOOR);

        // Second derivatives in z: F_zz[u, v] and the directional Jacobian.
        let mut zz = [0.0; NZ];
        m.d2_zz(&p.z, &p.b, p.w, &p.u, &p.v, &mut zz);
        let fd = richardson(|t| jv(&jacobian(&along(&p.z, &p.u, t), &p.b, p.w), &p.v), 1e-3);
        assert_close(&tag("d2_zz"), &zz, &fd, REL, FLOOR);
        let mut jd = [[0.0; NZ]; NZ];
        m.jacobian_dir(&p.z, &p.b, p.w, &p.v, &mut jd);
        let fd = richardson(|t| flat2(&jacobian(&along(&p.z, &p.v, t), &p.b, p.w)), 1e-3);
        assert_close(&tag("jacobian_dir"), &flat2(&jd), &fd, REL, FLOOR);

        // Mixed z–b: F_zb[v].
        let mut zp = [[0.0; NP]; NZ];
        m.d2_zp(&p.z, &p.b, p.w, &p.v, &mut zp);
        for k in 0..NP {
            let fd = richardson(|t| jv(&jacobian(&p.z, &bump(&p.b, k, t), p.w), &p.v), step(p.b[k]));
            let col: Vec<f64> = (0..NZ).map(|i| zp[i][k]).collect();
            assert_close(&tag(&format!("d2_zp column {k}")), &col, &fd, REL, FLOOR);
        }
        // Mixed with Ω.
        let mut zw = [0.0; NZ];
        m.d2_zw(&p.z, &p.b, p.w, &p.v, &mut zw);
        let fd = richardson(|t| jv(&jacobian(&p.z, &p.b, p.w + t), &p.v), step(p.w));
        assert_close(&tag("d2_zw"), &zw, &fd, REL, FLOOR);
        let mut pw = [[0.0; NP]; NZ];
        m.d2_pw(&p.z, &p.b, p.w, &mut pw);
        let fd = richardson(|t| flat2(&d_params(&p.z, &p.b, p.w + t)), step(p.w));
        assert_close(&tag("d2_pw"), &flat2(&pw), &fd, REL, FLOOR);
        let mut ww = [0.0; NZ];
        m.d2_ww(&p.z, &p.b, p.w, &mut ww);
        let fd = richardson(|t| d_omega(&p.z, &p.b, p.w + t), step(p.w));
        assert_close(&tag("d2_ww"), &ww, &fd, REL, FLOOR);
        let mut jw = [[0.0; NZ]; NZ];
        m.jacobian_dw(&p.z, &p.b, p.w, &mut jw);
        let fd = richardson(|t| flat2(&jacobian(&p.z, &p.b, p.w + t)), step(p.w));
        assert_close(&tag("jacobian_dw"), &flat2(&jw), &fd, REL, FLOOR);
    }
}

fn unit<const N: usize>(j: usize) -> [f64; N] {
    std::array::from_fn(|i| if i == j { 1.0 } else { 0.0 })
}

#[test]
fn double_pendulum_derivatives_match_finite_differences() {
    check_model(DoublePendulum, 1);
}

#[test]
fn governor_derivatives_match_finite_differences() {
    check_model(Governor, 2);
}

/// The magnitude bound is a bound: |J_ij| ≤ magnitude_ij everywhere.
#[test]
fn jacobian_magnitudes_bound_the_jacobian() {
    fn bound<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M) {
        let mut rng = StdRng::seed_from_u64(4);
        for _ in 0..20 {
            let p = random_point::<M, NZ, NP>(&mut rng);
            let (mut j, mut mag) = ([[0.0; NZ]; NZ], [[0.0; NZ]; NZ]);
            m.jacobian(&p.z, &p.b, p.w, &mut j);
            m.jacobian_magnitude(&p.z, &p.b, p.w, &mut mag);
            for a in 0..NZ {
                for c in 0..NZ {
                    assert!(
                        j[a][c].abs() <= mag[a][c] * (1.0 + 1e-12),
                        "{}: |J[{a}][{c}]| = {} > {}",
                        M::NAME,
                        j[a][c].abs(),
                        mag[a][c]
                    );
                }
            }
        }
    }
    bound(DoublePendulum);
    bound(Governor);
}

/// The KKT Jacobian of a conservative model is symmetric.
#[test]
fn kkt_jacobians_are_symmetric() {
    fn sym<M: Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M) {
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..10 {
            let p = random_point::<M, NZ, NP>(&mut rng);
            let mut j = [[0.0; NZ]; NZ];
            m.jacobian(&p.z, &p.b, p.w, &mut j);
            for a in 0..NZ {
                for c in 0..NZ {
                    assert!(
                        (j[a][c] - j[c][a]).abs() <= 1e-12 * (j[a][c].abs() + j[c][a].abs() + 1e-300),
                        "{}: J[{a}][{c}] = {} but J[{c}][{a}] = {}",
                        M::NAME,
                        j[a][c],
                        j[c][a]
                    );
                }
            }
        }
    }
    sym(DoublePendulum);
    sym(Governor);
}
