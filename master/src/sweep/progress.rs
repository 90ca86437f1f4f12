//! Sweep progress on stderr: an indicatif bar over points on a terminal, otherwise one line per finished point.

use std::sync::atomic::{AtomicU64, Ordering};

use indicatif::ProgressBar;

pub struct Progress {
    bar: Option<ProgressBar>,
    total: u64,
    done: AtomicU64,
    quiet: bool,
}

impl Progress {
    /// `done` of `total` points are finished already.
    pub fn new(total: u64, done: u64, quiet: bool) -> Progress {
        let bar = crate::progress_bar::terminal_bar(total, done, "points", quiet);
        Progress {
            bar,
            total,
            done: AtomicU64::new(done),
            quiet,
        }
    }

    /// A point finished (whichever executor ran it).
    pub fn point_done(&self, name: &str, seconds: f64) {
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        match &self.bar {
            Some(b) => {
                b.set_position(n);
                b.set_message(format!("{name} in {seconds:.1} s"));
            }
            None if !self.quiet => {
                eprintln!(
                    "hevsim sweep: point {n}/{} done: {name} in {seconds:.1} s",
                    self.total
                )
            }
            None => {}
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
