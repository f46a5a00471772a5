//! `OUT/config.toml`: the run's whole plan as the flags `--config` reads back.

use phaserl_export::Variant;

use super::super::config::RunConfig;
use super::plan::TrainPlan;
use crate::Result;
use crate::cli::train::TrainArgs;

/// Writes `OUT/config.toml`, unless a resumed run's folder has one already (a resumed run's
/// flags are the first run's, or its checkpoint refuses them: the file stays as it was).
pub(super) fn write_config(a: &TrainArgs, plan: &TrainPlan) -> Result<()> {
    if a.resume && a.out.join("config.toml").exists() {
        return Ok(());
    }
    match plan {
        TrainPlan::Grid(spec) => grid_config(spec, a)?,
        TrainPlan::Locomotion { spec, .. } => locomotion_config(spec, a)?,
        TrainPlan::Branch { spec, parent } => branch_config(spec, parent, a),
    }
    .write(&a.out)
}

/// What every run's configuration starts with: the task, the learner, the variant, the seed.
fn common_config(a: &TrainArgs, algo: &str, variant: &Variant, seed: u64) -> Result<RunConfig> {
    let mut c = RunConfig::new();
    c.string("env", a.task()?.env.name())
        .string("algo", algo)
        .string("variant", variant.name());
    control_points(&mut c, variant);
    c.integer("seed", seed);
    Ok(c)
}

/// `k = N` for a phase variant.
fn control_points(c: &mut RunConfig, variant: &Variant) {
    if let Variant::Functioned { control_points } = *variant {
        c.integer("k", u64::from(control_points));
    }
}

/// `HEIGHT,VELOCITY,N,LOW,HIGH`, as `--estimator` reads it.
fn estimator_flag(e: &phaserl_export::EstimatorSpec) -> String {
    format!(
        "{},{},{},{},{}",
        e.height_index, e.velocity_index, e.phases, e.low, e.high
    )
}

/// `OUT/config.toml` for a branch: the parent (folder, checkpoint step and CRC-32) and the
/// change, every choice written out; the parent's own settings are in its config.toml.
fn branch_config(
    spec: &crate::experiments::locomotion::LocomotionSpec,
    parent: &crate::experiments::branch::Branch,
    a: &TrainArgs,
) -> RunConfig {
    let mut c = RunConfig::new();
    c.string("branch-from", &parent.dir().display().to_string())
        .integer("parent-step", parent.step())
        .string("parent-crc32", &format!("{:08x}", parent.checksum()))
        .integer("steps", spec.total_steps() - parent.step())
        .string("variant", spec.variant.name())
        .string("critic-variant", spec.critic().name());
    // One `k` serves both (a phase actor's, else a phase critic's).
    let phase = [spec.variant, spec.critic()]
        .into_iter()
        .find(|v| matches!(v, Variant::Functioned { .. }));
    if let Some(v) = phase {
        control_points(&mut c, &v);
    }
    c.float("lr-scale", a.lr_scale.unwrap_or(1.0));
    if let (None, Some(e)) = (parent.estimator(), &spec.estimator) {
        c.string("estimator", &estimator_flag(e));
    }
    let nets = &spec.config.nets;
    c.integer("threads", spec.threads as u64)
        .integer("checkpoint-every", a.checkpoint_every)
        .comment(&format!(
            "The parent: {}, at step {} of its run ({}). The branch: {} steps in all, actor-lr \
             {} and critic-lr {}, estimator {:?}.",
            parent.dir().display(),
            parent.step(),
            parent.parent().identity(),
            spec.total_steps(),
            nets.actor_lr,
            nets.critic_lr,
            spec.estimator
        ));
    c
}

/// `OUT/config.toml` for a DQN or DRQN run.
fn grid_config(spec: &crate::experiments::run::RunSpec, a: &TrainArgs) -> Result<RunConfig> {
    use crate::experiments::run::EnvSpec;
    let mut c = common_config(a, spec.algorithm(), &spec.variant, spec.seed)?;
    match &spec.env {
        EnvSpec::Freeway { setting } => {
            c.string("setting", setting.as_str());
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
    Ok(c)
}

/// `OUT/config.toml` for a DDPG or TD3 run.
fn locomotion_config(
    spec: &crate::experiments::locomotion::LocomotionSpec,
    a: &TrainArgs,
) -> Result<RunConfig> {
    let config = &spec.config;
    let mut c = common_config(a, config.learner.name(), &spec.variant, spec.seed)?;
    if let Some(v) = spec.critic_variant {
        c.string("critic-variant", v.name());
    }
    c.string("protocol", spec.protocol.name())
        .integer("steps", spec.short_steps);
    if let Some(e) = &spec.estimator {
        c.string("estimator", &estimator_flag(e));
    }
    let nets = &config.nets;
    c.float("actor-lr", nets.actor_lr)
        .float("critic-lr", nets.critic_lr)
        .float("tau", nets.tau)
        .float("gamma", nets.gamma)
        .integer("batch", config.batch as u64)
        .integer("learning-starts", config.learning_starts)
        .string("critic-action", nets.critic_action.name());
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
    Ok(c)
}
