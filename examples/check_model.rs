//! Checks model files without building, with the size of what they generate:
//! `cargo run --release --example check_model -- models/x.yaml`.
fn main() {
    let mut failed = false;
    for arg in std::env::args().skip(1) {
        match spintol_codegen::read_model(arg.as_ref()) {
            Ok(src) => match spintol_codegen::generate_model(&arg, &src, &spintol_codegen::EmitOptions::default()) {
                Err(diags) => {
                    for d in diags {
                        eprint!("{d}");
                    }
                    failed = true;
                }
                Ok(m) => {
                    let ops = |f: &str| m.ops.iter().find(|(n, _)| n == f).map_or(0, |(_, c)| c.total());
                    println!(
                            "{arg}: ok ({} expression nodes, {} simplification steps, {} bytes of code; residual {} ops, Jacobian {} ops)",
                            m.nodes,
                            m.work,
                            m.source.len(),
                            ops("residual"),
                            ops("jacobian")
                        );
                }
            },
            Err(d) => {
                eprint!("{d}");
                failed = true;
            }
        }
    }
    std::process::exit(i32::from(failed));
}
