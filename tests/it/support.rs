//! Random networks, exported through the trainer, for the cross-crate tests.

use phaserl::export::{Activation, Head, Provenance, Variant};
use phaserl::trainer::files::policy_file::{self, PolicyMeta};
use phaserl::trainer::nn::{Mlp, ObsNorm, RecurrentNet};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

pub const TAU: f32 = std::f32::consts::TAU;

pub fn rng(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Every variant, with `k` in {4, 5, 8} for `phase`.
pub fn variants() -> Vec<Variant> {
    vec![
        Variant::NoPhase,
        Variant::InputPhase,
        Variant::InputSinCos,
        Variant::Functioned { control_points: 4 },
        Variant::Functioned { control_points: 5 },
        Variant::Functioned { control_points: 8 },
    ]
}

/// A random network of `widths`, ReLU hidden layers, linear (Q) or tanh (actor) output,
/// optionally with a random observation normalisation, and its policy-file bytes.
pub fn random_policy(
    variant: Variant,
    widths: &[usize],
    head: Head,
    norm: bool,
    seed: u64,
) -> (Mlp<f32>, Vec<u8>) {
    let mut r = rng(seed);
    let mut acts = vec![Activation::Relu; widths.len() - 2];
    acts.push(if head == Head::Actor {
        Activation::Tanh
    } else {
        Activation::Linear
    });
    let mut mlp = Mlp::<f32>::new(variant, widths, &acts, &mut r).unwrap();
    if norm {
        let mean = (0..widths[0])
            .map(|_| r.random_range(-1.0f32..1.0))
            .collect();
        let std = (0..widths[0])
            .map(|_| r.random_range(0.2f32..3.0))
            .collect();
        mlp = mlp.with_norm(ObsNorm { mean, std });
    }
    let out = widths[widths.len() - 1];
    let low: Vec<f32> = (0..out).map(|i| -1.0 - i as f32 * 0.25).collect();
    let high: Vec<f32> = (0..out).map(|i| 1.0 + i as f32 * 0.5).collect();
    let meta = PolicyMeta {
        head,
        action_bounds: (head == Head::Actor).then_some((low.as_slice(), high.as_slice())),
        estimator: None,
        provenance: provenance("test", "init", seed),
    };
    let bytes = policy_file::encode(&mlp, &meta).unwrap();
    (mlp, bytes)
}

/// The policy-file bytes of a recurrent Q network (no action bounds, no estimator).
pub fn recurrent_policy_bytes(net: &RecurrentNet<f32>) -> Vec<u8> {
    let meta = PolicyMeta {
        head: Head::QValues,
        action_bounds: None,
        estimator: None,
        provenance: provenance("test", "drqn", 0),
    };
    policy_file::encode_recurrent(net, &meta).unwrap()
}

/// Phases that exercise the spline: knots of `k`, 0, 2pi, negative and large values, and a
/// spread of random ones; `n` in all.
pub fn test_phases(k: usize, n: usize, seed: u64) -> Vec<f32> {
    let mut p = vec![
        0.0,
        TAU,
        -TAU,
        2.0 * TAU,
        1e4,
        -1e5,
        123_456.7,
        -0.0,
        1e-7,
        -1e-7,
    ];
    for j in -(k as i32)..=(2 * k as i32) {
        p.push(TAU * j as f32 / k as f32);
    }
    let mut r = rng(seed);
    while p.len() < n {
        p.push(r.random_range(-50.0f32..50.0));
    }
    p
}

/// The provenance of a test policy: untrained, made by this test suite.
pub fn provenance(
    environment: &'static str,
    algorithm: &'static str,
    seed: u64,
) -> Provenance<'static> {
    Provenance {
        environment,
        algorithm,
        seed,
        training_steps: 0,
        trainer_version: "test",
    }
}
