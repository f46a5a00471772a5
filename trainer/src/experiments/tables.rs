//! The paper's Tables 1 and 2: the sweep of runs, how each run leaves its folder, and the table
//! built from finished folders. `reproduce` executes the sweep in-process on worker threads;
//! `--plan` prints it as shell commands for another engine; `--collect` builds the table from
//! the folders either way left behind.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;
use phaserl_runtime::Policy;
use serde::{Deserialize, Serialize};

use super::eval::{EvalStats, Interval, evaluate};
use super::run::{self, EnvSpec, GRID_FRAME, RunSpec};
use super::stats;
use crate::algos::dqn::DqnConfig;
use crate::algos::drqn::SequenceConfig;
use crate::envs::{EVAL_START, FreewaySetting};
use crate::policy_file;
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
    pub fn of(spec: &RunSpec) -> Family {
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
    /// Seeds per cell.
    pub seeds: u64,
    /// Training steps per run.
    pub steps: u64,
    /// Evaluation episodes per run (and for the random row).
    pub episodes: usize,
}

impl SweepSize {
    /// The paper's protocol: 50,000 steps, 1000 evaluation episodes; 5 seeds.
    pub const FULL: SweepSize = SweepSize {
        seeds: 5,
        steps: 50_000,
        episodes: 1000,
    };
    /// A smoke test that finishes in well under two minutes.
    pub const QUICK: SweepSize = SweepSize {
        seeds: 2,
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
    pub spec: RunSpec,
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
                    setting: (*s).to_owned(),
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
                    for seed in 1..=size.seeds {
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
                            spec: RunSpec {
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
        }
    }
}

/// A run's `eval.json`.
pub fn read_eval(path: &Path) -> Result<EvalRecord> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| Error::Usage(format!("{}: {e}", path.display())))
}

/// Evaluates `policy_bytes` greedily through the runtime, from the paper's start cell.
pub fn evaluate_policy(env: &EnvSpec, policy_bytes: &[u8], episodes: usize) -> Result<EvalStats> {
    let policy = Policy::from_bytes(policy_bytes)?;
    let frames = (policy.network().observation_dim() / GRID_FRAME).max(1);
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
    let json = serde_json::to_string(&record).map_err(|e| Error::Usage(e.to_string()))?;
    policy_file::write_atomic(&folder.join("eval.json"), json.as_bytes())
}

/// Runs every planned run on `threads` worker threads; `on_done` sees each finished run.
pub fn execute_all(
    dir: &Path,
    runs: &[PlannedRun],
    episodes: usize,
    threads: usize,
    on_done: impl Fn(&PlannedRun) + Sync,
) -> Result<()> {
    super::in_parallel(runs, threads, |r| {
        execute(dir, r, episodes)?;
        on_done(r);
        Ok(())
    })
}

/// The shell command that performs one planned run, for `--plan`.
pub fn command_line(exe: &str, dir: &Path, planned: &PlannedRun, episodes: usize) -> String {
    let folder = dir.join(&planned.folder);
    let s = &planned.spec;
    let task = match &s.env {
        EnvSpec::Freeway { setting } => format!("--env freeway --setting {setting}"),
        EnvSpec::Wind { p_wind, directions } => {
            format!("--env wind --p-wind {p_wind} --directions {directions}")
        }
        #[cfg(feature = "mujoco")]
        EnvSpec::Locomotion { body } => format!("--env {}", body.name()),
    };
    let f = folder.display();
    let base = match s.recurrent {
        Some(_) => DqnConfig::drqn(),
        None => DqnConfig::default(),
    };
    let lr = if s.dqn.lr == base.lr {
        String::new()
    } else {
        format!(" --lr {}", s.dqn.lr)
    };
    format!(
        "{exe} train {task} --algo {} --variant {} --seed {} --steps {}{lr} --quiet --out {f} && {exe} eval {f}/policy.phrl {task} --episodes {episodes} --start {},{} --seed {EVAL_SEED} --json --out {f}/eval.json",
        s.algorithm(),
        s.variant.name(),
        s.seed,
        s.dqn.steps,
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

/// A cell of the table: across-seed mean and 95% interval of mean steps and mean return.
#[derive(Debug, Clone, Copy)]
pub struct Cell {
    /// Steps.
    pub steps: Interval,
    /// Return.
    pub ret: Interval,
}

/// The cell of `row`, `family` and `variant`.
pub fn cell(finished: &[Finished], row: usize, family: Family, variant: Variant) -> Option<Cell> {
    let of = |f: &Finished| {
        f.planned.row == row
            && f.planned.spec.variant == variant
            && Family::of(&f.planned.spec) == family
    };
    let steps: Vec<f64> = finished
        .iter()
        .filter(|f| of(f))
        .map(|f| f.eval.mean_steps)
        .collect();
    let ret: Vec<f64> = finished
        .iter()
        .filter(|f| of(f))
        .map(|f| f.eval.mean_return)
        .collect();
    (!steps.is_empty()).then(|| Cell {
        steps: Interval::of(&steps),
        ret: Interval::of(&ret),
    })
}

/// The paper's numbers (steps, return) for its recurrent columns, `None` where the paper
/// reports nothing.
fn paper_recurrent(table: Table, row: usize) -> [Option<(f64, f64)>; 4] {
    match table {
        Table::One => [
            [
                Some((33.0, -34.7)),
                Some((19.0, -31.5)),
                None,
                Some((30.0, -9.9)),
            ],
            [
                Some((20.0, -14.0)),
                Some((22.0, -1.9)),
                None,
                Some((26.0, 0.0)),
            ],
            [
                Some((21.0, 3.5)),
                Some((35.0, -10.5)),
                None,
                Some((22.0, 4.0)),
            ],
            [
                Some((51.0, -26.5)),
                Some((37.0, -12.5)),
                None,
                Some((23.0, -9.3)),
            ],
        ][row],
        Table::Two => [
            [None, Some((19.0, 2.0)), None, Some((22.6, -1.6))],
            [None, Some((36.8, -12.9)), None, Some((29.1, -8.1))],
            [None, Some((40.3, -26.0)), None, Some((25.4, -4.6))],
            [None, Some((30.7, -9.8)), None, Some((23.6, -2.6))],
            [None, Some((31.7, -10.7)), None, Some((25.0, -5.2))],
            [None, Some((34.7, -13.7)), None, Some((23.9, -2.9))],
        ][row],
    }
}

/// The paper's numbers (steps, return) for its feed-forward columns and its Random column,
/// `None` where the paper reports nothing.
fn paper(table: Table, row: usize) -> [Option<(f64, f64)>; 5] {
    match table {
        Table::One => [
            [
                Some((18.0, -26.2)),
                Some((19.0, -31.5)),
                None,
                Some((24.0, -18.0)),
                Some((203.0, -178.5)),
            ],
            [
                Some((21.0, -29.1)),
                Some((19.0, 1.1)),
                None,
                Some((18.0, 8.0)),
                Some((448.0, -442.0)),
            ],
            [
                Some((21.0, -0.9)),
                Some((18.0, -32.0)),
                None,
                Some((21.0, -0.9)),
                Some((610.0, -624.0)),
            ],
            [
                Some((17.0, -3.4)),
                Some((22.0, -1.9)),
                None,
                Some((20.0, 6.0)),
                Some((339.0, -314.5)),
            ],
        ][row],
        Table::Two => [
            [
                None,
                Some((18.6, 2.4)),
                None,
                Some((21.5, -0.5)),
                Some((496.8, -496.1)),
            ],
            [
                None,
                Some((18.5, 2.5)),
                None,
                Some((21.9, -0.9)),
                Some((344.6, -344.6)),
            ],
            [
                None,
                Some((19.1, 1.9)),
                None,
                Some((22.8, -1.8)),
                Some((236.8, -236.3)),
            ],
            [
                None,
                Some((20.6, 0.4)),
                None,
                Some((20.5, 0.5)),
                Some((162.8, -162.6)),
            ],
            [
                None,
                Some((24.4, -3.4)),
                None,
                Some((22.1, -1.3)),
                Some((116.7, -116.3)),
            ],
            [
                None,
                Some((25.0, -4.0)),
                None,
                Some((22.5, -1.8)),
                Some((95.2, -94.3)),
            ],
        ][row],
    }
}

fn fmt_cell(c: Option<Cell>) -> String {
    match c {
        Some(c) => format!(
            "{:.1} ± {:.1}, {:.1} ± {:.1}",
            c.steps.mean, c.steps.ci95, c.ret.mean, c.ret.ci95
        ),
        None => "–".into(),
    }
}

fn fmt_paper(p: Option<(f64, f64)>) -> String {
    p.map_or("–".into(), |(s, r)| format!("{s}, {r}"))
}

/// Whether `phase`'s return interval lies wholly above both `np`'s and `ip`'s in `family`.
pub fn phase_wins(finished: &[Finished], row: usize, family: Family) -> Option<bool> {
    let [np, ip] = improvements(finished, &[row], family);
    Some(np?.low > 0.5 && ip?.low > 0.5)
}

/// A cell's finished runs, in seed order.
fn runs_of(
    finished: &[Finished],
    row: usize,
    family: Family,
    variant: Variant,
) -> impl Iterator<Item = &Finished> {
    finished.iter().filter(move |f| {
        f.planned.row == row
            && f.planned.spec.variant == variant
            && Family::of(&f.planned.spec) == family
    })
}

/// Per variant, the final returns of `family`'s runs on every row, pooled: what a performance
/// profile is drawn from.
pub fn profile_runs(finished: &[Finished], family: Family) -> Vec<(String, Vec<f64>)> {
    VARIANTS
        .iter()
        .map(|&v| {
            let runs = finished
                .iter()
                .filter(|f| f.planned.spec.variant == v && Family::of(&f.planned.spec) == family)
                .map(|f| f.eval.mean_return)
                .collect();
            (v.name().to_owned(), runs)
        })
        .collect()
}

/// The final returns of a cell's runs, in seed order.
fn returns(finished: &[Finished], row: usize, family: Family, variant: Variant) -> Vec<f64> {
    runs_of(finished, row, family, variant)
        .map(|f| f.eval.mean_return)
        .collect()
}

const PHASE: Variant = Variant::Functioned { control_points: 4 };

/// `P(phase > np)` and `P(phase > ip)` over `rows` (averaged over them), with their intervals.
fn improvements(
    finished: &[Finished],
    rows: &[usize],
    family: Family,
) -> [Option<stats::Estimate>; 2] {
    [Variant::NoPhase, Variant::InputPhase].map(|other| {
        let x: Vec<Vec<f64>> = rows
            .iter()
            .map(|&r| returns(finished, r, family, PHASE))
            .collect();
        let y: Vec<Vec<f64>> = rows
            .iter()
            .map(|&r| returns(finished, r, family, other))
            .collect();
        if x.iter().chain(&y).any(Vec::is_empty) {
            return None;
        }
        let (x, y): (Vec<&[f64]>, Vec<&[f64]>) = (
            x.iter().map(Vec::as_slice).collect(),
            y.iter().map(Vec::as_slice).collect(),
        );
        Some(stats::probability_of_improvement(
            &x,
            &y,
            stats::RESAMPLES,
            stats::BOOTSTRAP_SEED,
        ))
    })
}

/// Whether each run failed (1) or not (0): a run fails if it never reaches a goal, every
/// evaluation episode running into the grid worlds' step cap.
fn failed(finished: &[Finished], row: usize, family: Family, variant: Variant) -> Vec<f64> {
    runs_of(finished, row, family, variant)
        .map(|f| {
            let cap = crate::envs::GridConfig::default().max_steps;
            if f.eval.mean_steps >= f64::from(cap) {
                1.0
            } else {
                0.0
            }
        })
        .collect()
}

/// Per family, the statistics section: each cell's IQM of the final returns with its bootstrap
/// interval and its share of failed runs, and per row (and over all rows) the probability of
/// improvement of `phase` over `np` and `ip`.
fn statistics_markdown(
    table: Table,
    finished: &[Finished],
    family: Family,
    row_name: &str,
) -> String {
    let mut s = String::new();
    let rows: Vec<usize> = (0..table.rows().len()).collect();
    let _ = writeln!(
        s,
        "| {row_name} | {} | P(phase > np) | P(phase > ip) | phase beats np and ip |",
        family
            .columns()
            .iter()
            .map(|c| format!("{c}: IQM [95% CI], failed"))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    let p = |e: Option<stats::Estimate>| {
        e.map_or("–".into(), |e| {
            format!("{:.2} [{:.2}, {:.2}]", e.point, e.low, e.high)
        })
    };
    let verdict = |[a, b]: [Option<stats::Estimate>; 2]| match (a, b) {
        (Some(a), Some(b)) => {
            if a.low > 0.5 && b.low > 0.5 {
                "**yes**"
            } else {
                "no"
            }
        }
        _ => "–",
    };
    for (row, env) in table.rows().iter().enumerate() {
        let cells: Vec<String> = VARIANTS
            .iter()
            .map(|&v| {
                let r = returns(finished, row, family, v);
                if r.is_empty() {
                    return "–".into();
                }
                let e =
                    stats::stratified(&[&r], stats::iqm, stats::RESAMPLES, stats::BOOTSTRAP_SEED);
                let fail = stats::mean(&failed(finished, row, family, v));
                format!(
                    "{:.1} [{:.1}, {:.1}], {:.0}%",
                    e.point,
                    e.low,
                    e.high,
                    100.0 * fail
                )
            })
            .collect();
        let imp = improvements(finished, &[row], family);
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            row_label(env),
            cells.join(" | "),
            p(imp[0]),
            p(imp[1]),
            verdict(imp)
        );
    }
    let all = improvements(finished, &rows, family);
    let _ = writeln!(
        s,
        "| all rows | | | | | {} | {} | {} |\n",
        p(all[0]),
        p(all[1]),
        verdict(all)
    );
    s
}

/// The random policy's row entry, evaluated here with the same protocol.
pub fn random_row(env: &EnvSpec, episodes: usize) -> Result<EvalStats> {
    let mut e = env.build(Some(EVAL_START), EVAL_SEED, 1)?;
    evaluate(&mut e, None, episodes, EVAL_SEED)
}

/// A row's first cell: `R 8:8,pi:0` or `0.6`.
fn row_label(env: &EnvSpec) -> String {
    match env {
        EnvSpec::Freeway { setting } => format!("R {setting}"),
        EnvSpec::Wind { p_wind, .. } => format!("{p_wind:.1}"),
        #[cfg(feature = "mujoco")]
        EnvSpec::Locomotion { body } => body.name().into(),
    }
}

/// The markdown tables: one per family that has finished runs, then the paper's numbers.
pub fn markdown(
    table: Table,
    finished: &[Finished],
    size: SweepSize,
    header: &str,
) -> Result<String> {
    let mut s = String::new();
    let (title, row_name) = match table {
        Table::One => ("Table 1: Freeway On-Ramp", "setting"),
        Table::Two => ("Table 2: Flying with Wind (8 directions)", "p_wind"),
    };
    let _ = writeln!(s, "# {title}\n\n{header}\n");
    let _ = writeln!(
        s,
        "Each cell: mean steps, mean return of {} greedy episodes from (5, 0), evaluated through the runtime on the exported policy, averaged over {} seeds, each ± its 95% interval across seeds (Student's t). Training: {} environment steps per run; DQN with the defaults of `DqnConfig::default()` on the current and two previous frames, DRQN with `DqnConfig::drqn()` and `SequenceConfig::default()` on the current frame only (identical for every variant within a family). Random: a uniformly random policy, {} episodes, ± the 95% interval across episodes.\n",
        size.episodes, size.seeds, size.steps, size.episodes
    );
    let random: Vec<EvalStats> = table
        .rows()
        .iter()
        .map(|env| random_row(env, size.episodes))
        .collect::<Result<_>>()?;
    let present: Vec<Family> = Family::ALL
        .into_iter()
        .filter(|&f| finished.iter().any(|r| Family::of(&r.planned.spec) == f))
        .collect();
    for family in present {
        let heading = match family {
            Family::FeedForward => "Feed-forward networks",
            Family::Recurrent => "Recurrent networks",
        };
        let _ = writeln!(s, "## {heading}\n");
        let _ = writeln!(s, "### Means\n");
        let _ = writeln!(
            s,
            "| {row_name} | {} | Random | phase beats np and ip |",
            family.columns().join(" | ")
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|");
        for (row, env) in table.rows().iter().enumerate() {
            let r = &random[row];
            let cells: Vec<String> = VARIANTS
                .iter()
                .map(|&v| fmt_cell(cell(finished, row, family, v)))
                .collect();
            let win = match phase_wins(finished, row, family) {
                Some(true) => "yes",
                Some(false) => "no",
                None => "–",
            };
            let _ = writeln!(
                s,
                "| {} | {} | {:.1}, {:.1} ± {:.1} | {win} |",
                row_label(env),
                cells.join(" | "),
                r.steps.mean,
                r.ret.mean,
                r.ret.ci95
            );
        }
        let _ = writeln!(
            s,
            "\n### IQM and probability of improvement\n\nAgarwal et al. (2021), computed as \
             rliable does (`experiments/stats.rs`, checked against rliable in \
             `trainer/tests/stats.rs`): each cell's interquartile mean of the runs' returns with \
             its 95% percentile bootstrap interval, and the share of runs that never reach a goal \
             (every evaluation episode at the step cap); `P(phase > X)`, the chance that a phase \
             run beats an X run (ties half), with its 95% interval from resampling both sides' \
             runs independently ({} resamples, seed {}); the last row averages it over the rows. \
             **phase beats np and ip** when both intervals lie above 0.5 (the column in the \
             means table above is decided the same way).\n",
            stats::RESAMPLES,
            stats::BOOTSTRAP_SEED
        );
        s.push_str(&statistics_markdown(table, finished, family, row_name));
    }
    let _ = writeln!(s, "## The paper's numbers (steps, return)\n");
    let recurrent = Family::Recurrent.columns();
    let feed_forward = Family::FeedForward.columns();
    let _ = writeln!(
        s,
        "| {row_name} | {} | {} | Random |",
        recurrent.join(" | "),
        feed_forward.join(" | ")
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for (row, env) in table.rows().iter().enumerate() {
        let cells: Vec<String> = paper_recurrent(table, row)
            .iter()
            .chain(paper(table, row).iter())
            .map(|c| fmt_paper(*c))
            .collect();
        let _ = writeln!(s, "| {} | {} |", row_label(env), cells.join(" | "));
    }
    Ok(s)
}
