//! Outputs (issue 22, SPEC §8) against closed forms: the conical pendulum's
//! rod tension and running radius, the radial slider's spring force and
//! rod reactions, the governor's link force from a free-body diagram of
//! its collar; first and second total derivatives against closed forms and
//! re-solves; σ against Monte Carlo over re-solves.

use spintol::models::governor::Governor;
use spintol::test_models::conical_pendulum::ConicalPendulum;
use spintol::test_models::radial_slider::RadialSlider;
use spintol::{Model, Study};

const G: f64 = 9.81;

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300),
        "{what}: {a} against {b} (relative {:e})",
        (a - b).abs() / b.abs()
    );
}

fn tiny(a: f64, scale: f64, what: &str) {
    assert!(a.abs() <= 1e-12 * scale, "{what}: {a} is not zero against {scale}");
}

/// On the branch above Ω_c = √(g/L): cos θ = g/(L Ω²), radius L sin θ,
/// tension m L Ω² (whatever θ), no force across the rod and no moment at
/// the pin; the bob's speed Ω r and acceleration Ω² r.
#[test]
fn conical_pendulum_on_its_branch() -> spintol::Result<()> {
    let (l, m) = (0.5, 0.3);
    for w in [4.6, 6.0, 11.0] {
        let eq = ConicalPendulum::study(w).equilibrium()?;
        let theta = eq.value("theta")?;
        close(theta.cos(), G / (l * w * w), 1e-12, "cos θ");
        let r = l * theta.sin();
        close(eq.value("radius")?, r, 1e-12, "radius");
        let t = m * l * w * w;
        close(eq.value("tension")?, t, 1e-12, "tension");
        for name in ["across", "along_pin"] {
            tiny(eq.value(name)?, t, name);
        }
        for name in ["moment_x", "moment_pin", "moment_z"] {
            tiny(eq.value(name)?, t * l, name);
        }
        close(eq.value("height")?, -l * theta.cos(), 1e-12, "height");
        close(eq.value("rod")?, l, 1e-12, "distance to the pivot");
        close(eq.value("speed")?, w * r, 1e-12, "speed");
        close(eq.value("accel")?, w * w * r, 1e-12, "acceleration");
        // At the reference instant the bob is in the X-Z plane: its
        // acceleration points to the axis (−X), its velocity along Y.
        close(eq.value("ax_bob")?, -w * w * r, 1e-12, "ax");
        close(eq.value("vy_bob")?.abs(), w * r, 1e-12, "|vy|");
        tiny(eq.value("spare")?, 1.0, "tension/(m L Ω²) − 1");
    }
    Ok(())
}

/// At rest below Ω_c the rod carries the weight, m g.
#[test]
fn conical_pendulum_at_rest() -> spintol::Result<()> {
    let eq = ConicalPendulum::study(3.0).guess("theta", 0.0)?.equilibrium()?;
    assert_eq!(eq.value("theta")?, 0.0);
    close(eq.value("tension")?, 0.3 * G, 1e-12, "tension at rest");
    assert_eq!(eq.value("radius")?, 0.0);
    Ok(())
}

/// Total derivatives along the branch: T = m L Ω² gives dT/dL = m Ω²,
/// dT/dm = L Ω², dT/dΩ = 2 m L Ω, d²T/dL dm = Ω², d²T/dL dΩ = 2 m Ω; the
/// radius r = √(L² − g²/Ω⁴) gives dr/dL = L/r, d²r/dL² = −g²/(Ω⁴ r³),
/// dr/dΩ = 2 g²/(Ω⁵ r).
#[test]
fn conical_pendulum_total_derivatives() -> spintol::Result<()> {
    let (l, m, w) = (0.5, 0.3, 6.0);
    let study = ConicalPendulum::study(w);
    let s = study.sensitivities()?;
    close(s.d("tension", "L")?, m * w * w, 1e-11, "dT/dL");
    close(s.d("tension", "m")?, l * w * w, 1e-11, "dT/dm");
    close(s.d_omega("tension")?, 2.0 * m * l * w, 1e-11, "dT/dΩ");
    let r = (l * l - G * G / w.powi(4)).sqrt();
    close(s.d("radius", "L")?, l / r, 1e-11, "dr/dL");
    close(s.d_omega("radius")?, 2.0 * G * G / (w.powi(5) * r), 1e-11, "dr/dΩ");
    let so = study.second_order(&["L", "m"])?;
    close(so.d2("tension", "L", "m")?, w * w, 1e-10, "d²T/dL dm");
    tiny(so.d2("tension", "L", "L")?, m * w * w / l, "d²T/dL²");
    close(so.d2_domega("tension", "L")?, 2.0 * m * w, 1e-10, "d²T/dL dΩ");
    close(so.d2_omega2("tension")?, 2.0 * m * l, 1e-10, "d²T/dΩ²");
    close(so.d2("radius", "L", "L")?, -G * G / (w.powi(4) * r.powi(3)), 1e-10, "d²r/dL²");
    // The same first derivatives by dual numbers through the generic
    // outputs, independent of the generated output derivatives.
    let eq = study.equilibrium()?;
    let ad = spintol::sensitivity::by_dual_numbers(&ConicalPendulum, &eq)?;
    // The height −L cos θ = −g/Ω² does not depend on L or m: those two
    // derivatives are zero to rounding, compared on the scale of dr/dL.
    tiny(s.d("height", "L")?, l / r, "dheight/dL");
    close(s.d_omega("height")?, 2.0 * G / w.powi(3), 1e-11, "dheight/dΩ");
    for name in ["radius", "tension", "speed", "accel", "height"] {
        let scale = s.d(name, "L")?.abs().max(l / r);
        for p in ["L", "m"] {
            let (a, b) = (ad.d(name, p)?, s.d(name, p)?);
            assert!((a - b).abs() <= 1e-10 * b.abs().max(scale), "d{name}/d{p}: {a} by dual numbers, {b} generated");
        }
        close(ad.d_omega(name)?, s.d_omega(name)?, 1e-10, &format!("d{name}/dΩ by dual numbers"));
    }
    Ok(())
}

/// r* = k r₀/(k − m Ω²); the spring carries m Ω² r*; the rod's reaction
/// is zero along the rod (its free direction), zero across it (no
/// Coriolis force in the steady state) and m g up the axis.
#[test]
fn radial_slider_closed_forms() -> spintol::Result<()> {
    let (m, k, r0) = (0.4, 250.0, 0.1);
    for w in [0.0, 5.0, 10.0, 20.0] {
        let eq = RadialSlider::study(w).equilibrium()?;
        let r = k * r0 / (k - m * w * w);
        close(eq.value("r")?, r, 1e-12, "r*");
        close(eq.value("radius")?, r, 1e-12, "radius");
        close(eq.value("spring_length")?, r, 1e-12, "spring length");
        let f = k * (r - r0);
        if w > 0.0 {
            close(eq.value("spring_force")?, m * w * w * r, 1e-11, "spring force = m Ω² r*");
        }
        close(eq.value("spring_force")?, f, 1e-11, "spring force = k (r* − r₀)");
        tiny(eq.value("along")?, k * r, "reaction along the rod");
        tiny(eq.value("across")?, k * r, "reaction across the rod");
        close(eq.value("vertical")?, m * G, 1e-12, "reaction up the axis");
        if w > 0.0 {
            close(eq.value("speed")?, w * r, 1e-12, "speed");
            close(eq.value("accel")?, w * w * r, 1e-12, "acceleration");
        }
        close(eq.value("clearance")?, 0.28 - r, 1e-12, "clearance");
    }
    Ok(())
}

/// The slider's first-order σ of r* and of the spring force against the
/// closed-form gradients, and against Monte Carlo over re-solves (N =
/// 4000, seed fixed, 4 standard errors).
#[test]
fn radial_slider_sigma_against_closed_form_and_monte_carlo() -> spintol::Result<()> {
    let (m, k, r0, w) = (0.4, 250.0, 0.1, 15.0);
    let study = RadialSlider::study(w).model_tolerances();
    let p = study.propagate()?;
    let d = k - m * w * w;
    let grad_r = [k * r0 * w * w / (d * d), -r0 * m * w * w / (d * d), k / d];
    // Tolerances of the model file: m ±2 %, k ±1 %, r0 ±0.5 %, T = 3σ.
    let sig = [0.02 * m / 3.0, 0.01 * k / 3.0, 0.005 * r0 / 3.0];
    let var_r: f64 = grad_r.iter().zip(&sig).map(|(g, s)| (g * s).powi(2)).sum();
    close(p.response("radius")?.sigma_first_order, var_r.sqrt(), 1e-10, "σ(r*)");
    close(p.response("radius")?.sigma_first_order, p.response("r")?.sigma_first_order, 1e-12, "σ(radius) = σ(r)");
    // Monte Carlo: normal draws (Box–Muller on SplitMix64), a re-solve each.
    let mut state = 0x5EED_u64;
    let mut uniform = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 + 0.5 / (1u64 << 53) as f64
    };
    let n = 4000;
    let mut values = Vec::with_capacity(n);
    let base = RadialSlider::study(w);
    let nominal = RadialSlider::NOMINAL;
    for _ in 0..n {
        let mut b = nominal;
        for (i, s) in [0usize, 1, 2].iter().zip(&sig) {
            let (u1, u2) = (uniform(), uniform());
            b[*i] += s * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        }
        let eq = base.clone().with_params(b)?.equilibrium()?;
        values.push(eq.value("spring_force")?);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let s1 = p.response("spring_force")?.sigma_first_order;
    let s2 = p.response("spring_force")?.sigma_second_order.expect("finite");
    // SE of a sample standard deviation ≈ σ/√(2N).
    let se = var.sqrt() / (2.0 * n as f64).sqrt();
    assert!(
        (var.sqrt() - s2).abs() <= 4.0 * se,
        "σ(spring force): Monte Carlo {} against second order {s2} (first {s1}), SE {se}",
        var.sqrt()
    );
    Ok(())
}

/// The governor's link force from its multiplier equals the force along
/// the link from a free-body diagram of the collar: along the spindle,
/// −m_c g + T_spring + 2 λ (y_P − y_O4)/ℓ = 0 with y_P − y_O4 = d − a cos θ₂.
#[test]
fn governor_link_force_from_a_free_body_diagram() -> spintol::Result<()> {
    for w in [4.0, 8.0, 12.0] {
        let eq = Governor::study(w).equilibrium()?;
        let (d, t2) = (eq.value("d")?, eq.value("theta2")?);
        let (a, ell, m_c) = (0.08, 0.1092, 1.0);
        let spring = eq.value("f_spring")?;
        close(spring, 1000.0 * (d - 0.15), 1e-12, "spring force k (d − l0)");
        let fbd = (m_c * G - spring) * ell / (2.0 * (d - a * t2.cos()));
        close(eq.value("f_link")?, fbd, 1e-10, "link force");
        close(eq.value("f_link")?, eq.value("lambda_link2")?, 0.0, "the output is the multiplier");
        close(eq.value("r_ball")?, 0.16 * t2.sin(), 1e-12, "ball radius L sin θ₂");
    }
    Ok(())
}

/// Names: an output is read like a coordinate; an unknown name lists the
/// outputs too.
#[test]
fn outputs_are_read_by_name() -> spintol::Result<()> {
    let eq = Governor::study(6.0).equilibrium()?;
    let info = Governor::INFO;
    assert_eq!(info.outputs.len(), eq.outputs.len());
    let e = eq.value("r_bal").unwrap_err().to_string();
    assert!(e.contains("r_ball") && e.contains("theta2"), "{e}");
    let s: Study<Governor, 5, 8> = Governor::study(6.0);
    let p = s.model_tolerances().propagate()?;
    let r = p.response("r_ball")?;
    assert!(r.sigma_first_order > 0.0 && r.sigma_second_order.is_some(), "{r:?}");
    Ok(())
}

/// The governor's spring force is k (d − l₀) and its ball radius L sin θ₂:
/// every analysis that takes a response must give for the outputs what
/// it gives for d and θ₂, scaled accordingly. With k and L held exact
/// (not toleranced), σ(f_spring) = k σ(d) along a sweep, and the speeds
/// and designs where a sensitivity of f_spring or r_ball vanishes are those
/// of d or θ₂ (∂r/∂b = L cos θ₂ ∂θ₂/∂b).
#[test]
fn governor_outputs_in_sweeps_and_searches_match_their_coordinates() -> spintol::Result<()> {
    use spintol::stats::Tolerance;
    use spintol::sweep::SweepOptions;
    let k = 1000.0;
    let st =
        Governor::study(4.0).tolerance("a", Tolerance::normal(0.0024))?.tolerance("m_ball", Tolerance::normal(0.03))?;
    let sw = st.sweep(14.0, &SweepOptions::grid(1.0).with_sigma())?;
    let (sd, sf) = (sw.sigmas("d")?, sw.sigmas("f_spring")?);
    assert_eq!(sd.len(), 11);
    for ((w, a), (_, b)) in sd.iter().zip(&sf) {
        close(*b, k * a, 1e-9, &format!("σ(f_spring) = k σ(d) at Ω = {w}"));
    }
    for ((w, d), (_, f)) in sw.values("d")?.iter().zip(&sw.values("f_spring")?) {
        close(*f, k * (d - 0.15), 1e-9, &format!("f_spring = k (d − l₀) at Ω = {w}"));
    }
    // Speeds where ∂/∂m_ball vanishes.
    let zr = st.zero_sensitivity_speeds("r_ball", "m_ball", 1.0..=14.0, 50)?;
    let zt = st.zero_sensitivity_speeds("theta2", "m_ball", 1.0..=14.0, 50)?;
    assert_eq!(zr.speeds.len(), zt.speeds.len());
    assert!(!zr.speeds.is_empty());
    for (a, b) in zr.speeds.iter().zip(&zt.speeds) {
        close(a.omega, b.omega, 1e-9, "zero speed of ∂r_ball/∂m_ball against ∂θ₂/∂m_ball");
        close(a.value, 0.16 * b.z[1].sin(), 1e-12, "r_ball = L sin θ₂ at the zero speed");
    }
    // The scatter of those speeds: the same speed for every design, so the
    // same gradient in the parameters.
    let (sr, st2) = (st.zero_scatter(&zr, "r_ball", "m_ball", None)?, st.zero_scatter(&zt, "theta2", "m_ball", None)?);
    for (a, b) in sr.iter().zip(&st2) {
        let (ga, gb) = (a.gradient.as_ref().expect("a gradient"), b.gradient.as_ref().expect("a gradient"));
        for (x, y) in ga.iter().zip(gb.iter()) {
            assert!((x - y).abs() <= 1e-7 * gb.iter().fold(0.0_f64, |m, v| m.max(v.abs())), "dΩ0/db: {x} against {y}");
        }
    }
    // Least σ over a speed range.
    let lf = st.min_sigma_speed("f_spring", 2.0..=14.0, 100)?;
    let ld = st.min_sigma_speed("d", 2.0..=14.0, 100)?;
    close(lf.omega, ld.omega, 1e-7, "least-σ speed of f_spring against d");
    close(lf.sigma, k * ld.sigma, 1e-6, "least σ(f_spring) = k least σ(d)");
    // The design with ∂/∂m_ball = 0 at 10 rad/s by adjusting L.
    let at10 = st.clone().at(10.0);
    let pr = at10.place("r_ball", "m_ball", &["L"], None)?;
    let pt = at10.place("theta2", "m_ball", &["L"], None)?;
    close(pr.adjusted[0].after, pt.adjusted[0].after, 1e-9, "L placing the zero for r_ball and θ₂");
    // Allocation: f_spring within ±T is d within ±T/k.
    let opts = spintol::AllocateOptions::new();
    let af = at10.allocate("f_spring", 0.2, 0.9973, &["a", "m_ball"], &opts)?;
    let ad = at10.allocate("d", 0.2 / k, 0.9973, &["a", "m_ball"], &opts)?;
    for (x, y) in af.allocated.iter().zip(&ad.allocated) {
        close(x.half_width, y.half_width, 1e-9, "allocated half-width for f_spring against d");
        close(x.gradient, k * y.gradient, 1e-12, "∂f_spring/∂b = k ∂d/∂b");
    }
    Ok(())
}

/// An output that is not differentiable at the state (the radius of a bob
/// on the axis) is a typed error where its derivatives are asked for, and
/// does not stop the coordinates' sensitivities.
#[test]
fn a_radius_on_the_axis_has_no_derivative_and_says_so() -> spintol::Result<()> {
    let study = ConicalPendulum::study(3.0).guess("theta", 0.0)?;
    let s = study.sensitivities()?;
    assert_eq!(s.d("theta", "L")?, 0.0);
    let e = s.d("radius", "L").expect_err("radius at zero");
    assert!(e.to_string().contains("radius"), "{e}");
    // σ of the tension at rest exists (m g does not need the radius).
    let st = study.tolerance("m", spintol::stats::Tolerance::normal(0.006))?;
    let p = st.propagate()?;
    close(p.response("tension")?.sigma_first_order, G * 0.002, 1e-9, "σ(tension) = g σ(m) at rest");
    assert!(p.response("radius").is_err());
    // Monte Carlo: the radius without a derivative does not stop the run;
    // the tension's sampled σ agrees (standard error about 1.1 %).
    use spintol::stats::monte_carlo::{McSettings, Sampler};
    let mc = st.monte_carlo(&McSettings::new(4000, 1, Sampler::Plain))?;
    let t = mc.output("tension")?;
    assert!(
        (t.sigma - G * 0.002).abs() < 5.0 * t.sigma_standard_error,
        "σ(tension) {} ± {}",
        t.sigma,
        t.sigma_standard_error
    );
    assert_eq!(mc.output("radius")?.sigma, 0.0, "every sample at rest on the axis");
    Ok(())
}

/// The governor's ball radius has a spec in its model file (±0.5 mm at
/// 0.9973): the fraction outside predicted from the propagation (normal
/// r_ball, first and second order) against the fraction a Monte Carlo
/// over re-solves finds outside the same limits.
#[test]
fn a_spec_in_the_model_file_predicts_the_fraction_outside() -> spintol::Result<()> {
    use spintol::stats::monte_carlo::{McSettings, Sampler, SpecLimit};
    use spintol::Model;
    let k = Governor::OUTPUTS.iter().position(|o| o.name == "r_ball").expect("r_ball");
    let spec = Governor::OUTPUTS[k].spec.expect("a spec in models/governor.yaml");
    assert_eq!((spec.half_width, spec.reliability), (0.5e-3, 0.9973));
    let st = Governor::study(10.0).model_tolerances();
    let eq = st.equilibrium()?;
    let y = eq.value("r_ball")?;
    let p = st.propagate()?;
    let o = p.response("r_ball")?.outside(spec.half_width)?;
    let n = 40_000;
    let limit = SpecLimit {
        index: Governor::INFO.mc_index(spintol::Response::Output(k)),
        lower: Some(y - spec.half_width),
        upper: Some(y + spec.half_width),
    };
    let mc = st.monte_carlo(&McSettings::new(n, 3, Sampler::Plain).with_spec_limits(vec![limit]))?;
    let f = mc.output("r_ball")?.outside_fraction.expect("spec limits were given");
    let se = (f * (1.0 - f) / mc.valid as f64).sqrt();
    for (what, pred) in [("first order", o.first_order), ("second order", o.second_order.expect("computed"))] {
        assert!((pred - f).abs() < 4.0 * se, "{what}: predicted {pred} outside, Monte Carlo {f} ± {se}");
    }
    // The first-order prediction is the normal tail at T/σ₁.
    let k1 = spec.half_width / p.response("r_ball")?.sigma_first_order;
    close(o.first_order, spintol::stats::normal_coverage(k1).1, 1e-14, "P(|δ| > T) to first order");
    assert!(p.response("r_ball")?.outside(-1.0).is_err());
    Ok(())
}

/// The gyroscope on its steady precession (θ from the upward vertical,
/// precession Ω about the vertical, spin s in a massless housing): Newton
/// on the rotor gives the pivot force m (a_G − g) with a_G = Ω² l sin θ
/// towards the axis, i.e. (m Ω² l sin θ cos θ + m g sin θ, m g cos θ −
/// m Ω² l sin² θ) along the housing's X and Y axes; Euler's equations
/// leave no moment for the massless housing to carry about its free tilt
/// axis, nor about the others, and the bearing passes the pivot's force on.
/// The bearing turns with the rotor against the precessing momentum: this
/// is where the gyroscopic term d/dt(∂T/∂u̇) of the reaction shows.
#[test]
fn gyroscope_bearing_loads_against_euler() -> spintol::Result<()> {
    use spintol::models::gyroscope::Gyroscope;
    let (m, l) = (0.5, 0.05);
    for w in [8.0, 10.0, 15.0] {
        let eq = Gyroscope::study(w).guess("theta", 2.0)?.equilibrium()?;
        let t = eq.value("theta")?;
        let (st, ct) = t.sin_cos();
        let fx = m * w * w * l * st * ct + m * G * st;
        let fy = m * G * ct - m * w * w * l * st * st;
        close(eq.value("pivot_radial")?, fx, 1e-10, "pivot force along the housing's X");
        close(eq.value("pivot_axial")?, fy, 1e-10, "pivot force along the rotor axis");
        close(eq.value("bearing_axial")?, fy, 1e-10, "bearing force = pivot force (massless housing)");
        for name in ["bearing_x", "bearing_z"] {
            tiny(eq.value(name)?, m * G * l, name);
        }
    }
    Ok(())
}

/// A running radius keeps its digits next to the axis: L sin θ for θ down
/// to 1e-12 (|d × â|, not √(|d|² − (d·â)²), which loses them all).
#[test]
fn a_radius_near_the_axis_keeps_its_digits() {
    use spintol::Model;
    let m = ConicalPendulum;
    let b = ConicalPendulum::NOMINAL;
    let mut y = vec![0.0; ConicalPendulum::OUTPUTS.len()];
    for theta in [1e-3, 1e-7, 1e-9, 1e-12] {
        let mut z = ConicalPendulum::INITIAL_GUESS;
        z[0] = theta;
        m.outputs(&z, &b, 5.0, &mut y);
        close(y[0], b[0] * theta.sin(), 1e-14, &format!("radius at θ = {theta:e}"));
    }
}

/// A reaction with the only driven joint inside the subtree: a rotor
/// spinning at Ω with its centre of mass e off its axis and a product of
/// inertia Ixz, on a free arm that does not spin. The arm pivot holds the
/// rotating unbalance: (−m e Ω², 0, m g) and (−Ω² Iyz, −(R + e) m g +
/// Ω² Ixz, 0) in the arm's frame at the reference instant (Newton–Euler:
/// m a_G with a_G = −Ω² e towards the rotor axis, dH/dt = Ω ẑ × I Ω ẑ).
#[test]
fn a_rotor_driven_inside_the_subtree_loads_the_arm_pivot() -> spintol::Result<()> {
    use spintol::test_models::unbalanced_rotor::UnbalancedRotor;
    let (m, e, r, ixz) = (0.5, 0.01, 0.2, 0.0005);
    for w in [5.0, 30.0] {
        let eq = UnbalancedRotor::study(w).equilibrium()?;
        close(eq.value("fx_arm")?, -m * e * w * w, 1e-12, "fx at the arm pivot");
        close(eq.value("fz_arm")?, m * G, 1e-12, "fz at the arm pivot");
        close(eq.value("my_arm")?, -(r + e) * m * G + w * w * ixz, 1e-12, "my at the arm pivot");
        for name in ["fy_arm", "mx_arm", "mz_arm"] {
            tiny(eq.value(name)?, m * G * r, name);
        }
    }
    Ok(())
}

/// Placing the ball-mass zero of the ball radius at a speed far below any
/// zero speed (Ω0 = √(g/(L cos θ0)) would need L of kilometres): the only
/// way the sensitivity vanishes is r_ball → 0 with L → 0, the trivial zero,
/// an error — not a design at some small L where ∂r/∂m is merely small
/// because r itself is.
#[test]
fn placing_a_radius_zero_by_shrinking_the_arm_is_the_trivial_zero() {
    let e = Governor::study(1e-6).place("r_ball", "m_ball", &["L"], None).expect_err("no design");
    assert!(e.to_string().contains("trivial zero"), "{e}");
}
