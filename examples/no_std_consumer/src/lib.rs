//! What firmware does with a policy: no OS, no heap, weights in flash.
#![no_std]

use phaserl_runtime::{Action, Policy, Workspace};

/// A 30-8-8-5 Phase-DQN policy (`phaserl init --arch 30,8,8,5 --variant phase --k 4 --seed 1`).
static POLICY: &[u8] = include_bytes!("../policy.phrl");

/// Activation buffers, sized for the policy's widest layer.
static mut WORKSPACE: Workspace<32> = Workspace::new();

/// The greedy action for `obs` (30 values) at `phase`, or a negative error code.
///
/// # Safety
/// `obs` must point to `len` readable f32s, and the function must not run concurrently with
/// itself (it owns the single static workspace).
#[unsafe(no_mangle)]
pub unsafe extern "C" fn demo_act(obs: *const f32, len: usize, phase: f32) -> i32 {
    let obs = unsafe { core::slice::from_raw_parts(obs, len) };
    let ws = unsafe { &mut *core::ptr::addr_of_mut!(WORKSPACE) };
    let Ok(policy) = Policy::load(POLICY, ws) else { return -1 };
    match policy.act(ws, obs, phase) {
        Ok(d) => match d.action {
            Action::Discrete(a) => a as i32,
            Action::Continuous(_) => -3,
        },
        Err(_) => -2,
    }
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
