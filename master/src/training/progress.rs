//! Training progress on stderr: an indicatif bar on a terminal, otherwise a plain line every tenth of the way.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::ProgressBar;

/// Completed iterations over all seeds.
pub struct Progress {
    bar: Option<ProgressBar>,
    total: u64,
    done: AtomicU64,
    /// Next tenth to report in plain mode.
    next_tenth: Mutex<u64>,
    start: Instant,
    quiet: bool,
}

impl Progress {
    pub fn new(total: u64, done: u64, quiet: bool) -> Progress {
        let bar = crate::progress_bar::terminal_bar(total, done, "iterations", quiet);
        Progress {
            bar,
            total,
            done: AtomicU64::new(done),
            next_tenth: Mutex::new((done * 10).checked_div(total).map_or(11, |x| x + 1)),
            start: Instant::now(),
            quiet,
        }
    }

    /// One more iteration done; `msg` describes the latest state (e.g. a seed's greedy mpg).
    pub fn inc(&self, msg: impl FnOnce() -> String) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(b) = &self.bar {
            b.set_message(msg());
            b.inc(1);
            return;
        }
        if self.quiet || self.total == 0 {
            return;
        }
        let mut next = self.next_tenth.lock().unwrap_or_else(|p| p.into_inner());
        if done * 10 >= *next * self.total {
            *next = done * 10 / self.total + 1;
            eprintln!(
                "hevsim train: {done}/{} iterations ({:.0} %) after {:.1} s; {}",
                self.total,
                100.0 * done as f64 / self.total as f64,
                self.start.elapsed().as_secs_f64(),
                msg()
            );
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
