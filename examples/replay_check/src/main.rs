//! `replay_check DIR`: replays `DIR/*.log` against `DIR/<same name>.phrl` with the runtime as
//! this binary was built, and exits 1 on the first log that differs anywhere.

use std::process::ExitCode;

use phaserl_export::log::Log;
use phaserl_runtime::{Policy, Workspace, replay};

fn check(policy: &[u8], log: &[u8]) -> Result<phaserl_runtime::replay::Replay, String> {
    let mut ws = Box::new(Workspace::<1024>::new());
    let policy = Policy::load(policy, &*ws).map_err(|e| e.to_string())?;
    let log = Log::parse(log).map_err(|e| e.to_string())?;
    let mut state = vec![0.0f32; policy.state_len()];
    replay(&policy, &log, &mut *ws, &mut state).map_err(|e| e.to_string())
}

fn main() -> ExitCode {
    let Some(dir) = std::env::args().nth(1) else {
        eprintln!("usage: replay_check DIR");
        return ExitCode::FAILURE;
    };
    let mut logs: Vec<_> = match std::fs::read_dir(&dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "log"))
            .collect(),
        Err(e) => {
            eprintln!("{dir}: {e}");
            return ExitCode::FAILURE;
        }
    };
    logs.sort();
    if logs.is_empty() {
        eprintln!("{dir}: no .log files");
        return ExitCode::FAILURE;
    }
    let mut ok = true;
    for log in &logs {
        let policy = log.with_extension("phrl");
        let outcome = match (std::fs::read(&policy), std::fs::read(log)) {
            (Ok(p), Ok(l)) => check(&p, &l),
            (Err(e), _) | (_, Err(e)) => Err(e.to_string()),
        };
        match outcome {
            Ok(r) if r.is_exact() => println!("{}: {} steps bit for bit", log.display(), r.matched),
            Ok(r) => {
                ok = false;
                println!("{}: differs at {:?}", log.display(), r.mismatch);
            }
            Err(e) => {
                ok = false;
                println!("{}: {e}", log.display());
            }
        }
    }
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
