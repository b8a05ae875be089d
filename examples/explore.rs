use spintol::models::governor::Governor;
use spintol::sensitivity::sensitivities;
use spintol::solve::{solve, Settings};
use spintol::Model;
fn main() {
    let mut z = Governor::INITIAL_GUESS;
    for k in [1000.0, 800.0, 600.0, 500.0, 450.0, 420.0, 400.0, 390.0, 380.0, 370.0, 360.0, 350.0, 300.0, 200.0] {
        let mut b = Governor::NOMINAL;
        b[3] = k;
        match solve(&Governor, 0.5, &b, &z, &Settings::default()) {
            Ok(e) => {
                let s = sensitivities(&Governor, &e);
                println!(
                    "k {k}: z {:?} cond {:.2e} it {} dd/dk {:.3e} {:?}",
                    e.z,
                    e.condition(),
                    e.iterations,
                    s.dz_db[0][3],
                    e.stability(3).verdict
                );
                z = e.z;
            }
            Err(e) => println!("k {k}: {e}"),
        }
    }
}
