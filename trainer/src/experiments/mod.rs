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
use std::sync::{Condvar, Mutex};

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
    in_parallel_after(items, workers, |_, _| false, work)
}

/// [`in_parallel`], except that an item waits until every item it `waits_for` (`waits_for(item,
/// other)`) has finished: a free thread takes the first item, in order, whose wait is over, so
/// a run that reads another starts as soon as that one is done, not after a whole stage.
pub fn in_parallel_after<T: Sync>(
    items: &[T],
    workers: usize,
    waits_for: impl Fn(&T, &T) -> bool + Sync,
    work: impl Fn(&T) -> crate::Result<()> + Sync,
) -> crate::Result<()> {
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        Waiting,
        Running,
        Done,
    }
    struct Board {
        states: Vec<State>,
        error: Option<crate::Error>,
    }
    let board = Mutex::new(Board {
        states: vec![State::Waiting; items.len()],
        error: None,
    });
    let changed = Condvar::new();
    let lock = || board.lock().unwrap_or_else(|e| e.into_inner());
    std::thread::scope(|s| {
        for _ in 0..workers.max(1) {
            s.spawn(|| {
                let mut b = lock();
                loop {
                    if b.error.is_some() || !b.states.contains(&State::Waiting) {
                        return;
                    }
                    let ready = (0..items.len()).find(|&i| {
                        b.states[i] == State::Waiting
                            && (0..items.len()).all(|j| {
                                j == i
                                    || b.states[j] == State::Done
                                    || !waits_for(&items[i], &items[j])
                            })
                    });
                    let Some(i) = ready else {
                        b = changed.wait(b).unwrap_or_else(|e| e.into_inner());
                        continue;
                    };
                    b.states[i] = State::Running;
                    drop(b);
                    let result = work(&items[i]);
                    b = lock();
                    b.states[i] = State::Done;
                    if let Err(e) = result {
                        b.error.get_or_insert(e);
                    }
                    changed.notify_all();
                }
            });
        }
    });
    match board.into_inner().unwrap_or_else(|e| e.into_inner()).error {
        Some(e) => Err(e),
        None => Ok(()),
    }
}
