//! `phaserl train`: the grid worlds (DQN, DRQN) and the MuJoCo tasks (DDPG, TD3).

use super::config::RunConfig;
use super::*;

#[derive(clap::Args, Debug)]
pub(super) struct TrainArgs {
    #[command(flatten)]
    task: EnvArgs,
    /// The learning algorithm.
    #[arg(long, value_enum, default_value = "dqn")]
    algo: AlgoArg,
    /// How the phase enters the network.
    #[arg(long, value_enum, default_value = "phase")]
    variant: VariantArg,
    /// Control points of a `phase` network (default 4).
    #[arg(long)]
    k: Option<usize>,
    /// Seed of everything random in the run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Environment steps (default: the paper's 50,000). With --algo ddpg or td3 the short
    /// budget S, which --protocol scales (default: Table 3's S, 50,000, so L is 200,000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    steps: Option<u64>,
    #[command(flatten)]
    dqn: DqnArgs,
    #[command(flatten)]
    actor_critic: ActorCriticArgs,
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
    /// Steps between checkpoints written to OUT/checkpoint.bin (0: none).
    #[arg(long, default_value_t = 10_000)]
    checkpoint_every: u64,
}

/// DDPG's and TD3's options; each hyperparameter defaults to the learner's own.
#[derive(clap::Args, Debug, Default)]
pub(super) struct ActorCriticArgs {
    /// DDPG/TD3: the paper's training protocol.
    #[arg(long, value_enum)]
    protocol: Option<ProtocolArg>,
    /// DDPG/TD3: the phase estimator HEIGHT,VELOCITY,N,LOW,HIGH for ip, ip-sincos and phase
    /// under S and L.
    #[arg(long, conflicts_with = "estimator_from")]
    estimator: Option<String>,
    /// DDPG/TD3: derive the estimator's thresholds from this trained np policy's motion.
    #[arg(long, value_name = "NP_POLICY")]
    estimator_from: Option<PathBuf>,
    /// DDPG/TD3: actor learning rate.
    #[arg(long)]
    actor_lr: Option<f64>,
    /// DDPG/TD3: critic learning rate.
    #[arg(long)]
    critic_lr: Option<f64>,
    /// DDPG/TD3: soft target update rate.
    #[arg(long)]
    tau: Option<f32>,
    /// DDPG/TD3: 2 runs each update's independent passes side by side on a second core (the
    /// results are the same bits at any count).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    threads: usize,
    /// DDPG/TD3: where the critic takes the action in (default: first-layer for DDPG, as its
    /// paper and this one did; input for TD3, as Fujimoto et al. did).
    #[arg(long, value_enum)]
    critic_action: Option<CriticActionArg>,
    /// DDPG/TD3: evaluate the current actor through the runtime every N environment steps,
    /// appending `env_step,mean_return,mean_steps` to OUT/eval.csv (default 10,000; 0: never).
    #[arg(long, value_name = "N")]
    eval_every: Option<u64>,
    /// DDPG/TD3: greedy episodes per evaluation during training (default 10).
    #[arg(long, value_name = "M")]
    eval_episodes: Option<usize>,
    /// DDPG/TD3: seed of the evaluation environment during training (default 54321).
    #[arg(long)]
    eval_seed: Option<u64>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum CriticActionArg {
    /// Beside the first hidden layer's output (Lillicrap et al.; this paper).
    FirstLayer,
    /// With the observation at the critic's input (Fujimoto et al.'s TD3).
    Input,
}

/// DQN's hyperparameters; each defaults to `DqnConfig::default()`.
#[derive(clap::Args, Debug, Default)]
pub(super) struct DqnArgs {
    /// Adam learning rate.
    #[arg(long)]
    lr: Option<f64>,
    /// Discount.
    #[arg(long)]
    gamma: Option<f32>,
    /// Minibatch size.
    #[arg(long)]
    batch: Option<usize>,
    /// Steps between target-network copies.
    #[arg(long)]
    target_period: Option<u64>,
    /// Steps over which epsilon decays to its final value.
    #[arg(long)]
    epsilon_decay: Option<u64>,
    /// Final exploration rate.
    #[arg(long)]
    epsilon_end: Option<f32>,
    /// Steps of exploration before learning starts.
    #[arg(long)]
    learning_starts: Option<u64>,
    /// Gradient updates per environment step.
    #[arg(long)]
    updates_per_step: Option<u32>,
    /// Huber loss (delta 1) instead of the paper's squared error.
    #[arg(long)]
    huber: bool,
    /// DRQN: steps per training sequence (default 8).
    #[arg(long)]
    sequence_length: Option<usize>,
    /// DRQN: leading steps of each sequence left out of the loss (default 0).
    #[arg(long)]
    burn_in: Option<usize>,
}

impl DqnArgs {
    fn apply(&self, c: &mut crate::algos::dqn::DqnConfig) {
        c.lr = self.lr.unwrap_or(c.lr);
        c.gamma = self.gamma.unwrap_or(c.gamma);
        c.batch = self.batch.unwrap_or(c.batch);
        c.target_period = self.target_period.unwrap_or(c.target_period);
        c.epsilon_decay = self.epsilon_decay.unwrap_or(c.epsilon_decay);
        c.epsilon_end = self.epsilon_end.unwrap_or(c.epsilon_end);
        c.learning_starts = self.learning_starts.unwrap_or(c.learning_starts);
        c.updates_per_step = self.updates_per_step.unwrap_or(c.updates_per_step);
        c.huber |= self.huber;
    }

    fn sequence(&self) -> crate::algos::drqn::SequenceConfig {
        let d = crate::algos::drqn::SequenceConfig::default();
        crate::algos::drqn::SequenceConfig {
            length: self.sequence_length.unwrap_or(d.length),
            burn_in: self.burn_in.unwrap_or(d.burn_in),
        }
    }
}

pub(super) fn train(a: TrainArgs) -> Result<()> {
    use crate::algos::dqn::DqnConfig;
    use crate::experiments::run::{self, RunSpec};
    if a.task.env.body().is_some() {
        return train_locomotion(a);
    }
    let ac = &a.actor_critic;
    if ac.protocol.is_some()
        || ac.estimator.is_some()
        || ac.estimator_from.is_some()
        || ac.actor_lr.is_some()
        || ac.critic_lr.is_some()
        || ac.tau.is_some()
        || ac.critic_action.is_some()
        || ac.eval_every.is_some()
        || ac.eval_episodes.is_some()
        || ac.eval_seed.is_some()
    {
        return Err(Error::Usage(
            "--protocol, --estimator, --estimator-from, --actor-lr, --critic-lr, --tau, \
             --critic-action and --eval-* are DDPG's and TD3's (add --algo ddpg or td3 and a \
             MuJoCo --env)"
                .into(),
        ));
    }
    let (mut dqn, recurrent, frames) = match a.algo {
        AlgoArg::Dqn => (DqnConfig::default(), None, 3),
        AlgoArg::Drqn => (DqnConfig::drqn(), Some(a.dqn.sequence()), 1),
        AlgoArg::Ddpg | AlgoArg::Td3 => return train_locomotion(a),
    };
    if recurrent.is_none() && (a.dqn.sequence_length.is_some() || a.dqn.burn_in.is_some()) {
        return Err(Error::Usage(
            "--sequence-length and --burn-in are DRQN's (add --algo drqn)".into(),
        ));
    }
    if let Some(steps) = a.steps {
        dqn.steps = steps;
    }
    a.dqn.apply(&mut dqn);
    let spec = RunSpec {
        env: a.task.spec()?,
        variant: variant_of(a.variant, a.k)?,
        seed: a.seed,
        dqn,
        recurrent,
        frames,
    };
    let _folder = run::RunFolder::claim(&a.out, a.resume, a.force)?;
    write_config(&a, grid_config(&spec, &a))?;
    let (bar, on_episode) = training_progress(spec.dqn.steps, a.quiet, 100)?;
    let ck = run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every,
        resume: a.resume,
    };
    let out = run::train_checkpointed(&spec, Some(ck), on_episode)?;
    bar.finish();
    print_resumed(&a.out, out.resumed_at);
    run::write(&a.out, &out)?;
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}

/// Writes `OUT/config.toml`, unless a resumed run's folder has one already (a resumed run's
/// flags are the first run's, or its checkpoint refuses them: the file stays as it was).
fn write_config(a: &TrainArgs, config: RunConfig) -> Result<()> {
    if a.resume && a.out.join("config.toml").exists() {
        return Ok(());
    }
    config.write(&a.out)
}

/// What every run's configuration starts with: the task, the learner, the variant, the seed.
fn common_config(a: &TrainArgs, algo: &str, variant: &Variant, seed: u64) -> RunConfig {
    let mut c = RunConfig::new();
    c.string("env", a.task.env.name())
        .string("algo", algo)
        .string("variant", variant.name());
    if let Variant::Functioned { control_points } = *variant {
        c.integer("k", u64::from(control_points));
    }
    c.integer("seed", seed);
    c
}

/// `OUT/config.toml` for a DQN or DRQN run.
fn grid_config(spec: &crate::experiments::run::RunSpec, a: &TrainArgs) -> RunConfig {
    use crate::experiments::run::EnvSpec;
    let mut c = common_config(a, spec.algorithm(), &spec.variant, spec.seed);
    match &spec.env {
        EnvSpec::Freeway { setting } => {
            c.string("setting", setting);
        }
        EnvSpec::Wind { p_wind, directions } => {
            c.float("p-wind", p_wind)
                .integer("directions", u64::from(*directions));
        }
        EnvSpec::Locomotion { .. } => {}
    }
    let d = &spec.dqn;
    c.integer("steps", d.steps)
        .float("lr", d.lr)
        .float("gamma", d.gamma)
        .integer("batch", d.batch as u64)
        .integer("target-period", d.target_period)
        .integer("epsilon-decay", d.epsilon_decay)
        .float("epsilon-end", d.epsilon_end)
        .integer("learning-starts", d.learning_starts)
        .integer("updates-per-step", u64::from(d.updates_per_step))
        .flag("huber", d.huber);
    if let Some(r) = &spec.recurrent {
        c.integer("sequence-length", r.length as u64)
            .integer("burn-in", r.burn_in as u64);
    }
    c.integer("checkpoint-every", a.checkpoint_every)
        .comment(&format!(
            "Fixed for {} (no flag): hidden {:?}, replay {}, epsilon from {}, {} frame(s).",
            spec.algorithm(),
            d.hidden,
            d.replay,
            d.epsilon_start,
            spec.frames
        ));
    c
}

/// `OUT/config.toml` for a DDPG or TD3 run.
fn locomotion_config(
    spec: &crate::experiments::locomotion::LocomotionSpec,
    a: &TrainArgs,
) -> RunConfig {
    let config = &spec.config;
    let mut c = common_config(a, config.learner.name(), &spec.variant, spec.seed);
    c.string("protocol", spec.protocol.name())
        .integer("steps", spec.short_steps);
    if let Some(e) = &spec.estimator {
        c.string(
            "estimator",
            &format!(
                "{},{},{},{},{}",
                e.height_index, e.velocity_index, e.phases, e.low, e.high
            ),
        );
    }
    let nets = &config.nets;
    c.float("actor-lr", nets.actor_lr)
        .float("critic-lr", nets.critic_lr)
        .float("tau", nets.tau)
        .float("gamma", nets.gamma)
        .integer("batch", config.batch as u64)
        .integer("learning-starts", config.learning_starts)
        .string(
            "critic-action",
            match nets.critic_action {
                crate::algos::ddpg::CriticAction::FirstLayer => "first-layer",
                crate::algos::ddpg::CriticAction::Input => "input",
            },
        );
    match &spec.eval {
        Some(e) => c
            .integer("eval-every", e.every)
            .integer("eval-episodes", e.episodes as u64)
            .integer("eval-seed", e.seed),
        None => c.integer("eval-every", 0),
    };
    c.integer("threads", spec.threads as u64)
        .integer("checkpoint-every", a.checkpoint_every)
        .comment(&format!(
            "Fixed for {} (no flag): hidden {:?}, replay {}, exploration {:?}, twin critics {}, \
             policy delay {}, target noise {} clipped to {}.",
            config.learner.name(),
            nets.hidden,
            config.replay,
            config.exploration,
            nets.twin_critics,
            nets.policy_delay,
            nets.target_noise,
            nets.target_noise_clip
        ));
    c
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

/// The evaluation during training that `--eval-every`, `--eval-episodes` and `--eval-seed`
/// ask for (Table 3's by default).
fn periodic_eval(
    ac: &ActorCriticArgs,
) -> Result<Option<crate::experiments::locomotion::PeriodicEval>> {
    let d = crate::experiments::table3::PERIODIC_EVAL;
    let every = ac.eval_every.unwrap_or(d.every);
    let episodes = ac.eval_episodes.unwrap_or(d.episodes);
    if every == 0 {
        if ac.eval_episodes.is_some() || ac.eval_seed.is_some() {
            return Err(Error::Usage(
                "--eval-episodes and --eval-seed need evaluations (--eval-every is 0)".into(),
            ));
        }
        return Ok(None);
    }
    if episodes == 0 {
        return Err(Error::Usage("--eval-episodes must be at least 1".into()));
    }
    Ok(Some(crate::experiments::locomotion::PeriodicEval {
        every,
        episodes,
        seed: ac.eval_seed.unwrap_or(d.seed),
    }))
}

/// `train` for DDPG and TD3 on the MuJoCo tasks.
fn train_locomotion(a: TrainArgs) -> Result<()> {
    use crate::algos::actor_critic::{ActorCriticConfig, Learner};
    use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
    let (Some(body), learner) = (
        a.task.env.body(),
        match a.algo {
            AlgoArg::Ddpg => Learner::Ddpg,
            AlgoArg::Td3 => Learner::Td3,
            AlgoArg::Dqn | AlgoArg::Drqn => {
                return Err(Error::Usage(
                    "the MuJoCo tasks have continuous actions: use --algo ddpg or td3".into(),
                ));
            }
        },
    ) else {
        return Err(Error::Usage(
            "DDPG and TD3 train on the MuJoCo tasks: --env hopper-v5 or walker2d-v5".into(),
        ));
    };
    let d = &a.dqn;
    if d.lr.is_some()
        || d.target_period.is_some()
        || d.epsilon_decay.is_some()
        || d.epsilon_end.is_some()
        || d.updates_per_step.is_some()
        || d.huber
        || d.sequence_length.is_some()
        || d.burn_in.is_some()
    {
        return Err(Error::Usage(
            "that flag is DQN's; DDPG and TD3 take --actor-lr, --critic-lr, --tau, --batch, \
             --gamma and --learning-starts"
                .into(),
        ));
    }
    let ac = &a.actor_critic;
    let mut config = ActorCriticConfig::of(learner);
    config.batch = d.batch.unwrap_or(config.batch);
    config.learning_starts = d.learning_starts.unwrap_or(config.learning_starts);
    config.nets.gamma = d.gamma.unwrap_or(config.nets.gamma);
    config.nets.actor_lr = ac.actor_lr.unwrap_or(config.nets.actor_lr);
    config.nets.critic_lr = ac.critic_lr.unwrap_or(config.nets.critic_lr);
    config.nets.tau = ac.tau.unwrap_or(config.nets.tau);
    if let Some(c) = ac.critic_action {
        config.nets.critic_action = match c {
            CriticActionArg::FirstLayer => crate::algos::ddpg::CriticAction::FirstLayer,
            CriticActionArg::Input => crate::algos::ddpg::CriticAction::Input,
        };
    }
    let estimator = match (&ac.estimator, &ac.estimator_from) {
        (Some(e), _) => Some(parse_estimator(e)?),
        (None, Some(path)) => {
            if !path.exists() {
                return Err(Error::Usage(format!(
                    "--estimator-from {}: no such policy yet; it is written by the run in {}, \
                     which must finish first (an earlier stage of a sweep's plan)",
                    path.display(),
                    path.parent()
                        .map_or(".".into(), |p| p.display().to_string())
                )));
            }
            let e = locomotion::derive_estimator(body, &policy_file::read_policy(path)?)?;
            outln!(
                "estimator from {}: height obs[{}], velocity obs[{}], {} phases, {} .. {}",
                path.display(),
                e.height_index,
                e.velocity_index,
                e.phases,
                e.low,
                e.high
            );
            Some(e)
        }
        (None, None) => None,
    };
    let protocol = match ac.protocol.unwrap_or(ProtocolArg::S) {
        ProtocolArg::S => Protocol::Short,
        ProtocolArg::L => Protocol::Long,
        ProtocolArg::Ft => Protocol::FineTune,
    };
    let spec = LocomotionSpec {
        body,
        variant: variant_of(a.variant, a.k)?,
        protocol,
        short_steps: a.steps.unwrap_or(crate::experiments::table3::SHORT_STEPS),
        seed: a.seed,
        estimator,
        config,
        threads: ac.threads,
        eval: periodic_eval(ac)?,
    };
    let _folder = crate::experiments::run::RunFolder::claim(&a.out, a.resume, a.force)?;
    write_config(&a, locomotion_config(&spec, &a))?;
    let total = protocol.total_steps(spec.short_steps);
    let (bar, on_episode) = training_progress(total, a.quiet, 20)?;
    let shown = bar.clone();
    let on_eval = move |p: &crate::experiments::logs::EvalPoint| {
        shown.println(format!(
            "step {}: evaluation return {:.1} ({:.0} steps per episode)",
            p.env_step, p.mean_return, p.mean_steps
        ));
    };
    let ck = crate::experiments::run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every,
        resume: a.resume,
    };
    let out = locomotion::train(&spec, Some(ck), on_episode, on_eval)?;
    bar.finish();
    print_resumed(&a.out, out.resumed_at);
    out.write(&a.out, spec.eval.is_some())?;
    if let Some(e) = out.estimator {
        outln!(
            "phase estimator in the policy: height obs[{}], velocity obs[{}], {} phases, {} .. {}",
            e.height_index,
            e.velocity_index,
            e.phases,
            e.low,
            e.high
        );
    }
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}
