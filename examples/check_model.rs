//! Checks model files without building: `cargo run --example check_model -- models/x.yaml`.
fn main() {
    let mut failed = false;
    for arg in std::env::args().skip(1) {
        match spintol_codegen::read_model(arg.as_ref()) {
            Ok(src) => {
                if let Err(diags) = spintol_codegen::check_model(&arg, &src) {
                    for d in diags {
                        eprint!("{d}");
                    }
                    failed = true;
                } else {
                    println!("{arg}: ok");
                }
            }
            Err(d) => {
                eprint!("{d}");
                failed = true;
            }
        }
    }
    std::process::exit(i32::from(failed));
}
