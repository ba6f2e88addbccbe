//! Printing a command's result for people or, with `--json`, for programs.

use serde::Serialize;

/// A command's result: printed as text, or as one JSON object with `--json`.
pub trait Report: Serialize {
    /// The human-readable form.
    fn text(&self) -> String;

    /// Print to stdout in the requested form.
    fn print(&self, json: bool) -> anyhow::Result<()> {
        if json {
            println!("{}", serde_json::to_string_pretty(self)?);
        } else {
            println!("{}", self.text());
        }
        Ok(())
    }
}
