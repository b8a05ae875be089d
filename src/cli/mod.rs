//! The `spintol` command: argument parsing, the subcommands, the default
//! study, tables and SVG figures.

/// `println!` for the command's output: a closed standard output (the
/// reader, say `head`, has gone) ends the command quietly instead of
/// panicking. Only inside functions returning [`commands::CliResult`].
macro_rules! outln {
    ($($arg:tt)*) => {
        $crate::cli::write_out(&format!("{}\n", format_args!($($arg)*)))?
    };
}

/// `print!` counterpart of [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::write_out(&format!($($arg)*))?
    };
}

pub mod accuracy;
pub mod args;
pub mod bench;
pub mod commands;
pub mod common;
pub mod json;
pub mod peers;
pub mod report;
pub mod svg;
pub mod table;

use args::{Cli, Command};
use clap::Parser;
use common::{unknown_model, CliError};

/// Writes to standard output; a broken pipe becomes [`CliError::Closed`]
/// (output piped into `head` ends quietly), a standard output that is not
/// open at all an error (exit 1, like a full disk: Rust's stdout would
/// otherwise drop the text without a word).
pub fn write_out(text: &str) -> common::CliResult {
    use std::io::Write;
    if stdout_was_closed() {
        return Err(CliError::Run("cannot write the output: standard output is closed".into()));
    }
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(CliError::Closed),
        Err(e) => Err(CliError::Run(format!("cannot write the output: {e}"))),
    }
}

/// Whether standard output was closed when the command started (`>&-`).
/// Rust's runtime then opens /dev/null on it, read-write, before `main`;
/// a redirection to /dev/null by a shell opens it write-only, so on Linux
/// the two are told apart by the open mode (`1<>/dev/null` looks like a
/// closed stream and is treated as one). Elsewhere: false.
fn stdout_was_closed() -> bool {
    #[cfg(target_os = "linux")]
    {
        let null = std::fs::read_link("/proc/self/fd/1").is_ok_and(|p| p == std::path::Path::new("/dev/null"));
        let read_write = std::fs::read_to_string("/proc/self/fdinfo/1").is_ok_and(|info| {
            info.lines()
                .find_map(|l| l.strip_prefix("flags:"))
                .and_then(|f| u32::from_str_radix(f.trim(), 8).ok())
                .is_some_and(|flags| flags & 0o3 == 0o2)
        });
        null && read_write
    }
    #[cfg(not(target_os = "linux"))]
    {
        false
    }
}

/// A line on standard error, ignoring a closed stream.
pub fn say_err(text: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{text}");
}

/// Parses the arguments; clap's help and version go to standard output,
/// its errors become one line on standard error (exit code 2).
fn parse_args() -> Result<Cli, i32> {
    match Cli::try_parse() {
        Ok(cli) => Ok(cli),
        Err(e) => {
            use clap::error::ErrorKind;
            if matches!(
                e.kind(),
                ErrorKind::DisplayHelp
                    | ErrorKind::DisplayVersion
                    | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
            ) {
                let text = e.render().to_string();
                return Err(match write_out(&text) {
                    Ok(()) | Err(CliError::Closed) => 0,
                    Err(_) => 1,
                });
            }
            say_err(&args::one_line_error(&e));
            Err(2)
        }
    }
}

/// Runs the command line and returns the process exit code.
pub fn main() -> i32 {
    let cli = match parse_args() {
        Ok(c) => c,
        Err(code) => return code,
    };
    let result = match &cli.command {
        None => report::default_run(&cli.out, cli.samples),
        Some(Command::Models(f)) => {
            if f.json {
                let models = spintol::models::NAMES
                    .iter()
                    .filter_map(|n| spintol::with_model!(*n, m => models_json_of(m)))
                    .collect();
                common::emit(true, &json::ModelsJson { models }, String::new())
            } else {
                let text: String = spintol::models::NAMES
                    .iter()
                    .filter_map(|n| spintol::with_model!(*n, m => models_text_of(m)))
                    .collect();
                write_out(&text)
            }
        }
        Some(Command::Solve(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::solve::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Tolerance(a)) => {
            spintol::with_model!(a.model.model.as_str(), m => commands::tolerance::run(m, a))
                .unwrap_or_else(|| Err(unknown_model(&a.model.model)))
        }
        Some(Command::Sweep(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::sweep::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Zero(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::zero::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Critical(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::critical::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::LeastSigma(a)) => {
            spintol::with_model!(a.model.model.as_str(), m => commands::least_sigma::run(m, a))
                .unwrap_or_else(|| Err(unknown_model(&a.model.model)))
        }
        Some(Command::Place(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::place::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Allocate(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::allocate::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Campbell(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::campbell::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Sobol(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::sobol::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Defects(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::defects::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Modes(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::modes::run(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Verify(a)) => {
            each_model(&a.model, |n| spintol::with_model!(n, m => commands::verify::run_one(m, a)))
                .and_then(|reports| commands::verify::finish(reports, a.json))
        }
        Some(Command::Bench(a)) if a.accuracy.is_some() || a.peers.is_some() => peers_and_accuracy(a),
        Some(Command::Bench(a)) => each_model(&a.model, |n| spintol::with_model!(n, m => bench_of(m)))
            .and_then(|results| bench::print(&results, a.json)),
    };
    finish(result)
}

/// `spintol bench --peers` and/or `--accuracy`: both in one run when both
/// are asked for (about 30 s in all on this project's machine).
fn peers_and_accuracy(a: &args::BenchArgs) -> common::CliResult {
    if let Some(dir) = a.peers.as_deref() {
        peers::compare(dir, a.json)?;
    }
    if let Some(svg) = a.accuracy.as_deref() {
        if a.peers.is_some() {
            write_out("\n")?;
        }
        accuracy::run(svg, 20)?;
    }
    Ok(())
}

/// Runs `f` on the model named `only`, or on every compiled-in model; the
/// results in name order, or the first error (an unknown name included).
fn each_model<T>(
    only: &Option<String>,
    mut f: impl FnMut(&str) -> Option<Result<T, CliError>>,
) -> Result<Vec<T>, CliError> {
    let names: Vec<&str> = match only {
        Some(n) if !spintol::models::NAMES.contains(&n.as_str()) => return Err(unknown_model(n)),
        Some(n) => vec![n.as_str()],
        None => spintol::models::NAMES.to_vec(),
    };
    names.into_iter().filter_map(&mut f).collect()
}

fn finish(result: common::CliResult) -> i32 {
    match result {
        Ok(()) | Err(CliError::Closed) => 0,
        Err(CliError::Usage(m)) => {
            say_err(&format!("error: {m}"));
            2
        }
        Err(CliError::Run(m)) => {
            say_err(&format!("error: {m}"));
            1
        }
    }
}

fn models_json_of<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(m: M) -> json::ModelJson {
    commands::models::json(&m)
}

fn models_text_of<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(_: M) -> String {
    commands::models::text::<M, NZ, NP>()
}

/// A speed at which the model's initial guess is a good start: 4 rad/s.
fn bench_of<M: spintol::ScalarResidual<NZ, NP>, const NZ: usize, const NP: usize>(
    m: M,
) -> Result<serde_json::Value, CliError> {
    bench::bench_model(m, 4.0)
}
