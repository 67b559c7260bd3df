//! indicatif progress bars for the library's phases.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// One bar per phase, drawn on stderr (hidden when stderr is not a terminal or `quiet`);
/// remembers how long each phase took.
pub struct Bars {
    current: Mutex<Option<(ProgressBar, String, Instant)>>,
    timings: Mutex<Vec<(String, Duration)>>,
    quiet: bool,
}

impl Bars {
    pub fn new(quiet: bool) -> Self {
        Bars {
            current: Mutex::new(None),
            timings: Mutex::new(vec![]),
            quiet,
        }
    }
    pub fn finish(&self) {
        if let Some((bar, name, start)) = self.current.lock().unwrap().take() {
            bar.finish_and_clear();
            self.timings.lock().unwrap().push((name, start.elapsed()));
        }
    }
    /// "phase 1.2 s, phase 3.4 s, …" for the phases finished so far.
    pub fn summary(&self) -> String {
        self.finish();
        self.timings
            .lock()
            .unwrap()
            .iter()
            .map(|(n, d)| format!("{n} {:.2} s", d.as_secs_f64()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl skysvd::progress::Progress for Bars {
    fn phase(&self, name: &str, total: u64) {
        self.finish();
        let mut current = self.current.lock().unwrap();
        let bar = ProgressBar::with_draw_target(
            Some(total),
            if self.quiet {
                ProgressDrawTarget::hidden()
            } else {
                ProgressDrawTarget::stderr()
            },
        );
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>16} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .unwrap()
            .progress_chars("=> "),
        );
        bar.set_prefix(name.to_string());
        *current = Some((bar, name.to_string(), Instant::now()));
    }
    fn advance(&self, n: u64) {
        if let Some((bar, _, _)) = self.current.lock().unwrap().as_ref() {
            bar.inc(n);
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}
