//! indicatif progress bars for the library's phases.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;

/// One bar per phase, drawn on stderr (hidden when stderr is not a terminal or `quiet`).
pub struct Bars {
    current: Mutex<Option<ProgressBar>>,
    quiet: bool,
}

impl Bars {
    pub fn new(quiet: bool) -> Self {
        Bars { current: Mutex::new(None), quiet }
    }
    pub fn finish(&self) {
        if let Some(bar) = self.current.lock().unwrap().take() {
            bar.finish();
        }
    }
}

impl skysvd::progress::Progress for Bars {
    fn phase(&self, name: &str, total: u64) {
        let mut current = self.current.lock().unwrap();
        if let Some(bar) = current.take() {
            bar.finish();
        }
        let bar = ProgressBar::with_draw_target(
            Some(total),
            if self.quiet { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() },
        );
        bar.set_style(
            ProgressStyle::with_template("{prefix:>16} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}")
                .unwrap()
                .progress_chars("=> "),
        );
        bar.set_prefix(name.to_string());
        *current = Some(bar);
    }
    fn advance(&self, n: u64) {
        if let Some(bar) = self.current.lock().unwrap().as_ref() {
            bar.inc(n);
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}
