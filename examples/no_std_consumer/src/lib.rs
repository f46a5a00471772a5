//! What firmware does with a policy: no OS, no heap, weights in flash, the policy checked once.
// docs:start
#![no_std]

use phaserl_runtime::{Action, Error, Policy, Workspace};

/// A 30-8-8-5 Phase-DQN policy (`phaserl init --arch 30,8,8,5 --variant phase --k 4 --seed 1`),
/// left in flash: the runtime reads its weights in place.
static POLICY: &[u8] = include_bytes!("../policy.phrl");

/// What a control loop owns: the policy, loaded once (magic, CRC-32, shapes and capacity are
/// checked there, not on every step), and the only RAM the runtime uses, 2 x 32 f32.
pub struct Controller {
    policy: Policy<'static>,
    workspace: Workspace<32>,
}

impl Controller {
    /// Loads and checks the policy; an error here means the image holds a bad policy.
    pub fn new() -> Result<Self, Error> {
        let workspace = Workspace::new();
        let policy = Policy::load(POLICY, &workspace)?;
        Ok(Controller { policy, workspace })
    }

    /// The greedy action for `obs` (30 values) at `phase`, in radians.
    pub fn act(&mut self, obs: &[f32], phase: f32) -> Result<usize, Error> {
        match self.policy.act(&mut self.workspace, obs, phase)?.action {
            Action::Discrete(a) => Ok(a),
            Action::Continuous(_) => Err(Error::WrongHead {
                found: "actor",
                wanted: "q-values",
            }),
        }
    }
}
// docs:end

/// The same from C: loads the policy once, then acts on `steps` observations of 30 values each
/// (at `phases[i]`), writing each action to `actions[i]`. Returns 0, -1 for a bad policy, or
/// -2 for a refused observation (its action and the later ones are left unwritten).
///
/// # Safety
/// `obs` must point to `30 * steps` readable f32s, `phases` to `steps`, and `actions` to
/// `steps` writable i32s.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn demo_run(
    obs: *const f32,
    phases: *const f32,
    steps: usize,
    actions: *mut i32,
) -> i32 {
    // SAFETY: the caller guarantees the three buffers' lengths (above).
    let (obs, phases, actions) = unsafe {
        (
            core::slice::from_raw_parts(obs, 30 * steps),
            core::slice::from_raw_parts(phases, steps),
            core::slice::from_raw_parts_mut(actions, steps),
        )
    };
    let Ok(mut controller) = Controller::new() else {
        return -1;
    };
    for ((o, &phase), out) in obs.chunks_exact(30).zip(phases).zip(actions) {
        match controller.act(o, phase) {
            Ok(a) => *out = a as i32,
            Err(_) => return -2,
        }
    }
    0
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
