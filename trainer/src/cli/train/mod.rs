//! `phaserl train`: the grid worlds (DQN, DRQN) and the MuJoCo tasks (DDPG, TD3). Its flags
//! become a checked [`TrainPlan`] before any work (`plan`); the run folder records the plan as
//! `config.toml` (`record`); then the run.

use std::path::PathBuf;

use crate::experiments::spec::RunSpec;
use crate::{Error, Result};

mod plan;
mod record;

use plan::TrainPlan;

/// How often a run checkpoints unless its settings say otherwise.
const CHECKPOINT_EVERY: u64 = 10_000;

#[derive(clap::Args, Debug)]
pub(super) struct TrainArgs {
    /// The run's settings: everything `OUT/config.toml` records.
    #[command(flatten)]
    run: RunSpec,
    /// Folder for log.csv and policy.phrl.
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Continue from OUT/checkpoint.bin (same flags as the run that wrote it); with no
    /// checkpoint there yet, start from scratch.
    #[arg(long)]
    resume: bool,
    /// Replace what OUT already holds (without it, or --resume, a non-empty OUT is refused).
    #[arg(long, conflicts_with = "resume")]
    force: bool,
}

impl TrainArgs {
    /// Steps between checkpoints.
    fn checkpoint_every(&self) -> u64 {
        self.run.checkpoint_every.unwrap_or(CHECKPOINT_EVERY)
    }
}

pub(super) fn train(a: TrainArgs) -> Result<()> {
    let plan = TrainPlan::try_from(&a)?;
    let _folder = crate::experiments::run::RunFolder::claim(&a.out, a.resume, a.force)?;
    record::write_config(&a, &plan)?;
    match plan {
        TrainPlan::Grid(spec) => run_grid(&a, &spec),
        TrainPlan::Locomotion {
            spec,
            estimator_from,
        } => run_locomotion(&a, &spec, estimator_from.as_deref(), |ck, e, v| {
            crate::experiments::locomotion::train(&spec, ck, e, v)
        }),
        TrainPlan::Branch { spec, parent } => {
            outln!(
                "branch of {} at step {} (checkpoint CRC-32 {:08x})",
                parent.dir().display(),
                parent.step(),
                parent.checksum()
            );
            run_locomotion(&a, &spec, None, |ck, e, v| (*parent).train(&spec, ck, e, v))
        }
    }
}

/// A DQN or DRQN run.
fn run_grid(a: &TrainArgs, spec: &crate::experiments::run::GridSpec) -> Result<()> {
    use crate::experiments::run;
    let (bar, on_episode) = training_progress(spec.dqn.steps, a.quiet, 100)?;
    let ck = run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every(),
        resume: a.resume,
    };
    let out = run::train_checkpointed(spec, Some(ck), on_episode)?;
    bar.finish();
    print_resumed(&a.out, out.resumed_at);
    run::write(&a.out, &out)?;
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}

/// A DDPG or TD3 run, which `train` performs; `estimator_from` names the policy its
/// thresholds came from, if any.
fn run_locomotion(
    a: &TrainArgs,
    spec: &crate::experiments::locomotion::LocomotionSpec,
    estimator_from: Option<&std::path::Path>,
    train: impl FnOnce(
        Option<crate::experiments::run::Checkpointing<'_>>,
        &mut dyn FnMut(&crate::algos::EpisodeRecord),
        &mut dyn FnMut(&crate::experiments::logs::EvalPoint),
    ) -> Result<crate::experiments::locomotion::LocomotionOutput>,
) -> Result<()> {
    let describe = |e: &phaserl_export::EstimatorSpec| {
        format!(
            "height obs[{}], velocity obs[{}], {} phases, {} .. {}",
            e.height_index, e.velocity_index, e.phases, e.low, e.high
        )
    };
    if let (Some(path), Some(e)) = (estimator_from, &spec.estimator) {
        outln!("estimator from {}: {}", path.display(), describe(e));
    }
    let total = spec.protocol.total_steps(spec.short_steps);
    let (bar, mut on_episode) = training_progress(total, a.quiet, 20)?;
    let shown = bar.clone();
    let mut on_eval = move |p: &crate::experiments::logs::EvalPoint| {
        shown.println(format!(
            "step {}: evaluation return {:.1} ({:.0} steps per episode)",
            p.env_step, p.mean_return, p.mean_steps
        ));
    };
    let ck = crate::experiments::run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every(),
        resume: a.resume,
    };
    let out = train(Some(ck), &mut on_episode, &mut on_eval)?;
    bar.finish();
    print_resumed(&a.out, out.resumed_at);
    out.write(&a.out, spec.eval.is_some())?;
    if let Some(e) = out.estimator {
        outln!("phase estimator in the policy: {}", describe(&e));
    }
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}

/// Says on stderr where a resumed run picked up.
fn print_resumed(out: &std::path::Path, at: Option<u64>) {
    if let Some(step) = at {
        eprintln!(
            "resumed at step {step} from {}",
            out.join("checkpoint.bin").display()
        );
    }
}

/// What `train` leaves in its folder.
fn print_wrote(out: &std::path::Path, episodes: usize) {
    outln!(
        "wrote {} ({episodes} episodes) and {}",
        out.join("log.csv").display(),
        out.join("policy.phrl").display()
    );
}

/// A training progress bar over `total` steps (hidden with `--quiet`) and the callback that
/// moves it after every episode, showing the mean return of the last `window` episodes. When
/// standard error is not a terminal (a log file, a batch job), where a bar would not show, the
/// same facts go there as a line at every tenth of the run.
fn training_progress(
    total: u64,
    quiet: bool,
    window: usize,
) -> Result<(
    indicatif::ProgressBar,
    impl FnMut(&crate::algos::EpisodeRecord),
)> {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps {per_sec} | {msg}")
            .map_err(|e| Error::Template(e.to_string()))?,
    );
    let shown = bar.clone();
    let mut recent = std::collections::VecDeque::new();
    let lines = !quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr());
    let tenth = total.div_ceil(10).max(1);
    let mut next_line = tenth;
    let on_episode = move |e: &crate::algos::EpisodeRecord| {
        recent.push_back(e.ret);
        if recent.len() > window {
            recent.pop_front();
        }
        shown.set_position(e.env_step);
        let mean = recent.iter().sum::<f32>() / recent.len() as f32;
        let facts = format!(
            "{} episodes, mean return (last {window}) {mean:.1}",
            e.index + 1
        );
        if lines && e.env_step >= next_line {
            eprintln!("step {}/{total}: {facts}", e.env_step);
            next_line = (e.env_step / tenth + 1) * tenth;
        }
        shown.set_message(facts);
    };
    Ok((bar, on_episode))
}
