//! The 400-input, 300-output layer of an 11-400-300-3 actor over 16 observations, in the kernel
//! shapes an AVX2 core with 16 vector registers allows, to see which bounds `act_many`.
//!
//! Every unfused shape computes the runtime's documented sum (eight accumulators a row,
//! accumulator `l` taking inputs `l, l + 8, ...` from zero, combined
//! `((a0 + a1) + (a2 + a3)) + ((a4 + a5) + (a6 + a7))`), and the program checks that they agree
//! bit for bit. The fused shapes give other bits: they show what fusing would buy at the same
//! loads. `cargo run --release` from this folder; it prints the median of 15 rounds of 200
//! layers each, as billions of 8-lane multiply-adds per second.
#![allow(unsafe_op_in_unsafe_fn)]

use std::arch::x86_64::{
    __m256, _mm_add_ss, _mm_cvtss_f32, _mm256_add_ps, _mm256_castps256_ps128,
    _mm256_extractf128_ps, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_mul_ps, _mm256_permute_ps,
    _mm256_set1_ps, _mm256_setzero_ps, _mm256_storeu_ps,
};
use std::time::Instant;

/// Inputs, outputs, observations.
const N: usize = 400;
const M: usize = 300;
const L: usize = 16;

/// The runtime's batch layout (`runtime/src/batch.rs`): observations in lanes, input `j` of
/// all 16 at `xt[16 j..]`, five weight rows a pass, each weight broadcast, one accumulator
/// index `l` at a time.
#[target_feature(enable = "avx")]
unsafe fn lanes(w: &[f32], xt: &[f32], y: &mut [f32]) {
    let mut parts = [[0f32; 16 * 5]; 8];
    for g in 0..M / 5 {
        for (l, part) in parts.iter_mut().enumerate() {
            let mut acc = [_mm256_setzero_ps(); 10];
            for b in 0..N / 8 {
                let j = 8 * b + l;
                let x0 = _mm256_loadu_ps(xt.as_ptr().add(j * 16));
                let x1 = _mm256_loadu_ps(xt.as_ptr().add(j * 16 + 8));
                for k in 0..5 {
                    let wv = _mm256_set1_ps(*w.get_unchecked((5 * g + k) * N + j));
                    acc[2 * k] = _mm256_add_ps(acc[2 * k], _mm256_mul_ps(wv, x0));
                    acc[2 * k + 1] = _mm256_add_ps(acc[2 * k + 1], _mm256_mul_ps(wv, x1));
                }
            }
            for (k, a) in acc.iter().enumerate() {
                _mm256_storeu_ps(part.as_mut_ptr().add(8 * k), *a);
            }
            std::hint::black_box(&mut *part);
        }
        for k in 0..10 {
            let p = |l: usize| _mm256_loadu_ps(parts[l].as_ptr().add(8 * k));
            let s = _mm256_add_ps(
                _mm256_add_ps(_mm256_add_ps(p(0), p(1)), _mm256_add_ps(p(2), p(3))),
                _mm256_add_ps(_mm256_add_ps(p(4), p(5)), _mm256_add_ps(p(6), p(7))),
            );
            _mm256_storeu_ps(y.as_mut_ptr().add(g * 80 + 8 * k), s);
        }
    }
}

/// The eight accumulators of one vector combined in the documented order.
#[inline(always)]
unsafe fn combine(a: __m256) -> f32 {
    let s = _mm256_add_ps(a, _mm256_permute_ps(a, 0b10_11_00_01));
    let t = _mm256_add_ps(s, _mm256_permute_ps(s, 0b01_00_11_10));
    _mm_cvtss_f32(_mm_add_ss(
        _mm256_castps256_ps128(t),
        _mm256_extractf128_ps(t, 1),
    ))
}

/// `act`'s one-row layout (the eight accumulators of a row in one vector) over a tile of `O`
/// rows by `R` observations, observations row-major (`x[N r..]`); fused or not.
#[target_feature(enable = "avx,fma")]
unsafe fn rows<const O: usize, const R: usize, const FUSED: bool>(
    w: &[f32],
    x: &[f32],
    y: &mut [f32],
) {
    for og in (0..M - M % O).step_by(O) {
        for rg in (0..L - L % R).step_by(R) {
            let mut acc = [[_mm256_setzero_ps(); R]; O];
            for b in 0..N / 8 {
                let mut xv = [_mm256_setzero_ps(); R];
                for (r, v) in xv.iter_mut().enumerate() {
                    *v = _mm256_loadu_ps(x.as_ptr().add((rg + r) * N + 8 * b));
                }
                for (o, acc) in acc.iter_mut().enumerate() {
                    let wv = _mm256_loadu_ps(w.as_ptr().add((og + o) * N + 8 * b));
                    for (a, xv) in acc.iter_mut().zip(&xv) {
                        *a = if FUSED {
                            _mm256_fmadd_ps(wv, *xv, *a)
                        } else {
                            _mm256_add_ps(*a, _mm256_mul_ps(wv, *xv))
                        };
                    }
                }
            }
            for (o, acc) in acc.iter().enumerate() {
                for (r, a) in acc.iter().enumerate() {
                    *y.get_unchecked_mut((og + o) * L + rg + r) = combine(*a);
                }
            }
        }
    }
}

/// Multiply-adds with two input loads per eight of them, the weights in registers: the
/// core's own rate, unfused or fused.
#[target_feature(enable = "avx,fma")]
unsafe fn peak<const FUSED: bool>(x: &[f32], n: usize) -> f32 {
    let mut a = [_mm256_setzero_ps(); 8];
    let w = [0.999, 0.5, 0.25, 0.125].map(|v| _mm256_set1_ps(v));
    for i in 0..n {
        let off = (i & 63) * 16;
        let x = [
            _mm256_loadu_ps(x.as_ptr().add(off)),
            _mm256_loadu_ps(x.as_ptr().add(off + 8)),
        ];
        for k in 0..8 {
            a[k] = if FUSED {
                _mm256_fmadd_ps(w[k / 2], x[k % 2], a[k])
            } else {
                _mm256_add_ps(a[k], _mm256_mul_ps(w[k / 2], x[k % 2]))
            };
        }
    }
    a.iter().map(|v| combine(*v)).sum()
}

/// Median seconds of one call, over 15 rounds of `reps` calls.
fn median(reps: usize, f: &mut dyn FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..15)
        .map(|_| {
            let s = Instant::now();
            for _ in 0..reps {
                f();
            }
            s.elapsed().as_secs_f64() / reps as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[7]
}

fn main() {
    assert!(is_x86_feature_detected!("avx") && is_x86_feature_detected!("fma"));
    let mut s = 12345u32;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 17;
        s ^= s << 5;
        s as f32 / u32::MAX as f32 - 0.5
    };
    let w: Vec<f32> = (0..N * M).map(|_| rnd()).collect();
    let x: Vec<f32> = (0..N * L).map(|_| rnd()).collect();
    let mut xt = vec![0f32; N * L];
    for r in 0..L {
        for j in 0..N {
            xt[j * L + r] = x[r * N + j];
        }
    }
    let (mut a, mut b) = (vec![0f32; M * L], vec![0f32; M * L]);
    // SAFETY: AVX and FMA are present (asserted above); every index is in bounds by the shapes.
    unsafe {
        lanes(&w, &xt, &mut a);
        rows::<6, 2, false>(&w, &x, &mut b);
    }
    // `lanes` writes output 5g + k of lane r at 80g + 16k + r, which is 16 (5g + k) + r.
    let same = a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits());
    println!("lanes and rows 6x2 give the same bits: {same}");
    assert!(same);
    let layer = (N * M * L / 8) as f64;
    let mut y = vec![0f32; M * L];
    type Kernel = unsafe fn(&[f32], &[f32], &mut [f32]);
    let shapes: [(&str, Kernel, bool, f64); 7] = [
        ("lanes 5 rows x 16 obs (kept)", lanes, true, 1.0),
        ("rows 6 x 2 obs", rows::<6, 2, false>, false, 1.0),
        ("rows 2 x 4 obs", rows::<2, 4, false>, false, 1.0),
        ("rows 3 x 3 obs", rows::<3, 3, false>, false, 15.0 / 16.0),
        ("rows 4 x 3 obs", rows::<4, 3, false>, false, 15.0 / 16.0),
        ("rows 6 x 2 obs, fused", rows::<6, 2, true>, false, 1.0),
        ("rows 2 x 4 obs, fused", rows::<2, 4, true>, false, 1.0),
    ];
    for round in 1..=2 {
        println!("round {round}");
        let xs: Vec<f32> = (0..2048).map(|i| i as f32 * 1e-4).collect();
        let n = 20_000_000;
        for (name, f) in [
            (
                "peak, unfused",
                peak::<false> as unsafe fn(&[f32], usize) -> f32,
            ),
            ("peak, fused", peak::<true>),
        ] {
            // SAFETY: as above.
            let t = median(1, &mut || {
                std::hint::black_box(unsafe { f(&xs, n) });
            });
            println!("  {name:30} {:5.2} G", 8.0 * n as f64 / t / 1e9);
        }
        for (name, k, transposed, share) in shapes {
            let input = if transposed { &xt } else { &x };
            // SAFETY: as above.
            let t = median(200, &mut || unsafe { k(&w, input, &mut y) });
            println!("  {name:30} {:5.2} G", layer * share / t / 1e9);
        }
    }
}
