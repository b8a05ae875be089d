//! Vibration about the dynamic equilibrium (issue 23, SPEC §9) against
//! closed forms: the radial slider ω² = k/m − Ω², the centrifugal pendulum
//! absorber ω = Ω √(R/l), the compound double pendulum at Ω = 0; the
//! complete stability verdict; eigenvalue derivatives against closed forms
//! and differences of re-solved frequencies.

use spintol::models::absorber::Absorber;
use spintol::models::bead_on_hoop::BeadOnHoop;
use spintol::models::double_pendulum::DoublePendulum;
use spintol::test_models::radial_slider::RadialSlider;
use spintol::vibration::{modes, ModeKind};
use spintol::{Model, Stability};

fn close(a: f64, b: f64, rel: f64, what: &str) {
    assert!(
        (a - b).abs() <= rel * b.abs().max(1e-300),
        "{what}: {a} against {b} (relative {:e})",
        (a - b).abs() / b.abs()
    );
}

#[test]
fn radial_slider_frequency_falls_as_the_spin_rises() -> spintol::Result<()> {
    let (m, k) = (0.4, 250.0);
    for w in [0.0, 5.0, 20.0, 24.0] {
        let st = RadialSlider::study(w);
        let eq = st.equilibrium()?;
        let md = modes(&RadialSlider, &eq)?;
        assert_eq!(md.modes.len(), 1);
        close(md.modes[0].frequency.powi(2), k / m - w * w, 1e-12, "ω²");
        assert_eq!(md.modes[0].kind, ModeKind::Oscillation);
        assert_eq!(md.verdict, Stability::Stable);
    }
    // Above √(k/m) = 25 rad/s there is no equilibrium (r* = k r0/(k − m Ω²)
    // runs off to infinity): the frequency goes to zero on the way.
    let eq = RadialSlider::study(24.99).equilibrium()?;
    let md = modes(&RadialSlider, &eq)?;
    close(md.modes[0].frequency.powi(2), k / m - 24.99f64.powi(2), 1e-9, "ω² near the limit");
    Ok(())
}

/// The bead at the bottom of the hoop above Ω_c = √(g/R): M = m R²,
/// K = m R (g − R Ω²), so s² = Ω² − g/R, a divergent mode.
#[test]
fn bead_at_the_bottom_above_the_critical_speed_diverges() -> spintol::Result<()> {
    let (r, g) = (0.5, 9.81);
    for (w, kind) in [(3.0, ModeKind::Oscillation), (6.0, ModeKind::Divergence)] {
        let eq = BeadOnHoop::study(w).guess("theta", 0.0)?.equilibrium()?;
        let md = modes(&BeadOnHoop, &eq)?;
        let s = md.modes[0].s;
        close((s * s).re, w * w - g / r, 1e-12, "s²");
        assert_eq!(md.modes[0].kind, kind);
        assert_eq!(md.verdict.is_stable(), kind == ModeKind::Oscillation);
    }
    Ok(())
}

#[test]
fn absorber_order_is_the_root_of_radius_over_length() -> spintol::Result<()> {
    let (r, l) = (0.08, 0.02);
    for w in [10.0, 100.0, 600.0] {
        let eq = Absorber::study(w).equilibrium()?;
        assert!(eq.value("phi")?.abs() < 1e-12);
        let md = modes(&Absorber, &eq)?;
        close(md.modes[0].frequency, w * (r / l as f64).sqrt(), 1e-12, "ω");
        close(md.modes[0].order(w), 2.0, 1e-12, "order");
    }
    Ok(())
}

/// Uniform bars of length L and mass m: M = m L² [4/3, 1/2; 1/2, 1/3],
/// K = m g L [3/2, 0; 0, 1/2] at rest, so ω² L/g = 3 ± 6/√7.
#[test]
fn compound_double_pendulum_at_rest() -> spintol::Result<()> {
    let eq = DoublePendulum::study(0.0).guess("theta1", 0.0)?.guess("theta2", 0.0)?.equilibrium()?;
    let md = modes(&DoublePendulum, &eq)?;
    let g = 9.81;
    let f = md.frequencies();
    close(f[0].powi(2), (3.0 - 6.0 / 7f64.sqrt()) * g, 1e-12, "ω₁²");
    close(f[1].powi(2), (3.0 + 6.0 / 7f64.sqrt()) * g, 1e-12, "ω₂²");
    assert!(!md.gyroscopic);
    Ok(())
}

/// Issue 23's example: at Ω = 8 the hanging state has two negative
/// directions, which the stiffness alone leaves undecided; the planar
/// motion has no gyroscopic coupling, so it is divergent.
#[test]
fn the_hanging_double_pendulum_at_speed_is_unstable_not_undecided() -> spintol::Result<()> {
    let eq = DoublePendulum::study(8.0).guess("theta1", 0.0)?.guess("theta2", 0.0)?.equilibrium()?;
    assert!(matches!(eq.stability().verdict, Stability::Undecided { negative: 2 }));
    let md = modes(&DoublePendulum, &eq)?;
    assert_eq!(md.verdict, Stability::Unstable { negative: 2 });
    assert_eq!(md.modes.iter().filter(|m| m.kind == ModeKind::Divergence).count(), 2);
    Ok(())
}

#[test]
fn absorber_order_derivatives_are_the_closed_forms() -> spintol::Result<()> {
    let w = 100.0;
    let st = Absorber::study(w);
    let eq = st.equilibrium()?;
    let sens = spintol::sensitivity::sensitivities(&Absorber, &eq);
    let md = modes(&Absorber, &eq)?;
    let d = spintol::vibration::mode_sensitivities(&Absorber, &eq, &sens, &md)?;
    let d = d[0].as_ref().map_err(|e| e.clone())?;
    let (r, l) = (0.08, 0.02);
    let n = (r / l as f64).sqrt();
    let info = Absorber::INFO;
    close(d.d_db[info.param_index("l")?], -n * w / (2.0 * l), 1e-12, "∂ω/∂l");
    close(d.d_db[info.param_index("R")?], n * w / (2.0 * r), 1e-12, "∂ω/∂R");
    close(d.d_domega, n, 1e-12, "∂ω/∂Ω");
    assert!(d.d_db[info.param_index("m")?].abs() < 1e-12 * n * w);
    Ok(())
}

/// Every frequency derivative (each parameter and Ω) against central
/// differences of re-solved frequencies, Richardson-extrapolated.
fn derivatives_match_resolves<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    st: spintol::Study<M, NZ, NP>,
) -> spintol::Result<()> {
    let modal = st.modes()?;
    let eq = st.equilibrium()?;
    let freq = |s: &spintol::Study<M, NZ, NP>| -> spintol::Result<Vec<f64>> {
        let e = s.clone().with_guess_values(eq.z)?.equilibrium()?;
        Ok(modes(s.model(), &e)?.frequencies())
    };
    let names: Vec<&str> = M::INFO.param_names();
    for (k, name) in names.iter().enumerate().map(|(k, n)| (Some(k), *n)).chain([(None, "omega")]) {
        let x0 = k.map_or(st.omega(), |k| st.params()[k]);
        let at = |h: f64| -> spintol::Result<Vec<f64>> {
            match k {
                Some(_) => freq(&st.clone().set(name, x0 + h)?),
                None => freq(&st.clone().at(x0 + h)),
            }
        };
        let d = |h: f64| -> spintol::Result<Vec<f64>> {
            let (p, m) = (at(h)?, at(-h)?);
            Ok(p.iter().zip(&m).map(|(a, b)| (a - b) / (2.0 * h)).collect())
        };
        let h = 1e-3 * x0.abs().max(1e-2);
        let (d1, d2) = (d(h)?, d(h / 2.0)?);
        for (i, mode) in modal.modes.modes.iter().enumerate() {
            let fd = (4.0 * d2[i] - d1[i]) / 3.0;
            let exact = modal.d(i, name)?;
            let scale = mode.frequency / x0.abs().max(1e-2);
            assert!(
                (exact - fd).abs() <= 1e-7 * scale.max(exact.abs()),
                "{}: mode {} dω/d{name} = {exact} exact, {fd} by re-solves",
                M::NAME,
                i + 1
            );
        }
    }
    Ok(())
}

#[test]
fn frequency_derivatives_match_resolved_frequencies() -> spintol::Result<()> {
    derivatives_match_resolves(spintol::models::governor::Governor::study(10.0))?;
    derivatives_match_resolves(DoublePendulum::study(1.2).guess("theta1", 0.0)?.guess("theta2", 0.0)?)?;
    derivatives_match_resolves(DoublePendulum::study(5.0))?;
    derivatives_match_resolves(spintol::models::gyroscope::Gyroscope::study(5.0))?;
    Ok(())
}
