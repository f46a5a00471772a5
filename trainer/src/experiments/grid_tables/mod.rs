//! The paper's Tables 1 and 2: the sweep of runs, how each run leaves its folder, and the table
//! built from finished folders. `reproduce` executes the sweep in-process on worker threads;
//! `--plan` prints it as shell commands for another engine; `--collect` builds the table from
//! the folders either way left behind.
//!
//! This module plans, runs and collects the sweep; `report` turns the finished runs into the
//! table, its statistics and its profiles.

mod report;

pub use report::{Cell, cell, markdown, phase_wins, profile_runs, random_row};

use std::path::{Path, PathBuf};

use phaserl_export::Variant;
use phaserl_runtime::Policy;
use serde::{Deserialize, Serialize};

use super::eval::{EvalStats, evaluate};
use super::run::{self, EnvSpec, GRID_FRAME, GridSpec};
use super::spec::RunSpec;
use crate::algos::dqn::DqnConfig;
use crate::algos::drqn::SequenceConfig;
use crate::envs::{EVAL_START, FreewaySetting, NamedSetting};
use crate::files::policy_file;
use crate::{Error, Result};

/// Which table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    /// Freeway On-Ramp, the paper's four reward settings.
    One,
    /// Flying with Wind, `p_wind` from 0 to 1.
    Two,
}

/// The two network families every table compares, each over [`VARIANTS`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// DQN on the current and two previous frames.
    FeedForward,
    /// DRQN (a GRU first hidden layer) on the current frame only.
    Recurrent,
}

impl Family {
    /// Both, in the order the tables show them.
    pub const ALL: [Family; 2] = [Family::FeedForward, Family::Recurrent];

    /// `dqn` or `drqn`.
    pub fn algorithm(self) -> &'static str {
        match self {
            Family::FeedForward => "dqn",
            Family::Recurrent => "drqn",
        }
    }

    /// The family of a run.
    pub fn of(spec: &GridSpec) -> Family {
        match spec.recurrent {
            Some(_) => Family::Recurrent,
            None => Family::FeedForward,
        }
    }

    /// Column headings, in [`VARIANTS`] order.
    fn columns(self) -> [&'static str; 4] {
        match self {
            Family::FeedForward => ["DQN-NP", "DQN-IP", "DQN-IP-sincos", "Phase-DQN"],
            Family::Recurrent => ["DRQN-NP", "DRQN-IP", "DRQN-IP-sincos", "Phase-DRQN"],
        }
    }

    /// A run's folder under its row, e.g. `phase` or `drqn-phase`.
    fn folder(self, variant: Variant) -> String {
        match self {
            Family::FeedForward => variant.name().to_owned(),
            Family::Recurrent => format!("drqn-{}", variant.name()),
        }
    }
}

/// The variants every table compares, in column order.
pub const VARIANTS: [Variant; 4] = [
    Variant::NoPhase,
    Variant::InputPhase,
    Variant::InputSinCos,
    Variant::Functioned { control_points: 4 },
];

/// How big a sweep is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SweepSize {
    /// Seeds per feed-forward (DQN) cell.
    pub seeds: u64,
    /// Seeds per recurrent (DRQN) cell.
    pub recurrent_seeds: u64,
    /// Training steps per run.
    pub steps: u64,
    /// Evaluation episodes per run (and for the random row).
    pub episodes: usize,
}

impl SweepSize {
    /// The paper's protocol, 50,000 steps and 1000 evaluation episodes, at 20 seeds per
    /// feed-forward cell and 10 per recurrent one (the paper reports no seed count): enough for
    /// the interquartile mean's bootstrap interval to separate bimodal outcomes.
    pub const FULL: SweepSize = SweepSize {
        seeds: 20,
        recurrent_seeds: 10,
        steps: 50_000,
        episodes: 1000,
    };
    /// A smoke test that finishes in well under two minutes.
    pub const QUICK: SweepSize = SweepSize {
        seeds: 2,
        recurrent_seeds: 2,
        steps: 5_000,
        episodes: 100,
    };
}

/// Seed of every evaluation environment (the same start phases for every policy).
const EVAL_SEED: u64 = 12345;

/// One run of a sweep and where it lives.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// The row it belongs to (a Freeway setting or a `p_wind`).
    pub row: usize,
    /// What it trains.
    pub spec: GridSpec,
    /// Its folder, relative to the sweep's folder.
    pub folder: PathBuf,
}

impl Table {
    /// `table1` or `table2`.
    pub fn name(self) -> &'static str {
        match self {
            Table::One => "table1",
            Table::Two => "table2",
        }
    }

    /// The rows' tasks, in table order.
    pub fn rows(self) -> Vec<EnvSpec> {
        match self {
            Table::One => FreewaySetting::PAPER
                .iter()
                .map(|s| EnvSpec::Freeway {
                    setting: NamedSetting::parse(s).expect("the paper's settings parse"),
                })
                .collect(),
            Table::Two => [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
                .into_iter()
                .map(|p_wind| EnvSpec::Wind {
                    p_wind,
                    directions: 8,
                })
                .collect(),
        }
    }

    /// Every run of the sweep over `families`.
    pub fn plan(self, size: SweepSize, families: &[Family]) -> Vec<PlannedRun> {
        let mut runs = Vec::new();
        for (row, env) in self.rows().into_iter().enumerate() {
            for &family in families {
                for variant in VARIANTS {
                    let seeds = match family {
                        Family::FeedForward => size.seeds,
                        Family::Recurrent => size.recurrent_seeds,
                    };
                    for seed in 1..=seeds {
                        let (base, recurrent, frames) = match family {
                            Family::FeedForward => (DqnConfig::default(), None, 3),
                            Family::Recurrent => {
                                (DqnConfig::drqn(), Some(SequenceConfig::default()), 1)
                            }
                        };
                        let dqn = DqnConfig {
                            steps: size.steps,
                            ..base
                        };
                        let folder = PathBuf::from(format!("row{row}"))
                            .join(family.folder(variant))
                            .join(format!("seed{seed}"));
                        runs.push(PlannedRun {
                            row,
                            spec: GridSpec {
                                env: env.clone(),
                                variant,
                                seed,
                                dqn,
                                recurrent,
                                frames,
                            },
                            folder,
                        });
                    }
                }
            }
        }
        runs
    }
}

/// An evaluation as written to a run's `eval.json` (the same fields `phaserl eval --json`
/// prints).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalRecord {
    /// The policy evaluated.
    pub policy: String,
    /// The task's name.
    pub env: String,
    /// Episodes run.
    pub episodes: usize,
    /// Mean steps per episode.
    pub mean_steps: f64,
    /// 95% half-width of the mean steps.
    pub steps_ci95: f64,
    /// Mean return per episode.
    pub mean_return: f64,
    /// 95% half-width of the mean return.
    pub return_ci95: f64,
    /// The share of steps at each of the policy's estimator's phases, for a policy with one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase_occupancy: Option<Vec<f64>>,
}

impl EvalRecord {
    /// The record of `stats` for `policy` on `env`.
    pub fn new(policy: &str, env: &EnvSpec, stats: &EvalStats) -> Self {
        EvalRecord {
            policy: policy.to_owned(),
            env: env.name(),
            episodes: stats.episodes,
            mean_steps: stats.steps.mean,
            steps_ci95: stats.steps.ci95,
            mean_return: stats.ret.mean,
            return_ci95: stats.ret.ci95,
            phase_occupancy: stats.phase_occupancy.clone(),
        }
    }
}

/// A run's `eval.json`.
pub fn read_eval(path: &Path) -> Result<EvalRecord> {
    let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
    serde_json::from_str(&text).map_err(|e| Error::Usage(format!("{}: {e}", path.display())))
}

/// Evaluates `policy_bytes` greedily through the runtime, from the paper's start cell.
pub fn evaluate_policy(env: &EnvSpec, policy_bytes: &[u8], episodes: usize) -> Result<EvalStats> {
    let policy = Policy::from_bytes(policy_bytes)?;
    let frames = (policy.observation_dim() / GRID_FRAME).max(1);
    let mut e = env.build(Some(EVAL_START), EVAL_SEED, frames)?;
    evaluate(&mut e, Some(&policy), episodes, EVAL_SEED)
}

/// Trains one planned run, evaluates it and leaves `log.csv`, `policy.phrl` and `eval.json`
/// in its folder under `dir`.
pub fn execute(dir: &Path, planned: &PlannedRun, episodes: usize) -> Result<()> {
    let folder = dir.join(&planned.folder);
    let out = run::train(&planned.spec, |_| {})?;
    run::write(&folder, &out)?;
    let stats = evaluate_policy(&planned.spec.env, &out.policy, episodes)?;
    let record = EvalRecord::new(
        &folder.join("policy.phrl").display().to_string(),
        &planned.spec.env,
        &stats,
    );
    let json = serde_json::to_string(&record)?;
    policy_file::write_atomic(&folder.join("eval.json"), json.as_bytes())
}

/// Runs every planned run that has not [`finished`](super::finished) on `threads` worker
/// threads; `on_done` sees each run as it finishes.
pub fn execute_all(
    dir: &Path,
    runs: &[PlannedRun],
    episodes: usize,
    threads: usize,
    on_done: impl Fn(&PlannedRun) + Sync,
) -> Result<()> {
    let todo: Vec<&PlannedRun> = runs
        .iter()
        .filter(|r| !super::finished(dir, &r.folder))
        .collect();
    super::in_parallel(&todo, threads, |r| {
        execute(dir, r, episodes)?;
        on_done(r);
        Ok(())
    })
}

/// The shell command that performs one planned run, for `--plan`.
pub fn command_line(exe: &str, dir: &Path, planned: &PlannedRun, episodes: usize) -> String {
    let folder = dir.join(&planned.folder);
    let s = &planned.spec;
    let mut task = RunSpec::default();
    match &s.env {
        EnvSpec::Freeway { setting } => {
            task.env = Some("freeway".into());
            task.setting = Some(setting.as_str().into());
        }
        EnvSpec::Wind { p_wind, directions } => {
            task.env = Some("wind".into());
            task.p_wind = Some(*p_wind);
            task.directions = Some(*directions);
        }
        #[cfg(feature = "mujoco")]
        EnvSpec::Locomotion { body } => task.env = Some(body.name().into()),
    }
    let base = match s.recurrent {
        Some(_) => DqnConfig::drqn(),
        None => DqnConfig::default(),
    };
    let settings = RunSpec {
        algo: Some(s.algorithm().into()),
        variant: Some(s.variant.name().into()),
        seed: Some(s.seed),
        steps: Some(s.dqn.steps),
        lr: (s.dqn.lr != base.lr).then_some(s.dqn.lr),
        ..task.clone()
    };
    let f = folder.display();
    format!(
        "{exe} train {} --quiet --out {f} && {exe} eval {f}/policy.phrl {} --episodes {episodes} --start {},{} --seed {EVAL_SEED} --json --out {f}/eval.json",
        settings.to_shell(),
        task.to_shell(),
        EVAL_START.0,
        EVAL_START.1,
    )
}

/// One finished run read back from its folder.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Its plan.
    pub planned: PlannedRun,
    /// Its evaluation.
    pub eval: EvalRecord,
    /// Returns of its training episodes, in order.
    pub returns: Vec<f64>,
}

/// Reads every planned run's folder under `dir`; a missing or unreadable run is an error that
/// names it.
pub fn collect(dir: &Path, runs: &[PlannedRun]) -> Result<Vec<Finished>> {
    runs.iter()
        .map(|r| {
            let folder = dir.join(&r.folder);
            let eval = read_eval(&folder.join("eval.json"))?;
            let returns = super::logs::read_log(&folder.join("log.csv"))?
                .iter()
                .map(|e| f64::from(e.ret))
                .collect();
            Ok(Finished {
                planned: r.clone(),
                eval,
                returns,
            })
        })
        .collect()
}
