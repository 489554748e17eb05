//! The `pixytrack` command line. The work is in the library; this stays thin.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
