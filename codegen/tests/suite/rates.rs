//! Per-joint rates in the generated code (interpreted by
//! tests/support/interp.rs): a joint driven at `rate: "2*omega"` gives the
//! equations of the same joint `driven: true` at twice the speed, with
//! ∂/∂Ω carrying the factor; a rate that is a parameter acts through the
//! parameter; and several rates add their kinetic energies as the closed
//! form of a two-rate mechanism says.

use crate::interp::{Args, Generated};
use spintol_codegen::EmitOptions;

fn generate(yaml: &str) -> Generated {
    let m = spintol_codegen::generate_model("m.yaml", yaml, &EmitOptions::default())
        .unwrap_or_else(|d| panic!("generation failed: {d:?}"));
    Generated::parse(&m.source)
}

fn hoop(drive: &str) -> String {
    format!(
        r#"gravity: [0, 0, "-g"]
parameters:
  R: 0.5
  g: 9.81
  n: 2.0
bodies:
  hoop: {{ mass: 1.0, inertia: [0.1, 0.1, 0.2] }}
  bead: {{ mass: 0.1, com: [0, 0, "-R"] }}
joints:
  - {{ name: spin, type: revolute, parent: ground, child: hoop, axis: [0, 0, 1], {drive} }}
  - {{ name: theta, type: revolute, parent: hoop, child: bead, axis: [0, -1, 0], initial: 0.8 }}
"#
    )
}

fn eval(g: &Generated, name: &str, z: &[f64], b: &[f64], w: f64) -> Vec<f64> {
    g.call(name, &Args { z, b, omega: w, u: &[0.0], v: &[0.0] })
}

#[test]
fn a_rate_of_twice_omega_is_the_single_rate_model_at_twice_the_speed() {
    let single = generate(&hoop("driven: true"));
    let double = generate(&hoop(r#"rate: "2*omega""#));
    let by_param = generate(&hoop(r#"rate: "n*omega""#));
    let b = [0.5, 9.81, 2.0];
    for (theta, w) in [(0.3, 1.5), (1.1, 4.0), (-0.7, 6.5)] {
        let z = [theta];
        for f in ["v_eff", "residual", "jacobian"] {
            let a = eval(&single, f, &z, &b, 2.0 * w);
            let c = eval(&double, f, &z, &b, w);
            let p = eval(&by_param, f, &z, &b, w);
            for i in 0..a.len() {
                assert!(
                    (a[i] - c[i]).abs() <= 1e-13 * a[i].abs().max(1.0),
                    "{f}[{i}] at Ω = {w}: {} against {}",
                    c[i],
                    a[i]
                );
                assert!(
                    (a[i] - p[i]).abs() <= 1e-13 * a[i].abs().max(1.0),
                    "{f}[{i}] with n: {} against {}",
                    p[i],
                    a[i]
                );
            }
        }
        // ∂F/∂Ω of the doubled rate is twice the single one's at 2Ω.
        let a = eval(&single, "d_omega", &z, &b, 2.0 * w);
        let c = eval(&double, "d_omega", &z, &b, w);
        assert!((c[0] - 2.0 * a[0]).abs() <= 1e-13 * a[0].abs().max(1.0));
        // With the rate n Ω, ∂F/∂n = (Ω/n) ∂F/∂Ω (F depends on n Ω only).
        let dn = eval(&by_param, "d_params", &z, &b, w)[2];
        let dw = eval(&by_param, "d_omega", &z, &b, w)[0];
        assert!(
            (dn - w / b[2] * dw).abs() <= 1e-12 * dw.abs().max(1.0),
            "∂F/∂n = {dn}, (Ω/n) ∂F/∂Ω = {}",
            w / b[2] * dw
        );
    }
}

#[test]
fn a_second_rate_adds_the_rotor_energy_of_the_closed_form() {
    // A thin rotor (axial inertia C, transverse A0) on an arm tilted by θ in
    // a frame turning at Ω, spinning at s about the arm: T₀ = ½ A0 Ω² sin²θ
    // + ½ C (s + Ω cos θ)² + ½ m (Ω l sin θ)², V = m g l cos θ.
    let yaml = r#"gravity: [0, "-g", 0]
parameters:
  m: 0.5
  l: 0.05
  C: 4e-4
  A0: 2e-4
  s: 50.0
  g: 9.81
bodies:
  frame: { mass: 0 }
  housing: { mass: 0 }
  rotor: { mass: m, com: [0, "l", 0], inertia: ["A0", "C", "A0"] }
joints:
  - { name: precess, type: revolute, parent: ground, child: frame, axis: [0, 1, 0], driven: true }
  - { name: theta, type: revolute, parent: frame, child: housing, axis: [0, 0, 1], initial: 1.5 }
  - { name: rotor_spin, type: revolute, parent: housing, child: rotor, axis: [0, 1, 0], rate: s }
"#;
    let g = generate(yaml);
    let b = [0.5, 0.05, 4e-4, 2e-4, 50.0, 9.81];
    let (m, l, c, a0, s, gr) = (b[0], b[1], b[2], b[3], b[4], b[5]);
    for (theta, w) in [(0.4, 3.0), (1.5, 12.0), (2.4, 7.0)] {
        let v = eval(&g, "v_eff", &[theta], &b, w)[0];
        let (st, ct): (f64, f64) = (f64::sin(theta), f64::cos(theta));
        let t0 = 0.5 * a0 * (w * st).powi(2) + 0.5 * c * (s + w * ct).powi(2) + 0.5 * m * (w * l * st).powi(2);
        let exact = m * gr * l * ct - t0;
        assert!((v - exact).abs() <= 1e-13 * exact.abs().max(1.0), "θ = {theta}, Ω = {w}: V_eff {v} against {exact}");
    }
}
