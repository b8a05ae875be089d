//! The consumer crate's model against its closed form, through the public
//! API only: rod mass m_r, length l, tip mass m_t, torsion spring kt, with
//!
//!   A = m_r l/2 + m_t l,  B = m_r l²/3 + m_t l²,
//!   V_eff(θ) = −g A cos θ + ½ kt θ² − ½ Ω² B sin²θ,
//!   equilibrium: f(θ) = g A sin θ + kt θ − Ω² B sin θ cos θ = 0,
//!   critical speed of θ = 0: Ω_c² = (g A + kt) / B (a pitchfork).

use spintol::{BifurcationKind, McSettings, Sampler, SweepOptions};
use spintol_consumer::models::torsion_pendulum::{Study, TorsionPendulum};

struct Closed {
    a: f64,
    b: f64,
    g: f64,
    kt: f64,
}

fn closed(st: &Study) -> Closed {
    let p = |n: &str| st.param(n).unwrap();
    let (l, mr, mt) = (p("l"), p("m_r"), p("m_t"));
    Closed { a: mr * l / 2.0 + mt * l, b: mr * l * l / 3.0 + mt * l * l, g: p("g"), kt: p("kt") }
}

#[test]
fn equilibrium_and_sensitivity_match_the_closed_form() {
    for omega in [6.0, 8.0, 15.0] {
        let st = TorsionPendulum::study(omega);
        let c = closed(&st);
        let eq = st.equilibrium().unwrap();
        let th = eq.value("theta").unwrap();
        assert!(th > 0.1, "the bent branch at {omega} rad/s, got {th}");
        let f = c.g * c.a * th.sin() + c.kt * th - omega * omega * c.b * th.sin() * th.cos();
        assert!(f.abs() < 1e-12 * (c.g * c.a + c.kt), "f(θ) = {f:e} at {omega} rad/s");
        // dθ/dkt = −θ / f_θ by implicit differentiation of f(θ; kt) = 0.
        let f_theta = c.g * c.a * th.cos() + c.kt - omega * omega * c.b * (2.0 * th).cos();
        let exact = -th / f_theta;
        let s = st.sensitivities().unwrap();
        let got = s.d("theta", "kt").unwrap();
        assert!((got - exact).abs() < 1e-10 * exact.abs(), "dθ/dkt {got:e} vs {exact:e}");
        assert_eq!(eq.stability().verdict, spintol::Stability::Stable);
    }
}

#[test]
fn critical_speed_and_branch_switch() {
    let st = TorsionPendulum::study(2.0).guess("theta", 0.0).unwrap();
    let c = closed(&st);
    let wc = ((c.g * c.a + c.kt) / c.b).sqrt();
    let found = st.clone().with_rest_guess().unwrap().critical_speeds(2.0..=10.0).unwrap();
    let lin = found.linearized.as_ref().expect("θ = 0 is an equilibrium at every Ω");
    assert_eq!(lin.len(), 1);
    assert!((lin[0] - wc).abs() < 1e-9 * wc, "linearized {} vs {wc}", lin[0]);
    assert!(found.disagreements.is_empty());
    let sweep = st.sweep(10.0, &SweepOptions::grid(0.5).switch_branch()).unwrap();
    let pf = sweep.switched_at.as_ref().expect("switched at the pitchfork");
    assert_eq!(pf.kind, BifurcationKind::Pitchfork);
    assert!((pf.omega - wc).abs() < 1e-8 * wc, "pitchfork at {} vs {wc}", pf.omega);
    // Past Ω_c the sweep is on the bent branch, which solves the closed form.
    let beyond: Vec<_> = sweep.points.iter().filter(|p| p.omega > wc + 0.1).collect();
    assert!(beyond.len() >= 8);
    for p in beyond {
        let th = p.z[0];
        let f = c.g * c.a * th.sin() + c.kt * th - p.omega * p.omega * c.b * th.sin() * th.cos();
        assert!(th.abs() > 0.1 && f.abs() < 1e-10, "Ω = {}: θ = {th}, f = {f:e}", p.omega);
    }
}

#[test]
fn sigma_matches_monte_carlo() {
    let st = TorsionPendulum::study(8.0).model_tolerances();
    let stats = st.propagate().unwrap();
    let sigma = stats.response("theta").unwrap().sigma_first_order;
    let mc = st.monte_carlo(&McSettings::new(20_000, 11, Sampler::Plain)).unwrap();
    let m = mc.output("theta").unwrap();
    assert!(
        (m.sigma - sigma).abs() < 4.0 * m.sigma_standard_error,
        "MC {} ± {} vs {sigma}",
        m.sigma,
        m.sigma_standard_error
    );
}

#[test]
fn the_binary_runs() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spintol-consumer")).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("pitchfork at 5.2756934"), "{text}");
    assert!(text.contains("theta = 1.09244"), "{text}");
}
