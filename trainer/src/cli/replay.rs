//! `phaserl replay`: an episode log re-run bit for bit.

use std::path::PathBuf;

use phaserl_runtime::{Policy, SliceWorkspace};

use crate::{Error, Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct ReplayArgs {
    /// The episode log.
    log: PathBuf,
    /// The policy file that made it.
    #[arg(long)]
    policy: PathBuf,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

pub(super) fn replay(a: ReplayArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let log_bytes = policy_file::read_log(&a.log)?;
    let policy = Policy::from_bytes(&bytes)?;
    let mut memory = vec![0.0f32; 2 * policy.required_capacity()];
    let log = phaserl_export::log::Log::parse(&log_bytes).map_err(|source| Error::File {
        path: a.log.display().to_string(),
        source,
    })?;
    let mut state = vec![0.0f32; policy.state_len()];
    let r = phaserl_runtime::replay(
        &policy,
        &log,
        &mut SliceWorkspace::new(&mut memory),
        &mut state,
    )?;
    let (step, what) = match r.mismatch {
        None => (None, None),
        Some(m) => (
            Some(m.step),
            Some(crate::files::replay_log::difference_text(&m.difference)),
        ),
    };
    if a.json {
        let line = serde_json::json!({
            "matched": r.matched,
            "exact": r.is_exact(),
            "first_mismatch": step,
            "difference": what,
        });
        outln!("{line}");
    } else if r.is_exact() {
        outln!("{} steps replayed bit for bit", r.matched);
    } else {
        outln!(
            "{} steps match; step {} differs: {}",
            r.matched,
            step.unwrap_or(0),
            what.clone().unwrap_or_default()
        );
    }
    if r.is_exact() {
        Ok(())
    } else {
        Err(Error::Replay {
            step: step.unwrap_or(0) as u64,
        })
    }
}
