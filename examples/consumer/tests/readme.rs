//! The README's "Using it from Rust" block, run as written (between the
//! markers, indented), and a check that the README still shows exactly it.

#[test]
fn the_readme_example_runs() -> Result<(), spintol::Error> {
    // README BEGIN
    use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
    use spintol::{AllocateOptions, McSettings, Sampler, SweepOptions};

    let study = Governor::study(4.0).tolerance_percent("k", 0.3)?; // k ± 0.3 %, normal, T = 3σ
    let eq = study.equilibrium()?; // Newton; converged or a typed error
    let d = eq.value("d")?; // collar position, m
    let dd_dk = study.sensitivities()?.d("d", "k")?; // exact ∂d/∂k
    let stats = study.propagate()?; // 1st/2nd order mean and σ, contributions
    let sigma_d = stats.response("d")?.sigma_first_order;
    let mc = study.monte_carlo(&McSettings::new(30_000, 1, Sampler::Plain))?;
    // A sweep goes from the study's Ω to the speed given; a range search follows
    // the branch through the guess from the start of its range `lo..=hi`.
    let sweep = study.clone().at(0.5).sweep(12.0, &SweepOptions::grid(0.5).with_sigma())?;
    let d_at_2 = sweep.points[3].value("d")?; // the grid point at 2 rad/s
    let zeros = study.zero_sensitivity_speeds("d", "m_ball", 1.0..=14.0, 20)?; // ∂d/∂m_ball = 0
    let placed = Governor::study(10.0).place("d", "m_ball", &["L"], None)?; // the L that makes it so at 10 rad/s
    let options = AllocateOptions::new().cost("k", 0.0, 2.0, 1.0).max("a", 1e-3);
    let allocation = study.allocate("d", 50e-6, 0.9973, &["a", "k"], &options)?; // d within ±50 µm
    let hanging = DoublePendulum::study(0.0).with_rest_guess()?; // q = 0 and the multipliers there
    let critical = hanging.critical_speeds(0.5..=9.0)?; // traced and linearized, cross-checked
    println!("d = {d} m, ∂d/∂k = {dd_dk}, σ(d) = {sigma_d} m (MC {}), d(2 rad/s) = {d_at_2}", mc.output("d")?.sigma);
    println!(
        "∂d/∂m_ball = 0 at {:?} rad/s; L = {} m",
        zeros.speeds.iter().map(|z| z.omega).collect::<Vec<_>>(),
        placed.adjusted[0].after
    );
    println!(
        "{} = ±{}, critical speeds {:?}",
        allocation.allocated[0].name(),
        allocation.allocated[0].half_width,
        critical.linearized
    );
    // README END
    Ok(())
}

#[test]
fn the_readme_shows_this_example() {
    let me = include_str!("readme.rs");
    let start = me.find("// README BEGIN\n").expect("marker") + "// README BEGIN\n".len();
    let end = me.find("    // README END").expect("marker");
    let block: String = me[start..end].lines().map(|l| format!("{}\n", l.strip_prefix("    ").unwrap_or(l))).collect();
    let readme = include_str!("../../../README.md");
    assert!(readme.contains(&format!("```rust\n{block}```")), "README.md no longer shows:\n{block}");
}
