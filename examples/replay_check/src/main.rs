//! `replay_check DIR`: replays `DIR/*.log` against `DIR/<same name>.phrl` with the runtime as
//! this binary was built, and exits 1 on the first log that differs anywhere. A feed-forward
//! policy's log is also replayed in one batch through `Policy::act_many` (portable, and built
//! for AVX where the CPU has it), whose every step must give the logged bits too.

use std::process::ExitCode;

use phaserl_export::log::{Log, LoggedAction};
use phaserl_runtime::{Action, Policy, Workspace, replay};

/// The steps of `log` whose `act_many` decisions differ from the logged ones (portable build,
/// then the AVX one), or why the batch could not run.
fn check_batched(policy: &Policy<'_>, log: &Log<'_>) -> Result<usize, String> {
    let (mut obs, mut phases, mut logged) = (Vec::new(), Vec::new(), Vec::new());
    for step in log.steps() {
        let step = step.map_err(|e| e.to_string())?;
        obs.extend(step.observation().iter());
        phases.push(step.phase());
        let action: Vec<u32> = match step.action {
            LoggedAction::Discrete(i) => vec![i],
            LoggedAction::Continuous(b) => b
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                .collect(),
        };
        logged.push((
            step.output_values()
                .iter()
                .map(f32::to_bits)
                .collect::<Vec<_>>(),
            action,
        ));
    }
    let mut scratch = vec![0.0f32; policy.batch_scratch_len()];
    let mut differ = 0;
    let mut compare = |i: usize, d: phaserl_runtime::Decision<'_>| {
        let action: Vec<u32> = match d.action {
            Action::Discrete(a) => vec![a as u32],
            Action::Continuous(a) => a.iter().map(|v| v.to_bits()).collect(),
        };
        let outputs: Vec<u32> = d.outputs.iter().map(|v| v.to_bits()).collect();
        if logged.get(i) != Some(&(outputs, action)) {
            differ += 1;
        }
    };
    policy
        .act_many(&mut scratch, &obs, &phases, &mut compare)
        .map_err(|e| e.to_string())?;
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked above.
        unsafe { policy.act_many_avx(&mut scratch, &obs, &phases, &mut compare) }
            .map_err(|e| e.to_string())?;
    }
    Ok(differ)
}

/// The step-by-step replay, and for a feed-forward policy how many steps the batched one got
/// wrong.
fn check(
    policy: &[u8],
    log: &[u8],
) -> Result<(phaserl_runtime::replay::Replay, Option<usize>), String> {
    let mut ws = Box::new(Workspace::<1024>::new());
    let policy = Policy::load(policy, &*ws).map_err(|e| e.to_string())?;
    let log = Log::parse(log).map_err(|e| e.to_string())?;
    let mut state = vec![0.0f32; policy.state_len()];
    let r = replay(&policy, &log, &mut *ws, &mut state).map_err(|e| e.to_string())?;
    let batched = if policy.is_recurrent() {
        None
    } else {
        Some(check_batched(&policy, &log)?)
    };
    Ok((r, batched))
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
            Ok((r, Some(0))) if r.is_exact() => println!(
                "{}: {} steps bit for bit, one at a time and batched",
                log.display(),
                r.matched
            ),
            Ok((r, None)) if r.is_exact() => {
                println!("{}: {} steps bit for bit", log.display(), r.matched)
            }
            Ok((r, Some(n))) if r.is_exact() => {
                ok = false;
                println!(
                    "{}: act_many differs from the log at {n} steps",
                    log.display()
                );
            }
            Ok((r, _)) => {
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
