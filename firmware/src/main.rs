//! The phaserl runtime on a Cortex-M core: replays every embedded episode log bit for bit,
//! measures one action of every embedded policy, and reports over semihosting. The exit code
//! is 0 only when every log replays exactly.
//!
//! Measurements, on the emulated core:
//! - **stack**: the free stack below the caller is painted with a pattern, one action runs, and
//!   the deepest word no longer holding the pattern gives the high-water mark;
//! - **instructions**: SysTick counts the processor clock, and QEMU's `-icount shift=0` makes
//!   that clock advance one nanosecond per instruction executed; a loop of a known number of
//!   instructions calibrates instructions per tick at start-up.

#![no_std]
#![no_main]

use core::arch::asm;

use cortex_m::peripheral::{SYST, syst::SystClkSource};
use cortex_m_rt::{ExceptionFrame, entry, exception};
use cortex_m_semihosting::{debug, hprintln};
use panic_semihosting as _;
use phaserl_runtime::format::Log;
use phaserl_runtime::{Observation, Policy, Workspace, replay};

#[cfg(peer)]
mod peer;

/// One embedded policy and, if there is one, its episode log.
struct Case {
    name: &'static str,
    policy: &'static [u8],
    log: Option<&'static [u8]>,
}

include!(concat!(env!("OUT_DIR"), "/data.rs"));

/// SysTick's reload: the whole 24-bit range.
const RELOAD: u32 = 0x00ff_ffff;

/// Ticks elapsed while `f` runs (at most `RELOAD`, which is hundreds of millions of
/// instructions), with SysTick free-running on the processor clock.
fn ticks<R>(f: impl FnOnce() -> R) -> (R, u32) {
    let start = SYST::get_current();
    let r = f();
    let end = SYST::get_current();
    (r, start.wrapping_sub(end) & RELOAD)
}

/// `n` turns of a two-instruction loop (`subs`, `bne`): `2 n` instructions.
#[inline(never)]
fn known_loop(n: u32) {
    // SAFETY: a register countdown; it touches no memory.
    unsafe {
        asm!("1:", "subs {0}, {0}, #1", "bne 1b", inout(reg) n => _, options(nomem, nostack));
    }
}

/// Instructions per SysTick tick, from a loop of two million instructions.
fn calibrate() -> u32 {
    const TURNS: u32 = 1_000_000;
    let ((), t) = ticks(|| known_loop(TURNS));
    (2 * TURNS + t / 2) / t.max(1)
}

const PAINT: u32 = 0x5a5a_a5a5;
/// Bytes of stack painted below the caller's frame.
const PAINTED: usize = 64 * 1024;
/// Bytes left unpainted just below the stack pointer, for `measure_stack`'s own frame.
const MARGIN: usize = 256;

fn stack_pointer() -> usize {
    cortex_m::register::msp::read() as usize
}

/// Runs `f` on a painted stack and returns its result and the stack it used below the
/// caller's stack pointer, in bytes.
#[inline(never)]
fn measure_stack<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let top = stack_pointer() - MARGIN;
    let bottom = top - PAINTED;
    // SAFETY: the words between `bottom` and `top` lie in RAM below every live frame (the
    // stack grows down from the top of RAM, far from .data and .bss).
    unsafe {
        for a in (bottom..top).step_by(4) {
            core::ptr::write_volatile(a as *mut u32, PAINT);
        }
    }
    let r = f();
    let deepest = (bottom..top)
        .step_by(4)
        // SAFETY: as above.
        .find(|&a| unsafe { core::ptr::read_volatile(a as *const u32) } != PAINT)
        .unwrap_or(top);
    (r, top + MARGIN - deepest)
}

/// Replays `case`'s log; whether it matched bit for bit.
fn replay_case(case: &Case, ws: &mut Workspace<WIDTH>, state: &mut [f32; STATE]) -> bool {
    let Some(log) = case.log.filter(|_| HAS_LOGS) else {
        return true;
    };
    let outcome = Policy::load(case.policy, ws).and_then(|policy| {
        let log = Log::parse(log).map_err(phaserl_runtime::Error::from)?;
        replay(&policy, &log, ws, state)
    });
    match outcome {
        Ok(r) if r.is_exact() => {
            hprintln!("{}: replay exact, {} steps", case.name, r.matched);
            true
        }
        Ok(r) => {
            hprintln!(
                "{}: replay MISMATCH after {} exact steps",
                case.name,
                r.matched
            );
            false
        }
        Err(e) => {
            hprintln!("{}: replay FAILED: {}", case.name, e);
            false
        }
    }
}

/// Measures one action of `case`'s policy (with its phase estimator, if it has one) on the
/// first logged observation, or without a log on fixed values spread over `[-0.9, 0.9]` at
/// phase 1 (not zeros: software floating point takes shortcuts on zeros).
fn measure_case(
    case: &Case,
    per_tick: u32,
    ws: &mut Workspace<WIDTH>,
    state: &mut [f32; STATE],
) -> bool {
    let policy = match Policy::load(case.policy, ws) {
        Ok(p) => p,
        Err(e) => {
            hprintln!("{}: load FAILED: {}", case.name, e);
            return false;
        }
    };
    let spread: [f32; WIDTH] = core::array::from_fn(|i| (i % 7) as f32 * 0.3 - 0.9);
    let first = case
        .log
        .filter(|_| HAS_LOGS)
        .and_then(|l| Log::parse(l).ok())
        .and_then(|l| l.steps().next())
        .and_then(|s| s.ok());
    let (obs, phase) = match &first {
        Some(s) => (Observation::Bytes(s.observation()), s.phase()),
        None => (
            Observation::Values(&spread[..policy.observation_dim()]),
            1.0,
        ),
    };
    let estimator = policy.estimator().ok().flatten();
    state.fill(0.0);
    let act = |ws: &mut Workspace<WIDTH>, state: &mut [f32; STATE]| {
        let phase = match estimator {
            Some(mut e) => e.observe(obs)?,
            None => phase,
        };
        let d = policy.decide(ws, state, obs, phase)?;
        Ok::<_, phaserl_runtime::Error>(d.outputs.first().map_or(0, |v| v.to_bits()))
    };
    // The stack and the instructions come from two runs of the same action (from the same
    // state): painting and scanning the stack inside the timed run would count some 100,000
    // instructions of the harness as the policy's.
    let (_, used) = measure_stack(|| act(ws, state));
    state.fill(0.0);
    let (result, t) = ticks(|| act(ws, state));
    match result {
        Ok(first_output) => {
            hprintln!(
                "{}: one action: {} instructions, {} bytes of stack, first output bits {:#010x}",
                case.name,
                t * per_tick,
                used,
                first_output
            );
            true
        }
        Err(e) => {
            hprintln!("{}: act FAILED: {}", case.name, e);
            false
        }
    }
}

#[entry]
fn main() -> ! {
    // SAFETY: the only use of the core peripherals, before anything else runs.
    let mut p = unsafe { cortex_m::Peripherals::steal() };
    p.SYST.set_clock_source(SystClkSource::Core);
    p.SYST.set_reload(RELOAD);
    p.SYST.clear_current();
    p.SYST.enable_counter();
    let per_tick = calibrate();
    let ws = cortex_m::singleton!(: Workspace<WIDTH> = Workspace::new()).unwrap();
    let state = cortex_m::singleton!(: [f32; STATE] = [0.0; STATE]).unwrap();
    hprintln!(
        "phaserl firmware: {} policies, workspace {} values, {} instructions per SysTick tick",
        CASES.len(),
        WIDTH,
        per_tick
    );
    // The integer kernel this build runs (the M4's DSP instructions on the M4F) against the
    // portable code, on random rows and inputs of every tail length.
    let mut ok = phaserl_runtime::math::integer::check_dsp(8);
    hprintln!(
        "integer kernel: {}",
        if ok {
            "equal to the portable code"
        } else {
            "DIFFERS from the portable code"
        }
    );
    for case in CASES {
        ok &= replay_case(case, ws, state);
        ok &= measure_case(case, per_tick, ws, state);
        #[cfg(peer)]
        {
            ok &= peer::compare(case, per_tick, ws);
        }
    }
    hprintln!("{}", if ok { "all replays exact" } else { "FAILED" });
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {}
}

#[exception]
unsafe fn HardFault(frame: &ExceptionFrame) -> ! {
    hprintln!("hard fault at pc {:#010x}", frame.pc());
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
