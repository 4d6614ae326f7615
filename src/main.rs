//! The `reachbc` binary: parse the command line, run the subcommand, print
//! its outcome and exit with its code (see [`cli`]).

mod cli;

use clap::Parser as _;

/// Stack of the thread that runs the subcommand and of the prover's worker
/// threads. Expressions are nested at most `front::expr::MAX_NESTING` deep,
/// but expansion and differentiation recurse over them several times over,
/// and a stack overflow aborts the process without a message.
const STACK_BYTES: usize = 256 << 20;

fn main() -> std::process::ExitCode {
    let args = cli::args::Cli::parse();
    // A pool already built (it cannot be, this early) keeps its stacks.
    let _ = rayon::ThreadPoolBuilder::new()
        .stack_size(STACK_BYTES)
        .build_global();
    let run = std::thread::Builder::new()
        .name("reachbc".into())
        .stack_size(STACK_BYTES)
        .spawn(move || cli::report(cli::run(&args.command), args.command.json()));
    match run.map(|t| t.join()) {
        Ok(Ok(code)) => code,
        // A panic has printed its message; exit as Rust does for one.
        Ok(Err(_)) => std::process::ExitCode::from(101),
        Err(e) => {
            eprintln!("error: cannot start the worker thread: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
