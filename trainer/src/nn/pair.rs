//! Two threads for one learning step: [`with_helper`] starts a helper thread that spins while
//! the step runs, and [`join`] hands it one of two closures.
//!
//! A DDPG update on two cores has a few dozen independent pairs of GEMMs of 50 to 200 us each.
//! Handing them to a thread pool whose idle worker has gone to sleep costs a futex wake-up each
//! time, about as long as the work itself; a helper that spins for the few milliseconds of the
//! step takes each closure within a fraction of a microsecond. Outside [`with_helper`] (or on the
//! helper itself) [`join`] runs both closures in turn, so the work and its results are the same
//! either way: only the thread that runs each closure changes.

use std::cell::Cell;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicU8, Ordering};

const EMPTY: u8 = 0;
const READY: u8 = 1;
const RUNNING: u8 = 2;
const DONE: u8 = 3;
const CLOSED: u8 = 4;

/// The one job a helper can hold: a type-erased `&mut dyn FnMut()` living on the stack of the
/// [`join`] that published it, which does not return before the job is done or taken back.
struct Slot {
    state: AtomicU8,
    job: Cell<Option<*mut (dyn FnMut() + Send)>>,
    /// The payload of a panic in the helper's job, re-raised on the joining thread.
    panicked: Cell<Option<Box<dyn std::any::Any + Send>>>,
}

// SAFETY: `job` and `panicked` are written by one side and read by the other only across the
// Release/Acquire transitions of `state` (EMPTY -> READY by the publisher, READY -> RUNNING by
// whichever side claims the job, RUNNING -> DONE by the helper), so no access races.
unsafe impl Sync for Slot {}

thread_local! {
    static HELPER: Cell<Option<*const Slot>> = const { Cell::new(None) };
}

/// Runs `f` with a helper thread that serves [`join`] calls made on this thread until `f`
/// returns (or with the helper this thread already has). Starting a thread takes longer than
/// one pair of GEMMs, so wrap a whole training loop, not one update.
pub fn with_helper<R>(f: impl FnOnce() -> R) -> R {
    if HELPER.with(Cell::get).is_some() {
        return f();
    }
    let slot = Slot {
        state: AtomicU8::new(EMPTY),
        job: Cell::new(None),
        panicked: Cell::new(None),
    };
    std::thread::scope(|s| {
        s.spawn(|| serve(&slot));
        // Closes the slot even if `f` panics, so the scope can join the helper.
        struct Close<'a>(&'a Slot);
        impl Drop for Close<'_> {
            fn drop(&mut self) {
                HELPER.with(|h| h.set(None));
                self.0.state.store(CLOSED, Ordering::Release);
            }
        }
        let _close = Close(&slot);
        HELPER.with(|h| h.set(Some(&slot as *const Slot)));
        f()
    })
}

impl Slot {
    /// Claims a READY job and runs it on this thread, noting a panic; false if there was none
    /// to claim.
    fn run_ready(&self) -> bool {
        if self
            .state
            .compare_exchange(READY, RUNNING, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return false;
        }
        if let Some(job) = self.job.get() {
            // SAFETY: the publisher keeps the closure alive and untouched until the slot is
            // DONE or it has claimed the job itself (see `join`).
            let ok = panic::catch_unwind(AssertUnwindSafe(|| unsafe { (*job)() }));
            self.panicked.set(ok.err());
        }
        true
    }
}

/// One wait of a spin loop: a pause instruction at first, then yielding the core, so that a
/// machine with more busy threads than cores still lets the thread being waited for run.
fn relax(spins: &mut u32) {
    if *spins < 1 << 10 {
        *spins += 1;
        std::hint::spin_loop();
    } else {
        std::thread::yield_now();
    }
}

fn serve(slot: &Slot) {
    let mut spins = 0;
    loop {
        match slot.state.load(Ordering::Acquire) {
            READY => {
                if slot.run_ready() {
                    slot.state.store(DONE, Ordering::Release);
                }
                spins = 0;
            }
            CLOSED => return,
            _ => relax(&mut spins),
        }
    }
}

/// [`join`] when `parallel` (a caller's explicit choice, as faer's `Par` is), else `a` then
/// `b` on this thread. Either way the same work, so the same bits.
pub fn join_if<A, B, RA, RB>(parallel: bool, a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA,
    B: FnOnce() -> RB + Send,
    RB: Send,
{
    if parallel {
        join(a, b)
    } else {
        let ra = a();
        (ra, b())
    }
}

/// Runs `a` on this thread and `b` on the helper when there is one, and returns both results;
/// without a helper, `a` then `b`.
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA,
    B: FnOnce() -> RB + Send,
    RB: Send,
{
    // SAFETY: the slot lives in `with_helper`'s frame, below this one on this thread's stack.
    let slot = HELPER.with(Cell::get).map(|s| unsafe { &*s });
    // Only this thread publishes, so a slot not EMPTY means the helper is busy with (or about to
    // take) an outer join's closure: a nested join runs in turn.
    let Some(slot) = slot.filter(|s| s.state.load(Ordering::Acquire) == EMPTY) else {
        let ra = a();
        return (ra, b());
    };
    let mut b = Some(b);
    let mut rb = None;
    let mut task = || {
        if let Some(b) = b.take() {
            rb = Some(b());
        }
    };
    let erased: &mut (dyn FnMut() + Send) = &mut task;
    // SAFETY: only the lifetime is erased; `Wait` below keeps `task` alive until the helper is
    // done with it, on every path out of this function, unwinding included.
    let erased: *mut (dyn FnMut() + Send) = unsafe { std::mem::transmute(erased) };
    slot.job.set(Some(erased));
    slot.state.store(READY, Ordering::Release);

    struct Wait<'a>(&'a Slot);
    impl Drop for Wait<'_> {
        fn drop(&mut self) {
            let s = self.0;
            let mut spins = 0;
            loop {
                match s.state.load(Ordering::Acquire) {
                    DONE => break,
                    // Not yet taken: take it back and run it here.
                    READY if s.run_ready() => break,
                    _ => relax(&mut spins),
                }
            }
            s.job.set(None);
            s.state.store(EMPTY, Ordering::Release);
        }
    }
    let wait = Wait(slot);
    let ra = a();
    drop(wait);
    if let Some(payload) = slot.panicked.take() {
        // The helper's own panic, message and all, as if it had happened here.
        panic::resume_unwind(payload);
    }
    match rb {
        Some(rb) => (ra, rb),
        None => unreachable!("the helper's closure ran to completion"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn join_runs_both_with_and_without_a_helper() {
        let work = || {
            let mut v = vec![0u64; 1000];
            let (l, r) = v.split_at_mut(500);
            let (a, b) = join(
                || {
                    l.iter_mut().enumerate().for_each(|(i, x)| *x = i as u64);
                    l.iter().sum::<u64>()
                },
                || {
                    r.iter_mut()
                        .enumerate()
                        .for_each(|(i, x)| *x = 2 * i as u64);
                    r.iter().sum::<u64>()
                },
            );
            (a, b, v)
        };
        let alone = work();
        assert_eq!(alone.0, (0..500).sum::<u64>());
        assert!(with_helper(|| (0..200).all(|_| work() == alone)));
    }

    #[test]
    #[should_panic(expected = "boom on the helper")]
    fn a_panic_on_the_helper_reaches_the_caller_with_its_message() {
        with_helper(|| join(|| 1, || -> u32 { panic!("boom on the helper") }));
    }

    #[test]
    fn nested_joins_run_in_turn() {
        // On the helper, and on this thread while the helper holds the outer closure.
        let r = with_helper(|| join(|| join(|| 1, || 2), || join(|| 3, || 4)));
        assert_eq!(r, ((1, 2), (3, 4)));
    }
}
