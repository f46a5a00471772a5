//! Row-major GEMM wrappers over faer: every matrix here is a row-major slice.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use faer::{Accum, MatMut, MatRef, Par};

use super::Scalar;

/// Which product a GEMM call computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GemmKind {
    /// `A B^T`.
    Nt,
    /// `A^T B`.
    Tn,
    /// `A B`.
    Nn,
}

/// One GEMM call's shape: `C` is `m x n`, the inner dimension `k`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GemmShape {
    /// The product.
    pub kind: GemmKind,
    /// Rows of `C`.
    pub m: usize,
    /// Columns of `C`.
    pub n: usize,
    /// Inner dimension.
    pub k: usize,
}

static RECORDING: AtomicBool = AtomicBool::new(false);
static RECORDED: Mutex<Vec<GemmShape>> = Mutex::new(Vec::new());

fn note(kind: GemmKind, m: usize, n: usize, k: usize) {
    if RECORDING.load(Ordering::Relaxed)
        && let Ok(mut v) = RECORDED.lock()
    {
        v.push(GemmShape { kind, m, n, k });
    }
}

/// Runs `f` and returns the shapes of every GEMM it called (on any thread), so a benchmark can
/// time faer alone on exactly the same products. Not for concurrent use.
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

fn replay_one(s: &GemmShape, (c, a, b): &mut (Vec<f32>, Vec<f32>, Vec<f32>), par: Par) {
    match s.kind {
        GemmKind::Nt => nt(c, a, b, s.m, s.n, s.k, false, par),
        GemmKind::Tn => tn(c, a, b, s.m, s.n, s.k, false, par),
        GemmKind::Nn => nn(c, a, b, s.m, s.n, s.k, false, par),
    }
}

/// Calls faer on `shapes` once, with buffers prepared by the caller (`bufs[i]` = `(c, a, b)`).
/// With `threads > 1` the calls are dealt round-robin to that many threads, each running its
/// share sequentially: what faer alone does with the update's GEMMs spread over threads.
pub fn replay_gemms(
    shapes: &[GemmShape],
    bufs: &mut [(Vec<f32>, Vec<f32>, Vec<f32>)],
    threads: usize,
) {
    use rayon::prelude::*;
    if threads <= 1 {
        for (s, b) in shapes.iter().zip(bufs) {
            replay_one(s, b, Par::Seq);
        }
        return;
    }
    let mut groups: Vec<Vec<_>> = (0..threads).map(|_| Vec::new()).collect();
    for (i, pair) in shapes.iter().zip(bufs.iter_mut()).enumerate() {
        groups[i % threads].push(pair);
    }
    groups.into_par_iter().for_each(|g| {
        for (s, b) in g {
            replay_one(s, b, Par::Seq);
        }
    });
}

/// `Par::Seq` for one thread, faer's rayon pool otherwise.
pub fn par_from_threads(threads: usize) -> Par {
    if threads <= 1 {
        Par::Seq
    } else {
        Par::rayon(threads)
    }
}

/// Floating-point operations of an `m x k` by `k x n` product.
pub fn gemm_flops(m: usize, n: usize, k: usize) -> u64 {
    2 * (m as u64) * (n as u64) * (k as u64)
}

fn accum(add: bool) -> Accum {
    if add { Accum::Add } else { Accum::Replace }
}

/// `C (m x n) (+)= A (m x k) * B^T`, with `B` stored `n x k`.
pub(crate) fn nt<T: Scalar>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    n: usize,
    k: usize,
    add: bool,
    par: Par,
) {
    nt_into(MatMut::from_row_major_slice_mut(c, m, n), a, b, k, add, par);
}

/// [`nt`] into a view (a block of columns of a larger row-major `C`, say), with `A` stored
/// `c.nrows() x k` and `B` stored `c.ncols() x k`.
pub(crate) fn nt_into<T: Scalar>(
    c: MatMut<'_, T>,
    a: &[T],
    b: &[T],
    k: usize,
    add: bool,
    par: Par,
) {
    let (m, n) = (c.nrows(), c.ncols());
    note(GemmKind::Nt, m, n, k);
    let a = MatRef::from_row_major_slice(a, m, k);
    let b = MatRef::from_row_major_slice(b, n, k);
    faer::linalg::matmul::matmul(c, accum(add), a, b.transpose(), T::from_f32(1.0), par);
}

/// `C (m x n) (+)= A^T * B`, with `A` stored `k x m` and `B` stored `k x n`.
pub(crate) fn tn<T: Scalar>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    n: usize,
    k: usize,
    add: bool,
    par: Par,
) {
    note(GemmKind::Tn, m, n, k);
    let c = MatMut::from_row_major_slice_mut(c, m, n);
    let a = MatRef::from_row_major_slice(a, k, m);
    let b = MatRef::from_row_major_slice(b, k, n);
    faer::linalg::matmul::matmul(c, accum(add), a.transpose(), b, T::from_f32(1.0), par);
}

/// `C (m x n) (+)= A (m x k) * B (k x n)`.
pub(crate) fn nn<T: Scalar>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    n: usize,
    k: usize,
    add: bool,
    par: Par,
) {
    note(GemmKind::Nn, m, n, k);
    let c = MatMut::from_row_major_slice_mut(c, m, n);
    let a = MatRef::from_row_major_slice(a, m, k);
    let b = MatRef::from_row_major_slice(b, k, n);
    faer::linalg::matmul::matmul(c, accum(add), a, b, T::from_f32(1.0), par);
}

/// `C (m x (n - from)) (+)= A (m x k) * B[:, from..]`, with `B` stored `k x n`: the trailing
/// columns of a product, each computed exactly as the whole product computes it.
#[allow(clippy::too_many_arguments)]
pub(crate) fn nn_from<T: Scalar>(
    c: &mut [T],
    a: &[T],
    b: &[T],
    m: usize,
    n: usize,
    from: usize,
    k: usize,
    add: bool,
    par: Par,
) {
    if from == 0 {
        return nn(c, a, b, m, n, k, add, par);
    }
    note(GemmKind::Nn, m, n - from, k);
    let c = MatMut::from_row_major_slice_mut(c, m, n - from);
    let a = MatRef::from_row_major_slice(a, m, k);
    let b = MatRef::from_row_major_slice(b, k, n).subcols(from, n - from);
    faer::linalg::matmul::matmul(c, accum(add), a, b, T::from_f32(1.0), par);
}
