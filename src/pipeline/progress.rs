//! How a long pipeline job tells its caller how far it is, without drawing anything itself:
//! the CLI draws it with indicatif (`cli::progress::Bars`), tests and library callers pass
//! [`Quiet`].

/// Where a job reports its progress. Tasks nest by `level` (0 the outermost: the scans of a
/// dataset; 1 the iterations of one scan); starting a task replaces the earlier one at its
/// level. Methods take `&self` so one sink serves nested calls.
pub trait ProgressSink {
    /// A task of `total` steps (0: of unknown length) starts at `level`.
    fn start(&self, level: usize, label: &str, total: u64);
    /// The task at `level` has done `done` of its steps; `status` is a short message.
    fn advance(&self, level: usize, done: u64, status: &str);
    /// The task at `level` is over.
    fn finish(&self, level: usize);
    /// A line for the user (a skipped item, a folder left alone), shown above any task.
    fn note(&self, line: &str);
}

/// A sink that drops everything.
#[derive(Clone, Copy, Debug, Default)]
pub struct Quiet;

impl ProgressSink for Quiet {
    fn start(&self, _: usize, _: &str, _: u64) {}
    fn advance(&self, _: usize, _: u64, _: &str) {}
    fn finish(&self, _: usize) {}
    fn note(&self, _: &str) {}
}

/// A sink that records every call as text, in order: what tests assert against.
#[derive(Debug, Default)]
pub struct Recorded {
    events: std::sync::Mutex<Vec<String>>,
}

impl Recorded {
    /// Every call so far: `start L label total`, `advance L done status`, `finish L`,
    /// `note line`.
    pub fn events(&self) -> Vec<String> {
        self.events.lock().map(|e| e.clone()).unwrap_or_default()
    }

    fn push(&self, event: String) {
        if let Ok(mut e) = self.events.lock() {
            e.push(event);
        }
    }
}

impl ProgressSink for Recorded {
    fn start(&self, level: usize, label: &str, total: u64) {
        self.push(format!("start {level} {label} {total}"));
    }
    fn advance(&self, level: usize, done: u64, status: &str) {
        self.push(format!("advance {level} {done} {status}"));
    }
    fn finish(&self, level: usize) {
        self.push(format!("finish {level}"));
    }
    fn note(&self, line: &str) {
        self.push(format!("note {line}"));
    }
}
