//! `radiant`: render, compare and inspect scenes. Errors print one line on stderr; bad input
//! exits with code 2, other failures with 1.

mod cli;

use clap::Parser;
use cli::Cli;

fn main() {
    let args = Cli::parse();
    cli::VERBOSE.store(args.verbose, std::sync::atomic::Ordering::Relaxed);
    let result = cli::run(args.command);
    if let Err(e) = result {
        // A reader that stopped early (`radiant info | head`) is not an error.
        let broken_pipe = e
            .chain()
            .any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe));
        if broken_pipe {
            std::process::exit(0);
        }
        // Some errors (the exr crate's) repeat their source's text: print each cause once.
        let mut line = String::new();
        for cause in e.chain().map(|c| c.to_string()) {
            if !line.ends_with(&cause) {
                line += &if line.is_empty() { cause } else { format!(": {cause}") };
            }
        }
        eprintln!("error: {line}");
        std::process::exit(cli::exit_code(&e));
    }
}
