//! The paper's Table 3: DDPG's `np`, `ip` and `phase` variants on Hopper and Walker under the
//! short, long and fine-tune protocols, each cell the mean over seeds of a 100-episode greedy
//! evaluation through the runtime.
//!
//! The paper's budgets (10,000 and 40,000 episodes) do not fit two cores; the sweep uses
//! [`SHORT_STEPS`] environment steps for S (and FT) and four times that for L, equal across
//! variants. Every `ip` and `phase` run under S and L reads the thresholds derived from the `np`
//! S run of the same body and seed, so those run first. A run whose `eval.json` exists is not
//! run again: an interrupted sweep picks up where it stopped.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;

use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::envs::Body;
use crate::experiments::eval::{Interval, evaluate};
use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
use crate::experiments::plot::StepCurve;
use crate::experiments::run::{self, EnvSpec, RunOutput};
use crate::experiments::tables::{EvalRecord, read_eval};
use crate::policy_file;
use crate::{Error, Result};

/// The short budget S in environment steps (L is four times this). Chosen so that the whole
/// sweep (2 bodies x 7 cells x 3 seeds) finishes within about 2.5 hours on two cores.
pub const SHORT_STEPS: u64 = 15_000;
/// Seeds per cell.
pub const SEEDS: u64 = 3;
/// Evaluation episodes per run.
pub const EVAL_EPISODES: usize = 100;
/// Seed of every evaluation.
pub const EVAL_SEED: u64 = 54_321;
/// The two bodies, in the paper's order.
pub const BODIES: [Body; 2] = [Body::Hopper, Body::Walker2d];

/// One column of the table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    /// The variant.
    pub variant: Variant,
    /// The protocol.
    pub protocol: Protocol,
}

const PHASE: Variant = Variant::Functioned { control_points: 4 };

/// The paper's seven columns, in its order.
pub const COLUMNS: [Column; 7] = [
    Column {
        variant: Variant::NoPhase,
        protocol: Protocol::Short,
    },
    Column {
        variant: Variant::NoPhase,
        protocol: Protocol::Long,
    },
    Column {
        variant: Variant::InputPhase,
        protocol: Protocol::Short,
    },
    Column {
        variant: Variant::InputPhase,
        protocol: Protocol::Long,
    },
    Column {
        variant: PHASE,
        protocol: Protocol::Short,
    },
    Column {
        variant: PHASE,
        protocol: Protocol::Long,
    },
    Column {
        variant: PHASE,
        protocol: Protocol::FineTune,
    },
];

/// The paper's Table 3, in [`COLUMNS`] order.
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

impl Column {
    /// `DDPG-NP (S)`, `Phase-DDPG (FT)`...
    pub fn label(self, learner: Learner) -> String {
        let l = learner.name().to_uppercase();
        let v = match self.variant {
            Variant::NoPhase => format!("{l}-NP"),
            Variant::InputPhase => format!("{l}-IP"),
            _ => format!("Phase-{l}"),
        };
        format!("{v} ({})", self.protocol.name().to_uppercase())
    }

    /// The run folder's name, e.g. `ddpg-phase-ft`.
    pub fn folder(self, learner: Learner) -> String {
        format!(
            "{}-{}-{}",
            learner.name(),
            self.variant.name(),
            self.protocol.name()
        )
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
    /// Evaluation episodes per run.
    pub eval_episodes: usize,
}

impl Default for Sweep {
    fn default() -> Self {
        Sweep {
            learner: Learner::Ddpg,
            short_steps: SHORT_STEPS,
            seeds: SEEDS,
            eval_episodes: EVAL_EPISODES,
        }
    }
}

impl Sweep {
    /// Every run: the `np` S runs first (the others read their thresholds), then the rest,
    /// longest first so the workers finish together.
    pub fn plan(&self) -> Vec<Planned> {
        let mut runs = Vec::new();
        for body in BODIES {
            for column in COLUMNS {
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
        let cost = |p: &Planned| -> u64 {
            let per_step = if matches!(p.column.variant, Variant::Functioned { .. }) {
                4
            } else {
                1
            };
            p.column.protocol.total_steps(self.short_steps) * per_step
        };
        runs.sort_by_key(|p| (!is_threshold_source(p.column), std::cmp::Reverse(cost(p))));
        runs
    }

    /// The `np` S policy whose motion sets `p`'s thresholds, for the runs that need one.
    fn threshold_source(&self, dir: &Path, p: &Planned) -> Option<PathBuf> {
        let reads_phase = p.column.variant != Variant::NoPhase;
        (reads_phase && p.column.protocol != Protocol::FineTune).then(|| {
            dir.join(p.body.name())
                .join(THRESHOLD_SOURCE.folder(self.learner))
                .join(format!("seed{}", p.seed))
                .join("policy.phrl")
        })
    }

    /// The shell command that performs and evaluates `p` exactly as [`execute`](Self::execute)
    /// does, for `--plan`.
    pub fn command_line(&self, exe: &str, dir: &Path, p: &Planned) -> String {
        let folder = dir.join(&p.folder);
        let f = folder.display();
        let estimator = self
            .threshold_source(dir, p)
            .map(|s| format!(" --estimator-from {}", s.display()))
            .unwrap_or_default();
        format!(
            "{exe} train --env {body} --algo {algo} --variant {variant} --protocol {protocol} \
             --steps {steps} --seed {seed}{estimator} --out {f} --quiet && {exe} eval \
             {f}/policy.phrl --env {body} --episodes {episodes} --seed {EVAL_SEED} --json \
             --out {f}/eval.json",
            body = p.body.name(),
            variant = p.column.variant.name(),
            algo = self.learner.name(),
            protocol = p.column.protocol.name(),
            steps = self.short_steps,
            seed = p.seed,
            episodes = self.eval_episodes,
        )
    }

    fn spec(&self, dir: &Path, p: &Planned) -> Result<LocomotionSpec> {
        let estimator = if let Some(source) = self.threshold_source(dir, p) {
            let bytes = policy_file::read(&source)?;
            Some(locomotion::derive_estimator(p.body, &bytes)?)
        } else {
            None
        };
        Ok(LocomotionSpec {
            body: p.body,
            variant: p.column.variant,
            protocol: p.column.protocol,
            short_steps: self.short_steps,
            seed: p.seed,
            estimator,
            config: ActorCriticConfig::of(self.learner),
            threads: 1,
        })
    }

    /// Trains, writes and evaluates one run (`log.csv`, `policy.phrl`, then `eval.json`).
    pub fn execute(&self, dir: &Path, p: &Planned) -> Result<()> {
        let folder = dir.join(&p.folder);
        let out = locomotion::train(&self.spec(dir, p)?, |_| {})?;
        run::write(
            &folder,
            &RunOutput {
                episodes: out.episodes,
                policy: out.policy.clone(),
            },
        )?;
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
        let (first, rest): (Vec<&Planned>, Vec<&Planned>) = todo
            .into_iter()
            .partition(|p| is_threshold_source(p.column));
        for stage in [first, rest] {
            super::in_parallel(&stage, workers, |p| {
                self.execute(dir, p)?;
                on_done(p);
                Ok(())
            })?;
        }
        Ok(())
    }
}

const THRESHOLD_SOURCE: Column = COLUMNS[0];

fn is_threshold_source(c: Column) -> bool {
    c == THRESHOLD_SOURCE
}

/// A finished run: its evaluation and its training log.
#[derive(Debug, Clone)]
pub struct Finished {
    /// The evaluation.
    pub eval: EvalRecord,
    /// `(env_step, return)` of every training episode.
    pub curve: StepCurve,
}

fn read_log(path: &Path) -> Result<StepCurve> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    let bad = || Error::Usage(format!("{}: not a training log", path.display()));
    text.lines()
        .skip(1)
        .filter(|l| !l.is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            match (f.get(1).map(|v| v.parse()), f.get(4).map(|v| v.parse())) {
                (Some(Ok(step)), Some(Ok(ret))) => Ok((step, ret)),
                _ => Err(bad()),
            }
        })
        .collect()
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
            Ok(Some(Finished {
                eval: read_eval(&eval_path)?,
                curve: read_log(&folder.join("log.csv"))?,
            }))
        })
        .collect()
}

/// A cell: the seed-mean of the runs' mean returns, its 95% interval over seeds, and each
/// seed's value.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Over seeds.
    pub ret: Interval,
    /// Per seed, in seed order.
    pub seeds: Vec<f64>,
}

/// The cell of `body` and `column` from the finished runs.
pub fn cell(
    runs: &[Planned],
    finished: &[Option<Finished>],
    body: Body,
    column: Column,
) -> Option<Cell> {
    let seeds: Vec<f64> = runs
        .iter()
        .zip(finished)
        .filter(|(p, _)| p.body == body && p.column == column)
        .filter_map(|(_, f)| f.as_ref().map(|f| f.eval.mean_return))
        .collect();
    (!seeds.is_empty()).then(|| Cell {
        ret: Interval::of(&seeds),
        seeds,
    })
}

/// The markdown of the table: ours, then the paper's, then every seed.
pub fn markdown(
    sweep: &Sweep,
    runs: &[Planned],
    finished: &[Option<Finished>],
    command: &str,
) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# Table 3: Hopper-v5 and Walker2d-v5 ({})\n",
        sweep.learner.name().to_uppercase()
    );
    let _ = writeln!(
        s,
        "Made by {command}.\n\nMean return over {} greedy evaluation episodes through the runtime \
         (evaluation seed {EVAL_SEED}), averaged over {} seeds; `+-` is the 95% interval over \
         seeds (Student's t). Budgets, equal across variants: **S = {} environment steps, L = {} \
         steps, FT = {} steps of np then {} of phase** (the paper: 10,000 and 40,000 episodes).\n",
        sweep.eval_episodes,
        sweep.seeds,
        sweep.short_steps,
        Protocol::Long.total_steps(sweep.short_steps),
        (sweep.short_steps as f64 * locomotion::FINE_TUNE_SPLIT).round(),
        sweep.short_steps - (sweep.short_steps as f64 * locomotion::FINE_TUNE_SPLIT).round() as u64,
    );
    let header: Vec<String> = COLUMNS.iter().map(|c| c.label(sweep.learner)).collect();
    let _ = writeln!(s, "| Environment | {} |", header.join(" | "));
    let _ = writeln!(s, "|---|{}", "---:|".repeat(COLUMNS.len()));
    for body in BODIES {
        let cells: Vec<String> = COLUMNS
            .iter()
            .map(|&c| match cell(runs, finished, body, c) {
                Some(c) => format!("{:.1} +- {:.1}", c.ret.mean, c.ret.ci95),
                None => "-".into(),
            })
            .collect();
        let _ = writeln!(s, "| {} (ours) | {} |", body.name(), cells.join(" | "));
        let p: Vec<String> = paper(body).iter().map(|v| format!("{v:.1}")).collect();
        let _ = writeln!(s, "| {} (paper) | {} |", body.name(), p.join(" | "));
    }
    let _ = writeln!(s, "\n## Every seed\n");
    let _ = writeln!(
        s,
        "| Environment | Column | per-seed mean return | mean steps per episode |"
    );
    let _ = writeln!(s, "|---|---|---|---|");
    for body in BODIES {
        for c in COLUMNS {
            let per: Vec<(u64, &Finished)> = runs
                .iter()
                .zip(finished)
                .filter(|(p, _)| p.body == body && p.column == c)
                .filter_map(|(p, f)| f.as_ref().map(|f| (p.seed, f)))
                .collect();
            if per.is_empty() {
                continue;
            }
            let rets: Vec<String> = per
                .iter()
                .map(|(seed, f)| format!("{seed}: {:.1}", f.eval.mean_return))
                .collect();
            let steps: Vec<String> = per
                .iter()
                .map(|(_, f)| format!("{:.0}", f.eval.mean_steps))
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                body.name(),
                c.label(sweep.learner),
                rets.join(", "),
                steps.join(", ")
            );
        }
    }
    s
}

/// The curves: per body, one PNG of the S-budget columns (np, ip, phase, FT) and one of the L
/// columns, training return over environment steps.
pub fn curves(
    sweep: &Sweep,
    runs: &[Planned],
    finished: &[Option<Finished>],
    results: &Path,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for body in BODIES {
        for (name, long) in [("short", false), ("long", true)] {
            let columns: Vec<Column> = COLUMNS
                .iter()
                .copied()
                .filter(|c| (c.protocol == Protocol::Long) == long)
                .collect();
            let series: Vec<(String, Vec<StepCurve>)> = columns
                .iter()
                .map(|&c| {
                    let seeds = runs
                        .iter()
                        .zip(finished)
                        .filter(|(p, _)| p.body == body && p.column == c)
                        .filter_map(|(_, f)| f.as_ref().map(|f| f.curve.clone()))
                        .collect();
                    (c.label(sweep.learner), seeds)
                })
                .filter(|(_, seeds): &(String, Vec<StepCurve>)| !seeds.is_empty())
                .collect();
            if series.is_empty() {
                continue;
            }
            let total = if long {
                Protocol::Long.total_steps(sweep.short_steps)
            } else {
                sweep.short_steps
            };
            let path = results.join(format!("table3_{}_{name}.png", body.name()));
            crate::experiments::plot::step_curves(
                &path,
                &format!("{} ({name} budget, {total} steps)", body.name()),
                total,
                &series,
            )?;
            written.push(path);
        }
    }
    Ok(written)
}
