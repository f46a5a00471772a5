//! Experiments: training runs, evaluation through the runtime, and the paper's tables.

#[cfg(feature = "mujoco")]
pub mod branch;
pub mod calibrate;
pub mod custom;
pub mod eval;
#[cfg(feature = "mujoco")]
pub mod ft_study;
pub mod grid_tables;
#[cfg(feature = "mujoco")]
pub mod locomotion;
#[cfg(feature = "mujoco")]
pub mod locomotion_table;
pub mod logs;
pub mod plot;
pub mod run;
pub mod spec;
pub mod stats;
pub mod weight_rounding;

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Whether the sweep run in `dir/folder` has finished: its `eval.json`, written last and
/// atomically, exists. A sweep skips such runs, so the same command resumes it.
pub fn finished(dir: &Path, folder: &Path) -> bool {
    dir.join(folder).join("eval.json").exists()
}

/// Runs `work` on every item on `workers` threads, handing the items out in order. The first
/// error stops the handing out (runs in progress finish) and is returned.
pub fn in_parallel<T: Sync>(
    items: &[T],
    workers: usize,
    work: impl Fn(&T) -> crate::Result<()> + Sync,
) -> crate::Result<()> {
    let next = AtomicUsize::new(0);
    let first_error = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                while let Some(item) = items.get(next.fetch_add(1, Ordering::Relaxed)) {
                    if let Err(e) = work(item) {
                        if let Ok(mut f) = first_error.lock() {
                            f.get_or_insert(e);
                        }
                        next.store(items.len(), Ordering::Relaxed);
                        return;
                    }
                }
            });
        }
    });
    match first_error.into_inner().ok().flatten() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
