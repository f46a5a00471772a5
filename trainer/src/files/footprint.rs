//! What a policy costs a device: flash (the file), RAM (the runtime's buffers) and the stack
//! depth of one action, so a firmware engineer can check a budget before flashing.

use std::hint::black_box;

use phaserl_runtime::{Policy, SliceWorkspace};
use serde::Serialize;

use crate::{Error, Result};

/// A policy's footprint on the runtime.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Footprint {
    /// Bytes of the policy file, which the runtime reads in place (flash).
    pub flash_bytes: usize,
    /// Of which weights, biases, normalisation and bounds.
    pub payload_bytes: usize,
    /// `N` of the runtime's `Workspace<N>`: values per activation buffer.
    pub workspace_values: usize,
    /// Bytes of the two activation buffers (`Workspace<N>`, `8 N`).
    pub workspace_bytes: usize,
    /// Bytes of the recurrent state (`RecurrentState<H>`, `4 H`; 0 for feed-forward).
    pub recurrent_state_bytes: usize,
    /// Bytes of the phase estimator (`PhaseEstimator`: its parameters and the phase it gave
    /// last; 0 when the policy carries none).
    pub estimator_state_bytes: usize,
    /// Everything the caller must reserve in RAM.
    pub ram_bytes: usize,
    /// Deepest stack one `step` reached, measured on this machine's build by stack painting.
    pub stack_bytes: usize,
    /// Where every figure above was measured: this host's architecture. On-target figures for
    /// Cortex-M come from `firmware/budgets.sh` (the firmware table in docs/firmware.md).
    pub measured_on: &'static str,
    /// How the weights are stored (`f32`, `f16`, `i8`).
    pub weights: &'static str,
}

/// The size of a region painted below the measuring frame; deeper use is reported as an error.
const PAINT: usize = 64 * 1024;
const MARK: u8 = 0xA5;

#[inline(never)]
fn paint() -> usize {
    let mut region = [MARK; PAINT];
    black_box(&mut region);
    region.as_ptr() as usize
}

#[inline(never)]
fn deepest_untouched(low: usize) -> usize {
    // Reads the painted region below this frame: memory of the thread's own stack that the
    // calls before wrote (the paint) and the measured call may have overwritten since. Raw,
    // volatile reads, because no Rust value lives there any more.
    let mut at = low;
    // SAFETY: `[low, low + PAINT)` lies inside this thread's stack (painted by `paint` from
    // the same caller frame), which is mapped and not used by any live value below this frame.
    while at < low + PAINT && unsafe { std::ptr::read_volatile(at as *const u8) } == MARK {
        at += 1;
    }
    at
}

/// The stack bytes that one `step` of `policy` uses below its caller's frame.
fn stack_depth(bytes: &[u8]) -> Result<usize> {
    let bytes = bytes.to_vec();
    let measured = std::thread::Builder::new()
        .stack_size(4 * PAINT)
        .spawn(move || -> Result<usize> {
            let policy = Policy::from_bytes(&bytes)?;
            let mut memory = vec![0.0f32; 2 * policy.required_capacity()];
            let mut state = vec![0.0f32; policy.state_len()];
            let obs = vec![0.5f32; policy.observation_dim()];
            let low = paint();
            let top = low + PAINT;
            {
                let mut ws = SliceWorkspace::new(&mut memory);
                let d = policy.decide(
                    black_box(&mut ws),
                    black_box(&mut state),
                    phaserl_runtime::Observation::Values(black_box(&obs)),
                    black_box(0.7),
                )?;
                black_box(d.outputs);
            }
            let untouched = deepest_untouched(low);
            Ok(top.saturating_sub(untouched))
        })
        .map_err(|e| Error::Thread(format!("cannot start the measuring thread: {e}")))?
        .join()
        .map_err(|_| Error::Thread("the stack measurement failed".into()))??;
    if measured >= PAINT {
        return Err(Error::Usage(format!(
            "one step used more than the {PAINT} bytes painted"
        )));
    }
    Ok(measured)
}

/// The footprint of the policy in `bytes`.
pub fn of(bytes: &[u8]) -> Result<Footprint> {
    let policy = Policy::from_bytes(bytes)?;
    let workspace_values = policy.required_capacity();
    let workspace_bytes = 2 * 4 * workspace_values;
    let recurrent_state_bytes = 4 * policy.state_len();
    let estimator_state_bytes = match policy.estimator()? {
        Some(_) => std::mem::size_of::<phaserl_runtime::PhaseEstimator>(),
        None => 0,
    };
    Ok(Footprint {
        flash_bytes: bytes.len(),
        payload_bytes: policy.file().payload().len(),
        workspace_values,
        workspace_bytes,
        recurrent_state_bytes,
        estimator_state_bytes,
        ram_bytes: workspace_bytes + recurrent_state_bytes + estimator_state_bytes,
        stack_bytes: stack_depth(bytes)?,
        measured_on: std::env::consts::ARCH,
        weights: policy.file().encoding().name(),
    })
}
