//! `phaserl eval`: greedy evaluation through the runtime, or a random policy.

use std::path::PathBuf;

use phaserl_runtime::Policy;

use crate::cli::args::EnvArgs;
use crate::cli::output::check_output;
use crate::{Error, Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct EvalArgs {
    /// The policy file (omit with --random).
    policy: Option<PathBuf>,
    #[command(flatten)]
    task: EnvArgs,
    /// Episodes to run (default 1000 on the grid worlds, 100 on the MuJoCo tasks).
    #[arg(long)]
    episodes: Option<usize>,
    /// Start cell x,y (the paper's evaluation start is 5,0); random free cells if omitted.
    #[arg(long, value_parser = parse_cell)]
    start: Option<(i32, i32)>,
    /// Evaluate a uniformly random policy instead.
    #[arg(long)]
    random: bool,
    /// Seed of the evaluation environment (and of the random policy).
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
    /// Also write the JSON line to this file (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Record every step (observation, phase, outputs, action) into this episode log.
    #[arg(long, value_name = "LOG")]
    record: Option<PathBuf>,
    /// Record only the first N steps (a prefix of the evaluation, short enough for a device).
    #[arg(long, value_name = "N", requires = "record", value_parser = clap::value_parser!(u64).range(1..))]
    record_steps: Option<u64>,
}

pub(super) fn eval(a: EvalArgs) -> Result<()> {
    let inputs: Vec<&std::path::Path> = a.policy.iter().map(PathBuf::as_path).collect();
    for (flag, path) in [("--out", &a.out), ("--record", &a.record)] {
        if let Some(path) = path {
            check_output(flag, path, &inputs)?;
        }
    }
    if a.task.env.body().is_some() && a.start.is_some() {
        return Err(Error::Usage(
            "--start is a grid world's start cell; a MuJoCo task starts from its own reset".into(),
        ));
    }
    let start = a.start;
    let spec = a.task.spec()?;
    let bytes = match (&a.policy, a.random) {
        (Some(p), false) => Some(policy_file::read_policy(p)?),
        (None, true) => None,
        (Some(_), true) => {
            return Err(Error::Usage(
                "give a policy file or --random, not both".into(),
            ));
        }
        (None, false) => return Err(Error::Usage("give a policy file, or --random".into())),
    };
    let policy = bytes.as_deref().map(Policy::from_bytes).transpose()?;
    let frames = policy.as_ref().map_or(1, |p| {
        (p.observation_dim() / crate::experiments::run::GRID_FRAME).max(1)
    });
    let mut env = spec.build(start, a.seed, frames)?;
    let mut log = match (&a.record, &policy) {
        (Some(_), Some(p)) => {
            let recorder = crate::files::replay_log::Recorder::new(p, &spec.name(), a.seed)?;
            let limit = a
                .record_steps
                .map_or(usize::MAX, |n| usize::try_from(n).unwrap_or(usize::MAX));
            Some(recorder.with_limit(limit))
        }
        (Some(_), None) => {
            return Err(Error::Usage(
                "--record needs a policy file (a random policy has nothing to replay)".into(),
            ));
        }
        (None, _) => None,
    };
    let stats = crate::experiments::eval::evaluate_recorded(
        &mut env,
        policy.as_ref(),
        a.episodes.unwrap_or(if a.task.env.body().is_some() {
            100
        } else {
            1000
        }),
        a.seed,
        log.as_mut(),
    )?;
    if let (Some(path), Some(log)) = (&a.record, log) {
        policy_file::write_atomic(path, &log.into_bytes())?;
    }
    let name = a
        .policy
        .as_ref()
        .map_or("random".to_owned(), |p| p.display().to_string());
    let record = crate::experiments::grid_tables::EvalRecord::new(&name, &spec, &stats);
    let line = serde_json::to_string(&record)?;
    if let Some(out) = &a.out {
        policy_file::write_atomic(out, line.as_bytes())?;
    }
    if a.json {
        outln!("{line}");
    } else {
        outln!(
            "{name} on {} over {} episodes:",
            spec.name(),
            stats.episodes
        );
        outln!(
            "  steps  {:.1} +- {:.1}",
            stats.steps.mean,
            stats.steps.ci95
        );
        outln!("  return {:.1} +- {:.1}", stats.ret.mean, stats.ret.ci95);
        if let Some(shares) = &stats.phase_occupancy {
            let n = shares.len();
            let parts: Vec<String> = shares
                .iter()
                .enumerate()
                .map(|(i, s)| format!("{}/{n}: {:.1}%", 2 * i, 100.0 * s))
                .collect();
            outln!("  steps at each phase (x pi): {}", parts.join(", "));
        }
    }
    Ok(())
}

/// A grid cell written `x,y`.
fn parse_cell(s: &str) -> std::result::Result<(i32, i32), String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("expected x,y, got {s:?}"))?;
    let int = |v: &str| v.trim().parse::<i32>().map_err(|e| format!("{v:?}: {e}"));
    Ok((int(x)?, int(y)?))
}
