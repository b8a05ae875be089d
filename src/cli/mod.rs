//! The `spintol` command: argument parsing, the subcommands, the default
//! study, tables and SVG figures.

pub mod args;
pub mod bench;
pub mod commands;
pub mod report;
pub mod svg;
pub mod table;

use args::{Cli, Command};
use clap::Parser;
use commands::{unknown_model, CliError};

/// Runs the command line and returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    let result = match &cli.command {
        None => report::default_run(&cli.out, cli.samples),
        Some(Command::Models(f)) => {
            if f.json {
                let all: Vec<serde_json::Value> = spintol::models::NAMES
                    .iter()
                    .filter_map(|n| spintol::with_model!(*n, m => models_json_of(m)))
                    .collect();
                println!("{}", serde_json::to_string_pretty(&serde_json::json!({"models": all})).expect("plain data"));
            } else {
                for n in spintol::models::NAMES {
                    if let Some(t) = spintol::with_model!(*n, m => models_text_of(m)) {
                        print!("{t}");
                    }
                }
            }
            Ok(())
        }
        Some(Command::Solve(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::solve_cmd(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Tolerance(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::tolerance_cmd(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Sweep(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::sweep_cmd(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Zero(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::zero_cmd(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Critical(a)) => spintol::with_model!(a.model.model.as_str(), m => commands::critical_cmd(m, a))
            .unwrap_or_else(|| Err(unknown_model(&a.model.model))),
        Some(Command::Bench(a)) => {
            let names: Vec<&str> = match &a.model {
                Some(n) if !spintol::models::NAMES.contains(&n.as_str()) => return finish(Err(unknown_model(n))),
                Some(n) => vec![n.as_str()],
                None => spintol::models::NAMES.to_vec(),
            };
            let mut results = Vec::new();
            let mut err = None;
            for n in names {
                match spintol::with_model!(n, m => bench_of(m)) {
                    Some(Ok(v)) => results.push(v),
                    Some(Err(e)) => err = Some(e),
                    None => {}
                }
            }
            match err {
                Some(e) => Err(e),
                None => bench::print(&results, a.json),
            }
        }
    };
    finish(result)
}

fn finish(result: commands::CliResult) -> i32 {
    match result {
        Ok(()) => 0,
        Err(CliError::Usage(m)) => {
            eprintln!("error: {m}");
            2
        }
        Err(CliError::Run(m)) => {
            eprintln!("error: {m}");
            1
        }
    }
}

fn models_json_of<M: spintol::Model<NZ, NP>, const NZ: usize, const NP: usize>(_: M) -> serde_json::Value {
    commands::models_json::<M, NZ, NP>()
}

fn models_text_of<M: spintol::Model<NZ, NP>, const NZ: usize, const NP: usize>(_: M) -> String {
    commands::models_text::<M, NZ, NP>()
}

/// A speed at which the model's initial guess is a good start: 4 rad/s.
fn bench_of<M: spintol::Model<NZ, NP>, const NZ: usize, const NP: usize>(m: M) -> Result<serde_json::Value, CliError> {
    bench::bench_model(m, 4.0)
}
