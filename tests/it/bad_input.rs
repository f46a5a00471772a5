//! Bad input never panics: over 100,000 mutated, truncated and random byte strings the loader
//! returns errors (or a policy, for a mutation that happens to be valid), and the policies
//! answer NaN, infinite and huge observations and phases with values or typed errors.

use crate::support::*;
use phaserl::export::{Head, Variant, WeightEncoding};
use phaserl::runtime::{Error, Policy, RecurrentState, Workspace};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::sync::OnceLock;

fn seeds() -> &'static Vec<Vec<u8>> {
    static SEEDS: OnceLock<Vec<Vec<u8>>> = OnceLock::new();
    SEEDS.get_or_init(|| {
        vec![
            random_policy(
                Variant::Functioned { control_points: 4 },
                &[6, 5, 3],
                Head::QValues,
                true,
                1,
            )
            .1,
            random_policy(Variant::InputSinCos, &[4, 7, 2], Head::Actor, true, 2).1,
            random_policy(Variant::NoPhase, &[3, 2], Head::QValues, false, 3).1,
            recurrent_policy(),
            phaserl_trainer::files::phase_table::tabulate(
                &random_policy(
                    Variant::Functioned { control_points: 4 },
                    &[5, 6, 2],
                    Head::Actor,
                    false,
                    4,
                )
                .1,
                12,
                phaserl::export::Interpolation::Linear,
            )
            .unwrap(),
            // Version 4: f16 and i8 weights, so mutations reach the encoded arrays and scales.
            phaserl_trainer::files::policy_file::reencode(&recurrent_policy(), WeightEncoding::F16)
                .unwrap(),
            phaserl_trainer::files::policy_file::reencode(
                &random_policy(
                    Variant::Functioned { control_points: 4 },
                    &[5, 9, 2],
                    Head::Actor,
                    true,
                    5,
                )
                .1,
                WeightEncoding::I8,
            )
            .unwrap(),
        ]
    })
}

fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
    if bytes.len() >= 4 {
        let n = bytes.len() - 4;
        let crc = crc32fast_hash(&bytes[..n]);
        bytes[n..].copy_from_slice(&crc.to_le_bytes());
    }
    bytes
}

/// CRC-32 (IEEE), bit by bit: an independent implementation, to re-sign mutated files.
fn crc32fast_hash(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0xEDB8_8320
            } else {
                crc >> 1
            };
        }
    }
    !crc
}

/// A small recurrent policy: a phase-functioned GRU then a dense layer.
fn recurrent_policy() -> Vec<u8> {
    use phaserl::export::Activation;
    use phaserl::trainer::nn::RecurrentNet;
    let net = RecurrentNet::<f32>::new(
        Variant::Functioned { control_points: 4 },
        3,
        4,
        &[2],
        &[Activation::Linear],
        &mut rng(4),
    )
    .unwrap();
    recurrent_policy_bytes(&net)
}

/// Loads `bytes`; when it loads, steps it twice on a fixed observation. Must never panic.
fn exercise(bytes: &[u8]) -> bool {
    let mut ws = Workspace::<64>::new();
    let mut state = RecurrentState::<64>::new();
    match Policy::load(bytes, &ws) {
        Ok(p) => {
            let obs = vec![0.5f32; p.observation_dim()];
            let _ = p.act(&mut ws, &obs, 1.0);
            let _ = p.step(&mut ws, &mut state, &obs, 1.0);
            let _ = p.step(&mut ws, &mut state, &obs, 2.0);
            true
        }
        Err(_) => false,
    }
}

#[derive(Debug, Clone)]
enum Mutation {
    Flip { at: usize, bit: u8 },
    Set { at: usize, value: u8 },
    Truncate { len: usize },
    Splice { at: usize, junk: Vec<u8> },
}

fn mutations() -> impl Strategy<Value = (usize, Vec<Mutation>, bool)> {
    let m = prop_oneof![
        (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        (any::<usize>(), any::<u8>()).prop_map(|(at, value)| Mutation::Set { at, value }),
        any::<usize>().prop_map(|len| Mutation::Truncate { len }),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 0..16)
        )
            .prop_map(|(at, junk)| Mutation::Splice { at, junk }),
    ];
    (
        0usize..seeds().len(),
        proptest::collection::vec(m, 1..4),
        any::<bool>(),
    )
}

fn apply(mut b: Vec<u8>, ms: &[Mutation]) -> Vec<u8> {
    for m in ms {
        if b.is_empty() {
            break;
        }
        match m {
            Mutation::Flip { at, bit } => {
                let i = at % b.len();
                b[i] ^= 1 << bit;
            }
            Mutation::Set { at, value } => {
                let i = at % b.len();
                b[i] = *value;
            }
            Mutation::Truncate { len } => b.truncate(len % b.len()),
            Mutation::Splice { at, junk } => {
                let i = at % b.len();
                b.splice(i..i, junk.iter().copied());
            }
        }
    }
    b
}

#[test]
fn mutated_and_random_bytes_never_panic() {
    let mut runner = TestRunner::new(Config {
        cases: 60_000,
        failure_persistence: None,
        ..Config::default()
    });
    let loaded = std::cell::Cell::new(0usize);
    runner
        .run(&mutations(), |(which, ms, resign)| {
            let mut b = apply(seeds()[which].clone(), &ms);
            if resign {
                // Re-sign, so the mutation reaches the header and value checks behind the CRC.
                b = with_crc(b);
            }
            if exercise(&b) {
                loaded.set(loaded.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    let mut runner = TestRunner::new(Config {
        cases: 40_000,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(&proptest::collection::vec(any::<u8>(), 0..300), |mut b| {
            // Half of the random strings get a valid preamble (a version this reader reads: 2,
            // 3 or 4, and zero flags), so parsing goes past the magic and the version.
            if b.len() > 8 && b[0] & 1 == 0 {
                let version = 2 + u16::from(b[1] % 3);
                b[..4].copy_from_slice(b"PHRL");
                b[4..6].copy_from_slice(&version.to_le_bytes());
                b[6..8].copy_from_slice(&[0, 0]);
            }
            let b = with_crc(b);
            exercise(&b);
            Ok(())
        })
        .unwrap();
    // Some re-signed mutations (of weights, say) are valid files: the loader must accept them.
    eprintln!("{} of 60,000 mutated files loaded", loaded.get());
    assert!(
        loaded.get() > 0,
        "no mutated file loaded: the mutations never left the file valid"
    );
}

#[test]
fn unsigned_mutations_are_caught_by_the_checksum() {
    let good = &seeds()[0];
    for i in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[i] ^= 1 << bit;
            let ws = Workspace::<64>::new();
            assert!(
                Policy::load(&b, &ws).is_err(),
                "flip at byte {i} bit {bit} was accepted"
            );
        }
    }
}

fn wild_f32() -> impl Strategy<Value = f32> {
    prop_oneof![
        Just(f32::NAN),
        Just(f32::INFINITY),
        Just(f32::NEG_INFINITY),
        Just(f32::MAX),
        Just(f32::MIN),
        Just(f32::MIN_POSITIVE),
        Just(-0.0f32),
        any::<f32>(),
        -1e6f32..1e6,
    ]
}

#[test]
fn wild_observations_and_phases_never_panic() {
    let policies: Vec<Policy<'static>> = seeds()
        .iter()
        .map(|b| Policy::from_bytes(b).unwrap())
        .collect();
    let mut runner = TestRunner::new(Config {
        cases: 20_000,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        .run(
            &(
                0usize..seeds().len(),
                proptest::collection::vec(wild_f32(), 0..9),
                wild_f32(),
            ),
            |(which, obs, phase)| {
                let p = &policies[which];
                let mut ws = Workspace::<64>::new();
                let mut state = RecurrentState::<64>::new();
                match p.step(&mut ws, &mut state, &obs, phase) {
                    Ok(d) => {
                        prop_assert!(obs.iter().all(|v| v.is_finite()) && phase.is_finite());
                        prop_assert!(d.outputs.iter().all(|v| v.is_finite()));
                    }
                    Err(Error::NonFinitePhase) => prop_assert!(!phase.is_finite()),
                    Err(Error::NonFiniteObservation { index }) => {
                        prop_assert!(!obs[index].is_finite())
                    }
                    Err(Error::ObservationLength { expected, got }) => {
                        prop_assert_ne!(expected, got)
                    }
                    Err(Error::NonFiniteOutput) => prop_assert!(obs.iter().any(|v| v.abs() > 1e30)),
                    Err(e) => prop_assert!(false, "unexpected error {e}"),
                }
                Ok(())
            },
        )
        .unwrap();
}

#[test]
fn too_wide_for_the_workspace_is_a_capacity_error() {
    let (_, bytes) = random_policy(Variant::NoPhase, &[4, 100, 2], Head::QValues, false, 9);
    let ws = Workspace::<64>::new();
    assert_eq!(
        Policy::load(&bytes, &ws).unwrap_err(),
        Error::Capacity {
            needed: 100,
            capacity: 64
        }
    );
    let p = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    assert!(matches!(
        p.act(&mut ws, &[0.0; 4], 0.0),
        Err(Error::Capacity { .. })
    ));
}

/// The reader promises version 2 files (dense and GRU layers, no tables, f32 weights): a file
/// written today without a table, relabelled version 2, loads and acts the same.
#[test]
fn a_version_2_file_loads() {
    let v3 = &seeds()[0];
    assert_eq!(u16::from_le_bytes([v3[4], v3[5]]), 3);
    let mut v2 = v3.clone();
    v2[4..6].copy_from_slice(&2u16.to_le_bytes());
    let v2 = with_crc(v2);
    let ws = Workspace::<64>::new();
    let p = Policy::load(&v2, &ws).unwrap();
    assert_eq!(p.file().version(), 2);
    let q = Policy::load(v3, &ws).unwrap();
    let obs = [0.25f32, -1.0, 0.5, 2.0, 0.0, 1.0];
    let (mut a, mut b) = (Workspace::<64>::new(), Workspace::<64>::new());
    assert_eq!(
        p.act(&mut a, &obs, 1.0).unwrap().outputs,
        q.act(&mut b, &obs, 1.0).unwrap().outputs
    );
}
