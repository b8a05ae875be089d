use spintol::models::governor::Governor;
use spintol::sensitivity::sensitivities;
use spintol::solve::{solve, Settings, WarmStart};
use spintol::stats::monte_carlo::{monte_carlo, McSettings, Sampler};
use spintol::stats::Tolerances;
use spintol::Model;
use std::time::Instant;
fn main() {
    let m = Governor;
    let eq = solve(&m, 4.0, &Governor::NOMINAL, &Governor::INITIAL_GUESS, &Settings::default()).unwrap();
    let s = sensitivities(&m, &eq);
    let tol = Tolerances::from_model::<Governor, 5>();
    for threads in [1, 2] {
        let mut set = McSettings::new(30000, 1, Sampler::Plain);
        set.threads = threads;
        let t = Instant::now();
        let r = monte_carlo(&m, &eq, &s, &tol, &set, None).unwrap();
        println!("threads {threads}: {:.2} ms, fallbacks {}", t.elapsed().as_secs_f64() * 1e3, r.newton_fallbacks);
    }
    let act = tol.active();
    let so = spintol::sensitivity::second_order(&m, &eq, &s, &act);
    let sig = spintol::stats::propagate::first_order_sigma(&s.dz_db, &tol.covariance());
    let warm = WarmStart::new(&m, &eq, &s.dz_db, &Settings::default())
        .with_second_order(&act, &so.d2z_db2)
        .with_step_tolerance(std::array::from_fn(|i| 1e-6 * sig[i]));
    let mut b = Governor::NOMINAL;
    let t = Instant::now();
    let mut its = [0usize; 13];
    for i in 0..30000 {
        b[3] = 1000.0 * (1.0 + 0.01 * ((i as f64 * 0.37).sin()));
        b[1] = 0.08 * (1.0 + 0.01 * ((i as f64 * 0.71).sin()));
        b[5] = 1.0 * (1.0 + 0.01 * ((i as f64 * 0.13).sin()));
        let w = warm.solve(&b).unwrap();
        if let spintol::solve::WarmPath::Chord(k) = w.path {
            its[k] += 1;
        }
    }
    println!(
        "30000 warm solves serial: {:.2} ms; chord iterations histogram {:?}",
        t.elapsed().as_secs_f64() * 1e3,
        its
    );
}
