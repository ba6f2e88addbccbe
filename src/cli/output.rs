//! Printing a command's result for people or, with `--json`, for programs.

use hc_geom::backend::OpenedDevice;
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

    /// [`print`](Report::print) for a command that computed on `device`: the JSON form
    /// gains a `device` field (backend and adapter in words), the text form a line on stderr.
    fn print_on(&self, json: bool, device: &OpenedDevice) -> anyhow::Result<()>
    where
        Self: Sized,
    {
        if json {
            let summary = OnDevice {
                device: &device.description,
                summary: self,
            };
            println!("{}", serde_json::to_string_pretty(&summary)?);
        } else {
            println!("{}", self.text());
            eprintln!("device: {}", device.description);
        }
        Ok(())
    }
}

/// A summary with the device it was computed on, as one flat JSON object.
#[derive(Serialize)]
struct OnDevice<'a, T: Serialize> {
    device: &'a str,
    #[serde(flatten)]
    summary: &'a T,
}
