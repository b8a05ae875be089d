use spintol::models::{double_pendulum::DoublePendulum, governor::Governor};
use spintol::sweep::{continuation::continuation, critical::critical_speeds, bifurcation::switch_branch, ContinuationSettings, zero::{zero_sensitivity_speeds, min_sigma_speed}};
use spintol::solve::Settings;
use spintol::stats::{Tolerance, Tolerances};
use spintol::Model;
use std::time::Instant;
fn main() {
    let b = DoublePendulum::NOMINAL;
    println!("linear critical speeds: {:?}", critical_speeds(&DoublePendulum, &b, &[0.0, 0.0]).unwrap());
    let set = ContinuationSettings::new(0.5, 9.0).grid(0.5);
    let t = Instant::now();
    let br = continuation(&DoublePendulum, &b, &[0.0, 0.0], 0.5, true, &set).unwrap();
    println!("trivial branch: {} points, stop {:?}, {:?}", br.points.len(), br.stop, t.elapsed());
    for bif in &br.bifurcations { println!("  bif at {:.12} {:?} phi {:?} ind {:e} {:e}", bif.omega, bif.kind, bif.null_vector, bif.fold_indicator, bif.quadratic_indicator); }
    let bif = &br.bifurcations[0];
    let (z, w) = switch_branch(&DoublePendulum, &b, bif, 1e-3).unwrap();
    println!("switched: z {:?} w {}", z, w);
    let mut orient = nalgebra::DVector::zeros(3); orient[0] = bif.null_vector[0]; orient[1] = bif.null_vector[1];
    let mut s2 = ContinuationSettings::new(0.5, 9.0).grid(0.5);
    s2.tolerances = Some(Tolerances::single(0, Tolerance::normal(0.003)));
    let br2 = spintol::sweep::continuation::trace(&DoublePendulum, &b, &z, w, &orient, &s2).unwrap();
    println!("new branch: {} points stop {}", br2.points.len(), br2.stop);
    for p in br2.grid() { println!("  w {:.2} z {:?} {:?} sigma {:?}", p.omega, p.z, p.stability, p.sigma); }
    for bif in &br2.bifurcations { println!("  bif at {:.12} {:?}", bif.omega, bif.kind); }
    // governor zero-sensitivity speeds
    let g = Governor::NOMINAL;
    for (name, k) in [("k", 3), ("m_ball", 5), ("a", 1)] {
        let t = Instant::now();
        let zs = zero_sensitivity_speeds(&Governor, &g, &Governor::INITIAL_GUESS, (0.5, 30.0), 0, k, 200, &Settings::default()).unwrap();
        println!("gov zero dd/d{name}: {:?} in {:?}", zs.iter().map(|z| (z.omega, z.slope, z.newton_iterations)).collect::<Vec<_>>(), t.elapsed());
    }
    let tol = Tolerances::<8>::from_model::<Governor, 5>();
    println!("min sigma: {:?}", min_sigma_speed(&Governor, &g, &Governor::INITIAL_GUESS, (0.5, 30.0), 0, &tol, 200, &Settings::default()));
}
