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

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;

use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::ddpg::CriticAction;
use crate::envs::Body;
use crate::experiments::eval::{Interval, evaluate};
use crate::experiments::locomotion::{self, LocomotionSpec, PeriodicEval, Protocol};
use crate::experiments::logs;
use crate::experiments::plot::StepCurve;
use crate::experiments::run::{Checkpointing, EnvSpec};
use crate::experiments::stats::{self, BOOTSTRAP_SEED, Estimate, RESAMPLES};
use crate::experiments::tables::{EvalRecord, read_eval};
use crate::policy_file;
use crate::{Error, Result};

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

/// Training speed on this project's 2-core machine at one thread, environment steps per
/// second (`phaserl bench --what ddpg-train`, results/bench-ddpg.md): what `--plan` estimates
/// a sweep's time from. A second concurrent run costs each about a fifth (the last sweep ran
/// 1.2 times the sum of its runs' times over two).
fn steps_per_second(learner: Learner, variant: Variant) -> f64 {
    match (learner, variant) {
        (Learner::Ddpg, Variant::Functioned { .. }) => 192.0,
        (Learner::Ddpg, _) => 568.0,
        (Learner::Td3, Variant::Functioned { .. }) => 137.0,
        (Learner::Td3, _) => 329.0,
    }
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
        let mut extra = String::new();
        if let Some(s) = self.threshold_source(dir, p) {
            let _ = write!(extra, " --estimator-from {}", q(&s));
        }
        if let Some(c) = p.column.critic_action {
            let _ = write!(extra, " --critic-action {}", c.name());
        }
        format!(
            "test -f {done} || {{ {exe} train --env {body} --algo {algo} --variant {variant} \
             --protocol {protocol} --steps {steps} --seed {seed}{extra} --eval-every {every} \
             --eval-episodes {eval_episodes} --eval-seed {eval_seed} --checkpoint-every \
             {CHECKPOINT_EVERY} --out {f} --quiet --resume && {exe} eval {policy} --env {body} \
             --episodes {episodes} --seed {EVAL_SEED} --json --out {done}; }}",
            done = q(&folder.join("eval.json")),
            policy = q(&folder.join("policy.phrl")),
            body = p.body.name(),
            variant = p.column.variant.name(),
            algo = self.learner.name(),
            protocol = p.column.protocol.name(),
            steps = p.column.steps_flag(self.short_steps),
            seed = p.seed,
            every = self.periodic.every,
            eval_episodes = self.periodic.episodes,
            eval_seed = self.periodic.seed,
            episodes = self.eval_episodes,
        )
    }

    /// `--plan`'s header: the runs, the stages and what depends on what, and the estimated time
    /// with `workers` runs at a time.
    pub fn plan_header(&self, runs: &[Planned], workers: usize) -> String {
        let total: f64 = runs.iter().map(|p| self.seconds(p)).sum();
        let workers = workers.max(1);
        let slowdown = if workers > 1 { 1.2 } else { 1.0 };
        let hours = total * slowdown / workers as f64 / 3600.0;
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
        let json = serde_json::to_string(&record).map_err(|e| Error::Usage(e.to_string()))?;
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
            .filter(|p| !dir.join(&p.folder).join("eval.json").exists())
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

/// A finished run: its evaluation, its training log and its evaluations during training.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The final policy's evaluation.
    pub eval: EvalRecord,
    /// `(env_step, return)` of every training episode.
    pub curve: StepCurve,
    /// `(env_step, mean return)` of every evaluation during training.
    pub evals: StepCurve,
}

impl Finished {
    /// The mean return of the last [`LAST_EVALS`] evaluations during training.
    pub fn last_evals(&self) -> Option<f64> {
        let n = self.evals.len().min(LAST_EVALS);
        (n > 0).then(|| {
            self.evals[self.evals.len() - n..]
                .iter()
                .map(|e| e.1)
                .sum::<f64>()
                / n as f64
        })
    }
}

/// Reads every finished run of `runs` under `dir` (`None` where a run has not finished).
pub fn collect(dir: &Path, runs: &[Planned]) -> Result<Vec<Option<Finished>>> {
    runs.iter()
        .map(|p| {
            let folder = dir.join(&p.folder);
            let eval_path = folder.join("eval.json");
            if !eval_path.exists() {
                return Ok(None);
            }
            let evals = folder.join("eval.csv");
            Ok(Some(Finished {
                eval: read_eval(&eval_path)?,
                curve: logs::read_log(&folder.join("log.csv"))?
                    .iter()
                    .map(|e| (e.env_step, f64::from(e.ret)))
                    .collect(),
                evals: if evals.exists() {
                    logs::read_evals(&evals)?
                        .iter()
                        .map(|p| (p.env_step, p.mean_return))
                        .collect()
                } else {
                    Vec::new()
                },
            }))
        })
        .collect()
}

/// A cell: over seeds, the mean of the final policies' mean returns and of the runs' last
/// evaluations during training, each with its 95% interval, and each seed's values.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// The final policies' returns, over seeds.
    pub ret: Interval,
    /// Per seed, in seed order.
    pub seeds: Vec<f64>,
    /// The mean of each run's last evaluations during training, over seeds (when they have
    /// them).
    pub last: Option<Interval>,
    /// Per seed.
    pub last_seeds: Vec<f64>,
}

/// The finished runs of `body` and `column`, with their seeds, in seed order.
fn finished_in<'f>(
    runs: &'f [Planned],
    finished: &'f [Option<Finished>],
    body: Body,
    column: Column,
) -> impl Iterator<Item = (u64, &'f Finished)> {
    runs.iter()
        .zip(finished)
        .filter(move |(p, _)| p.body == body && p.column == column)
        .filter_map(|(p, f)| f.as_ref().map(|f| (p.seed, f)))
}

/// The cell of `body` and `column` from the finished runs.
pub fn cell(
    runs: &[Planned],
    finished: &[Option<Finished>],
    body: Body,
    column: Column,
) -> Option<Cell> {
    let (seeds, last_seeds) = cell_runs(runs, finished, body, column);
    (!seeds.is_empty()).then(|| Cell {
        ret: Interval::of(&seeds),
        seeds,
        last: (!last_seeds.is_empty()).then(|| Interval::of(&last_seeds)),
        last_seeds,
    })
}

/// The markdown of the table: ours (final policy, and the last evaluations during training),
/// then the paper's, then every seed.
pub fn markdown(
    sweep: &Sweep,
    runs: &[Planned],
    finished: &[Option<Finished>],
    command: &str,
) -> String {
    let learner = sweep.learner;
    let cols = columns(learner);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table 3: Hopper-v5 and Walker2d-v5 ({})\n",
        learner.name().to_uppercase()
    );
    let critic = match ActorCriticConfig::of(learner).nets.critic_action {
        CriticAction::FirstLayer => {
            "the action joins the critic after its first layer (the DDPG paper's critic, which this paper used)"
        }
        CriticAction::Input => {
            "the action enters the critic at its input, beside the observation (Fujimoto et al.'s TD3 critic)"
        }
    };
    let short = sweep.short_steps;
    let ft_np = locomotion::fine_tune_switch_step(short);
    let _ = writeln!(
        s,
        "Made by {command}.\n\n**final**: mean return over {} greedy evaluation episodes of the \
         final policy through the runtime (evaluation seed {EVAL_SEED}), averaged over {} seeds. \
         **last {LAST_EVALS} evals**: the mean of each run's last {LAST_EVALS} evaluations during \
         training ({} episodes every {} steps, the same seed), averaged over seeds; much less \
         noisy than one end-of-training policy. `+-` is the 95% interval over seeds (Student's \
         t). Budgets, equal across variants: **S = {short} environment steps, L = {} steps; FT = \
         {ft_np} steps of np then {} of phase** (at L: 70% and 30% of L). The paper trained for \
         10,000 and 40,000 episodes. Critic: {critic}, unless a column says otherwise.\n",
        sweep.eval_episodes,
        sweep.seeds,
        sweep.periodic.episodes,
        sweep.periodic.every,
        Protocol::Long.total_steps(short),
        short - ft_np,
    );
    let header: Vec<String> = cols.iter().map(|c| c.label(learner)).collect();
    let _ = writeln!(s, "| Environment | {} |", header.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(cols.len()));
    let fmt = |i: Interval| format!("{:.1} +- {:.1}", i.mean, i.ci95);
    for body in BODIES {
        let cells: Vec<Option<Cell>> = cols
            .iter()
            .map(|&c| cell(runs, finished, body, c))
            .collect();
        let final_row: Vec<String> = cells
            .iter()
            .map(|c| c.as_ref().map_or("-".into(), |c| fmt(c.ret)))
            .collect();
        let _ = writeln!(s, "| {} final | {} |", body.name(), final_row.join(" | "));
        let last_row: Vec<String> = cells
            .iter()
            .map(|c| c.as_ref().and_then(|c| c.last).map_or("-".into(), fmt))
            .collect();
        let _ = writeln!(
            s,
            "| {} last {LAST_EVALS} evals | {} |",
            body.name(),
            last_row.join(" | ")
        );
        if learner == Learner::Ddpg {
            let p: Vec<String> = paper(body).iter().map(|v| format!("{v:.1}")).collect();
            let _ = writeln!(s, "| {} (paper) | {} |", body.name(), p.join(" | "));
        }
    }
    let _ = writeln!(s, "\n## Every seed\n");
    let _ = writeln!(
        s,
        "| Environment | Column | final mean return per seed | last {LAST_EVALS} evals per seed | mean steps per episode |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|");
    for body in BODIES {
        for &c in cols {
            let per: Vec<(u64, &Finished)> = finished_in(runs, finished, body, c).collect();
            if per.is_empty() {
                continue;
            }
            let rets: Vec<String> = per
                .iter()
                .map(|(seed, f)| format!("{seed}: {:.1}", f.eval.mean_return))
                .collect();
            let last: Vec<String> = per
                .iter()
                .map(|(_, f)| f.last_evals().map_or("-".into(), |v| format!("{v:.1}")))
                .collect();
            let steps: Vec<String> = per
                .iter()
                .map(|(_, f)| format!("{:.0}", f.eval.mean_steps))
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} |",
                body.name(),
                c.label(learner),
                rets.join(", "),
                last.join(", "),
                steps.join(", ")
            );
        }
    }
    s
}

/// The pairs whose probability of improvement the table reports: each phase column against
/// the `np` and `ip` columns of the same budget (fine-tuning against those of its own budget).
pub fn comparisons(learner: Learner) -> Vec<(Column, Column)> {
    let cols = columns(learner);
    let mut pairs = Vec::new();
    for &x in cols
        .iter()
        .filter(|c| matches!(c.variant, Variant::Functioned { .. }))
    {
        for &y in cols.iter().filter(|c| {
            !matches!(c.variant, Variant::Functioned { .. })
                && c.budget == x.budget
                && c.critic_action.is_none()
        }) {
            pairs.push((x, y));
        }
    }
    pairs
}

/// A cell's runs, by seed: `(final return, mean of the last evaluations)`.
fn cell_runs(
    runs: &[Planned],
    finished: &[Option<Finished>],
    body: Body,
    column: Column,
) -> (Vec<f64>, Vec<f64>) {
    (
        finished_in(runs, finished, body, column)
            .map(|(_, f)| f.eval.mean_return)
            .collect(),
        finished_in(runs, finished, body, column)
            .filter_map(|(_, f)| f.last_evals())
            .collect(),
    )
}

fn estimate(e: Estimate) -> String {
    format!("{:.1} [{:.1}, {:.1}]", e.point, e.low, e.high)
}

fn probability(e: Estimate) -> String {
    format!("{:.2} [{:.2}, {:.2}]", e.point, e.low, e.high)
}

/// The statistics section: every cell's IQM with its bootstrap interval, and the probability of
/// improvement of each phase column over each baseline, per body and over both bodies.
pub fn statistics_markdown(
    sweep: &Sweep,
    runs: &[Planned],
    finished: &[Option<Finished>],
) -> String {
    let learner = sweep.learner;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## IQM and probability of improvement\n\nAgarwal et al. (2021), computed as rliable \
         does (`experiments/stats.rs`, checked against rliable in `trainer/tests/stats.rs`): the \
         interquartile mean over seeds (with 3 seeds, their mean) with its 95% percentile \
         bootstrap interval, and `P(X > Y)`, the chance that a run of X beats a run of Y (ties \
         half), averaged over the bodies for the last rows, with its 95% interval from resampling \
         the runs of X and of Y independently ({RESAMPLES} resamples, seed {BOOTSTRAP_SEED}). \
         **X beats Y** where the interval lies above 0.5. With {} seeds a cell has only {} \
         distinct resamples' worth of information, so these intervals are coarse.\n",
        sweep.seeds,
        sweep.seeds.pow(sweep.seeds as u32),
    );
    let _ = writeln!(
        s,
        "| Environment | Column | IQM final [95% CI] | IQM last {LAST_EVALS} evals [95% CI] |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for body in BODIES {
        for &c in columns(learner) {
            let (fin, last) = cell_runs(runs, finished, body, c);
            if fin.is_empty() {
                continue;
            }
            let iqm = |v: &[f64]| {
                if v.is_empty() {
                    "-".to_owned()
                } else {
                    estimate(stats::stratified(
                        &[v],
                        stats::iqm,
                        RESAMPLES,
                        BOOTSTRAP_SEED,
                    ))
                }
            };
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                body.name(),
                c.label(learner),
                iqm(&fin),
                iqm(&last)
            );
        }
    }
    let _ = writeln!(
        s,
        "\n| Environment | X vs Y | P(X > Y) final [95% CI] | X beats Y (final) | P(X > Y) last {LAST_EVALS} evals [95% CI] | X beats Y (last evals) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for (x, y) in comparisons(learner) {
        let mut per_body: Vec<[(Vec<f64>, Vec<f64>); 2]> = Vec::new();
        for body in BODIES {
            let (a, b) = (
                cell_runs(runs, finished, body, x),
                cell_runs(runs, finished, body, y),
            );
            per_body.push([a, b]);
        }
        let rows = BODIES
            .iter()
            .map(|b| b.name().to_owned())
            .zip(per_body.iter().map(|p| vec![p]))
            .chain(std::iter::once((
                "both".to_owned(),
                per_body.iter().collect(),
            )));
        for (name, bodies) in rows {
            let pick = |last: bool| -> Option<Estimate> {
                let xs: Vec<&[f64]> = bodies
                    .iter()
                    .map(|[a, _]| if last { &a.1[..] } else { &a.0[..] })
                    .collect();
                let ys: Vec<&[f64]> = bodies
                    .iter()
                    .map(|[_, b]| if last { &b.1[..] } else { &b.0[..] })
                    .collect();
                (xs.iter().chain(&ys).all(|v| !v.is_empty()))
                    .then(|| stats::probability_of_improvement(&xs, &ys, RESAMPLES, BOOTSTRAP_SEED))
            };
            let (f, l) = (pick(false), pick(true));
            if f.is_none() {
                continue;
            }
            let show = |e: Option<Estimate>| {
                e.map_or(("-".into(), "-"), |e| {
                    (probability(e), if e.low > 0.5 { "**yes**" } else { "no" })
                })
            };
            let ((fp, fb), (lp, lb)) = (show(f), show(l));
            let _ = writeln!(
                s,
                "| {name} | {} vs {} | {fp} | {fb} | {lp} | {lb} |",
                x.label(learner),
                y.label(learner)
            );
        }
    }
    s
}

/// The curves: per body, one PNG per budget of the evaluation return during training over
/// environment steps (seed mean and the band between the lowest and highest seed), and one
/// per budget of the training return (exploration noise on).
pub fn curves(
    sweep: &Sweep,
    runs: &[Planned],
    finished: &[Option<Finished>],
    results: &Path,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let learner = sweep.learner;
    let prefix = match learner {
        Learner::Ddpg => "table3".to_owned(),
        l => format!("table3-{}", l.name()),
    };
    for body in BODIES {
        for (name, budget) in [("short", Budget::Short), ("long", Budget::Long)] {
            let cols: Vec<Column> = columns(learner)
                .iter()
                .copied()
                .filter(|c| c.budget == budget)
                .collect();
            for (kind, what) in [("eval", "evaluation return"), ("train", "training return")] {
                let series: Vec<(String, Vec<StepCurve>)> = cols
                    .iter()
                    .map(|&c| {
                        let seeds = finished_in(runs, finished, body, c)
                            .map(|(_, f)| {
                                if kind == "eval" {
                                    f.evals.clone()
                                } else {
                                    f.curve.clone()
                                }
                            })
                            .filter(|curve| !curve.is_empty())
                            .collect();
                        (c.label(learner), seeds)
                    })
                    .filter(|(_, seeds): &(String, Vec<StepCurve>)| !seeds.is_empty())
                    .collect();
                if series.is_empty() {
                    continue;
                }
                let total = match budget {
                    Budget::Short => sweep.short_steps,
                    Budget::Long => Protocol::Long.total_steps(sweep.short_steps),
                };
                let path = results.join(format!("{prefix}_{}_{name}_{kind}.png", body.name()));
                let title = format!("{} {} ({name} budget, {total} steps)", body.name(), what);
                if kind == "eval" {
                    crate::experiments::plot::evaluation_curves(&path, &title, &series)?;
                } else {
                    crate::experiments::plot::step_curves(&path, &title, total, &series)?;
                }
                written.push(path);
            }
        }
        // The performance profile of every column's final returns on this body.
        let profile: Vec<(String, Vec<f64>)> = columns(learner)
            .iter()
            .map(|&c| (c.label(learner), cell_runs(runs, finished, body, c).0))
            .filter(|(_, r)| !r.is_empty())
            .collect();
        if !profile.is_empty() {
            let path = results.join(format!("{prefix}_{}_profile.png", body.name()));
            crate::experiments::plot::performance_profiles(
                &path,
                &format!("{}: performance profile of the final policies", body.name()),
                "mean return over the evaluation episodes",
                &profile,
            )?;
            written.push(path);
        }
    }
    Ok(written)
}
