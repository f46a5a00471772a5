//! Any bytes, as a policy file and as an episode log: parsing must return a value or an
//! error, never panic or read out of bounds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use phaserl_export::log::Log;
use phaserl_runtime::Policy;

fuzz_target!(|data: &[u8]| {
    if let Ok(p) = Policy::from_bytes(data) {
        let _ = (p.observation_dim(), p.output_dim(), p.state_len());
    }
    if let Ok(log) = Log::parse(data) {
        for step in log.steps().take(1000) {
            if step.is_err() {
                break;
            }
        }
    }
});
