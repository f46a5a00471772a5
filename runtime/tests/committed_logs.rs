//! The committed episode logs (`tests/data`, recorded by a release build with
//! `tests/data/make.sh`) replay bit for bit with this build of the runtime. `.ci/run` runs
//! this crate's tests built at opt-level 0, at opt-level 3 and for the native CPU.

use phaserl_export::Log;
use phaserl_runtime::{Policy, Workspace, replay};

#[test]
fn the_committed_logs_replay_bit_for_bit() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    for name in ["q_phase", "drqn_phase", "actor_phase"] {
        let policy = std::fs::read(dir.join(format!("{name}.phrl"))).unwrap();
        let log = std::fs::read(dir.join(format!("{name}.log"))).unwrap();
        let mut ws = Box::new(Workspace::<512>::new());
        let mut state = [0.0f32; 64];
        let p = Policy::load(&policy, &*ws).unwrap();
        let r = replay(&p, &Log::parse(&log).unwrap(), &mut *ws, &mut state).unwrap();
        assert!(r.is_exact(), "{name}: {:?}", r.mismatch);
        assert!(r.matched >= 50, "{name}: only {} steps", r.matched);
    }
}
