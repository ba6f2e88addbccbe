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
            // A cause already quoted at the end of its parent's message (typed errors that
            // print "path: reason" and keep the reason as their source) is not repeated.
            let mut chain: Vec<String> = Vec::new();
            for cause in err.chain() {
                let text = cause.to_string();
                if !chain.last().is_some_and(|p| p.ends_with(&text)) {
                    chain.push(text);
                }
            }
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
