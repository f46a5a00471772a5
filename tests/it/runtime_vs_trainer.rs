//! The trainer's batched forward pass and the runtime's forward pass over the exported file agree
//! to 1e-5 relative, and give identical greedy actions.

use crate::support::*;
use phaserl::export::Head;
use phaserl::runtime::{Action, Policy, Workspace};
use phaserl::trainer::nn::MlpCache;
use phaserl::trainer::nn::Par;

fn argmax(v: &[f32]) -> usize {
    let mut best = 0;
    for (i, &x) in v.iter().enumerate() {
        if x > v[best] {
            best = i;
        }
    }
    best
}

/// Largest difference between the two output vectors, relative to the largest output. The scale
/// is floored at 0.05: for outputs near zero (a tanh of a sum that nearly cancels) a relative
/// error measures only f32 cancellation, so those are held to 5e-7 absolute instead.
fn relative_error(a: &[f32], b: &[f32]) -> f32 {
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(0.05);
    a.iter()
        .zip(b)
        .fold(0.0f32, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

fn compare(widths: &[usize], head: Head, norm: bool, phases_per_net: usize, seed: u64) {
    for (vi, variant) in variants().into_iter().enumerate() {
        let seed = seed + vi as u64;
        let (mlp, bytes) = random_policy(variant, widths, head, norm, seed);
        let phases = test_phases(variant.control_points().max(4), phases_per_net, seed);
        let batch = phases.len();
        let mut r = rng(seed ^ 0x5eed);
        let obs: Vec<f32> = (0..batch * widths[0])
            .map(|_| rand::RngExt::random_range(&mut r, -2.0f32..2.0))
            .collect();

        let mut cache = MlpCache::default();
        let trainer_out = mlp
            .forward(&obs, &phases, batch, &mut cache, Par::Seq)
            .unwrap()
            .to_vec();

        let mut ws = Box::new(Workspace::<512>::new());
        let policy = Policy::load(&bytes, &*ws).unwrap();
        let out_dim = mlp.output_dim();
        let mut worst = 0.0f32;
        for (s, &p) in phases.iter().enumerate() {
            let o = &obs[s * widths[0]..(s + 1) * widths[0]];
            let t = &trainer_out[s * out_dim..(s + 1) * out_dim];
            let d = policy.act(&mut *ws, o, p).unwrap();
            let err = relative_error(d.outputs, t);
            worst = worst.max(err);
            assert!(
                err <= 1e-5,
                "{variant:?} {widths:?} phase {p}: relative error {err}\nruntime {:?}\ntrainer {t:?}",
                d.outputs
            );
            match d.action {
                Action::Discrete(a) => {
                    assert_eq!(a, argmax(t), "{variant:?} phase {p}: greedy actions differ")
                }
                Action::Continuous(a) => {
                    assert_eq!(a.len(), out_dim);
                    assert!(a.iter().all(|v| v.is_finite()));
                }
            }
        }
        eprintln!(
            "{variant:?} {widths:?} {head:?} norm={norm}: {batch} phases, worst relative error {worst:e}"
        );
    }
}

#[test]
fn grid_world_q_networks() {
    compare(&[30, 8, 8, 5], Head::QValues, false, 3000, 1);
}

#[test]
fn large_q_networks_with_normalisation() {
    compare(&[17, 400, 300, 6], Head::QValues, true, 2000, 20);
}

#[test]
fn hopper_sized_actors() {
    compare(&[11, 400, 300, 3], Head::Actor, true, 2000, 40);
}

#[test]
fn odd_widths() {
    compare(&[13, 37, 9, 2], Head::QValues, true, 2000, 60);
}
