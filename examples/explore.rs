use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::stats::Tolerance;
use spintol::Study;
fn show<M: spintol::Model<NZ, NP>, const NZ: usize, const NP: usize>(s: &Study<M, NZ, NP>, r: usize) {
    let p = s.propagate().unwrap();
    let mc = s.monte_carlo(&McSettings::new(30000, 11, Sampler::Plain)).unwrap();
    let (r, o) = (&p.responses[r], &mc.outputs[r]);
    let se_mean = o.sigma / (mc.valid as f64).sqrt();
    println!("  v{} f{} j{} {:8} mean: (m0-mc)/se {:6.1} (m2-mc)/se {:6.1} | sigma: (s1-mc)/se {:6.1} (s2-mc)/se {:6.1}  s1 {:.4e} s2 {:.4e}", mc.valid, mc.failed, mc.branch_jumps, r.name, (r.nominal-o.mean)/se_mean, (r.mean_second_order-o.mean)/se_mean, (r.sigma_first_order-o.sigma)/o.sigma_standard_error, (r.sigma_second_order.unwrap()-o.sigma)/o.sigma_standard_error, r.sigma_first_order, r.sigma_second_order.unwrap());
}
fn main() {
    for w in [2.8, 2.9, 3.0, 3.5] {
        for (p, nom) in [("L1", 1.0), ("m2", 3.0), ("L2", 1.0)] {
            println!("DP {p} 10% at {w}");
            let s = Study::new(DoublePendulum, w).tolerance(p, Tolerance::normal(0.1 * nom)).unwrap();
            show(&s, 0);
        }
    }
    for w in [1.0, 2.0, 6.0, 10.0] {
        for (p, nom) in [("k", 1000.0), ("m_ball", 1.0)] {
            println!("gov {p} 10% at {w}");
            show(&Study::new(Governor, w).tolerance(p, Tolerance::normal(0.1 * nom)).unwrap(), 0);
        }
    }
}
