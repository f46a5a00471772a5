//! The one matrix product every layer calls: faer's GEMM on views of row-major slices.

use faer::{Accum, MatMut, MatRef, Par};

use super::{Scalar, trace};

/// A row-major `nrows x ncols` slice as a matrix view.
pub(crate) fn rows<T: Scalar>(s: &[T], nrows: usize, ncols: usize) -> MatRef<'_, T> {
    MatRef::from_row_major_slice(s, nrows, ncols)
}

/// A row-major `nrows x ncols` slice as a mutable matrix view.
pub(crate) fn rows_mut<T: Scalar>(s: &mut [T], nrows: usize, ncols: usize) -> MatMut<'_, T> {
    MatMut::from_row_major_slice_mut(s, nrows, ncols)
}

/// `C = A B`, or `C += A B` with `add`: faer's product, seen by [`trace::record_gemms`].
/// A transposed operand is a transposed view (`rows(w, n, k).transpose()`).
pub(crate) fn product<T: Scalar>(
    c: MatMut<'_, T>,
    a: MatRef<'_, T>,
    b: MatRef<'_, T>,
    add: bool,
    par: Par,
) {
    trace::note(&a, &b);
    let accum = if add { Accum::Add } else { Accum::Replace };
    faer::linalg::matmul::matmul(c, accum, a, b, T::from_f32(1.0), par);
}

/// `Par::Seq` for one thread, faer's rayon pool otherwise.
pub fn par_from_threads(threads: usize) -> Par {
    if threads <= 1 {
        Par::Seq
    } else {
        Par::rayon(threads)
    }
}
