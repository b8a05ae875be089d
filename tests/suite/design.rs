//! Robust design (`spintol::design`) against closed forms derived from the
//! physics, and the derived speeds' σ against Monte Carlo that recomputes
//! the speeds per sample.
//!
//! Governor (models/governor.yaml): at the speed Ω₀ where the link forces
//! vanish, the collar hangs where the spring carries its weight alone,
//! d₀ = l0 + m_c g / k, the link geometry (d − a cos θ)² + (a sin θ)² = ℓ²
//! gives cos θ₀ = (d₀² + a² − ℓ²)/(2 a d₀), and each pendulum is a free
//! conical pendulum, cos θ₀ = g/(Ω₀² L). None of that involves the ball
//! mass, so ∂z/∂m_ball = 0 there: Ω₀ = √(g/(L cos θ₀)), and the L that puts
//! the zero at Ω is g/(Ω² cos θ₀).
//!
//! Bead on a hoop: Ω_c = √(g/R), so dΩ_c/dR = −Ω_c/(2R) and dΩ_c/dg = Ω_c/(2g).

use spintol::design::{
    allocate, critical_speed_gradient, draw_parameters, place, speed_sigma, zero_speed_gradient, zero_speed_near,
    AllocateSettings, Cost, PlaceOptions,
};
use spintol::models::bead_on_hoop::BeadOnHoop;
use spintol::models::governor::Governor;
use spintol::solve::Settings;
use spintol::stats::{Tolerance, Tolerances};
use spintol::{Error, Model, Response};

const L: usize = 0;
const A: usize = 1;
const ELL: usize = 2;
const K: usize = 3;
const L0: usize = 4;
const M_BALL: usize = 5;
const M_C: usize = 6;
const G: usize = 7;
const D: usize = 0;
const THETA2: usize = 1;

fn names_are_as_assumed() {
    let n = Governor::INFO.param_names();
    assert_eq!(n, ["L", "a", "ell", "k", "l0", "m_ball", "m_collar", "g"]);
    assert_eq!(Governor::INFO.z_names()[..2], ["d", "theta2"]);
}

/// cos θ₀ at the ball-mass zero, from the closed form.
fn cos_theta0(b: &[f64; 8]) -> f64 {
    let d0 = b[L0] + b[M_C] * b[G] / b[K];
    (d0 * d0 + b[A] * b[A] - b[ELL] * b[ELL]) / (2.0 * b[A] * d0)
}

fn omega0(b: &[f64; 8]) -> f64 {
    (b[G] / (b[L] * cos_theta0(b))).sqrt()
}

#[test]
fn the_ball_mass_zero_speed_of_the_governor_is_the_conical_pendulum_speed() {
    names_are_as_assumed();
    let b = Governor::NOMINAL;
    let w0 = omega0(&b);
    assert!(w0 > 8.0 && w0 < 9.5, "closed form Ω₀ = {w0}");
    for out in ["d", "theta2"] {
        let z = Governor::study(1.0).zero_sensitivity_speeds(out, "m_ball", 1.0..=14.0, 20).expect("search");
        assert_eq!(z.speeds.len(), 1, "{out}: {:?}", z.speeds.iter().map(|s| s.omega).collect::<Vec<_>>());
        let w = z.speeds[0].omega;
        assert!((w - w0).abs() <= 1e-9 * w0, "{out}: found {w}, closed form {w0}");
        // The collar hangs where the spring carries its weight alone, and
        // the link forces vanish.
        let zz = z.speeds[0].z;
        assert!((zz[D] - (b[L0] + b[M_C] * b[G] / b[K])).abs() < 1e-10);
        assert!((zz[THETA2].cos() - cos_theta0(&b)).abs() < 1e-10);
        assert!(zz[3].abs() < 1e-8 && zz[4].abs() < 1e-8, "link forces {} {}", zz[3], zz[4]);
    }
}

#[test]
fn place_finds_the_arm_length_that_puts_the_ball_mass_zero_at_the_operating_speed() {
    let b = Governor::NOMINAL;
    for w in [6.0, 10.0, 12.0] {
        let exact = b[G] / (w * w * cos_theta0(&b));
        let p =
            place(&Governor, &Governor::INITIAL_GUESS, &b, w, Response::Z(D), M_BALL, &[L], &PlaceOptions::default())
                .expect("placement");
        let got = p.adjusted[0].after;
        assert!((got - exact).abs() <= 1e-9 * exact, "Ω = {w}: L = {got}, closed form {exact}");
        assert!(p.sensitivity_before.abs() > 1e-4);
        assert!(p.sensitivity_after.abs() <= 1e-9 * p.sensitivity_before.abs());
        // The new design's zero speed is the operating speed.
        assert!((omega0(&p.params) - w).abs() <= 1e-9 * w);
        // Bracketing over a range gives the same value.
        let opts = PlaceOptions { range: Some((0.05, 0.4)), ..PlaceOptions::default() };
        let r =
            place(&Governor, &Governor::INITIAL_GUESS, &b, w, Response::Z(D), M_BALL, &[L], &opts).expect("bracketed");
        assert!((r.adjusted[0].after - exact).abs() <= 1e-9 * exact, "Ω = {w}, range: {}", r.adjusted[0].after);
    }
}

#[test]
fn place_reports_no_solution_in_a_range_without_one_with_the_closest_value() {
    let b = Governor::NOMINAL;
    // L = g/(Ω² cos θ₀) ≈ 0.125 at 10 rad/s: nothing in [0.2, 0.3].
    let opts = PlaceOptions { range: Some((0.2, 0.3)), ..PlaceOptions::default() };
    match place(&Governor, &Governor::INITIAL_GUESS, &b, 10.0, Response::Z(D), M_BALL, &[L], &opts) {
        Err(Error::NoPlacement { closest, reason, .. }) => {
            assert!(closest.len() == 1 && closest[0].0 == "L" && (closest[0].1 - 0.2).abs() < 1e-12, "{closest:?}");
            match &reason {
                spintol::PlacementFailure::NoZeroInScan(scan) => {
                    assert!(scan.unrefined.is_empty() && !scan.only_excluded, "{reason}");
                    assert!(reason.to_string().contains("keeps its sign"), "{reason}");
                }
                _ => panic!("expected no zero in the scan, got {reason}"),
            }
        }
        other => panic!("expected NoPlacement, got {other:?}"),
    }
}

#[test]
fn several_adjusted_parameters_give_the_least_relative_change() {
    let b = Governor::NOMINAL;
    let w = 10.0;
    let p =
        place(&Governor, &Governor::INITIAL_GUESS, &b, w, Response::Z(D), M_BALL, &[L, L0], &PlaceOptions::default())
            .expect("placement");
    assert!(p.least_change);
    // On the constraint: the closed-form zero speed of the new design is w.
    assert!((omega0(&p.params) - w).abs() <= 1e-8 * w, "Ω₀ = {}", omega0(&p.params));
    // Least change: the relative change (u_L, u_l0) is parallel to the
    // gradient of the constraint in those variables. With the closed form
    // c(L, l0) = L cos θ₀(l0) − g/w², ∇_u c = (L cos θ₀, L l0 ∂cos θ₀/∂l0)
    // (by a central difference of the closed form).
    let u = [(p.params[L] - b[L]) / b[L], (p.params[L0] - b[L0]) / b[L0]];
    let h = 1e-7;
    let mut bp = p.params;
    bp[L0] += h;
    let mut bm = p.params;
    bm[L0] -= h;
    let dcos = (cos_theta0(&bp) - cos_theta0(&bm)) / (2.0 * h);
    let grad = [p.params[L] * cos_theta0(&p.params) * b[L] / p.params[L], p.params[L] * dcos * b[L0]];
    let cross = u[0] * grad[1] - u[1] * grad[0];
    let norm = (u[0] * u[0] + u[1] * u[1]).sqrt() * (grad[0] * grad[0] + grad[1] * grad[1]).sqrt();
    assert!(cross.abs() <= 1e-6 * norm, "change {u:?} not parallel to the gradient {grad:?}");
    // And it changes less than adjusting L alone.
    let single =
        place(&Governor, &Governor::INITIAL_GUESS, &b, w, Response::Z(D), M_BALL, &[L], &PlaceOptions::default())
            .expect("single");
    let u1 = (single.params[L] - b[L]) / b[L];
    assert!(u[0].hypot(u[1]) < u1.abs(), "{u:?} against {u1}");
}

#[test]
fn the_zero_speed_moves_with_the_parameters_as_the_closed_form_does() {
    let b = Governor::NOMINAL;
    let w0 = omega0(&b);
    let z = Governor::study(w0).equilibrium().expect("solve").z;
    let grad =
        zero_speed_gradient(&Governor, &z, &b, w0, Response::Z(D), M_BALL, &Settings::default()).expect("gradient");
    for k in 0..8 {
        // Central difference of the closed form, step 1e-6 relative.
        let h = 1e-6 * b[k].abs();
        let (mut bp, mut bm) = (b, b);
        bp[k] += h;
        bm[k] -= h;
        let fd = (omega0(&bp) - omega0(&bm)) / (2.0 * h);
        let scale = w0 / b[k].abs();
        assert!(
            (grad[k] - fd).abs() <= 1e-6 * scale,
            "dΩ₀/d{}: {} against closed form {fd}",
            Governor::INFO.param_names()[k],
            grad[k]
        );
    }
    assert!(grad[M_BALL].abs() <= 1e-9 * w0, "Ω₀ does not depend on the ball mass: {}", grad[M_BALL]);
}

#[test]
fn the_zero_speed_sigma_matches_a_monte_carlo_that_recomputes_the_speed() {
    let b = Governor::NOMINAL;
    let w0 = omega0(&b);
    let tol = Tolerances::from_model(&Governor); // a ± 3 %, k ± 0.3 %, m_ball ± 3 %
    let z = Governor::study(w0).equilibrium().expect("solve").z;
    let grad =
        zero_speed_gradient(&Governor, &z, &b, w0, Response::Z(D), M_BALL, &Settings::default()).expect("gradient");
    let sigma = speed_sigma(&grad, &tol).expect("finite σ");
    let n = 2000;
    let samples = draw_parameters(&tol, &b, n, 11).expect("draws");
    let mut xs = Vec::with_capacity(n);
    for p in &samples {
        let w = zero_speed_near(&Governor, &z, p, w0, Response::Z(D), M_BALL, &Settings::default()).expect("zero near");
        // Each recomputed speed is the closed form's at the sample.
        assert!((w - omega0(p)).abs() <= 1e-8 * w0, "{w} against {}", omega0(p));
        xs.push(w);
    }
    let mean = xs.iter().sum::<f64>() / n as f64;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let se = sd / (2.0 * (n as f64 - 1.0)).sqrt();
    // First order at 3 % on a: the nonlinearity is far below the sampling error.
    assert!((sd - sigma).abs() <= 4.0 * se, "MC σ {sd} ± {se} against analytic {sigma}");
}

#[test]
fn the_hoop_critical_speed_moves_as_the_square_root_of_g_over_r() {
    let b = BeadOnHoop::NOMINAL;
    let names = BeadOnHoop::INFO.param_names();
    let (r, g) = (names.iter().position(|n| *n == "R").unwrap(), names.iter().position(|n| *n == "g").unwrap());
    let wc = (b[g] / b[r]).sqrt();
    let found = spintol::sweep::critical::critical_speeds(&BeadOnHoop, &[0.0], &b).expect("critical speeds");
    assert!((found[0] - wc).abs() <= 1e-12 * wc);
    let d = critical_speed_gradient(&BeadOnHoop, &[0.0], &b, found[0]).expect("gradient");
    assert!((d[r] + wc / (2.0 * b[r])).abs() <= 1e-10 * wc / b[r], "dΩc/dR = {}", d[r]);
    assert!((d[g] - wc / (2.0 * b[g])).abs() <= 1e-10 * wc / b[g], "dΩc/dg = {}", d[g]);
    for k in 0..names.len() {
        if k != r && k != g {
            assert!(d[k].abs() <= 1e-12 * wc, "dΩc/d{} = {}", names[k], d[k]);
        }
    }
    // σ against a Monte Carlo of the recomputed critical speed.
    let mut tol = Tolerances::none();
    tol.set(r, Some(Tolerance::normal(0.01 * b[r])));
    let sigma = speed_sigma(&d, &tol).expect("finite σ");
    let n = 4000;
    let xs: Vec<f64> = draw_parameters(&tol, &b, n, 5)
        .expect("draws")
        .iter()
        .map(|p| spintol::sweep::critical::critical_speeds(&BeadOnHoop, &[0.0], p).expect("speeds")[0])
        .collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let se = sd / (2.0 * (n as f64 - 1.0)).sqrt();
    assert!((sd - sigma).abs() <= 4.0 * se, "MC σ {sd} ± {se} against analytic {sigma}");
}

#[test]
fn allocating_one_tolerance_gives_the_spec_over_the_sensitivity() {
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    let s = spintol::sensitivity::sensitivities(&Governor, &eq);
    let spec = 50e-6;
    let mut o = AllocateSettings::new(vec![K]);
    o.second_order = false;
    let a = allocate(&Governor, &eq, Response::Z(D), spec, 0.9973, &o).expect("allocation");
    let exact = spec / s.dz_db[D][K].abs();
    assert!(
        (a.allocated[0].half_width - exact).abs() <= 1e-10 * exact,
        "{} against {exact}",
        a.allocated[0].half_width
    );
    assert!((a.allocated[0].share - 1.0).abs() < 1e-12);
    // Worst case with one parameter: the same.
    o.worst_case = true;
    let w = allocate(&Governor, &eq, Response::Z(D), spec, 0.9973, &o).expect("worst case");
    assert!((w.allocated[0].half_width - exact).abs() <= 1e-10 * exact);
}

#[test]
fn equal_costs_allocate_in_proportion_to_the_sensitivities_to_the_minus_two_thirds() {
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    let s = spintol::sensitivity::sensitivities(&Governor, &eq);
    let params = vec![A, K, M_BALL, L];
    let mut o = AllocateSettings::new(params.clone());
    o.second_order = false;
    let spec = 50e-6;
    let a = allocate(&Governor, &eq, Response::Z(D), spec, 0.9973, &o).expect("allocation");
    let g: Vec<f64> = params.iter().map(|&k| s.dz_db[D][k].abs()).collect();
    for i in 1..params.len() {
        let ratio = a.allocated[i].half_width / a.allocated[0].half_width;
        let expected = (g[0] / g[i]).powf(2.0 / 3.0);
        assert!((ratio - expected).abs() <= 1e-9 * expected, "T ratio {ratio} against |g|^(-2/3) ratio {expected}");
    }
    // The spec is met exactly, to first order: σ = T_Y / 3.
    assert!((a.sigma_first_order - spec / 3.0).abs() <= 1e-10 * spec);
    let shares: f64 = a.allocated.iter().map(|x| x.share).sum();
    assert!((shares - 1.0).abs() < 1e-12);
    // Worst case, equal costs, k = 1: T_i ∝ |g_i|^(−1/2), Σ |g_i| T_i = T_Y.
    o.worst_case = true;
    let w = allocate(&Governor, &eq, Response::Z(D), spec, 0.9973, &o).expect("worst case");
    for i in 1..params.len() {
        let ratio = w.allocated[i].half_width / w.allocated[0].half_width;
        assert!((ratio - (g[0] / g[i]).sqrt()).abs() <= 1e-9 * ratio);
    }
    let total: f64 = (0..params.len()).map(|i| g[i] * w.allocated[i].half_width).sum();
    assert!((total - spec).abs() <= 1e-10 * spec);
}

#[test]
fn bounds_costs_and_an_infeasible_spec() {
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    let mut o = AllocateSettings::new(vec![A, K]);
    o.second_order = false;
    // A lower bound on a too large for the spec: infeasible, typed.
    o.min[A] = Some(0.01);
    assert!(matches!(
        allocate(&Governor, &eq, Response::Z(D), 1e-6, 0.9973, &o),
        Err(Error::InfeasibleAllocation { .. })
    ));
    // A binding upper bound: a sits on it, the rest takes up the spec.
    o.min[A] = None;
    let free = allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &o).expect("unbounded");
    o.max[A] = Some(0.5 * free.allocated[0].half_width);
    let b = allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &o).expect("bounded");
    assert_eq!(b.allocated[0].at_bound, Some(false));
    assert!(b.allocated[1].half_width > free.allocated[1].half_width);
    assert!((b.sigma_first_order - 50e-6 / 3.0).abs() <= 1e-10 * 50e-6);
    // Tightening k costs 8 times as much (B = 8): the optimum gives k the
    // looser tolerance.
    let mut c = AllocateSettings::new(vec![A, K]);
    c.second_order = false;
    c.costs[K] = Cost { a: 0.0, b: 8.0, k: 1.0 };
    let dear = allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &c).expect("costs");
    // T ∝ B^(1/3) for k = 1: 8^(1/3) = 2 times larger relative to a.
    let r_free = free.allocated[1].half_width / free.allocated[0].half_width;
    let r_dear = dear.allocated[1].half_width / dear.allocated[0].half_width;
    assert!((r_dear / r_free - 2.0).abs() < 1e-9, "{r_dear} / {r_free}");
}

#[test]
fn a_large_spec_is_allocated_on_the_second_order_sigma() {
    // d within ±5 mm at 99.73 % by a and m_ball: tolerances of tens of per
    // cent, where the first order underestimates σ.
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    let o = AllocateSettings::new(vec![A, M_BALL]);
    let a = allocate(&Governor, &eq, Response::Z(D), 5e-3, 0.9973, &o).expect("allocation");
    let s2 = a.sigma_second_order.expect("second order");
    assert!(s2 <= a.sigma_allowed * 1.001, "second-order σ {s2} above the allowed {}", a.sigma_allowed);
    // The first-order allocation missed it (its second-order σ was above the
    // allowed one), so it was rescaled: the first-order σ now sits below.
    assert!(a.second_order_iterations >= 1);
    assert!(a.sigma_first_order < a.sigma_allowed * 0.9999, "{} against {}", a.sigma_first_order, a.sigma_allowed);
    assert!(s2 >= a.sigma_allowed * 0.99, "not rescaled further than needed: {s2}");
}

#[test]
fn steep_costs_correlations_and_domain_bounds_are_handled_or_refused() {
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    // Cost exponents of 20 put the multiplier far beyond e^±700: the
    // allocation still meets the spec exactly (RSS and worst case).
    let mut o = AllocateSettings::new(vec![A, K, M_BALL]);
    o.second_order = false;
    for k in [A, K, M_BALL] {
        o.costs[k] = Cost { a: 0.0, b: 1.0, k: 20.0 };
    }
    let a = allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &o).expect("steep costs");
    assert!((a.sigma_first_order - 50e-6 / 3.0).abs() <= 1e-9 * 50e-6, "σ = {}", a.sigma_first_order);
    o.worst_case = true;
    let w = allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &o).expect("steep costs, worst case");
    assert!((w.sigma_first_order - 50e-6).abs() <= 1e-9 * 50e-6, "Σ|g|T = {}", w.sigma_first_order);
    // Correlated allocated parameters are refused (the closed form assumes independence).
    let mut c = AllocateSettings::new(vec![A, M_BALL]);
    c.held.set(A, Some(Tolerance::normal(1e-3))).set(M_BALL, Some(Tolerance::normal(1e-2)));
    c.held.correlate(A, M_BALL, -0.9).expect("correlation");
    assert!(matches!(allocate(&Governor, &eq, Response::Z(D), 50e-6, 0.9973, &c), Err(Error::InvalidInput(_))));
    // A lower bound beyond the domain (m_ball ± 2 kg leaves m_ball > 0) is infeasible.
    let mut d = AllocateSettings::new(vec![M_BALL]);
    d.min[M_BALL] = Some(2.0);
    assert!(matches!(
        allocate(&Governor, &eq, Response::Z(D), 1.0, 0.9973, &d),
        Err(Error::InfeasibleAllocation { .. })
    ));
    // Without bounds the domain bounds m_ball's tolerance below its nominal 1 kg.
    let mut e = AllocateSettings::new(vec![M_BALL]);
    e.second_order = false;
    let big = allocate(&Governor, &eq, Response::Z(D), 1.0, 0.9973, &e).expect("loose spec");
    assert!(big.allocated[0].half_width < 1.0 && big.allocated[0].bound_from_domain);
}

#[test]
fn a_critical_speed_gradient_needs_a_rest_state() {
    // The governor's solved state at 4 rad/s is not an equilibrium at Ω = 0.
    let eq = Governor::study(4.0).equilibrium().expect("solve");
    assert!(matches!(critical_speed_gradient(&Governor, &eq.z, &eq.b, 4.0), Err(Error::NotARestState { .. })));
}
