//! Which GEMMs a computation makes, so that a benchmark can time faer alone on exactly the same
//! products (`phaserl bench`). Off, it costs [`super::gemm::product`] one relaxed load.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use faer::MatRef;

/// One GEMM call: `C (m x n) = A (m x k) B (k x n)`, and which operands were transposed views
/// of row-major storage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GemmShape {
    /// Rows of `C`.
    pub m: usize,
    /// Columns of `C`.
    pub n: usize,
    /// Inner dimension.
    pub k: usize,
    /// `A` is stored `k x m` and used transposed.
    pub a_transposed: bool,
    /// `B` is stored `n x k` and used transposed.
    pub b_transposed: bool,
}

static RECORDING: AtomicBool = AtomicBool::new(false);
static RECORDED: Mutex<Vec<GemmShape>> = Mutex::new(Vec::new());

/// Notes the product `a b` while [`record_gemms`] is running.
pub(super) fn note<T>(a: &MatRef<'_, T>, b: &MatRef<'_, T>) {
    if RECORDING.load(Ordering::Relaxed)
        && let Ok(mut v) = RECORDED.lock()
    {
        v.push(GemmShape {
            m: a.nrows(),
            n: b.ncols(),
            k: a.ncols(),
            a_transposed: a.col_stride() != 1,
            b_transposed: b.col_stride() != 1,
        });
    }
}

/// Runs `f` and returns the shapes of every GEMM it called (on any thread). Not for concurrent
/// use.
pub fn record_gemms<R>(f: impl FnOnce() -> R) -> (R, Vec<GemmShape>) {
    RECORDED.lock().map(|mut v| v.clear()).ok();
    RECORDING.store(true, Ordering::SeqCst);
    let out = f();
    RECORDING.store(false, Ordering::SeqCst);
    let shapes = RECORDED
        .lock()
        .map(|mut v| std::mem::take(&mut *v))
        .unwrap_or_default();
    (out, shapes)
}
