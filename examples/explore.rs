use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::stats::Tolerance;
use spintol::Study;
fn main() {
    let s = Study::new(Governor, 4.0).tolerance("k", Tolerance::normal(3.0)).unwrap();
    let eq = s.equilibrium().unwrap();
    println!("governor z = {:?} it={} res={:e} cond={:e} stab={:?}", eq.z, eq.iterations, eq.residual, eq.condition, eq.stability(3));
    let p = s.propagate().unwrap();
    for r in &p.responses { println!("  {} nominal {:.6e} sigma1 {:.6e} sigma2 {:?} mean2 {:.6e}", r.name, r.nominal, r.sigma_first_order, r.sigma_second_order, r.mean_second_order); }
    for sampler in [Sampler::Plain, Sampler::LatinHypercube, Sampler::Sobol, Sampler::ControlVariate] {
        let n = if sampler == Sampler::Sobol { 32768 } else { 30000 };
        let mc = s.monte_carlo(&McSettings::new(n, 7, sampler)).unwrap();
        println!("  {:?} sigma(d) {:.6e} ± {:.2e} valid {} fb {} jumps {} t {:.3} ms", sampler, mc.outputs[0].sigma, mc.outputs[0].sigma_standard_error, mc.valid, mc.newton_fallbacks, mc.branch_jumps, mc.seconds*1e3);
    }
    let s = Study::new(DoublePendulum, 4.0).tolerance("L1", Tolerance::normal(0.003)).unwrap();
    let eq = s.equilibrium().unwrap();
    println!("dp z = {:?} it={} stab={:?}", eq.z, eq.iterations, eq.stability(2));
    let p = s.propagate().unwrap();
    for r in &p.responses { println!("  {} sigma1 {:.6e} sigma2 {:?}", r.name, r.sigma_first_order, r.sigma_second_order); }
    let mc = s.monte_carlo(&McSettings::new(30000, 7, Sampler::Plain)).unwrap();
    for o in &mc.outputs { println!("  mc {} {:.6e} ± {:.2e}", o.name, o.sigma, o.sigma_standard_error); }
}
