//! The CLI's progress display: a [`ProgressSink`] drawn as indicatif bars on stderr, one
//! line per nesting level.

use std::sync::Mutex;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

use crate::pipeline::progress::ProgressSink;

/// Bars on stderr: level 0 on top, deeper levels below it.
pub struct Bars {
    multi: MultiProgress,
    levels: Mutex<Vec<Option<ProgressBar>>>,
}

impl Bars {
    pub fn new() -> Self {
        Bars {
            multi: MultiProgress::new(),
            levels: Mutex::new(Vec::new()),
        }
    }

    fn with_bar(&self, level: usize, f: impl FnOnce(&ProgressBar)) {
        if let Ok(levels) = self.levels.lock()
            && let Some(Some(bar)) = levels.get(level)
        {
            f(bar);
        }
    }
}

impl Default for Bars {
    fn default() -> Self {
        Self::new()
    }
}

/// A bar of known length, or a spinner for tasks of unknown length.
fn styled(label: &str, total: u64) -> ProgressBar {
    let (bar, template) = if total > 0 {
        (
            ProgressBar::new(total),
            "{prefix} {bar:30} {pos}/{len} {msg} [{elapsed}<{eta}]",
        )
    } else {
        (
            ProgressBar::new_spinner(),
            "{prefix} {spinner} {msg} [{elapsed}]",
        )
    };
    // The templates above are constants that parse; the fallback keeps indicatif's default.
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style);
    }
    bar.set_prefix(label.to_string());
    if total == 0 {
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    bar
}

impl ProgressSink for Bars {
    fn start(&self, level: usize, label: &str, total: u64) {
        let Ok(mut levels) = self.levels.lock() else {
            return;
        };
        if levels.len() <= level {
            levels.resize(level + 1, None);
        }
        if let Some(old) = levels[level].take() {
            old.finish_and_clear();
            self.multi.remove(&old);
        }
        // Keep the levels in order on screen: insert after the nearest shallower bar.
        let bar = styled(label, total);
        let above = levels[..level].iter().rev().flatten().next();
        let bar = match above {
            Some(a) => self.multi.insert_after(a, bar),
            None => self.multi.insert(0, bar),
        };
        levels[level] = Some(bar);
    }

    fn advance(&self, level: usize, done: u64, status: &str) {
        self.with_bar(level, |b| {
            b.set_position(done);
            b.set_message(status.to_string());
        });
    }

    fn finish(&self, level: usize) {
        if let Ok(mut levels) = self.levels.lock()
            && let Some(slot) = levels.get_mut(level)
            && let Some(bar) = slot.take()
        {
            bar.finish_and_clear();
            self.multi.remove(&bar);
        }
    }

    fn note(&self, line: &str) {
        // Above the bars, not through them; printed when stderr is no terminal too.
        self.multi.suspend(|| eprintln!("{line}"));
    }
}
