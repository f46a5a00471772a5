//! Recurrent policies: over whole episodes of random phases and observations, the runtime's
//! step-by-step GRU policy matches the trainer's sequence forward pass at every step, with
//! identical greedy actions.

use crate::support::*;
use phaserl::export::Activation;
use phaserl::runtime::{Action, Error, Policy, RecurrentState, Workspace};
use phaserl::trainer::nn::{Par, RecurrentNet};
use rand::RngExt;

fn argmax(v: &[f32]) -> usize {
    (0..v.len()).fold(0, |m, i| if v[i] > v[m] { i } else { m })
}

#[test]
fn runtime_steps_match_the_trainer_sequence_forward() {
    for (vi, variant) in variants().into_iter().enumerate() {
        let mut r = rng(700 + vi as u64);
        let (obs_dim, hidden) = (10, 8);
        let net = RecurrentNet::<f32>::new(
            variant,
            obs_dim,
            hidden,
            &[8, 5],
            &[Activation::Relu, Activation::Linear],
            &mut r,
        )
        .unwrap();
        let bytes = recurrent_policy_bytes(&net);
        let policy = Policy::from_bytes(&bytes).unwrap();
        assert!(policy.is_recurrent());
        let (batch, steps) = (3, 300);
        let k = variant.control_points().max(4);
        let obs: Vec<Vec<f32>> = (0..steps)
            .map(|_| {
                (0..batch * obs_dim)
                    .map(|_| r.random_range(-1.0f32..1.0))
                    .collect()
            })
            .collect();
        let phases: Vec<Vec<f32>> = (0..steps)
            .map(|t| {
                (0..batch)
                    .map(|s| {
                        if (t + s) % 7 == 0 {
                            TAU * (t % k) as f32 / k as f32
                        } else {
                            r.random_range(-20.0f32..20.0)
                        }
                    })
                    .collect()
            })
            .collect();
        let trainer = net
            .forward_sequence(&obs, &phases, batch, Par::Seq)
            .unwrap();
        let mut worst = 0.0f32;
        for s in 0..batch {
            let mut ws = Workspace::<64>::new();
            let mut state = RecurrentState::<8>::new();
            for t in 0..steps {
                let d = policy
                    .step(
                        &mut ws,
                        &mut state,
                        &obs[t][s * obs_dim..(s + 1) * obs_dim],
                        phases[t][s],
                    )
                    .unwrap();
                let want = &trainer[t][s * 5..(s + 1) * 5];
                let scale = want.iter().fold(0.05f32, |m, v| m.max(v.abs()));
                let err = d
                    .outputs
                    .iter()
                    .zip(want)
                    .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()))
                    / scale;
                worst = worst.max(err);
                assert!(
                    err <= 1e-5,
                    "{variant:?} sequence {s} step {t}: relative error {err}"
                );
                assert_eq!(
                    d.action,
                    Action::Discrete(argmax(want)),
                    "{variant:?} step {t}: greedy actions differ"
                );
            }
        }
        eprintln!("{variant:?}: {batch} x {steps} steps, worst relative error {worst:e}");
    }
}

#[test]
fn a_recurrent_policy_needs_a_state_big_enough() {
    let mut r = rng(9);
    let net = RecurrentNet::<f32>::new(
        phaserl::export::Variant::NoPhase,
        4,
        6,
        &[3],
        &[Activation::Linear],
        &mut r,
    )
    .unwrap();
    let bytes = recurrent_policy_bytes(&net);
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    assert_eq!(
        policy.act(&mut ws, &[0.0; 4], 0.0).unwrap_err(),
        Error::StateCapacity {
            needed: 6,
            capacity: 0
        }
    );
    let mut small = RecurrentState::<5>::new();
    assert_eq!(
        policy
            .step(&mut ws, &mut small, &[0.0; 4], 0.0)
            .unwrap_err(),
        Error::StateCapacity {
            needed: 6,
            capacity: 5
        }
    );
    // The workspace must hold the GRU's joined input and two gates: 3 * 6 + 4 = 22.
    let mut narrow = Workspace::<21>::new();
    let mut state = RecurrentState::<6>::new();
    assert_eq!(
        policy
            .step(&mut narrow, &mut state, &[0.0; 4], 0.0)
            .unwrap_err(),
        Error::Capacity {
            needed: 22,
            capacity: 21
        }
    );
    // The state carries memory: the same input gives a new output once the state has moved.
    let first = policy
        .step(&mut ws, &mut state, &[1.0; 4], 0.0)
        .unwrap()
        .outputs
        .to_vec();
    let second = policy
        .step(&mut ws, &mut state, &[1.0; 4], 0.0)
        .unwrap()
        .outputs
        .to_vec();
    assert_ne!(first, second);
    state.reset();
    assert_eq!(
        policy
            .step(&mut ws, &mut state, &[1.0; 4], 0.0)
            .unwrap()
            .outputs,
        &first[..]
    );
}
