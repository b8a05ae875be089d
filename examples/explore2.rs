use spintol::models::double_pendulum::DoublePendulum;
use spintol::solve::{solve, Settings};
use spintol::Model;
fn main() {
    for w in [3.0, 4.0, 6.0, 8.0] {
    for g in [[0.5, 0.7], [1.0, 1.2], [1.2, 1.4], [0.8, 1.0], [1.3,1.5]] {
        let z0 = [g[0], g[1]];
        match solve(&DoublePendulum, w, &DoublePendulum::NOMINAL, &z0, &Settings::default()) {
            Ok(e) => println!("w={w} guess {:?} -> {:?} it {} {:?}", g, e.z, e.iterations, e.stability(2).verdict),
            Err(e) => println!("w={w} guess {:?} -> {e}", g),
        }
    }}
}
