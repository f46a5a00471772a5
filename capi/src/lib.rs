//! The phaserl runtime behind a C interface (`include/phaserl.h`): a `no_std` static library
//! with no allocator. The caller owns every byte: the policy (flash, a static array) and the
//! memory the handle, the activation buffers and the recurrent state live in, sized by
//! `phaserl_memory_size`. All the math is the runtime's; this crate only moves pointers.
//!
//! Safety contract (the header says the same): pointers are valid for the lengths given, the
//! policy bytes outlive the handle, and one handle is used by one caller at a time.

#![no_std]
#![allow(non_camel_case_types)]

use core::ffi::{c_char, c_int};
use core::mem::{align_of, size_of};

use phaserl_export::Head;

use phaserl_export::log::Log;
use phaserl_runtime::{Action, Error, Observation, PhaseEstimator, Policy, SliceWorkspace, replay};

/// Status codes; the values are the header's.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum phaserl_status {
    /// Success.
    PHASERL_OK = 0,
    /// A required pointer is NULL.
    PHASERL_NULL_ARGUMENT = 1,
    /// Less memory than `phaserl_memory_size()`.
    PHASERL_MEMORY_TOO_SMALL = 2,
    /// An output or action buffer is too short.
    PHASERL_BUFFER_TOO_SMALL = 3,
    /// The policy bytes end early.
    PHASERL_FILE_TRUNCATED = 4,
    /// Not a phaserl policy file.
    PHASERL_FILE_BAD_MAGIC = 5,
    /// A format version this runtime does not read.
    PHASERL_FILE_VERSION = 6,
    /// The CRC-32 does not match: corrupted.
    PHASERL_FILE_CHECKSUM = 7,
    /// Header, shapes or values are invalid.
    PHASERL_FILE_INVALID = 8,
    /// The phase is NaN or infinite.
    PHASERL_NON_FINITE_PHASE = 9,
    /// An observation value is NaN or infinite.
    PHASERL_NON_FINITE_OBSERVATION = 10,
    /// `obs_len` differs from the policy's.
    PHASERL_OBSERVATION_LENGTH = 11,
    /// The network produced a NaN or infinite output.
    PHASERL_NON_FINITE_OUTPUT = 12,
    /// Not an episode log, or its widths differ.
    PHASERL_LOG_INVALID = 13,
    /// The log was recorded with another policy file.
    PHASERL_LOG_OTHER_POLICY = 14,
    /// A step's outputs or action differ from the log.
    PHASERL_REPLAY_MISMATCH = 15,
    /// The policy carries no phase estimator.
    PHASERL_NO_ESTIMATOR = 16,
    /// A recurrent policy where only a feed-forward one will do (`phaserl_act_many`).
    PHASERL_RECURRENT = 17,
    /// Anything else (a future error of the runtime).
    PHASERL_OTHER = 99,
}

use phaserl_status::*;

/// The opaque handle C sees.
pub struct phaserl_policy {
    _private: [u8; 0],
}

/// What lives at the start of the caller's memory; the f32 buffers follow it.
struct Handle {
    policy: Policy<'static>,
    /// The policy's phase estimator, if it carries one.
    estimator: Option<PhaseEstimator>,
    /// Values per activation buffer.
    width: usize,
    /// Recurrent state values.
    state_len: usize,
    /// `2 * width + state_len` floats right after the handle.
    floats: *mut f32,
}

impl Handle {
    fn floats_len(&self) -> usize {
        2 * self.width + self.state_len
    }
}

fn status_of(e: Error) -> phaserl_status {
    use phaserl_export::Error as F;
    match e {
        Error::File(F::Truncated { .. }) => PHASERL_FILE_TRUNCATED,
        Error::File(F::BadMagic) => PHASERL_FILE_BAD_MAGIC,
        Error::File(F::UnsupportedVersion { .. }) => PHASERL_FILE_VERSION,
        Error::File(F::ChecksumMismatch { .. }) => PHASERL_FILE_CHECKSUM,
        Error::File(_)
        | Error::ControlPoints(_)
        | Error::TableSamples(_)
        | Error::WrongHead { .. }
        | Error::Encoding(_) => PHASERL_FILE_INVALID,
        Error::NonFinitePhase => PHASERL_NON_FINITE_PHASE,
        Error::NonFiniteObservation { .. } => PHASERL_NON_FINITE_OBSERVATION,
        Error::ObservationLength { .. } => PHASERL_OBSERVATION_LENGTH,
        Error::NonFiniteOutput => PHASERL_NON_FINITE_OUTPUT,
        Error::Capacity { .. } | Error::StateCapacity { .. } => PHASERL_MEMORY_TOO_SMALL,
        Error::LogShape => PHASERL_LOG_INVALID,
        Error::Estimator => PHASERL_FILE_INVALID,
        Error::LogPolicy { .. } => PHASERL_LOG_OTHER_POLICY,
        _ => PHASERL_OTHER,
    }
}

/// # Safety
/// `ptr` is valid for `len` bytes for `'a` (or `len` is 0).
unsafe fn bytes<'a>(ptr: *const u8, len: usize) -> Option<&'a [u8]> {
    if ptr.is_null() {
        return None;
    }
    // SAFETY: the caller promises `ptr` is valid for `len` bytes.
    Some(unsafe { core::slice::from_raw_parts(ptr, len) })
}

/// Bytes `policy` needs: handle, alignment slack and the f32 buffers.
fn memory_for(policy: &Policy<'_>) -> usize {
    align_of::<Handle>()
        + size_of::<Handle>()
        + size_of::<f32>() * (2 * policy.required_capacity() + policy.state_len())
}

/// See `phaserl.h`.
///
/// # Safety
/// `policy` is valid for `policy_len` bytes; `status` is NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_memory_size(
    policy: *const u8,
    policy_len: usize,
    status: *mut phaserl_status,
) -> usize {
    // SAFETY: forwarded from the caller.
    let (size, s) = match unsafe { bytes(policy, policy_len) } {
        None => (0, PHASERL_NULL_ARGUMENT),
        Some(b) => match Policy::from_bytes(b) {
            Ok(p) => (memory_for(&p), PHASERL_OK),
            Err(e) => (0, status_of(e)),
        },
    };
    if !status.is_null() {
        // SAFETY: non-null and writable by contract.
        unsafe { status.write(s) };
    }
    size
}

/// See `phaserl.h`.
///
/// # Safety
/// `policy` is valid for `policy_len` bytes and outlives the handle; `memory` is valid for
/// `memory_len` writable bytes, not moved or used otherwise while the handle lives; `out` is
/// writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_load(
    policy: *const u8,
    policy_len: usize,
    memory: *mut core::ffi::c_void,
    memory_len: usize,
    out: *mut *mut phaserl_policy,
) -> phaserl_status {
    if memory.is_null() || out.is_null() {
        return PHASERL_NULL_ARGUMENT;
    }
    // SAFETY: the caller keeps the policy bytes alive as long as the handle.
    let Some(b) = (unsafe { bytes::<'static>(policy, policy_len) }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    let policy = match Policy::from_bytes(b) {
        Ok(p) => p,
        Err(e) => return status_of(e),
    };
    if memory_len < memory_for(&policy) {
        return PHASERL_MEMORY_TOO_SMALL;
    }
    let base = memory.cast::<u8>();
    let offset = base.align_offset(align_of::<Handle>());
    if offset >= align_of::<Handle>() {
        return PHASERL_MEMORY_TOO_SMALL;
    }
    let estimator = match policy.estimator() {
        Ok(e) => e,
        Err(e) => return status_of(e),
    };
    let (width, state_len) = (policy.required_capacity(), policy.state_len());
    // SAFETY: `offset + size_of::<Handle>() + 4 * floats` fits in `memory_len` (checked above
    // through `memory_for`); the handle address is aligned, and so are the floats after it
    // (the handle's size is a multiple of its alignment, which is at least f32's).
    unsafe {
        let handle = base.add(offset).cast::<Handle>();
        let floats = handle.add(1).cast::<f32>();
        core::ptr::write_bytes(floats, 0, 2 * width + state_len);
        handle.write(Handle {
            policy,
            estimator,
            width,
            state_len,
            floats,
        });
        out.write(handle.cast::<phaserl_policy>());
    }
    PHASERL_OK
}

/// # Safety
/// `p` is NULL or came from `phaserl_load` and is not in use elsewhere.
unsafe fn handle<'h>(p: *const phaserl_policy) -> Option<&'h Handle> {
    // SAFETY: by contract `p` points to a live, aligned `Handle`.
    unsafe { p.cast::<Handle>().as_ref() }
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_observation_dim(p: *const phaserl_policy) -> usize {
    // SAFETY: forwarded.
    unsafe { handle(p) }.map_or(0, |h| h.policy.observation_dim())
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_output_dim(p: *const phaserl_policy) -> usize {
    // SAFETY: forwarded.
    unsafe { handle(p) }.map_or(0, |h| h.policy.output_dim())
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_is_discrete(p: *const phaserl_policy) -> c_int {
    // SAFETY: forwarded.
    match unsafe { handle(p) } {
        Some(h) => c_int::from(h.policy.head() == Head::QValues),
        None => 0,
    }
}

/// The handle's f32 buffers: the two activation halves, then the recurrent state.
///
/// # Safety
/// `h` is a live handle used by this caller only.
unsafe fn buffers<'h>(h: &Handle) -> (SliceWorkspace<'h>, &'h mut [f32]) {
    // SAFETY: `floats` points to `floats_len()` f32s owned by this handle (see `phaserl_load`).
    let all = unsafe { core::slice::from_raw_parts_mut(h.floats, h.floats_len()) };
    let (ws, state) = all.split_at_mut(2 * h.width);
    (SliceWorkspace::new(ws), state)
}

/// Whether the caller's buffers hold `rows` decisions: `outputs` (if not NULL) `rows` times the
/// output width, and an actor's `action` (required) as much.
fn fits(
    h: &Handle,
    outputs: *mut f32,
    outputs_len: usize,
    action: *mut f32,
    action_len: usize,
    rows: usize,
) -> Result<(), phaserl_status> {
    let need = rows
        .checked_mul(h.policy.output_dim())
        .ok_or(PHASERL_BUFFER_TOO_SMALL)?;
    if !outputs.is_null() && outputs_len < need {
        return Err(PHASERL_BUFFER_TOO_SMALL);
    }
    if h.policy.head() == Head::Actor {
        if action.is_null() {
            return Err(PHASERL_NULL_ARGUMENT);
        }
        if action_len < need {
            return Err(PHASERL_BUFFER_TOO_SMALL);
        }
    }
    Ok(())
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is a live handle; `obs` is valid for `obs_len` floats; `outputs` (if not NULL) for
/// `outputs_len`; `action_index` NULL or writable; `action` (if not NULL) for `action_len`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_act(
    p: *mut phaserl_policy,
    obs: *const f32,
    obs_len: usize,
    phase: f32,
    outputs: *mut f32,
    outputs_len: usize,
    action_index: *mut u32,
    action: *mut f32,
    action_len: usize,
) -> phaserl_status {
    // SAFETY: forwarded.
    let Some(h) = (unsafe { handle(p) }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    if obs.is_null() {
        return PHASERL_NULL_ARGUMENT;
    }
    // Every check that does not need the step comes first: a refused call leaves a recurrent
    // policy's state where it was.
    if let Err(status) = fits(h, outputs, outputs_len, action, action_len, 1) {
        return status;
    }
    // SAFETY: `obs` is valid for `obs_len` floats by contract.
    let obs = unsafe { core::slice::from_raw_parts(obs, obs_len) };
    // SAFETY: a live handle, this caller only.
    let (mut ws, state) = unsafe { buffers(h) };
    let d = match h
        .policy
        .decide(&mut ws, state, Observation::Values(obs), phase)
    {
        Ok(d) => d,
        Err(e) => return status_of(e),
    };
    if !outputs.is_null() {
        if outputs_len < d.outputs.len() {
            return PHASERL_BUFFER_TOO_SMALL;
        }
        // SAFETY: valid for `outputs_len >= d.outputs.len()` floats by contract.
        unsafe { core::ptr::copy_nonoverlapping(d.outputs.as_ptr(), outputs, d.outputs.len()) };
    }
    match d.action {
        Action::Discrete(i) => {
            if !action_index.is_null() {
                // SAFETY: writable by contract.
                unsafe { action_index.write(i as u32) };
            }
        }
        Action::Continuous(values) => {
            if action.is_null() {
                return PHASERL_NULL_ARGUMENT;
            }
            if action_len < values.len() {
                return PHASERL_BUFFER_TOO_SMALL;
            }
            // SAFETY: valid for `action_len >= values.len()` floats by contract.
            unsafe { core::ptr::copy_nonoverlapping(values.as_ptr(), action, values.len()) };
        }
    }
    PHASERL_OK
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_batch_scratch_len(p: *const phaserl_policy) -> usize {
    // SAFETY: forwarded.
    unsafe { handle(p) }.map_or(0, |h| h.policy.batch_scratch_len())
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is a live handle; `scratch` is valid for `scratch_len` floats and used by this call
/// only; `obs` for `obs_len` floats; `phases` for `rows`; `outputs` (if not NULL) for
/// `outputs_len`; `action_index` (if not NULL) for `rows` values; `action` (if not NULL) for
/// `action_len`; `rows_done` NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_act_many(
    p: *const phaserl_policy,
    scratch: *mut f32,
    scratch_len: usize,
    obs: *const f32,
    obs_len: usize,
    phases: *const f32,
    rows: usize,
    outputs: *mut f32,
    outputs_len: usize,
    action_index: *mut u32,
    action: *mut f32,
    action_len: usize,
    rows_done: *mut usize,
) -> phaserl_status {
    let mut done = 0;
    // SAFETY: forwarded; every pointer's contract is the caller's.
    let status = unsafe {
        act_many(
            p,
            (scratch, scratch_len),
            (obs, obs_len),
            (phases, rows),
            (outputs, outputs_len),
            action_index,
            (action, action_len),
            &mut done,
        )
    };
    if !rows_done.is_null() {
        // SAFETY: writable by contract.
        unsafe { rows_done.write(done) };
    }
    status
}

/// The body of [`phaserl_act_many`], each buffer with its length; `done` counts the rows
/// written.
///
/// # Safety
/// As [`phaserl_act_many`].
#[allow(clippy::too_many_arguments)]
unsafe fn act_many(
    p: *const phaserl_policy,
    (scratch, scratch_len): (*mut f32, usize),
    (obs, obs_len): (*const f32, usize),
    (phases, rows): (*const f32, usize),
    (outputs, outputs_len): (*mut f32, usize),
    action_index: *mut u32,
    (action, action_len): (*mut f32, usize),
    done: &mut usize,
) -> phaserl_status {
    // SAFETY: forwarded.
    let Some(h) = (unsafe { handle(p) }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    if scratch.is_null() || obs.is_null() || (phases.is_null() && rows > 0) {
        return PHASERL_NULL_ARGUMENT;
    }
    if h.policy.state_len() > 0 {
        return PHASERL_RECURRENT;
    }
    // Every buffer is checked before the first row runs.
    if let Err(status) = fits(h, outputs, outputs_len, action, action_len, rows) {
        return status;
    }
    let n_out = h.policy.output_dim();
    // SAFETY: valid for the lengths given, by contract.
    let (scratch, obs, phases) = unsafe {
        (
            core::slice::from_raw_parts_mut(scratch, scratch_len),
            core::slice::from_raw_parts(obs, obs_len),
            if rows == 0 {
                &[][..]
            } else {
                core::slice::from_raw_parts(phases, rows)
            },
        )
    };
    let result = h.policy.act_many(scratch, obs, phases, |r, d| {
        if !outputs.is_null() {
            // SAFETY: `outputs` holds `rows * n_out` floats (checked above), `r < rows`.
            unsafe {
                core::ptr::copy_nonoverlapping(d.outputs.as_ptr(), outputs.add(r * n_out), n_out)
            };
        }
        match d.action {
            Action::Discrete(i) => {
                if !action_index.is_null() {
                    // SAFETY: `action_index` holds `rows` values by contract, `r < rows`.
                    unsafe { action_index.add(r).write(i as u32) };
                }
            }
            Action::Continuous(values) => {
                // SAFETY: `action` holds `rows * n_out` floats (checked above), `r < rows`.
                unsafe {
                    core::ptr::copy_nonoverlapping(values.as_ptr(), action.add(r * n_out), n_out)
                };
            }
        }
        *done = r + 1;
    });
    match result {
        Ok(()) => PHASERL_OK,
        Err(e) => status_of(e),
    }
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is NULL or a live handle.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_reset(p: *mut phaserl_policy) -> phaserl_status {
    // SAFETY: by contract `p` is NULL or a live handle used by this caller only.
    let Some(h) = (unsafe { p.cast::<Handle>().as_mut() }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    if let Some(e) = &mut h.estimator {
        e.reset();
    }
    // SAFETY: a live handle, this caller only.
    let (_, state) = unsafe { buffers(h) };
    state.fill(0.0);
    PHASERL_OK
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is a live handle; `obs` is valid for `obs_len` floats; `phase` is writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_estimate_phase(
    p: *mut phaserl_policy,
    obs: *const f32,
    obs_len: usize,
    phase: *mut f32,
) -> phaserl_status {
    // SAFETY: by contract `p` is NULL or a live handle used by this caller only.
    let Some(h) = (unsafe { p.cast::<Handle>().as_mut() }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    if obs.is_null() || phase.is_null() {
        return PHASERL_NULL_ARGUMENT;
    }
    let Some(e) = &mut h.estimator else {
        return PHASERL_NO_ESTIMATOR;
    };
    // SAFETY: `obs` is valid for `obs_len` floats by contract.
    let obs = unsafe { core::slice::from_raw_parts(obs, obs_len) };
    match e.phase(obs) {
        Ok(v) => {
            // SAFETY: writable by contract.
            unsafe { phase.write(v) };
            PHASERL_OK
        }
        Err(err) => status_of(err),
    }
}

/// See `phaserl.h`.
///
/// # Safety
/// `p` is a live handle; `log` is valid for `log_len` bytes; `matched` and `mismatch_step`
/// are NULL or writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn phaserl_replay(
    p: *mut phaserl_policy,
    log: *const u8,
    log_len: usize,
    matched: *mut usize,
    mismatch_step: *mut usize,
) -> phaserl_status {
    // SAFETY: forwarded.
    let (Some(h), Some(log)) = (unsafe { handle(p) }, unsafe { bytes(log, log_len) }) else {
        return PHASERL_NULL_ARGUMENT;
    };
    let Ok(log) = Log::parse(log) else {
        return PHASERL_LOG_INVALID;
    };
    // SAFETY: a live handle, this caller only.
    let (mut ws, state) = unsafe { buffers(h) };
    let r = match replay(&h.policy, &log, &mut ws, state) {
        Ok(r) => r,
        Err(e) => return status_of(e),
    };
    if !matched.is_null() {
        // SAFETY: writable by contract.
        unsafe { matched.write(r.matched) };
    }
    match r.mismatch {
        None => PHASERL_OK,
        Some(m) => {
            if !mismatch_step.is_null() {
                // SAFETY: writable by contract.
                unsafe { mismatch_step.write(m.step) };
            }
            PHASERL_REPLAY_MISMATCH
        }
    }
}

/// Every status with its name, for `phaserl_status_name`.
const NAMES: [(phaserl_status, &[u8]); 19] = [
    (PHASERL_OK, b"PHASERL_OK\0"),
    (PHASERL_NULL_ARGUMENT, b"PHASERL_NULL_ARGUMENT\0"),
    (PHASERL_MEMORY_TOO_SMALL, b"PHASERL_MEMORY_TOO_SMALL\0"),
    (PHASERL_BUFFER_TOO_SMALL, b"PHASERL_BUFFER_TOO_SMALL\0"),
    (PHASERL_FILE_TRUNCATED, b"PHASERL_FILE_TRUNCATED\0"),
    (PHASERL_FILE_BAD_MAGIC, b"PHASERL_FILE_BAD_MAGIC\0"),
    (PHASERL_FILE_VERSION, b"PHASERL_FILE_VERSION\0"),
    (PHASERL_FILE_CHECKSUM, b"PHASERL_FILE_CHECKSUM\0"),
    (PHASERL_FILE_INVALID, b"PHASERL_FILE_INVALID\0"),
    (PHASERL_NON_FINITE_PHASE, b"PHASERL_NON_FINITE_PHASE\0"),
    (
        PHASERL_NON_FINITE_OBSERVATION,
        b"PHASERL_NON_FINITE_OBSERVATION\0",
    ),
    (PHASERL_OBSERVATION_LENGTH, b"PHASERL_OBSERVATION_LENGTH\0"),
    (PHASERL_NON_FINITE_OUTPUT, b"PHASERL_NON_FINITE_OUTPUT\0"),
    (PHASERL_LOG_INVALID, b"PHASERL_LOG_INVALID\0"),
    (PHASERL_LOG_OTHER_POLICY, b"PHASERL_LOG_OTHER_POLICY\0"),
    (PHASERL_REPLAY_MISMATCH, b"PHASERL_REPLAY_MISMATCH\0"),
    (PHASERL_NO_ESTIMATOR, b"PHASERL_NO_ESTIMATOR\0"),
    (PHASERL_RECURRENT, b"PHASERL_RECURRENT\0"),
    (PHASERL_OTHER, b"PHASERL_OTHER\0"),
];

/// See `phaserl.h`. Takes the plain integer, so an unknown value from C is safe: it names
/// itself "PHASERL_UNKNOWN".
#[unsafe(no_mangle)]
pub extern "C" fn phaserl_status_name(status: c_int) -> *const c_char {
    let name = NAMES
        .iter()
        .find(|(s, _)| *s as c_int == status)
        .map_or(b"PHASERL_UNKNOWN\0".as_slice(), |(_, n)| n);
    name.as_ptr().cast()
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    // The runtime returns errors instead of panicking; nothing here should ever get here.
    loop {}
}
