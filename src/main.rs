//! The `headcraft` command line. A thin layer over the library crates: it parses
//! arguments, picks the device, calls the library, and reports errors on one line.

use std::process::ExitCode;

use clap::Parser;
use headcraft::cli::{Cli, run};

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            // One line: the error and its causes, outermost first (multi-line messages
            // from parsers are folded).
            let chain: Vec<String> = err.chain().map(|c| c.to_string()).collect();
            let text = chain.join(": ");
            let folded: Vec<&str> = text
                .lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .collect();
            eprintln!("error: {}", folded.join("; "));
            ExitCode::FAILURE
        }
    }
}
