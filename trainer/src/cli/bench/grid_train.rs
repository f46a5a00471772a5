//! `bench --what dqn-train` and `drqn-train`: DQN and DRQN training speed on Freeway.

use super::{BenchArgs, TrainRow, emit, median_rate};
use crate::Result;

/// DQN or DRQN training speed per variant: median over `rounds` fresh runs (after a warm-up
/// run), with the sweep's own settings.
pub(super) fn run(a: &BenchArgs, recurrent: bool) -> Result<()> {
    use crate::algos::dqn::DqnConfig;
    use crate::algos::drqn::SequenceConfig;
    use crate::experiments::grid_tables::VARIANTS;
    use crate::experiments::run::{self, EnvSpec, GridSpec};
    let env = EnvSpec::Freeway {
        setting: crate::envs::NamedSetting::parse("8:8,pi:0")?,
    };
    let (base, sequence, frames) = if recurrent {
        (DqnConfig::drqn(), Some(SequenceConfig::default()), 1)
    } else {
        (DqnConfig::default(), None, 3)
    };
    if !a.json {
        let what = match sequence {
            Some(s) => format!(
                "DRQN training on {}, GRU 8 then 8 ReLU, batches of {} sequences x {} steps",
                env.name(),
                base.batch,
                s.length
            ),
            None => format!(
                "DQN training on {}, 8-8 network, batches of {}",
                env.name(),
                base.batch
            ),
        };
        outln!(
            "{what}, {} steps per run, {} updates per step",
            a.steps,
            base.updates_per_step
        );
        outln!("{:>10} {:>14}", "variant", "env steps/s");
    }
    for variant in VARIANTS {
        let spec = GridSpec {
            env: env.clone(),
            variant,
            seed: 1,
            dqn: DqnConfig {
                steps: a.steps,
                ..base.clone()
            },
            recurrent: sequence,
            frames,
        };
        let rate = median_rate(
            a.rounds,
            1,
            || Ok(()),
            |_| run::train(&spec, |_| {}).map(drop),
        )? * a.steps as f64;
        let row = TrainRow {
            algorithm: spec.algorithm(),
            variant: variant.name(),
            env: env.name(),
            steps: a.steps,
            updates_per_step: spec.dqn.updates_per_step,
            threads: 1,
            steps_per_s: rate,
        };
        emit(a.json, &row, || {
            outln!("{:>10} {:>14.0}", row.variant, row.steps_per_s);
        })?;
    }
    Ok(())
}
