//! The gyroscope (models/gyroscope.yaml), a model with two prescribed
//! rates, against the closed form of a symmetric top in steady precession.
//!
//! The rotor (mass m, axial inertia C = m r²/2, transverse A0 = m r²/4 about
//! its centre, centre at l from the pivot on its axis) spins at s relative
//! to its housing; the housing is tilted by θ from the upward vertical in a
//! frame precessing at Ω about the vertical. The rotor's angular velocity is
//! Ω Ŷ + s â, with components Ω cos θ + s along its axis â and Ω sin θ across
//! it, and its centre moves at Ω l sin θ, so with A = A0 + m l²
//!
//!   T₀ = ½ A Ω² sin²θ + ½ C (s + Ω cos θ)²,   V = m g l cos θ,
//!
//! and ∂(V − T₀)/∂θ = 0 away from sin θ = 0 gives the classical condition
//!
//!   m g l = Ω (C (s + Ω cos θ) − A Ω cos θ),  cos θ = (C Ω s − m g l) / ((A − C) Ω²).

use spintol::models::gyroscope::Gyroscope;
use spintol::Model;

const M: usize = 0;
const R: usize = 1;
const L: usize = 2;
const S: usize = 3;
const G: usize = 4;

fn inertias(b: &[f64; 5]) -> (f64, f64) {
    let c = 0.5 * b[M] * b[R] * b[R];
    let a = 0.25 * b[M] * b[R] * b[R] + b[M] * b[L] * b[L];
    (a, c)
}

/// cos θ of steady precession at Ω.
fn cos_theta(b: &[f64; 5], w: f64) -> f64 {
    let (a, c) = inertias(b);
    (c * w * b[S] - b[M] * b[G] * b[L]) / ((a - c) * w * w)
}

#[test]
fn the_parameters_are_as_assumed() {
    assert_eq!(Gyroscope::INFO.param_names(), ["m", "r", "l", "s", "g"]);
    assert_eq!(Gyroscope::INFO.z_names(), ["theta"]);
}

#[test]
fn steady_precession_satisfies_the_classical_top_condition() {
    let b = Gyroscope::NOMINAL;
    for w in [9.0, 11.0, 12.0, 15.0, 18.0] {
        let c = cos_theta(&b, w);
        assert!(c.abs() < 1.0, "no precessing state at {w} rad/s in the closed form");
        let eq = Gyroscope::study(w).guess("theta", c.acos() + 0.05).expect("guess").equilibrium().expect("solve");
        let theta = eq.value("theta").expect("theta");
        assert!((theta.cos() - c).abs() <= 1e-12, "Ω = {w}: cos θ = {} against {c}", theta.cos());
        // The condition itself, in N·m.
        let (a, cc) = inertias(&b);
        let lhs = b[M] * b[G] * b[L];
        let rhs = w * (cc * (b[S] + w * theta.cos()) - a * w * theta.cos());
        assert!((lhs - rhs).abs() <= 1e-12 * lhs, "m g l = {lhs}, Ω(Cω₃ − AΩ cos θ) = {rhs}");
    }
}

#[test]
fn the_sensitivities_to_the_spin_rate_and_to_omega_match_the_closed_form() {
    let b = Gyroscope::NOMINAL;
    let (a, c) = inertias(&b);
    for w in [9.0, 12.0, 15.0] {
        let st = Gyroscope::study(w).guess("theta", cos_theta(&b, w).acos()).expect("guess");
        let sens = st.sensitivities().expect("sensitivities");
        let theta = st.equilibrium().expect("solve").value("theta").expect("theta");
        // cos θ = (C Ω s − m g l)/((A − C) Ω²): −sin θ dθ = d(cos θ).
        let dcos_ds = c / ((a - c) * w);
        let dcos_dw = (-c * w * b[S] + 2.0 * b[M] * b[G] * b[L]) / ((a - c) * w.powi(3));
        let (ds, dw) = (-dcos_ds / theta.sin(), -dcos_dw / theta.sin());
        let got_s = sens.d("theta", "s").expect("d/ds");
        let got_w = sens.d_omega("theta").expect("d/dΩ");
        assert!((got_s - ds).abs() <= 1e-10 * ds.abs(), "Ω = {w}: dθ/ds = {got_s}, closed form {ds}");
        assert!((got_w - dw).abs() <= 1e-10 * dw.abs(), "Ω = {w}: dθ/dΩ = {got_w}, closed form {dw}");
        // And every parameter's against Richardson-extrapolated central
        // differences of re-solves.
        for k in 0..5 {
            let h = 1e-4 * b[k].abs();
            let at = |d: f64| {
                let mut b2 = *st.params();
                b2[k] += d;
                st.clone().with_params(b2).expect("in the domain").equilibrium().expect("re-solve").z[0]
            };
            let d1 = (at(h) - at(-h)) / (2.0 * h);
            let d2 = (at(h / 2.0) - at(-h / 2.0)) / h;
            let fd = (4.0 * d2 - d1) / 3.0;
            let exact = sens.dz_db[0][k];
            // m cancels from cos θ (A and C are both ∝ m): dθ/dm = 0, and
            // both sides are rounding there; judge against θ/|b_k| then.
            let floor = 1e-6 * theta.abs() / b[k].abs();
            assert!(
                (exact - fd).abs() <= 1e-7 * exact.abs().max(floor),
                "Ω = {w}: dθ/d{}: {exact} against {fd}",
                Gyroscope::INFO.param_names()[k]
            );
        }
    }
}

#[test]
fn the_spin_rate_is_a_parameter_with_a_tolerance_like_any_other() {
    // s ± 2 % (the model file's) acts on θ; its first-order σ against a
    // Monte Carlo of the full model.
    let w = 12.0;
    let b = Gyroscope::NOMINAL;
    let st = Gyroscope::study(w)
        .guess("theta", cos_theta(&b, w).acos())
        .expect("guess")
        .tolerance_percent("s", 2.0)
        .expect("tolerance");
    let sigma = st.propagate().expect("propagate").response("theta").expect("theta").sigma_first_order;
    let mc = st
        .monte_carlo(&spintol::stats::monte_carlo::McSettings::new(
            20_000,
            3,
            spintol::stats::monte_carlo::Sampler::Plain,
        ))
        .expect("mc");
    let o = mc.output("theta").expect("theta");
    assert!(sigma > 0.0);
    assert!(
        (o.sigma - sigma).abs() <= 4.0 * o.sigma_standard_error + 0.02 * sigma,
        "MC {} ± {} against {sigma}",
        o.sigma,
        o.sigma_standard_error
    );
}

#[test]
fn with_every_joint_at_omega_the_residual_is_quadratic_in_omega() {
    // The governor's driven joint turns at Ω (no `rate`), so T₀ ∝ Ω² and
    // F(Ω) − F(0) scales with Ω² exactly: F(3) − F(0) = 9 (F(1) − F(0)).
    // (That its generated code is unchanged by per-joint rates is
    // tests/suite/snapshot.rs's job.)
    use spintol::models::governor::Governor;
    let eq = spintol::solve::solve_nominal(&Governor, 4.0).expect("solve");
    let (mut f0, mut f1, mut f2) = ([0.0; 5], [0.0; 5], [0.0; 5]);
    Governor.residual(&eq.z, &eq.b, 0.0, &mut f0);
    Governor.residual(&eq.z, &eq.b, 1.0, &mut f1);
    Governor.residual(&eq.z, &eq.b, 3.0, &mut f2);
    for i in 0..5 {
        assert!(((f2[i] - f0[i]) - 9.0 * (f1[i] - f0[i])).abs() <= 1e-12 * (f0[i].abs() + f2[i].abs() + 1.0));
    }
}
