//! `bench --what ddpg-train`: DDPG and TD3 training speed on a MuJoCo task.

use super::{BenchArgs, TrainRow, emit, median_rate};
use crate::nn::par_from_threads;
use crate::{Error, Result};

/// DDPG and TD3 training speed per variant on a MuJoCo task: median over `rounds` fresh runs
/// (after a warm-up run) of the steps after the random warm-up, one update per step.
pub(super) fn run(a: &BenchArgs) -> Result<()> {
    use crate::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining, Learner};
    use crate::envs::{Body, Locomotion};
    use crate::experiments::grid_tables::VARIANTS;
    let body = Body::parse(&a.env).ok_or_else(|| {
        Error::Usage(format!(
            "--env {}: ddpg-train runs hopper-v5 or walker2d-v5",
            a.env
        ))
    })?;
    // Any valid thresholds do for timing: the estimator costs the same at every height.
    let (height_index, velocity_index) = body.estimator_inputs();
    let estimator = phaserl_export::EstimatorSpec {
        height_index,
        velocity_index,
        phases: 8,
        low: 1.0,
        high: 1.3,
    };
    if a.threads.contains(&0) {
        return Err(Error::Usage("--threads must be positive".into()));
    }
    if !a.json {
        outln!(
            "DDPG and TD3 training on {}: environment steps per second with learning (one update per step), {} steps per run, median of {} runs",
            body.name(),
            a.steps,
            a.rounds
        );
        outln!("| learner | variant | threads | steps/s |");
        outln!("|---|---|---|---|");
    }
    let learners = [Learner::Ddpg, Learner::Td3];
    if let Some(o) = a.only.iter().find(|o| {
        learners.iter().all(|l| l.name() != o.as_str())
            && VARIANTS.iter().all(|v| v.name() != o.as_str())
    }) {
        return Err(Error::Usage(format!(
            "--only {o}: neither a learner (ddpg, td3) nor a variant (np, ip, ip-sincos, phase)"
        )));
    }
    let wanted = |name: &str| a.only.is_empty() || a.only.iter().any(|o| o == name);
    for learner in learners
        .into_iter()
        .filter(|l| wanted(l.name()) || a.only.iter().all(|o| o != "ddpg" && o != "td3"))
    {
        for variant in VARIANTS.into_iter().filter(|v| {
            wanted(v.name())
                || a.only
                    .iter()
                    .all(|o| VARIANTS.iter().all(|w| w.name() != o))
        }) {
            for &threads in &a.threads {
                let config = ActorCriticConfig::of(learner);
                let warm = config.learning_starts;
                let setup = || -> Result<_> {
                    let mut env = Locomotion::new(body, 1, Some(estimator))?;
                    let par = par_from_threads(threads);
                    let mut t =
                        ActorCriticTraining::new(&mut env, variant, variant, config, 1, par)?;
                    t.run(&mut env, warm, |_| {})?;
                    Ok((env, t))
                };
                let rate = median_rate(a.rounds, 1, setup, |(env, t)| {
                    t.run(env, warm + a.steps, |_| {})
                })? * a.steps as f64;
                let row = TrainRow {
                    algorithm: learner.name(),
                    variant: variant.name(),
                    env: body.name().into(),
                    steps: a.steps,
                    updates_per_step: 1,
                    threads,
                    steps_per_s: rate,
                };
                emit(a.json, &row, || {
                    outln!(
                        "| {} | {} | {} | {:.1} |",
                        row.algorithm,
                        row.variant,
                        row.threads,
                        row.steps_per_s
                    );
                })?;
            }
        }
    }
    Ok(())
}
