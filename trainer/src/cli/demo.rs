//! `phaserl demo`: the main job.

use std::path::PathBuf;

use phaserl_export::Variant;

use crate::Result;

#[derive(clap::Args, Debug)]
pub(super) struct DemoArgs {
    /// Training steps per policy.
    #[arg(long, default_value_t = 50_000)]
    steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the two runs.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
}

pub(super) fn demo(a: DemoArgs) -> Result<()> {
    use crate::experiments::grid_tables::evaluate_policy;
    use crate::experiments::run::{self, EnvSpec, GridSpec};
    let env = EnvSpec::Freeway {
        setting: crate::envs::NamedSetting::parse("8:8,pi:0")?,
    };
    outln!(
        "Freeway On-Ramp R 8:8,pi:0: training DQN for {} steps per variant (seed {}), then 1000 greedy episodes from (5, 0) through the runtime",
        a.steps,
        a.seed
    );
    let mut rows = Vec::new();
    for (variant, name) in [
        (Variant::Functioned { control_points: 4 }, "phase"),
        (Variant::InputPhase, "ip"),
    ] {
        let dqn = crate::algos::dqn::DqnConfig {
            steps: a.steps,
            ..Default::default()
        };
        let spec = GridSpec {
            env: env.clone(),
            variant,
            seed: a.seed,
            dqn,
            recurrent: None,
            frames: 3,
        };
        let t = std::time::Instant::now();
        let out = run::train(&spec, |_| {})?;
        let dir = a.out.join(name);
        run::write(&dir, &out)?;
        let stats = evaluate_policy(&env, &out.policy, 1000)?;
        rows.push((
            name,
            stats,
            t.elapsed().as_secs_f64(),
            dir.join("policy.phrl"),
        ));
    }
    outln!(
        "{:>8} {:>16} {:>18} {:>9}  policy",
        "variant",
        "steps",
        "return",
        "seconds"
    );
    for (name, s, secs, path) in rows {
        outln!(
            "{name:>8} {:>8.1} ± {:<5.1} {:>9.1} ± {:<6.1} {secs:>9.1}  {}",
            s.steps.mean,
            s.steps.ci95,
            s.ret.mean,
            s.ret.ci95,
            path.display()
        );
    }
    outln!(
        "(Paper, Table 1 feed-forward: Phase-DQN 24 steps, -18 return; DQN-IP 19 steps, -31.5.)"
    );
    Ok(())
}
