//! The `reachbc` binary: parse the command line, run the subcommand, print
//! its outcome and exit with its code (see [`cli`]).

mod cli;

use clap::Parser as _;

fn main() -> std::process::ExitCode {
    let args = cli::args::Cli::parse();
    cli::report(cli::run(&args.command), args.command.json())
}
