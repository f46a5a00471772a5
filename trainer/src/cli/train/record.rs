//! `OUT/config.toml`: the run's whole plan, as a [`RunSpec`] with every value it used, which
//! `--config` reads back.

use phaserl_export::Variant;

use super::plan::TrainPlan;
use crate::Result;
use crate::cli::train::TrainArgs;
use crate::experiments::spec::{RunSpec, actor_critic_note, dqn_note};

/// Writes `OUT/config.toml`, unless a resumed run's folder has one already (a resumed run's
/// flags are the first run's, or its checkpoint refuses them: the file stays as it was).
pub(super) fn write_config(a: &TrainArgs, plan: &TrainPlan) -> Result<()> {
    if a.resume && a.out.join("config.toml").exists() {
        return Ok(());
    }
    let (spec, note) = match plan {
        TrainPlan::Grid(spec) => grid_config(spec, a)?,
        TrainPlan::Locomotion { spec, .. } => locomotion_config(spec, a)?,
        TrainPlan::Branch { spec, parent } => branch_config(spec, parent, a),
    };
    spec.write_config(&a.out, &note)
}

/// What every run's configuration starts with: the task, the learner, the variant, the seed;
/// then `rest`.
fn common_config(
    a: &TrainArgs,
    algo: &str,
    variant: &Variant,
    seed: u64,
    rest: RunSpec,
) -> RunSpec {
    RunSpec {
        env: a.run.env.clone(),
        algo: Some(algo.into()),
        variant: Some(variant.name().into()),
        k: control_points(variant),
        seed: Some(seed),
        ..rest
    }
}

/// `k` for a phase variant.
fn control_points(variant: &Variant) -> Option<usize> {
    match *variant {
        Variant::Functioned { control_points } => Some(usize::from(control_points)),
        _ => None,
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
) -> (RunSpec, String) {
    // One `k` serves both (a phase actor's, else a phase critic's).
    let phase = [spec.variant, spec.critic()]
        .into_iter()
        .find(|v| matches!(v, Variant::Functioned { .. }));
    let nets = &spec.config.nets;
    let settings = RunSpec {
        branch_from: Some(parent.dir().to_path_buf()),
        parent_step: Some(parent.step()),
        parent_crc32: Some(format!("{:08x}", parent.checksum())),
        steps: Some(spec.total_steps() - parent.step()),
        variant: Some(spec.variant.name().into()),
        critic_variant: Some(spec.critic().name().into()),
        k: phase.as_ref().and_then(control_points),
        lr_scale: Some(a.run.lr_scale.unwrap_or(1.0)),
        estimator: match (parent.estimator(), &spec.estimator) {
            (None, Some(e)) => Some(estimator_flag(e)),
            _ => None,
        },
        threads: Some(spec.threads),
        checkpoint_every: Some(a.checkpoint_every()),
        ..RunSpec::default()
    };
    let fixed = format!(
        "The parent: {}, at step {} of its run ({}). The branch: {} steps in all, actor-lr {} \
         and critic-lr {}, estimator {:?}.",
        parent.dir().display(),
        parent.step(),
        parent.parent().identity(),
        spec.total_steps(),
        nets.actor_lr,
        nets.critic_lr,
        spec.estimator
    );
    (settings, fixed)
}

/// `OUT/config.toml` for a DQN or DRQN run.
fn grid_config(
    spec: &crate::experiments::run::GridSpec,
    a: &TrainArgs,
) -> Result<(RunSpec, String)> {
    use crate::experiments::run::EnvSpec;
    let d = &spec.dqn;
    let mut c = RunSpec {
        sequence_length: spec.recurrent.as_ref().map(|r| r.length),
        burn_in: spec.recurrent.as_ref().map(|r| r.burn_in),
        checkpoint_every: Some(a.checkpoint_every()),
        ..common_config(
            a,
            spec.algorithm(),
            &spec.variant,
            spec.seed,
            RunSpec::of_dqn(d),
        )
    };
    match &spec.env {
        EnvSpec::Freeway { setting } => c.setting = Some(setting.as_str().into()),
        EnvSpec::Wind { p_wind, directions } => {
            c.p_wind = Some(*p_wind);
            c.directions = Some(*directions);
        }
        #[cfg(feature = "mujoco")]
        EnvSpec::Locomotion { .. } => {}
    }
    Ok((c, dqn_note(spec.algorithm(), d, spec.frames)))
}

/// `OUT/config.toml` for a DDPG or TD3 run.
fn locomotion_config(
    spec: &crate::experiments::locomotion::LocomotionSpec,
    a: &TrainArgs,
) -> Result<(RunSpec, String)> {
    let config = &spec.config;
    let (every, episodes, seed) = match &spec.eval {
        Some(e) => (e.every, Some(e.episodes), Some(e.seed)),
        None => (0, None, None),
    };
    let c = RunSpec {
        critic_variant: spec.critic_variant.map(|v| v.name().into()),
        protocol: Some(spec.protocol.name().into()),
        steps: Some(spec.short_steps),
        estimator: spec.estimator.as_ref().map(estimator_flag),
        eval_every: Some(every),
        eval_episodes: episodes,
        eval_seed: seed,
        threads: Some(spec.threads),
        checkpoint_every: Some(a.checkpoint_every()),
        ..common_config(
            a,
            config.learner.name(),
            &spec.variant,
            spec.seed,
            RunSpec::of_actor_critic(config),
        )
    };
    Ok((c, actor_critic_note(config)))
}
