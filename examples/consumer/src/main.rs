//! A torsion-spring pendulum on a spinning shaft, studied from another
//! crate: solve → sensitivities → σ (first and second order) → Monte Carlo
//! → a sweep that switches onto the branch born at the critical speed.

use spintol::{McSettings, Sampler, SweepOptions};
use spintol_consumer::models::torsion_pendulum::TorsionPendulum;

fn main() -> Result<(), spintol::Error> {
    // At 8 rad/s with the model file's tolerances (l ± 0.2 %, m_t ± 1 %, kt ± 5 %).
    let study = TorsionPendulum::study(8.0).model_tolerances();

    let eq = study.equilibrium()?;
    println!("theta = {:.9} rad at 8 rad/s, {}", eq.value("theta")?, eq.stability().verdict.label());

    let s = study.sensitivities()?;
    println!(
        "dtheta/dkt = {:.6e} rad/(N m/rad), dtheta/dOmega = {:.6e} rad/(rad/s)",
        s.d("theta", "kt")?,
        s.d_omega("theta")?
    );

    let stats = study.propagate()?;
    let theta = stats.response("theta")?;
    println!(
        "sigma(theta): first order {:.6e} rad, second order {:.6e} rad",
        theta.sigma_first_order,
        theta.sigma_second_order.unwrap_or(f64::NAN)
    );

    let mc = study.monte_carlo(&McSettings::new(20_000, 7, Sampler::Plain))?;
    let m = mc.output("theta")?;
    println!(
        "Monte Carlo sigma(theta) {:.6e} ± {:.1e} rad ({} valid samples)",
        m.sigma, m.sigma_standard_error, mc.valid
    );

    // From rest at 2 rad/s upwards, onto the bent branch at the pitchfork.
    let sweep = study
        .clone()
        .at(2.0)
        .guess("theta", 0.0)?
        .sweep(10.0, &SweepOptions::grid(1.0).switch_branch().with_sigma())?;
    for b in &sweep.bifurcations {
        println!("{} at {:.9} rad/s", b.kind.label(), b.omega);
    }
    let stability: Vec<&str> = sweep.points.iter().map(|p| p.stability.label()).collect();
    for (((w, theta), (_, sigma)), stab) in sweep.values("theta")?.iter().zip(sweep.sigmas("theta")?).zip(stability) {
        println!("  Omega {w:>4.1}  theta {theta:.6}  sigma {sigma:.3e}  {stab}");
    }
    Ok(())
}
