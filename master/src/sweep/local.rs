//! The local executor: the sweep's unfinished points on a pool of threads, one point per thread at a time, with a
//! progress bar.
//!
//! The pool hands out points, not seeds: each point trains one seed with `hevsim train`'s pool of one thread and
//! then evaluates its table, so its thread's CPU time is the point's. Every point loads its own system (its own
//! parameter assignments), and only while it runs: a sweep of hundreds of settings never holds hundreds of
//! unpacked FMUs. The first failing point stops the others at their next point (the finished ones stay in DIR).

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use super::point;
use super::progress::Progress;
use super::spec::{Point, Sweep};
use crate::commands::SystemArgs;
use crate::error::{Error, Result};

/// Runs every point of `pending` into `out` on `jobs` threads.
pub fn run(
    sweep: &Sweep,
    pending: &[&Point],
    system: &SystemArgs,
    out: &Path,
    jobs: usize,
    progress: &Progress,
) -> Result<()> {
    let next = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    let errors: Mutex<Vec<Error>> = Mutex::new(Vec::new());
    let threads = jobs.max(1).min(pending.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let n = next.fetch_add(1, Ordering::Relaxed);
                if n >= pending.len() || cancel.load(Ordering::Relaxed) {
                    return;
                }
                let p = pending[n];
                match point::run(sweep, p, system, out) {
                    Ok(r) => progress.point_done(&p.name, r.wall_seconds),
                    Err(e) => {
                        cancel.store(true, Ordering::Relaxed);
                        errors.lock().unwrap_or_else(|p| p.into_inner()).push(e);
                        return;
                    }
                }
            });
        }
    });
    match errors
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .next()
    {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
