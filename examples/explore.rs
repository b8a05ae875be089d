use spintol::models::governor::Governor;
use spintol::solve::Settings;
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::stats::Tolerance;
use spintol::sweep::zero::zero_sensitivity_speeds;
use spintol::{Model, Study};
fn main() {
    for (name, k) in [("a", 1usize), ("k", 3)] {
        let zs = zero_sensitivity_speeds(
            &Governor,
            &Governor::NOMINAL,
            &Governor::INITIAL_GUESS,
            (0.5, 14.0),
            0,
            k,
            200,
            &Settings::default(),
        )
        .unwrap();
        let w = zs[0].omega;
        for pct in [3.0, 10.0] {
            let s =
                Study::new(Governor, w).tolerance(name, Tolerance::normal(pct / 100.0 * Governor::NOMINAL[k])).unwrap();
            let p = s.propagate().unwrap();
            let mc = s.monte_carlo(&McSettings::new(30000, 3, Sampler::Plain)).unwrap();
            let r = &p.responses[0];
            let o = &mc.outputs[0];
            println!("{name} {pct}% at {w:.4}: s1 {:.4e} s2 {:.4e} mc {:.4e} ± {:.1e}  mean0 {:.8} mean2 {:.8} mc {:.8} ± {:.1e} fails {} {}", r.sigma_first_order, r.sigma_second_order.unwrap(), o.sigma, o.sigma_standard_error, r.nominal, r.mean_second_order, o.mean, o.sigma/(mc.valid as f64).sqrt(), mc.failed, mc.branch_jumps);
        }
    }
}
