//! A policy and the inputs to run it on, from one byte string: `u32` policy length `L`
//! (little-endian), `L` bytes of policy file, then f32 values (little-endian) consumed as
//! observation and phase, step after step. Every step must return a decision or an error;
//! the runtime never panics, whatever the weights or inputs. Seeds: `fuzz/seeds/act`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use phaserl_runtime::{Policy, RecurrentState, Workspace};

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
});
