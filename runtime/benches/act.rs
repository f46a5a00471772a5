//! Per-action time of a Hopper-sized actor (11-400-300-3): plain, phase-functioned (k = 4) and
//! as a 50-sample nearest phase table, beside the streaming floor: the fastest pure read of
//! the phase actor's weight bytes (every byte a forward pass reads) that this machine can do,
//! an XOR of 64-bit words into 32 independent accumulators, compiled for the host's widest
//! vectors (AVX2 where it has them). Then the per-step time of recurrent Q policies: the
//! paper's grid-world DRQN (10 inputs, GRU 8, 8 ReLU, 5 outputs) and a wider one (GRU 64,
//! 64 ReLU), each plain and phase-functioned.
//!
//! Run: `cargo bench -p phaserl-runtime --bench act`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use phaserl_export::layout::Layout;
use phaserl_export::{
    Activation, DenseSpec, GruSpec, Head, Header, Interpolation, LayerSpec, Provenance, Variant,
    encode_to_vec,
};
use phaserl_runtime::{Policy, RecurrentState, Workspace};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

const WIDTHS: [u32; 4] = [11, 400, 300, 3];

/// A header for the bench's policies (no normalisation, no estimator).
fn bench_header(
    variant: Variant,
    head: Head,
    observation_dim: u32,
    layers: heapless::Vec<LayerSpec, 16>,
) -> Header<'static> {
    Header {
        variant,
        head,
        observation_dim,
        observation_norm: false,
        layers,
        estimator: None,
        provenance: Provenance {
            environment: "bench",
            algorithm: "init",
            seed: 0,
            training_steps: 0,
            trainer_version: "bench",
        },
    }
}

fn actor(variant: Variant) -> Vec<u8> {
    let mut layers = heapless::Vec::new();
    for (i, pair) in WIDTHS.windows(2).enumerate() {
        let activation = if i == 2 {
            Activation::Tanh
        } else {
            Activation::Relu
        };
        layers
            .push(LayerSpec::Dense(DenseSpec {
                inputs: pair[0],
                outputs: pair[1],
                activation,
            }))
            .unwrap();
    }
    let header = bench_header(variant, Head::Actor, WIDTHS[0], layers);
    let layout = Layout::of(&header).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let mut payload: Vec<f32> = (0..layout.len)
        .map(|_| rng.random_range(-0.05f32..0.05))
        .collect();
    payload[layout.action_low.clone().unwrap()].fill(-1.0);
    payload[layout.action_high.clone().unwrap()].fill(1.0);
    encode_to_vec(&header, &payload).unwrap()
}

/// A recurrent Q policy: `obs` inputs, a GRU of `hidden`, a ReLU layer of `hidden`, 5 outputs.
fn recurrent(variant: Variant, obs: u32, hidden: u32) -> Vec<u8> {
    let mut layers = heapless::Vec::new();
    let gru = GruSpec {
        inputs: obs + variant.extra_inputs() as u32,
        hidden,
    };
    let dense = |inputs, outputs, activation| {
        LayerSpec::Dense(DenseSpec {
            inputs,
            outputs,
            activation,
        })
    };
    layers.push(LayerSpec::Gru(gru)).unwrap();
    layers
        .push(dense(hidden, hidden, Activation::Relu))
        .unwrap();
    layers.push(dense(hidden, 5, Activation::Linear)).unwrap();
    let header = bench_header(variant, Head::QValues, obs, layers);
    let layout = Layout::of(&header).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
    let payload: Vec<f32> = (0..layout.len)
        .map(|_| rng.random_range(-0.3f32..0.3))
        .collect();
    encode_to_vec(&header, &payload).unwrap()
}

fn bench_recurrent(c: &mut Criterion) {
    let obs: Vec<f32> = (0..10).map(|i| (i as f32 * 0.7).sin()).collect();
    let mut ws = Box::new(Workspace::<256>::new());
    let mut state = RecurrentState::<64>::new();
    let mut group = c.benchmark_group("recurrent_q_step");
    for hidden in [8, 64] {
        for (name, variant) in [
            ("plain", Variant::NoPhase),
            ("phase_k4", Variant::Functioned { control_points: 4 }),
        ] {
            let bytes = recurrent(variant, 10, hidden);
            let p = Policy::load(&bytes, &*ws).unwrap();
            let mut t = 0.0f32;
            group.bench_function(format!("gru{hidden}_{name}"), |b| {
                b.iter(|| {
                    t += 0.01;
                    p.step(&mut *ws, &mut state, black_box(&obs), black_box(t))
                        .unwrap()
                        .outputs[0]
                })
            });
        }
    }
    group.finish();
}

fn bench(c: &mut Criterion) {
    let obs: Vec<f32> = (0..11).map(|i| (i as f32 * 0.7).sin()).collect();
    let plain = actor(Variant::NoPhase);
    let phase = actor(Variant::Functioned { control_points: 4 });
    let mut ws = Box::new(Workspace::<512>::new());
    let table = actor(Variant::Table {
        samples: 50,
        interpolation: Interpolation::Nearest,
    });
    let mut group = c.benchmark_group("hopper_actor_11_400_300_3");

    let p = Policy::load(&plain, &*ws).unwrap();
    group.bench_function("plain", |b| {
        b.iter(|| {
            p.act(&mut *ws, black_box(&obs), black_box(1.0))
                .unwrap()
                .outputs[0]
        })
    });
    let q = Policy::load(&phase, &*ws).unwrap();
    let mut t = 0.0f32;
    group.bench_function("phase_k4", |b| {
        b.iter(|| {
            t += 0.01;
            q.act(&mut *ws, black_box(&obs), black_box(t))
                .unwrap()
                .outputs[0]
        })
    });

    let r = Policy::load(&table, &*ws).unwrap();
    group.bench_function("table50_nearest", |b| {
        b.iter(|| {
            t += 0.01;
            r.act(&mut *ws, black_box(&obs), black_box(t))
                .unwrap()
                .outputs[0]
        })
    });

    // The floor: the phase actor's weight bytes, read as fast as this machine reads memory.
    let words: Vec<u64> = q
        .file()
        .payload()
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    group.bench_function("floor_stream_phase_bytes", |b| {
        b.iter(|| stream(black_box(&words)))
    });
    group.finish();
}

/// XOR of every word into 32 accumulators: a pure read with no dependency between loads.
#[inline(always)]
fn xor_words(words: &[u64]) -> u64 {
    let mut acc = [0u64; 32];
    for c in words.chunks_exact(32) {
        for j in 0..32 {
            acc[j] ^= c[j];
        }
    }
    acc.iter().fold(0, |s, v| s ^ v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn xor_words_avx2(words: &[u64]) -> u64 {
    xor_words(words)
}

/// [`xor_words`] compiled for AVX2 when the host has it.
fn stream(words: &[u64]) -> u64 {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the host has AVX2 (checked just above).
        return unsafe { xor_words_avx2(words) };
    }
    xor_words(words)
}

/// `act_many` over 4096 rows of the plain and phase actors (random phases, sorted as
/// `act_batch` sorts them, so that each pass's rows share their weight sets), portable and,
/// where the host has it, compiled for AVX: rows per second is 4096 over the time shown.
fn bench_batch(c: &mut Criterion) {
    const ROWS: usize = 4096;
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let obs: Vec<f32> = (0..ROWS * 11)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    let mut phases: Vec<f32> = (0..ROWS)
        .map(|_| rng.random_range(0.0f32..std::f32::consts::TAU))
        .collect();
    phases.sort_by(f32::total_cmp);
    let mut group = c.benchmark_group("act_many_4096_rows");
    group.sample_size(10);
    for (name, variant) in [
        ("plain", Variant::NoPhase),
        ("phase_k4", Variant::Functioned { control_points: 4 }),
    ] {
        let bytes = actor(variant);
        let p = Policy::from_bytes(&bytes).unwrap();
        let mut scratch = vec![0.0f32; p.batch_scratch_len()];
        let mut sum = 0.0f32;
        group.bench_function(format!("{name}_portable"), |b| {
            b.iter(|| {
                p.act_many(&mut scratch, black_box(&obs), black_box(&phases), |_, d| {
                    sum += d.outputs[0]
                })
                .unwrap()
            })
        });
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx") {
            group.bench_function(format!("{name}_avx"), |b| {
                b.iter(|| {
                    // SAFETY: the host has AVX (checked just above).
                    unsafe {
                        p.act_many_avx(&mut scratch, black_box(&obs), black_box(&phases), |_, d| {
                            sum += d.outputs[0]
                        })
                    }
                    .unwrap()
                })
            });
        }
        black_box(sum);
    }
    group.finish();
}

criterion_group!(benches, bench, bench_recurrent, bench_batch);
criterion_main!(benches);
