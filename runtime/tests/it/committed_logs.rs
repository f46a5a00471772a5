//! The committed episode logs (`tests/data`, recorded by a release build with
//! `tests/data/make.sh`) replay bit for bit with this build of the runtime. `.ci/run` runs
//! this crate's tests built at opt-level 0, at opt-level 3 and for the native CPU.

use phaserl_export::log::Log;
use phaserl_runtime::{Policy, Workspace, replay};

#[test]
fn the_committed_logs_replay_bit_for_bit() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            let stem = p.file_stem()?.to_str()?.to_owned();
            (p.extension()? == "log").then_some(stem)
        })
        .collect();
    names.sort();
    // Every kind of policy, f32 and quantized, has its log.
    for kind in [
        "q_phase",
        "drqn_phase",
        "actor_phase",
        "_f16",
        "_i8",
        "hopper_phase_i8",
    ] {
        assert!(names.iter().any(|n| n.contains(kind)), "no {kind} log");
    }
    for name in &names {
        let policy = std::fs::read(dir.join(format!("{name}.phrl"))).unwrap();
        let log = std::fs::read(dir.join(format!("{name}.log"))).unwrap();
        let mut ws = Box::new(Workspace::<512>::new());
        let mut state = [0.0f32; 64];
        let p = Policy::load(&policy, &*ws).unwrap();
        let r = replay(&p, &Log::parse(&log).unwrap(), &mut *ws, &mut state).unwrap();
        assert!(r.is_exact(), "{name}: {:?}", r.mismatch);
        assert!(r.matched >= 40, "{name}: only {} steps", r.matched);
    }
}
