//! Row-major GEMM wrappers over faer: every matrix here is a row-major slice.

use faer::{Accum, MatMut, MatRef, Par};

use super::Scalar;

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
    let c = MatMut::from_row_major_slice_mut(c, m, n);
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
    let c = MatMut::from_row_major_slice_mut(c, m, n);
    let a = MatRef::from_row_major_slice(a, m, k);
    let b = MatRef::from_row_major_slice(b, k, n);
    faer::linalg::matmul::matmul(c, accum(add), a, b, T::from_f32(1.0), par);
}
