//! Elementwise loops compiled for the CPU the trainer runs on.
//!
//! The trainer is built for baseline x86-64, so LLVM vectorises its own loops four floats wide
//! with SSE, while faer picks AVX-512 or AVX2 GEMM kernels at run time. [`vectorized`] gives a
//! loop the same choice: through pulp (faer's own SIMD layer), the kernel is compiled a second
//! time with AVX2 enabled, and that copy runs where the CPU has it. Adam's step, the largest
//! loop of a DDPG update, runs about 1.5 times as fast so.
//!
//! The bits do not change: each operation (add, multiply, divide, square root, compare) is an
//! IEEE one, rounded the same at any vector width, and Rust never fuses a multiply and an add
//! on its own. Only loops whose iterations are independent go through here; a reduction keeps
//! its order because LLVM does not reorder float sums.

/// Runs `kernel`, compiled with the best instruction set the CPU offers (AVX2 on x86-64 where
/// present). A kernel is a struct implementing [`pulp::WithSimd`] whose `with_simd` is
/// `#[inline(always)]`, as is everything it calls: a closure would stay a function of its own,
/// compiled for the baseline.
#[inline(always)]
pub(crate) fn vectorized<K: pulp::WithSimd>(kernel: K) -> K::Output {
    pulp::Arch::new().dispatch(kernel)
}
