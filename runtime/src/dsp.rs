//! The one place the runtime uses `unsafe`: the integer layers' inner loop for the Cortex-M4's
//! DSP extension, behind the `dsp` feature (off by default; it compiles only for Arm targets
//! with the extension, such as `thumbv7em-none-eabihf`).
//!
//! `SXTB16` unpacks a weight word's bytes 0 and 2 (or, rotated by 8, 1 and 3) into two
//! sign-extended 16-bit halves, and `SMLAD` multiplies both halves by a staged input word's and
//! adds the two products to the accumulator: four multiply-accumulates in four instructions
//! where portable code takes eight. LLVM does not form `SXTB16` from portable code, its `SMLAD`
//! pass only pairs 16-bit loads, and left to itself it indexes the rows from a shared counter
//! and spills; so the loop is written out here, post-incrementing its three pointers: 24
//! instructions for 16 multiply-accumulates, and the last inputs past whole blocks in five
//! each. The results are the portable loop's, wrapping
//! included: the committed integer logs replay bit for bit on the M4F (this loop) and the M3
//! (the portable one), and `firmware/src/main.rs` checks the two on random data.

#![allow(unsafe_code)]

/// One block of four inputs for both rows, as `asm!` template lines: the block's two staged
/// words, then per row a weight word, its even and odd bytes unpacked and multiplied into the
/// row's accumulator. The pointers advance past what was read.
macro_rules! block {
    () => {
        concat!(
            "ldrd {xa}, {xb}, [{px}], #8\n",
            "ldr {w}, [{p0}], #4\n",
            "sxtb16 {t}, {w}\n",
            "smlad {a0}, {t}, {xa}, {a0}\n",
            "sxtb16 {w}, {w}, ror #8\n",
            "smlad {a0}, {w}, {xb}, {a0}\n",
            "ldr {w}, [{p1}], #4\n",
            "sxtb16 {t}, {w}\n",
            "smlad {a1}, {t}, {xa}, {a1}\n",
            "sxtb16 {w}, {w}, ror #8\n",
            "smlad {a1}, {w}, {xb}, {a1}\n",
        )
    };
}

/// `[sum_i r0[i] x[i], sum_i r1[i] x[i]]` over `n` inputs, the staged words `xs` holding them
/// as `integer.rs` lays them out (whole blocks two to a word, then the tail one to a word).
/// `None` (nothing read) when a slice is shorter than `n` needs.
#[inline(never)]
pub(crate) fn dot2(r0: &[u8], r1: &[u8], xs: &[f32], n: usize) -> Option<[i32; 2]> {
    pair(r0, r1, xs, n)
}

/// [`dot2`] for rows `r[0], r[1]` and then `r[2], r[3]`, in one call (the four control points
/// of one output of a phase layer).
#[inline(never)]
pub(crate) fn dot4(r: [&[u8]; 4], xs: &[f32], n: usize) -> Option<[i32; 4]> {
    let [a0, a1] = pair(r[0], r[1], xs, n)?;
    let [a2, a3] = pair(r[2], r[3], xs, n)?;
    Some([a0, a1, a2, a3])
}

#[inline(always)]
fn pair(r0: &[u8], r1: &[u8], xs: &[f32], n: usize) -> Option<[i32; 2]> {
    let blocks = n / 4;
    let (r0, r1, xs) = (r0.get(..n)?, r1.get(..n)?, xs.get(..2 * blocks + n % 4)?);
    let (mut a0, mut a1) = (0i32, 0i32);
    let (mut p0, mut p1, mut px) = (r0.as_ptr(), r1.as_ptr(), xs.as_ptr());
    if blocks % 2 == 1 {
        // SAFETY: one block: 4 bytes of each row and 8 of `xs`, all inside the slices cut
        // above (`blocks` is at least 1). The pointers advance past what was read.
        unsafe {
            core::arch::asm!(
                block!(),
                px = inout(reg) px,
                p0 = inout(reg) p0,
                p1 = inout(reg) p1,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                xa = out(reg) _,
                xb = out(reg) _,
                w = out(reg) _,
                t = out(reg) _,
                options(readonly, nostack),
            );
        }
    }
    let pairs = blocks / 2;
    if pairs > 0 {
        // SAFETY: `pairs` turns (at least one) of two blocks each read the rest of the three
        // slices exactly: 8 bytes of each row and 16 of `xs` a turn. `xs` is f32-aligned, as
        // LDRD needs; the rows' word loads are plain LDRs, which the M3 and M4 serve unaligned.
        // Nothing is written to memory; the flags the loop sets are not read afterwards.
        unsafe {
            core::arch::asm!(
                "2:",
                block!(),
                block!(),
                "subs {n}, {n}, #1",
                "bne 2b",
                px = inout(reg) px,
                p0 = inout(reg) p0,
                p1 = inout(reg) p1,
                n = inout(reg) pairs => _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                xa = out(reg) _,
                xb = out(reg) _,
                w = out(reg) _,
                t = out(reg) _,
                options(readonly, nostack),
            );
        }
    }
    let tail = n % 4;
    if tail > 0 {
        // SAFETY: `tail` turns (1 to 3) each read one byte of each row and the low half of one
        // word of `xs`: the rest of the three slices, exactly.
        unsafe {
            core::arch::asm!(
                "2:",
                "ldrsh {x}, [{px}], #4",
                "ldrsb {w}, [{p0}], #1",
                "mla {a0}, {w}, {x}, {a0}",
                "ldrsb {w}, [{p1}], #1",
                "mla {a1}, {w}, {x}, {a1}",
                "subs {n}, {n}, #1",
                "bne 2b",
                px = inout(reg) px => _,
                p0 = inout(reg) p0 => _,
                p1 = inout(reg) p1 => _,
                n = inout(reg) tail => _,
                a0 = inout(reg) a0,
                a1 = inout(reg) a1,
                x = out(reg) _,
                w = out(reg) _,
                options(readonly, nostack),
            );
        }
    }
    Some([a0, a1])
}
