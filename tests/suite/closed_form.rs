//! The double pendulum's V_eff, Π and Jacobian against textbook closed forms
//! derived by hand (independent of the generator).
//!
//! With absolute angles θ₁, θ₂ from the downward vertical, bar i of mass mᵢ
//! and length Lᵢ, spin Ω about the vertical:
//!
//! V  = −g [ (m₁L₁/2 + m₂L₁) cos θ₁ + m₂L₂/2 cos θ₂ ]
//! I  = m₁L₁² sin²θ₁/3 + m₂ (L₁² sin²θ₁ + L₁L₂ sin θ₁ sin θ₂ + L₂² sin²θ₂/3)
//!      (moment of inertia of both bars about the spin axis)
//! V_eff = V − ½ Ω² I

use crate::common;

use common::assert_close;
use spintol::models::double_pendulum::DoublePendulum;
use spintol::Model;

struct Data {
    l1: f64,
    l2: f64,
    m1: f64,
    m2: f64,
    g: f64,
    w: f64,
}

fn v_eff(d: &Data, t1: f64, t2: f64) -> f64 {
    let (s1, c1, s2, c2) = (t1.sin(), t1.cos(), t2.sin(), t2.cos());
    let v = -d.g * ((d.m1 * d.l1 / 2.0 + d.m2 * d.l1) * c1 + d.m2 * d.l2 / 2.0 * c2);
    let i = d.m1 * d.l1.powi(2) * s1 * s1 / 3.0
        + d.m2 * (d.l1.powi(2) * s1 * s1 + d.l1 * d.l2 * s1 * s2 + d.l2.powi(2) * s2 * s2 / 3.0);
    v - 0.5 * d.w * d.w * i
}

fn pi(d: &Data, t1: f64, t2: f64) -> [f64; 2] {
    let (s1, c1, s2, c2) = (t1.sin(), t1.cos(), t2.sin(), t2.cos());
    let w2 = d.w * d.w;
    [
        d.g * (d.m1 * d.l1 / 2.0 + d.m2 * d.l1) * s1
            - 0.5
                * w2
                * (2.0 / 3.0 * d.m1 * d.l1.powi(2) * s1 * c1
                    + d.m2 * (2.0 * d.l1.powi(2) * s1 * c1 + d.l1 * d.l2 * c1 * s2)),
        d.g * d.m2 * d.l2 / 2.0 * s2 - 0.5 * w2 * d.m2 * (d.l1 * d.l2 * s1 * c2 + 2.0 / 3.0 * d.l2.powi(2) * s2 * c2),
    ]
}

fn jac(d: &Data, t1: f64, t2: f64) -> [[f64; 2]; 2] {
    let (s1, c1, s2, c2) = (t1.sin(), t1.cos(), t2.sin(), t2.cos());
    let w2 = d.w * d.w;
    let cos2_1 = c1 * c1 - s1 * s1;
    let cos2_2 = c2 * c2 - s2 * s2;
    let j11 = d.g * (d.m1 * d.l1 / 2.0 + d.m2 * d.l1) * c1
        - 0.5
            * w2
            * (2.0 / 3.0 * d.m1 * d.l1.powi(2) * cos2_1 + d.m2 * (2.0 * d.l1.powi(2) * cos2_1 - d.l1 * d.l2 * s1 * s2));
    let j12 = -0.5 * w2 * d.m2 * d.l1 * d.l2 * c1 * c2;
    let j22 =
        d.g * d.m2 * d.l2 / 2.0 * c2 - 0.5 * w2 * d.m2 * (-d.l1 * d.l2 * s1 * s2 + 2.0 / 3.0 * d.l2.powi(2) * cos2_2);
    [[j11, j12], [j12, j22]]
}

#[test]
fn double_pendulum_matches_closed_forms() {
    let cases = [
        (1.0, 1.0, 3.0, 3.0, 9.81, 4.0, 0.3, 0.9),
        (1.1, 0.7, 2.0, 5.0, 9.7, 6.5, 1.2, -0.4),
        (0.9, 1.3, 3.5, 1.5, 9.81, 0.5, -2.0, 2.5),
    ];
    for (l1, l2, m1, m2, g, w, t1, t2) in cases {
        let d = Data { l1, l2, m1, m2, g, w };
        // Parameter order of the model file: L1, L2, m1, m2, g.
        let names: Vec<&str> = DoublePendulum::PARAMETERS.iter().map(|p| p.name).collect();
        assert_eq!(names, ["L1", "L2", "m1", "m2", "g"]);
        let b = [l1, l2, m1, m2, g];
        let z = [t1, t2];
        let m = DoublePendulum;
        assert_close("V_eff", &[m.v_eff(&z, &b, w)], &[v_eff(&d, t1, t2)], 1e-13, 0.0);
        let mut f = [0.0; 2];
        m.residual(&z, &b, w, &mut f);
        assert_close("Π", &f, &pi(&d, t1, t2), 1e-12, 1e-12);
        let mut j = [[0.0; 2]; 2];
        m.jacobian(&z, &b, w, &mut j);
        let want = jac(&d, t1, t2);
        assert_close(
            "J",
            &[j[0][0], j[0][1], j[1][0], j[1][1]],
            &[want[0][0], want[0][1], want[1][0], want[1][1]],
            1e-12,
            1e-12,
        );
    }
}
