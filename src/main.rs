//! The `spintol` command. `spintol --help` lists the subcommands; without one
//! it runs the reference studies.
mod cli;

fn main() {
    std::process::exit(cli::main());
}
