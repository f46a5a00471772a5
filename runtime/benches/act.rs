//! Per-action time of a Hopper-sized actor (11-400-300-3), plain and phase-functioned (k = 4),
//! beside the memory-bound floor: one f32 dot-product sweep over the phase actor's four weight
//! sets that a forward pass reads, with the same kernel. Then the per-step time of recurrent Q
//! policies: the paper's grid-world DRQN (10 inputs, GRU 8, 8 ReLU, 5 outputs) and a wider one
//! (GRU 64, 64 ReLU), each plain and phase-functioned.
//!
//! Run: `cargo bench -p phaserl-runtime --bench act`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use phaserl_export::{
    Activation, DenseSpec, GruSpec, Head, Header, LayerLayout, LayerSpec, Layout, Provenance,
    Variant, encode_to_vec,
};
use phaserl_runtime::{Policy, RecurrentState, Workspace, layers::dot};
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

    // The floor: every weight row the phase actor reads (all four sets of every layer), dotted
    // with an input of the right width by the same kernel, and nothing else.
    let file = q.network().file();
    let rows: Vec<(&[u8], usize)> = file
        .header()
        .layers
        .iter()
        .zip(&file.layout().layers)
        .flat_map(|(spec, l)| {
            let LayerLayout::Dense(l) = l else {
                unreachable!("the bench actor is dense")
            };
            let w = file.array(&l.weights).as_bytes();
            w.chunks_exact(spec.inputs() * 4)
                .map(move |r| (r, spec.inputs()))
        })
        .collect();
    let x = vec![0.5f32; 400];
    group.bench_function("floor_dot_sweep_phase_bytes", |b| {
        b.iter(|| {
            rows.iter()
                .fold(0.0f32, |s, &(r, n)| s + dot(black_box(r), &x[..n]))
        })
    });
    group.finish();
}

criterion_group!(benches, bench, bench_recurrent);
criterion_main!(benches);
