//! The `armlab` binary: parses the command line and hands over to the library.

use clap::Parser;

fn main() {
    let cli = armlab::cli::Cli::parse_from(armlab::cli::normalize_args(std::env::args_os()));
    match armlab::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            if let Some(armlab::cli::EndedBy(code)) = e.downcast_ref::<armlab::cli::EndedBy>() {
                std::process::exit(*code);
            }
            eprintln!("armlab: {e:#}");
            std::process::exit(1);
        }
    }
}
