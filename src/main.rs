//! `radiant`: render, compare and inspect scenes. Errors print one line on stderr; bad input
//! exits with code 2, other failures with 1.

mod cli;

use clap::Parser;
use cli::{Cli, Command};

fn main() {
    let args = Cli::parse();
    let result = match args.command {
        Command::Render(a) => cli::render(a),
        Command::Compare(a) => cli::compare(a),
        Command::Info(a) => cli::info(a),
        Command::Converge(a) => cli::converge(a),
        Command::Merge(a) => cli::merge(a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(cli::exit_code(&e));
    }
}
