//! The `spintol` command (the full CLI comes with the command-line issue).
fn main() {
    println!("spintol: compiled-in models {:?}", spintol::models::NAMES);
}
