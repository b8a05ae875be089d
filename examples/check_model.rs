//! Checks model files without building, with the size of what they generate:
//! `cargo run --release --example check_model -- models/x.yaml`.
//! With `--verbose`: every generated function's operation count, the time
//! of each generation stage and the process's peak memory. With `--print`:
//! the generated module on standard output.
/// `println!` that ends the program quietly when standard output is closed
/// (`check_model --print x.yaml | head`).
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write;
        if writeln!(std::io::stdout(), $($t)*).is_err() {
            std::process::exit(0);
        }
    }};
}

/// `eprint!` that ends the program quietly when standard error is closed.
macro_rules! errout {
    ($($t:tt)*) => {{
        use std::io::Write;
        if write!(std::io::stderr(), $($t)*).is_err() {
            std::process::exit(1);
        }
    }};
}

fn main() {
    let mut failed = false;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let verbose = args.iter().any(|a| a == "--verbose" || a == "-v");
    let print = args.iter().any(|a| a == "--print");
    if !args.iter().any(|a| !a.starts_with('-')) {
        errout!("usage: check_model [--verbose] [--print] MODEL.yaml ...\n");
        std::process::exit(2);
    }
    if let Some(bad) = args.iter().find(|a| a.starts_with('-') && !matches!(a.as_str(), "--verbose" | "-v" | "--print"))
    {
        errout!("check_model: unknown option `{bad}`, expected --verbose or --print\n");
        std::process::exit(2);
    }
    for arg in args.iter().filter(|a| !a.starts_with('-')) {
        match spintol_codegen::read_model(arg.as_ref()) {
            Ok(src) => match spintol_codegen::generate_model(arg, &src, &spintol_codegen::EmitOptions::default()) {
                Err(diags) => {
                    for d in diags {
                        errout!("{d}");
                    }
                    failed = true;
                }
                Ok(m) if print => outln!("{}", m.source.trim_end()),
                Ok(m) => {
                    let ops = |f: &str| m.ops.iter().find(|(n, _)| n == f).map_or(0, |(_, c)| c.total());
                    outln!(
                        "{arg}: ok ({} expression nodes, {} simplification steps, {} bytes of code; residual {} ops, Jacobian {} ops)",
                        m.nodes,
                        m.work,
                        m.source.len(),
                        ops("residual"),
                        ops("jacobian")
                    );
                    if verbose {
                        for (name, c) in &m.ops {
                            outln!("  {name:<22} {:>9} ops", c.total());
                        }
                        let total: f64 = m.timings.iter().map(|(_, t)| t.as_secs_f64()).sum();
                        let stages: Vec<String> =
                            m.timings.iter().map(|(s, t)| format!("{s} {:.3} s", t.as_secs_f64())).collect();
                        outln!("  time {total:.3} s: {}", stages.join(", "));
                        if let Some(kb) = peak_kib() {
                            outln!("  peak memory {:.0} MB", kb as f64 / 1024.0);
                        }
                    }
                }
            },
            Err(d) => {
                errout!("{d}");
                failed = true;
            }
        }
    }
    std::process::exit(i32::from(failed));
}

/// Peak resident memory of this process (Linux), in KiB.
fn peak_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}
