//! The command line's [`Progress`]: status lines on stderr, and a bar for counted work
//! (indicatif hides it where stderr is not a terminal).

use std::sync::OnceLock;

use indicatif::{ProgressBar, ProgressStyle};
use scanrig::jobs::Progress;

/// Progress on stderr; `bar_template` draws counted work (none: no bar).
pub struct StderrProgress {
    bar_template: Option<&'static str>,
    bar: OnceLock<ProgressBar>,
}

impl StderrProgress {
    /// Status lines only.
    pub fn lines() -> Self {
        StderrProgress {
            bar_template: None,
            bar: OnceLock::new(),
        }
    }

    /// Status lines and a bar drawn with `template` (indicatif's syntax).
    pub fn with_bar(template: &'static str) -> Self {
        StderrProgress {
            bar_template: Some(template),
            bar: OnceLock::new(),
        }
    }
}

impl Progress for StderrProgress {
    fn status(&self, message: &str) {
        match self.bar.get() {
            Some(bar) => bar.println(message),
            None => eprintln!("{message}"),
        }
    }

    fn start(&self, total: u64) {
        let Some(template) = self.bar_template else {
            return;
        };
        let bar = ProgressBar::new(total);
        if let Ok(style) = ProgressStyle::with_template(template) {
            bar.set_style(style.progress_chars("=> "));
        }
        let _ = self.bar.set(bar);
    }

    fn advance(&self, done: u64) {
        if let Some(bar) = self.bar.get() {
            bar.inc(done);
        }
    }

    fn finish(&self) {
        if let Some(bar) = self.bar.get() {
            bar.finish_and_clear();
        }
    }
}
