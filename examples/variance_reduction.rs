//! Measures how many fewer samples scrambled Sobol and the control variate
//! need than plain Monte Carlo for the same error of σ(d): the governor at
//! Ω = 4 rad/s with its model tolerances (a, k, ball mass), 20 independent
//! seeds per sampler, errors against a reference σ from 2²⁰ Sobol points.
//!
//! `cargo run --release --example variance_reduction`

use spintol::models::governor::Governor;
use spintol::stats::monte_carlo::{McSettings, Sampler};
use spintol::Study;

fn main() {
    let s = Study::new(Governor, 4.0).model_tolerances();
    let reference = s.monte_carlo(&McSettings::new(1 << 20, 99, Sampler::Sobol)).expect("reference run");
    let sref = reference.outputs[0].sigma;
    println!("reference σ(d) = {sref:.6e} m ± {:.1e} (Sobol, N = 2^20)\n", reference.outputs[0].sigma_standard_error);
    println!("{:<16} {:>6} {:>14} {:>14} {:>16}", "sampler", "N", "RMS error", "mean est. SE", "samples saved");
    let n = 4096;
    let mut plain_rms = 0.0;
    for sampler in [Sampler::Plain, Sampler::LatinHypercube, Sampler::Sobol, Sampler::ControlVariate] {
        let (mut sq, mut se) = (0.0, 0.0);
        let seeds = 20;
        for seed in 0..seeds {
            let r = s.monte_carlo(&McSettings::new(n, 1000 + seed, sampler)).expect("run");
            sq += (r.outputs[0].sigma - sref).powi(2);
            se += r.outputs[0].sigma_standard_error;
        }
        let rms = (sq / seeds as f64).sqrt() / sref;
        if sampler == Sampler::Plain {
            plain_rms = rms;
        }
        // Error ∝ N^(−1/2) for plain sampling: equal error needs (ratio)² times the samples.
        println!(
            "{:<16} {:>6} {:>13.3}% {:>13.3}% {:>15.0}x",
            sampler.name(),
            n,
            100.0 * rms,
            100.0 * se / seeds as f64 / sref,
            (plain_rms / rms).powi(2)
        );
    }
}
