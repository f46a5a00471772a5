//! The paper's Table 3: DDPG's `np`, `ip` and `phase` variants on Hopper and Walker under the
//! short, long and fine-tune protocols, and the same comparison with TD3; each cell the mean
//! over seeds of a 100-episode greedy evaluation through the runtime, beside the mean of the
//! run's last five evaluations during training.
//!
//! The paper's budgets (10,000 and 40,000 episodes) do not fit two cores; the sweep uses
//! [`SHORT_STEPS`] environment steps for S and four times that for L, equal across variants.
//! Every `ip` and `phase` run under S and L reads the thresholds derived from a trained `np`
//! run of the same body and seed (DDPG's `np` S, TD3's `np` L): those runs are stage 1, and
//! everything else stage 2. Each run checkpoints as it goes; a run whose `eval.json` exists is
//! not run again and a partial one resumes from its checkpoint, so an interrupted sweep picks up
//! where it stopped.
//!
//! This module plans and runs the sweep; `report` reads the finished runs back into the
//! table, its statistics and its curves.

mod report;

pub use report::{
    Cell, Finished, cell, collect, comparisons, curves, markdown, statistics_markdown,
};

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;

use crate::Result;
use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::ddpg::CriticAction;
use crate::envs::Body;
use crate::experiments::eval::evaluate;
use crate::experiments::grid_tables::EvalRecord;
use crate::experiments::locomotion::{self, LocomotionSpec, PeriodicEval, Protocol};
use crate::experiments::run::{Checkpointing, EnvSpec};
use crate::experiments::spec::RunSpec;
use crate::files::policy_file;

/// The short budget S in environment steps (L is four times this): where DDPG and TD3 start to
/// hop on Hopper and walk on Walker2d.
pub const SHORT_STEPS: u64 = 50_000;
/// Seeds per cell.
pub const SEEDS: u64 = 3;
/// Evaluation episodes per finished run.
pub const EVAL_EPISODES: usize = 100;
/// Seed of every evaluation.
pub const EVAL_SEED: u64 = 54_321;
/// Evaluation during training: every 10,000 steps, 10 episodes, the evaluation seed.
pub const PERIODIC_EVAL: PeriodicEval = PeriodicEval {
    every: 10_000,
    episodes: 10,
    seed: EVAL_SEED,
};
/// The periodic evaluations a cell's "last evaluations" figure averages (TD3's paper's habit).
pub const LAST_EVALS: usize = 5;
/// Steps between a run's checkpoints.
pub const CHECKPOINT_EVERY: u64 = 10_000;
/// The two bodies, in the paper's order.
pub const BODIES: [Body; 2] = [Body::Hopper, Body::Walker2d];

/// A column's budget: the short one, or four times it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Budget {
    /// S.
    Short,
    /// L = 4 S.
    Long,
}

/// One column of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The variant.
    pub variant: Variant,
    /// The protocol.
    pub protocol: Protocol,
    /// The budget (implied by S and L; fine-tuning runs at either).
    pub budget: Budget,
    /// The critic's action entry, where the column departs from the learner's own.
    pub critic_action: Option<CriticAction>,
}

const PHASE: Variant = Variant::Functioned { control_points: 4 };

const fn column(variant: Variant, protocol: Protocol) -> Column {
    Column {
        variant,
        protocol,
        budget: match protocol {
            Protocol::Long => Budget::Long,
            _ => Budget::Short,
        },
        critic_action: None,
    }
}

/// The paper's seven DDPG columns, in its order.
pub const DDPG_COLUMNS: [Column; 7] = [
    column(Variant::NoPhase, Protocol::Short),
    column(Variant::NoPhase, Protocol::Long),
    column(Variant::InputPhase, Protocol::Short),
    column(Variant::InputPhase, Protocol::Long),
    column(PHASE, Protocol::Short),
    column(PHASE, Protocol::Long),
    column(PHASE, Protocol::FineTune),
];

/// TD3's columns: the long budget for `np`, `ip` and `phase`, fine-tuning at the long budget
/// (70% `np`, then 30% `phase`), and `np` with DDPG's critic (the action after the first layer)
/// to show what the critic's shape does.
pub const TD3_COLUMNS: [Column; 5] = [
    column(Variant::NoPhase, Protocol::Long),
    column(Variant::InputPhase, Protocol::Long),
    column(PHASE, Protocol::Long),
    Column {
        budget: Budget::Long,
        ..column(PHASE, Protocol::FineTune)
    },
    Column {
        critic_action: Some(CriticAction::FirstLayer),
        ..column(Variant::NoPhase, Protocol::Long)
    },
];

/// The columns of `learner`'s table.
pub fn columns(learner: Learner) -> &'static [Column] {
    match learner {
        Learner::Ddpg => &DDPG_COLUMNS,
        Learner::Td3 => &TD3_COLUMNS,
    }
}

/// The paper's Table 3 (DDPG), in [`DDPG_COLUMNS`] order.
fn paper(body: Body) -> [f64; 7] {
    match body {
        Body::Hopper => [
            2007.72, 2050.00, 2133.34, 2559.47, 1397.72, 2630.16, 3325.57,
        ],
        Body::Walker2d => [
            2820.99, 3424.48, 3333.92, 3740.77, 2532.24, 4491.60, 5124.44,
        ],
    }
}

/// Training speed at one thread, environment steps per second, as `phaserl bench --what
/// ddpg-train` measured it on results/bench-ddpg.md's machine (a 2-core Intel Xeon VM): what
/// `--plan` estimates a sweep's time from. Other machines differ: a 2-core AMD EPYC (Zen 3) VM
/// trained Hopper TD3-NP at 183 and Walker2d Phase-TD3 at 76 (2026-12-18).
pub(crate) fn steps_per_second(learner: Learner, variant: Variant) -> f64 {
    match (learner, variant) {
        (Learner::Ddpg, Variant::Functioned { .. }) => 192.0,
        (Learner::Ddpg, _) => 568.0,
        (Learner::Td3, Variant::Functioned { .. }) => 137.0,
        (Learner::Td3, _) => 329.0,
    }
}

/// Hours of wall time for `core_seconds` of runs, `workers` at a time. Concurrent runs cost
/// each about a fifth more: a sweep on results/bench-ddpg.md's machine ran 1.2 times the sum of
/// its runs' times over two (on a 2-core AMD EPYC VM, 2026-12-18, two runs each ran within 7%
/// of its speed alone).
pub(crate) fn wall_hours(core_seconds: f64, workers: usize) -> f64 {
    let workers = workers.max(1);
    let slowdown = if workers > 1 { 1.2 } else { 1.0 };
    core_seconds * slowdown / workers as f64 / 3600.0
}

impl Column {
    /// `DDPG-NP (S)`, `Phase-DDPG (FT)`, `Phase-TD3 (FT, L)`, `TD3-NP (L, first-layer critic)`.
    pub fn label(self, learner: Learner) -> String {
        let l = learner.name().to_uppercase();
        let v = match self.variant {
            Variant::NoPhase => format!("{l}-NP"),
            Variant::InputPhase => format!("{l}-IP"),
            _ => format!("Phase-{l}"),
        };
        let mut p = self.protocol.name().to_uppercase();
        if self.protocol == Protocol::FineTune && self.budget == Budget::Long {
            p.push_str(", L");
        }
        if let Some(c) = self.critic_action {
            let _ = write!(p, ", {} critic", c.name());
        }
        format!("{v} ({p})")
    }

    /// The run folder's name, e.g. `ddpg-phase-ft`, `td3-phase-ft-l`, `td3-np-l-first-layer`.
    pub fn folder(self, learner: Learner) -> String {
        let mut f = format!(
            "{}-{}-{}",
            learner.name(),
            self.variant.name(),
            self.protocol.name()
        );
        if self.protocol == Protocol::FineTune && self.budget == Budget::Long {
            f.push_str("-l");
        }
        if let Some(c) = self.critic_action {
            let _ = write!(f, "-{}", c.name());
        }
        f
    }

    /// The `--steps` of its runs: S, except fine-tuning at the long budget (4 S).
    pub fn steps_flag(self, short: u64) -> u64 {
        match (self.protocol, self.budget) {
            (Protocol::FineTune, Budget::Long) => locomotion::LONG_FACTOR * short,
            _ => short,
        }
    }

    /// Environment steps its runs train for.
    pub fn total_steps(self, short: u64) -> u64 {
        self.protocol.total_steps(self.steps_flag(short))
    }
}

/// One run of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Planned {
    /// The body.
    pub body: Body,
    /// The column.
    pub column: Column,
    /// The seed.
    pub seed: u64,
    /// Its folder under the sweep's folder.
    pub folder: PathBuf,
}

/// How big a sweep is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// The learner.
    pub learner: Learner,
    /// S in environment steps.
    pub short_steps: u64,
    /// Seeds per cell, from 1.
    pub seeds: u64,
    /// Evaluation episodes per finished run.
    pub eval_episodes: usize,
    /// Evaluation during training.
    pub periodic: PeriodicEval,
}

impl Default for Sweep {
    fn default() -> Self {
        Sweep {
            learner: Learner::Ddpg,
            short_steps: SHORT_STEPS,
            seeds: SEEDS,
            eval_episodes: EVAL_EPISODES,
            periodic: PERIODIC_EVAL,
        }
    }
}

/// `s` quoted for a POSIX shell: in single quotes, each `'` as `'\''`.
pub fn shell_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

impl Sweep {
    /// The column whose `np` policies set the others' thresholds.
    fn threshold_column(&self) -> Column {
        columns(self.learner)[0]
    }

    /// Whether `p` is a threshold source (stage 1).
    pub fn is_threshold_source(&self, p: &Planned) -> bool {
        p.column == self.threshold_column()
    }

    /// `runs` in their two stages: the threshold sources, then the runs that read them.
    pub fn stages<'p>(&self, runs: impl IntoIterator<Item = &'p Planned>) -> [Vec<&'p Planned>; 2] {
        let (first, rest) = runs.into_iter().partition(|p| self.is_threshold_source(p));
        [first, rest]
    }

    /// Every run: the threshold sources first (stage 1: the others read their thresholds),
    /// then the rest (stage 2), longest first so that the workers finish together, and the
    /// critic comparison last.
    pub fn plan(&self) -> Vec<Planned> {
        let mut runs = Vec::new();
        for body in BODIES {
            for &column in columns(self.learner) {
                for seed in 1..=self.seeds {
                    runs.push(Planned {
                        body,
                        column,
                        seed,
                        folder: PathBuf::from(body.name())
                            .join(column.folder(self.learner))
                            .join(format!("seed{seed}")),
                    });
                }
            }
        }
        runs.sort_by(|a, b| {
            let key = |p: &Planned| {
                (
                    !self.is_threshold_source(p),
                    p.column.critic_action.is_some(),
                )
            };
            key(a)
                .cmp(&key(b))
                .then(self.seconds(b).total_cmp(&self.seconds(a)))
        });
        runs
    }

    /// The estimated time of `p` on one core of this project's machine, in seconds.
    pub fn seconds(&self, p: &Planned) -> f64 {
        let c = p.column;
        let total = c.total_steps(self.short_steps);
        match c.fine_tune_split(self.short_steps) {
            Some((np, phase)) => {
                np as f64 / steps_per_second(self.learner, Variant::NoPhase)
                    + phase as f64 / steps_per_second(self.learner, c.variant)
            }
            None => total as f64 / steps_per_second(self.learner, c.variant),
        }
    }

    /// The `np` policy whose motion sets `p`'s thresholds, for the runs that need one.
    pub fn threshold_source(&self, dir: &Path, p: &Planned) -> Option<PathBuf> {
        let reads_phase = p.column.variant != Variant::NoPhase;
        (reads_phase && p.column.protocol != Protocol::FineTune).then(|| {
            dir.join(p.body.name())
                .join(self.threshold_column().folder(self.learner))
                .join(format!("seed{}", p.seed))
                .join("policy.phrl")
        })
    }

    /// The shell command that performs and evaluates `p` exactly as [`execute`](Self::execute)
    /// does, for `--plan`: skipped when its `eval.json` exists, resumed from its checkpoint when
    /// it has one, every path quoted.
    pub fn command_line(&self, exe: &str, dir: &Path, p: &Planned) -> String {
        let folder = dir.join(&p.folder);
        let q = |p: &Path| shell_quote(&p.display().to_string());
        let f = q(&folder);
        let exe = shell_quote(exe);
        let settings = RunSpec {
            env: Some(p.body.name().into()),
            algo: Some(self.learner.name().into()),
            variant: Some(p.column.variant.name().into()),
            protocol: Some(p.column.protocol.name().into()),
            steps: Some(p.column.steps_flag(self.short_steps)),
            seed: Some(p.seed),
            estimator_from: self.threshold_source(dir, p),
            critic_action: p.column.critic_action.map(|c| c.name().into()),
            eval_every: Some(self.periodic.every),
            eval_episodes: Some(self.periodic.episodes),
            eval_seed: Some(self.periodic.seed),
            checkpoint_every: Some(CHECKPOINT_EVERY),
            ..RunSpec::default()
        };
        format!(
            "test -f {done} || {{ {exe} train {settings} --out {f} --quiet --resume && {exe} eval \
             {policy} --env {body} --episodes {episodes} --seed {EVAL_SEED} --json --out {done}; }}",
            settings = settings.to_shell(),
            done = q(&folder.join("eval.json")),
            policy = q(&folder.join("policy.phrl")),
            body = p.body.name(),
            episodes = self.eval_episodes,
        )
    }

    /// `--plan`'s header: the runs, the stages and what depends on what, and the estimated time
    /// with `workers` runs at a time.
    pub fn plan_header(&self, runs: &[Planned], workers: usize) -> String {
        let total: f64 = runs.iter().map(|p| self.seconds(p)).sum();
        let workers = workers.max(1);
        let hours = wall_hours(total, workers);
        let first = self.threshold_column().label(self.learner);
        format!(
            "# reproduce table3 ({learner}): {n} runs in 2 stages, about {hours:.1} h with \
             {workers} at a time on this project's 2-core machine ({cpu:.1} core-hours)\n\
             # stage 1: the {first} runs; every ip and phase S and L line of stage 2 reads one \
             of their policies (--estimator-from), so stage 1 must finish first. Within a stage \
             the lines are independent. A line whose eval.json exists does nothing; an \
             interrupted one resumes from its checkpoint.\n",
            learner = self.learner.name(),
            n = runs.len(),
            cpu = total / 3600.0,
        )
    }

    fn spec(&self, dir: &Path, p: &Planned) -> Result<LocomotionSpec> {
        let estimator = if let Some(source) = self.threshold_source(dir, p) {
            let bytes = policy_file::read_policy(&source)?;
            Some(locomotion::derive_estimator(p.body, &bytes)?)
        } else {
            None
        };
        let mut config = ActorCriticConfig::of(self.learner);
        if let Some(c) = p.column.critic_action {
            config.nets.critic_action = c;
        }
        Ok(LocomotionSpec {
            body: p.body,
            variant: p.column.variant,
            critic_variant: None,
            protocol: p.column.protocol,
            short_steps: p.column.steps_flag(self.short_steps),
            seed: p.seed,
            estimator,
            config,
            threads: 1,
            eval: Some(self.periodic),
        })
    }

    /// Trains (resuming from the run's checkpoint when it has one), writes and evaluates one
    /// run (`log.csv`, `eval.csv`, `policy.phrl`, then `eval.json`).
    pub fn execute(&self, dir: &Path, p: &Planned) -> Result<()> {
        let folder = dir.join(&p.folder);
        let ck = Checkpointing {
            dir: &folder,
            every: CHECKPOINT_EVERY,
            resume: true,
        };
        let out = locomotion::train(&self.spec(dir, p)?, Some(ck), |_| {}, |_| {})?;
        out.write(&folder, true)?;
        let env = EnvSpec::Locomotion { body: p.body };
        let policy = phaserl_runtime::Policy::from_bytes(&out.policy)?;
        let mut e = env.build(None, EVAL_SEED, 1)?;
        let stats = evaluate(&mut e, Some(&policy), self.eval_episodes, EVAL_SEED)?;
        let record = EvalRecord::new(
            &folder.join("policy.phrl").display().to_string(),
            &env,
            &stats,
        );
        let json = serde_json::to_string(&record)?;
        policy_file::write_atomic(&folder.join("eval.json"), json.as_bytes())
    }

    /// Runs every planned run whose `eval.json` is missing on `workers` threads; the threshold
    /// sources all finish before anything that reads them starts. `on_done` sees each run.
    pub fn execute_all(
        &self,
        dir: &Path,
        runs: &[Planned],
        workers: usize,
        on_done: impl Fn(&Planned) + Sync,
    ) -> Result<()> {
        let todo: Vec<&Planned> = runs
            .iter()
            .filter(|p| !super::finished(dir, &p.folder))
            .collect();
        for stage in self.stages(todo) {
            super::in_parallel(&stage, workers, |p| {
                self.execute(dir, p)?;
                on_done(p);
                Ok(())
            })?;
        }
        Ok(())
    }
}

impl Column {
    /// Fine-tuning's `np` and `phase` steps at `short`, for fine-tuning columns.
    fn fine_tune_split(self, short: u64) -> Option<(u64, u64)> {
        (self.protocol == Protocol::FineTune).then(|| {
            let total = self.steps_flag(short);
            let np = locomotion::fine_tune_switch_step(total);
            (np, total - np)
        })
    }
}
