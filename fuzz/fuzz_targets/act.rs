//! A policy and the inputs to run it on, from one byte string: `u32` policy length `L`
//! (little-endian), `L` bytes of policy file, then f32 values (little-endian) consumed as
//! observation and phase, step after step. Every step must return a decision or an error;
//! the runtime never panics, whatever the weights or inputs. Then the whole-width steps go
//! through `act_many` (portable, and AVX where the CPU has it), which must hand over exactly
//! `act`'s decisions, bit for bit, up to the first row `act` refuses, and then `act`'s error.
//! Seeds: `fuzz/seeds/act`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use phaserl_runtime::{Action, Decision, Error, Policy, RecurrentState, Workspace};

fuzz_target!(|data: &[u8]| {
    let Some((len, rest)) = data.split_first_chunk::<4>() else {
        return;
    };
    let len = (u32::from_le_bytes(*len) as usize).min(rest.len());
    let (policy, inputs) = rest.split_at(len);
    let mut ws = Workspace::<512>::new();
    let Ok(p) = Policy::load(policy, &ws) else {
        return;
    };
    let mut state = RecurrentState::<256>::new();
    let width = p.observation_dim();
    let values: Vec<f32> = inputs
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    for step in values.chunks(width + 1).take(64) {
        let (obs, phase) = step.split_at(step.len().saturating_sub(1));
        let phase = phase.first().copied().unwrap_or(0.0);
        if let Ok(d) = p.step(&mut ws, &mut state, obs, phase) {
            assert!(d.outputs.iter().all(|v| v.is_finite()));
        }
        let _ = p.act(&mut ws, obs, phase);
    }
    let (mut rows, mut phases) = (Vec::new(), Vec::new());
    for step in values.chunks_exact(width + 1).take(64) {
        rows.extend_from_slice(&step[..width]);
        phases.push(step[width]);
    }
    let mut scratch = vec![0.0f32; p.batch_scratch_len()];
    let bits = |d: &Decision<'_>| -> (Vec<u32>, Vec<u32>) {
        let action = match d.action {
            Action::Discrete(a) => vec![a as u32],
            Action::Continuous(a) => a.iter().map(|v| v.to_bits()).collect(),
        };
        (d.outputs.iter().map(|v| v.to_bits()).collect(), action)
    };
    let mut check = |seen: Vec<(usize, (Vec<u32>, Vec<u32>))>, result: Result<(), Error>| {
        for (k, (i, got)) in seen.iter().enumerate() {
            assert_eq!(*i, k, "act_many hands rows over in order");
            let want = p.act(&mut ws, &rows[i * width..(i + 1) * width], phases[*i]);
            assert_eq!(Some(got), want.as_ref().ok().map(bits).as_ref());
        }
        match result {
            Ok(()) => assert_eq!(seen.len(), phases.len()),
            Err(e) => {
                let i = seen.len();
                let want = p.act(&mut ws, &rows[i * width..(i + 1) * width], phases[i]);
                assert_eq!(want.err(), Some(e), "act_many's error is act's for row {i}");
            }
        }
    };
    let mut seen = Vec::new();
    let result = p.act_many(&mut scratch, &rows, &phases, |i, d| {
        seen.push((i, bits(&d)))
    });
    check(seen, result);
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        let mut seen = Vec::new();
        // SAFETY: the CPU has AVX, checked above.
        let result = unsafe {
            p.act_many_avx(&mut scratch, &rows, &phases, |i, d| {
                seen.push((i, bits(&d)))
            })
        };
        check(seen, result);
    }
});
