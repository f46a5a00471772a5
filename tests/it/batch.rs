//! `Policy::act_many` gives every row exactly `act`'s bits: every variant, plain and phase
//! layers, phase tables, f16 and i8 weights, widths that are and are not multiples of the
//! kernels' eight inputs and four outputs, batches that do and do not fill the last pass, rows
//! in any phase order, the AVX build beside the portable one, and `act`'s error for the first
//! row that has one.

use crate::support::*;
use phaserl::export::{Head, Interpolation, Variant, WeightEncoding};
use phaserl::runtime::{Action, Decision, Error, Policy, Workspace};
use phaserl::trainer::files::{phase_table, policy_file};
use rand::RngExt;

/// A decision's outputs and action, as bits.
type Bits = (Vec<u32>, Vec<u32>);

/// One run of `act_many`: the rows it handed over, with their bits, and how it ended.
type Run = (Vec<(usize, Bits)>, Result<(), Error>);

/// A decision's outputs and action as bits.
fn bits(d: &Decision<'_>) -> Bits {
    let action = match d.action {
        Action::Discrete(a) => vec![a as u32],
        Action::Continuous(a) => a.iter().map(|v| v.to_bits()).collect(),
    };
    (d.outputs.iter().map(|v| v.to_bits()).collect(), action)
}

/// Every row's decision from `act_many` (portable, then AVX where the CPU has it), or the
/// error and the rows seen before it.
fn many(policy: &Policy<'_>, obs: &[f32], phases: &[f32]) -> Vec<Run> {
    let mut scratch = vec![0.0f32; policy.batch_scratch_len()];
    let mut runs = Vec::new();
    let mut seen = Vec::new();
    let r = policy.act_many(&mut scratch, obs, phases, |i, d| seen.push((i, bits(&d))));
    runs.push((seen, r));
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        let mut seen = Vec::new();
        // SAFETY: the CPU has AVX, checked above.
        let r = unsafe {
            policy.act_many_avx(&mut scratch, obs, phases, |i, d| seen.push((i, bits(&d))))
        };
        runs.push((seen, r));
    }
    runs
}

/// `rows` random observations at phases near one another (sharing weight sets) and anywhere,
/// through `act_many` against `act` on each row.
fn same_bits_as_act(bytes: &[u8], rows: usize, seed: u64) {
    let policy = Policy::from_bytes(bytes).unwrap();
    let d = policy.observation_dim();
    let mut r = rng(seed);
    let mut single = Workspace::<64>::new();
    for round in 0..4 {
        let obs: Vec<f32> = (0..rows * d)
            .map(|_| r.random_range(-3.0f32..3.0))
            .collect();
        let base = r.random_range(0.0f32..TAU);
        let phases: Vec<f32> = (0..rows)
            .map(|i| {
                if round % 2 == 0 {
                    base + 1e-3 * i as f32
                } else {
                    r.random_range(-TAU..2.0 * TAU)
                }
            })
            .collect();
        let want: Vec<_> = (0..rows)
            .map(|i| {
                let d = policy
                    .act(&mut single, &obs[i * d..(i + 1) * d], phases[i])
                    .unwrap();
                (i, bits(&d))
            })
            .collect();
        for (run, (seen, result)) in many(&policy, &obs, &phases).into_iter().enumerate() {
            result.unwrap();
            assert_eq!(seen.len(), rows);
            for (got, want) in seen.iter().zip(&want) {
                assert_eq!(
                    got, want,
                    "round {round}, run {run} (1: AVX), row {}",
                    want.0
                );
            }
        }
    }
}

#[test]
fn every_variant_and_encoding_gives_acts_bits() {
    for (v, variant) in variants().into_iter().enumerate() {
        for (widths, head, rows) in [
            (&[11, 40, 30, 3][..], Head::Actor, 37),
            (&[13, 17, 9, 5][..], Head::QValues, Policy::BATCH_ROWS),
            (&[8, 16, 2][..], Head::Actor, 5),
            (&[3, 4][..], Head::QValues, 2 * Policy::BATCH_ROWS + 1),
        ] {
            let seed = 100 + v as u64;
            let (_, f32s) = random_policy(variant, widths, head, v % 2 == 0, seed);
            same_bits_as_act(&f32s, rows, seed);
            for encoding in [WeightEncoding::F16, WeightEncoding::I8] {
                let bytes = policy_file::reencode(&f32s, encoding).unwrap();
                same_bits_as_act(&bytes, rows, seed);
            }
        }
    }
}

#[test]
fn phase_tables_give_acts_bits() {
    let (_, bytes) = random_policy(
        Variant::Functioned { control_points: 5 },
        &[11, 40, 30, 3],
        Head::Actor,
        true,
        7,
    );
    for interpolation in [Interpolation::Nearest, Interpolation::Linear] {
        let table = phase_table::tabulate(&bytes, 16, interpolation).unwrap();
        same_bits_as_act(&table, 40, 8);
    }
}

#[test]
fn the_first_bad_row_gives_acts_error_after_the_rows_before_it() {
    let (_, bytes) = random_policy(
        Variant::Functioned { control_points: 4 },
        &[6, 10, 2],
        Head::Actor,
        false,
        3,
    );
    let policy = Policy::from_bytes(&bytes).unwrap();
    let rows = 2 * Policy::BATCH_ROWS + 3;
    let mut obs = vec![0.5f32; rows * 6];
    let mut phases = vec![1.0f32; rows];
    // Row 20: a NaN observation; row 25 (later, in the same pass): an infinite phase.
    obs[20 * 6 + 1] = f32::NAN;
    phases[25] = f32::INFINITY;
    for (seen, result) in many(&policy, &obs, &phases) {
        assert_eq!(result, Err(Error::NonFiniteObservation { index: 1 }));
        assert_eq!(
            seen.iter().map(|s| s.0).collect::<Vec<_>>(),
            (0..20).collect::<Vec<_>>()
        );
    }
    obs[20 * 6 + 1] = 0.5;
    for (seen, result) in many(&policy, &obs, &phases) {
        assert_eq!(result, Err(Error::NonFinitePhase));
        assert_eq!(seen.len(), 25);
    }
    // An observation that overflows the sums: act's non-finite output, in that row.
    phases[25] = 1.0;
    obs[30 * 6..31 * 6].fill(3e38);
    for (seen, result) in many(&policy, &obs, &phases) {
        assert_eq!(result, Err(Error::NonFiniteOutput));
        assert_eq!(seen.len(), 30);
    }
}

#[test]
fn short_scratch_and_ragged_observations_are_refused() {
    let (_, bytes) = random_policy(Variant::NoPhase, &[6, 10, 2], Head::Actor, false, 3);
    let policy = Policy::from_bytes(&bytes).unwrap();
    let needed = policy.batch_scratch_len();
    let mut small = vec![0.0f32; needed - 1];
    let e = policy
        .act_many(&mut small, &[0.5; 12], &[0.0; 2], |_, _| {})
        .unwrap_err();
    assert_eq!(
        e,
        Error::Capacity {
            needed,
            capacity: needed - 1
        }
    );
    let mut scratch = vec![0.0f32; needed];
    let e = policy
        .act_many(&mut scratch, &[0.5; 13], &[0.0; 2], |_, _| {})
        .unwrap_err();
    assert_eq!(
        e,
        Error::ObservationLength {
            expected: 12,
            got: 13
        }
    );
}
