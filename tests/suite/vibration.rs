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
    let (r, l): (f64, f64) = (0.08, 0.02);
    for w in [10.0, 100.0, 600.0] {
        let eq = Absorber::study(w).equilibrium()?;
        assert!(eq.value("phi")?.abs() < 1e-12);
        let md = modes(&Absorber, &eq)?;
        close(md.modes[0].frequency, w * (r / l).sqrt(), 1e-12, "ω");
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
    let (r, l): (f64, f64) = (0.08, 0.02);
    let n = (r / l).sqrt();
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

/// A spherical pendulum (point mass on a massless arm from a universal
/// joint on the spin axis, e = 0) hanging below the joint, seen in the
/// frame that turns at Ω: M = m L² I, G = 2 m L² Ω J, K = m L (g − L Ω²) I,
/// so s = i (ω₀ ± Ω), ω₀ = √(g/L): a forward and a backward whirl. Above
/// Ω = ω₀ the stiffness is negative in both directions, but the pendulum
/// is of course still stable (the frame's rotation is fictitious): the
/// gyroscopic coupling holds it, and the verdict says so.
#[test]
fn a_hanging_pendulum_in_a_turning_frame_is_held_gyroscopically() -> spintol::Result<()> {
    use spintol::test_models::universal_pendulum::UniversalPendulum;
    let (l, g): (f64, f64) = (0.3, 9.81);
    let w0 = (g / l).sqrt();
    for (w, stiff) in [(3.0, true), (8.0, false), (20.0, false)] {
        let st = UniversalPendulum::study(w).set("e", 0.0)?.guess("alpha", 0.0)?.guess("beta", 0.0)?;
        let eq = st.equilibrium()?;
        let md = modes(&UniversalPendulum, &eq)?;
        assert!(md.gyroscopic);
        let f = md.frequencies();
        assert_eq!(f.len(), 2);
        close(f[0], (w0 - w).abs(), 1e-10, "the slower whirl");
        close(f[1], w0 + w, 1e-10, "the faster whirl");
        assert!(md.modes.iter().all(|m| m.kind == ModeKind::Oscillation));
        // In the inertial frame both are the pendulum's own ω₀: below ω₀
        // the slower whirl turns with the spin (forward), the faster
        // against it; above ω₀ both turn against it.
        use spintol::Whirl;
        let senses: Vec<Option<Whirl>> = md.modes.iter().map(|m| m.whirl).collect();
        let want = if stiff { [Some(Whirl::Forward), Some(Whirl::Backward)] } else { [Some(Whirl::Backward); 2] };
        assert_eq!(senses, want, "Ω = {w}");
        for m in &md.modes {
            close(m.whirl_ratio.abs(), 1.0, 1e-10, "circular whirl");
            close(m.inertial_frequency(w).expect("a whirl"), w0, 1e-10, "inertial frequency");
        }
        if stiff {
            assert_eq!(md.verdict, Stability::Stable);
        } else {
            assert!(matches!(eq.stability().verdict, Stability::Undecided { negative: 2 }));
            assert_eq!(md.verdict, Stability::GyroscopicallyStabilized { negative: 2 });
            assert_eq!(st.stability_at(&eq)?, md.verdict);
            // It settles where it is: no descent for a stabilized state.
            assert!(st.stable_equilibrium()?.value("beta")?.abs() < 1e-12);
        }
    }
    Ok(())
}

/// The hanging double pendulum: its centrifugal stiffness is −Ω² M, so
/// ω_i² = ω_i0² − Ω² and a frequency meets order k where
/// Ω* = ω_i0/√(1 + k²), with dω/dΩ = −1/k there.
#[test]
fn campbell_crossings_of_the_hanging_double_pendulum() -> spintol::Result<()> {
    let g = 9.81;
    let w1 = ((3.0 - 6.0 / 7f64.sqrt()) * g).sqrt();
    let st = DoublePendulum::study(0.2).guess("theta1", 0.0)?.guess("theta2", 0.0)?.tolerance_percent("L1", 0.3)?;
    let c = st.campbell(2.6, 0.1, &[1.0, 2.0, 3.0])?;
    let w2 = ((3.0 + 6.0 / 7f64.sqrt()) * g).sqrt();
    // Mode 1 meets orders 3, 2, 1; mode 2 order 3 (at 2.273 rad/s).
    // Traced downwards the same crossings are found.
    let down =
        DoublePendulum::study(2.6).guess("theta1", 0.0)?.guess("theta2", 0.0)?.campbell(0.2, 0.1, &[1.0, 2.0, 3.0])?;
    assert_eq!(down.crossings.len(), 4);
    assert_eq!(c.crossings.len(), 4, "{:?}", c.crossings);
    for (x, (mode, k, w0)) in c.crossings.iter().zip([(1, 3.0, w1), (1, 2.0, w1), (1, 1.0, w1), (2, 3.0, w2)]) {
        assert_eq!((x.mode, x.order), (mode, k));
        close(x.omega, w0 / (1.0 + k * k).sqrt(), 1e-11, "Ω*");
        close(x.frequency, k * x.omega, 1e-12, "ω at Ω*");
        close(x.slope, -1.0 / k - k, 1e-9, "dω/dΩ − k");
        assert!(x.sigma > 0.0);
    }
    assert!(c.unlocated.is_empty() && c.tuned.is_empty());
    // dΩ*/dL1 against crossings located again at L1 ± h.
    let h = 1e-4;
    let at = |l1: f64| -> spintol::Result<f64> {
        Ok(st.clone().set("L1", l1)?.campbell(2.6, 0.1, &[1.0])?.crossings[0].omega)
    };
    let fd = (at(1.0 + h)? - at(1.0 - h)?) / (2.0 * h);
    let exact = c.crossings[2].d_db[DoublePendulum::INFO.param_index("L1")?];
    assert!((fd - exact).abs() <= 1e-6 * exact.abs(), "dΩ*/dL1 {exact} exact, {fd} by differences");
    Ok(())
}

/// σ of the absorber's frequency: first order against a Monte Carlo of
/// re-solved frequencies (l ±1 %, R ±0.2 % at 3σ, the model file's).
#[test]
fn absorber_frequency_sigma_against_monte_carlo() -> spintol::Result<()> {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let w = 200.0;
    let st = Absorber::study(w).model_tolerances();
    let modal = st.modes()?;
    let sigma = modal.sigma[0].expect("a simple mode");
    // σ(ω) = ω √((σ_R/2R)² + (σ_l/2l)²).
    let want = 2.0 * w * ((0.002 / 3.0 / 2.0f64).powi(2) + (0.01 / 3.0 / 2.0f64).powi(2)).sqrt();
    close(sigma, want, 1e-9, "first-order σ(ω)");
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let (nr, nl) = (Normal::new(0.08, 0.08 * 0.002 / 3.0).unwrap(), Normal::new(0.02, 0.02 * 0.01 / 3.0).unwrap());
    let n = 4000;
    let f: Vec<f64> = (0..n)
        .map(|_| {
            let s = st.clone().set("R", nr.sample(&mut rng)).and_then(|s| s.set("l", nl.sample(&mut rng)))?;
            let eq = s.equilibrium()?;
            Ok(modes(&Absorber, &eq)?.modes[0].frequency)
        })
        .collect::<spintol::Result<_>>()?;
    let mean = f.iter().sum::<f64>() / n as f64;
    let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    // The sample σ's standard error is σ/√(2n) ≈ 1.1 %: within 4 of them.
    assert!((sd - sigma).abs() <= 4.0 * sigma / (2.0 * n as f64).sqrt(), "Monte Carlo σ {sd} against {sigma}");
    Ok(())
}

/// The linearization against the full nonlinear motion: the absorber's
/// Lagrange equation M(φ) φ̈ + ½ M′(φ) φ̇² + Π(φ) = 0 (M′ by dual numbers
/// through the generated kinetic terms, Π the generated residual),
/// integrated by RK4 from φ = 10⁻³ at rest; the period between zero
/// crossings over 20 cycles is 2π/ω of the eigenvalue, to the amplitude's
/// nonlinearity (relative 10⁻⁶ at this amplitude).
#[test]
fn the_absorbers_simulated_swing_has_the_eigenvalues_period() -> spintol::Result<()> {
    use spintol::scalar::Dual;
    use spintol::ScalarResidual;
    let w = 150.0;
    let st = Absorber::study(w);
    let eq = st.equilibrium()?;
    let omega_mode = modes(&Absorber, &eq)?.modes[0].frequency;
    let b = *st.params();
    let accel = |phi: f64, rate: f64| -> f64 {
        let z = [Dual::<1>::variable(phi, 0)];
        let bd = b.map(Dual::<1>::constant);
        let (mut m, mut g) = ([Dual::constant(0.0)], [Dual::constant(0.0)]);
        Absorber.kinetic_generic(&z, &bd, Dual::constant(w), &mut m, &mut g);
        let mut f = [0.0];
        Absorber.residual(&[phi], &b, w, &mut f);
        -(0.5 * m[0].eps[0] * rate * rate + f[0]) / m[0].re
    };
    let period = std::f64::consts::TAU / omega_mode;
    let dt = period / 400.0;
    let (mut phi, mut rate, mut t) = (1e-3, 0.0, 0.0);
    let mut crossings = Vec::new();
    while crossings.len() < 41 {
        let k1 = (rate, accel(phi, rate));
        let k2 = (rate + 0.5 * dt * k1.1, accel(phi + 0.5 * dt * k1.0, rate + 0.5 * dt * k1.1));
        let k3 = (rate + 0.5 * dt * k2.1, accel(phi + 0.5 * dt * k2.0, rate + 0.5 * dt * k2.1));
        let k4 = (rate + dt * k3.1, accel(phi + dt * k3.0, rate + dt * k3.1));
        let next = phi + dt / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        rate += dt / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        if next.signum() != phi.signum() {
            crossings.push(t + dt * phi / (phi - next));
        }
        phi = next;
        t += dt;
    }
    let simulated = (crossings[40] - crossings[0]) / 20.0;
    close(simulated, period, 1e-6, "period of the simulated swing");
    Ok(())
}

/// The governor's collar-hunting frequency at 10 rad/s: first-order σ(ω)
/// under the model's tolerances against the library's Monte Carlo of
/// recomputed frequencies (5 000 samples: the sample σ's standard error
/// is σ/√(2N) = 1 %).
#[test]
fn governor_frequency_sigma_against_its_monte_carlo() -> spintol::Result<()> {
    let st = spintol::models::governor::Governor::study(10.0).model_tolerances();
    let sigma = st.modes()?.sigma[0].expect("a simple mode");
    let n = 5_000;
    let mc = st.modes_monte_carlo(n, 3)?;
    assert_eq!(mc.excluded, 0);
    let se = sigma / (2.0 * n as f64).sqrt();
    assert!((mc.sigma[0] - sigma).abs() <= 4.0 * se, "Monte Carlo σ {} against first order {sigma}", mc.sigma[0]);
    Ok(())
}

/// The hostile pass's cases: a crossing between the last grid speed and
/// the range's end, one on the first speed, negative speeds (orders of
/// |Ω|), and a zero direction beside a divergent one (unstable, not
/// critical). The bead at the bottom: ω² = g/R − Ω², so ω = |Ω| at
/// Ω* = √(g/(2R)).
#[test]
fn campbell_ends_signs_and_a_zero_beside_a_divergence() -> spintol::Result<()> {
    let w_star = (9.81f64 / (2.0 * 0.5)).sqrt();
    let bottom = |w: f64| BeadOnHoop::study(w).guess("theta", 0.0);
    // The grid 0, 3 does not reach the crossing; the end 3.5 does.
    let c = bottom(0.0)?.campbell(3.5, 3.0, &[1.0])?;
    assert_eq!(c.crossings.len(), 1);
    close(c.crossings[0].omega, w_star, 1e-12, "Ω* before the end");
    // On the first grid speed.
    let c = bottom(w_star)?.campbell(4.0, 0.5, &[1.0])?;
    assert_eq!(c.crossings.len(), 1, "{:?}", c.crossings);
    close(c.crossings[0].omega, w_star, 1e-12, "Ω* at the start");
    // Negative speeds, traced downwards: ω = |Ω| at −Ω*.
    let c = bottom(-1.0)?.campbell(-4.0, 0.5, &[1.0])?;
    assert_eq!(c.crossings.len(), 1);
    close(c.crossings[0].omega, -w_star, 1e-12, "−Ω*");
    // The hanging double pendulum at its second critical speed: one
    // direction of zero stiffness, the other divergent.
    // (7.18867087 rad/s, the hostile pass's speed, is within 10⁻⁸ of
    // √((3 + 6/√7) g/L) = 7.188670867…)
    let st = DoublePendulum::study(7.18867087).guess("theta1", 0.0)?.guess("theta2", 0.0)?;
    let eq = st.equilibrium()?;
    assert_eq!(eq.stability().verdict, Stability::Critical);
    assert_eq!(st.stability_at(&eq)?, Stability::Unstable { negative: 1 });
    assert_eq!(modes(&DoublePendulum, &eq)?.verdict, Stability::Unstable { negative: 1 });
    Ok(())
}

/// Every built-in and test model at two speeds: modes with finite
/// frequencies and shapes whose verdict agrees with the stiffness's where
/// that decides, or a typed error; never a panic or a NaN.
#[test]
fn every_model_has_finite_modes_or_a_typed_error() {
    fn one<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M) -> Vec<String> {
        let mut out = Vec::new();
        for w in [0.7, 3.0] {
            let Ok(eq) = spintol::Study::new(m, w).equilibrium() else { continue };
            match modes(&m, &eq) {
                Ok(md) => {
                    for mode in &md.modes {
                        assert!(mode.s.re.is_finite() && mode.s.im.is_finite(), "{} at {w}: {mode:?}", M::NAME);
                        assert!(mode.shape.iter().all(|c| c.re.is_finite() && c.im.is_finite()));
                    }
                    let stiff = eq.stability().verdict;
                    if matches!(stiff, Stability::Stable | Stability::Unstable { .. }) {
                        assert_eq!(md.verdict, stiff, "{} at {w}", M::NAME);
                    }
                    assert!(!matches!(md.verdict, Stability::Undecided { .. }), "{} at {w}", M::NAME);
                    out.push(format!("{} at {w}: {:?} {}", M::NAME, md.frequencies(), md.verdict.label()));
                }
                Err(e) => {
                    assert!(matches!(e, spintol::Error::NoModes { .. }), "{} at {w}: {e}", M::NAME);
                    out.push(format!("{} at {w}: {e}", M::NAME));
                }
            }
        }
        out
    }
    let mut seen = Vec::new();
    for name in spintol::models::NAMES {
        seen.extend(spintol::with_model!(*name, m => one(m)).expect("listed"));
    }
    for name in spintol::test_models::NAMES {
        seen.extend(spintol::with_test_model!(*name, m => one(m)).expect("listed"));
    }
    assert!(seen.len() >= 20, "{seen:#?}");
    println!("{}", seen.join("\n"));
}

/// A symmetric mechanism's repeated frequency (the spherical pendulum at
/// rest: both directions swing at √(g/L)) is said, and its derivative is
/// an error naming it, not a division by zero.
#[test]
fn a_repeated_frequency_is_said_and_has_no_derivative() -> spintol::Result<()> {
    use spintol::test_models::universal_pendulum::UniversalPendulum;
    let st = UniversalPendulum::study(0.0)
        .set("e", 0.0)?
        .guess("alpha", 0.0)?
        .guess("beta", 0.0)?
        .tolerance_percent("L", 1.0)?;
    let modal = st.modes()?;
    let f = modal.modes.frequencies();
    close(f[0], (9.81f64 / 0.3).sqrt(), 1e-12, "ω");
    close(f[1], f[0], 1e-12, "repeated ω");
    assert!(modal.modes.modes.iter().all(|m| m.repeated));
    for i in 0..2 {
        assert!(matches!(
            modal.derivative(i),
            Err(spintol::Error::NoDerivative { reason: spintol::NoDerivativeReason::RepeatedFrequency { .. } })
        ));
        assert!(modal.sigma[i].is_none());
    }
    Ok(())
}

/// A direction without mass (the flap's angle) is condensed statically:
/// the slider keeps ω² = k/m − Ω², and the verdict is the stiffness's.
#[test]
fn a_massless_direction_is_condensed() -> spintol::Result<()> {
    use spintol::test_models::massless_flap::MasslessFlap;
    for w in [0.0, 10.0, 20.0] {
        let eq = MasslessFlap::study(w).equilibrium()?;
        close(eq.value("flap")?.abs() + 1.0, 1.0, 1e-12, "flap at its free angle");
        let md = modes(&MasslessFlap, &eq)?;
        assert_eq!(md.condensed, 1);
        assert_eq!(md.modes.len(), 1);
        close(md.modes[0].frequency.powi(2), 250.0 / 0.4 - w * w, 1e-12, "ω²");
        assert_eq!(md.verdict, Stability::Stable);
    }
    Ok(())
}

/// The speed at which the governor's frequency is least sensitive to its
/// tolerances (24.16 rad/s, where σ(ω) falls to 2 % of its value at
/// 10 rad/s): a minimum of σ(ω)(Ω) computed again at re-solved speeds on
/// both sides, and below every grid speed's σ.
#[test]
fn the_governors_frequency_is_least_sensitive_at_one_speed() -> spintol::Result<()> {
    use spintol::models::governor::Governor;
    let st = Governor::study(2.0).model_tolerances();
    let c = st.campbell(30.0, 1.0, &[1.0])?;
    let l = &c.least_sigma[0];
    assert!(l.interior, "{l:?}");
    assert!(c.points.iter().all(|p| p.sigma.first().copied().flatten().is_none_or(|s| s >= l.sigma)));
    let sigma_at = |w: f64| -> spintol::Result<f64> { Ok(st.clone().at(w).modes()?.sigma[0].expect("simple")) };
    close(sigma_at(l.omega)?, l.sigma, 1e-9, "σ at the least-σ speed");
    for dw in [1e-3, -1e-3, 0.05, -0.05] {
        assert!(sigma_at(l.omega + dw)? >= l.sigma, "σ({}) below the minimum {}", l.omega + dw, l.sigma);
    }
    assert!(l.sigma < 0.05 * sigma_at(10.0)?);
    Ok(())
}
