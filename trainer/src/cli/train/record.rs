//! `OUT/config.toml`: the run's whole plan as the flags `--config` reads back.

use super::super::config::RunConfig;
use super::plan::TrainPlan;
use super::*;

/// Writes `OUT/config.toml`, unless a resumed run's folder has one already (a resumed run's
/// flags are the first run's, or its checkpoint refuses them: the file stays as it was).
pub(super) fn write_config(a: &TrainArgs, plan: &TrainPlan) -> Result<()> {
    if a.resume && a.out.join("config.toml").exists() {
        return Ok(());
    }
    match plan {
        TrainPlan::Grid(spec) => grid_config(spec, a),
        TrainPlan::Locomotion { spec, .. } => locomotion_config(spec, a),
    }
    .write(&a.out)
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
    c
}
