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
    // A subcommand's wall limit counts from here: parsing the command line
    // and starting the threads take milliseconds of it (3 ms unoptimised).
    let started = std::time::Instant::now();
    let args = cli::args::Cli::parse();
    // A pool already built (it cannot be, this early) keeps its stacks.
    let _ = rayon::ThreadPoolBuilder::new()
        .stack_size(STACK_BYTES)
        .build_global();
    let json = args.command.json();
    let limit = cli::wall_limit(&args.command);
    let (send, receive) = std::sync::mpsc::channel();
    let run = std::thread::Builder::new()
        .name("reachbc".into())
        .stack_size(STACK_BYTES)
        .spawn(move || {
            // The receiver is gone only once main has reported a timeout.
            let _ = send.send(cli::run(&args.command));
        });
    if let Err(e) = run {
        eprintln!("error: cannot start the worker thread: {e}");
        return std::process::ExitCode::from(1);
    }
    let result = match limit {
        Some((limit, on_timeout)) => {
            match receive.recv_timeout(limit.saturating_sub(started.elapsed())) {
                Ok(result) => result,
                // The subcommand is still running: report, and let the process
                // end with it unfinished.
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => Ok(on_timeout),
                Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    return std::process::ExitCode::from(101);
                }
            }
        }
        // A panic drops the sender after printing its message.
        None => match receive.recv() {
            Ok(result) => result,
            Err(_) => return std::process::ExitCode::from(101),
        },
    };
    cli::report(result, json)
}
