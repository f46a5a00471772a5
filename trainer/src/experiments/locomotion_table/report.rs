//! Table 3 from the finished runs: the markdown table, its statistics (IQM, probability of
//! improvement) and its curves.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use phaserl_export::Variant;

use super::{BODIES, Budget, Column, EVAL_SEED, LAST_EVALS, Planned, Sweep, columns, paper};
use crate::Result;
use crate::algos::actor_critic::{ActorCriticConfig, Learner};
use crate::algos::ddpg::CriticAction;
use crate::envs::Body;
use crate::experiments::eval::Interval;
use crate::experiments::grid_tables::{EvalRecord, read_eval};
use crate::experiments::locomotion::{self, Protocol};
use crate::experiments::logs;
use crate::experiments::plot::StepCurve;
use crate::experiments::stats::{self, BOOTSTRAP_SEED, Estimate, RESAMPLES};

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

/// The fewest and the most seeds any cell has finished (a sweep extended with `--seeds` can
/// leave cells at different counts; the text then says so rather than claiming the plan's).
fn seed_range(learner: Learner, runs: &[Planned], finished: &[Option<Finished>]) -> (usize, usize) {
    let counts: Vec<usize> = BODIES
        .iter()
        .flat_map(|&body| {
            columns(learner)
                .iter()
                .map(move |&c| finished_in(runs, finished, body, c).count())
        })
        .filter(|&n| n > 0)
        .collect();
    let (lo, hi) = (counts.iter().min(), counts.iter().max());
    (lo.copied().unwrap_or(0), hi.copied().unwrap_or(0))
}

/// "3 seeds", or "3 to 5 seeds per cell" where cells differ.
fn seeds_phrase((lo, hi): (usize, usize)) -> String {
    if lo >= hi {
        format!("{hi} seeds")
    } else {
        format!("{lo} to {hi} seeds per cell (see Every seed)")
    }
}

/// The warning a few seeds deserve: a cell of `n` seeds has only `n^n` distinct resamples.
/// Only up to 5 seeds, where it matters (and where `n^n` cannot overflow).
fn coarseness(n: usize) -> String {
    if n > 5 {
        return String::new();
    }
    format!(
        " With {n} seeds a cell has only {} distinct resamples' worth of information, so these \
         intervals are coarse.",
        n.pow(n as u32)
    )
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
    let long = Protocol::Long.total_steps(short);
    let (ft_s, ft_l) = (
        locomotion::fine_tune_switch_step(short),
        locomotion::fine_tune_switch_step(long),
    );
    let _ = writeln!(
        s,
        "Made by {command}.\n\n**final**: mean return over {} greedy evaluation episodes of the \
         final policy through the runtime (evaluation seed {EVAL_SEED}), averaged over {}. \
         **last {LAST_EVALS} evals**: the mean of each run's last {LAST_EVALS} evaluations during \
         training ({} episodes every {} steps, the same seed), averaged over seeds; much less \
         noisy than one end-of-training policy. `+-` is the 95% interval over seeds (Student's \
         t). Budgets, equal across variants: **S = {short} environment steps, L = {long} steps; \
         FT = np for 70% of its budget, then phase (at a tenth of the learning rates) for 30%: \
         {ft_s} + {} steps at S, {ft_l} + {} at L**. The paper trained for 10,000 (S) and 40,000 \
         (L) episodes; 200,000 steps are about a thousand episodes for an agent that hops, so \
         every budget here, L included, is below the paper's S (`results/README.md`). Critic: \
         {critic}, unless a column says otherwise.\n",
        sweep.eval_episodes,
        seeds_phrase(seed_range(learner, runs, finished)),
        sweep.periodic.episodes,
        sweep.periodic.every,
        short - ft_s,
        long - ft_l,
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
    let (lo, _) = seed_range(learner, runs, finished);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "\n## IQM and probability of improvement\n\nAgarwal et al. (2021), computed as rliable \
         does (`experiments/stats.rs`, checked against rliable in `trainer/tests/it/stats.rs`): the \
         interquartile mean over seeds (with 3 seeds, their mean; with 5, the mean of the middle \
         three) with its 95% percentile \
         bootstrap interval, and `P(X > Y)`, the chance that a run of X beats a run of Y (ties \
         half), averaged over the bodies for the last rows, with its 95% interval from resampling \
         the runs of X and of Y independently ({RESAMPLES} resamples, seed {BOOTSTRAP_SEED}). \
         **X beats Y** where the interval lies above 0.5.{}\n",
        coarseness(lo),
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
/// environment steps (the IQM across seeds and its bootstrap band), and one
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

#[cfg(test)]
mod tests {
    use super::*;

    fn finished(ret: f64) -> Finished {
        Finished {
            eval: EvalRecord {
                policy: String::new(),
                env: String::new(),
                episodes: 100,
                mean_steps: 500.0,
                steps_ci95: 0.0,
                mean_return: ret,
                return_ci95: 0.0,
                phase_occupancy: None,
            },
            curve: Vec::new(),
            evals: Vec::new(),
        }
    }

    /// A sweep extended to 5 seeds where only the first column got seeds 4 and 5: the text
    /// gives the counts the cells have, not the plan's.
    #[test]
    fn the_text_gives_each_cells_seed_count() {
        let sweep = Sweep {
            learner: Learner::Td3,
            seeds: 5,
            ..Sweep::default()
        };
        let runs = sweep.plan();
        let first = sweep.threshold_column();
        let done = |p: &Planned| p.seed <= 3 || p.column == first;
        let fin: Vec<Option<Finished>> = runs
            .iter()
            .map(|p| done(p).then(|| finished(100.0 * p.seed as f64)))
            .collect();
        let md = markdown(&sweep, &runs, &fin, "`test`");
        assert!(md.contains("averaged over 3 to 5 seeds per cell"), "{md}");
        assert!(md.contains(
            "| hopper-v5 | TD3-NP (L) | 1: 100.0, 2: 200.0, 3: 300.0, 4: 400.0, 5: 500.0 |"
        ));
        let stats = statistics_markdown(&sweep, &runs, &fin);
        assert!(
            stats.contains("With 3 seeds a cell has only 27 distinct"),
            "{stats}"
        );

        let three: Vec<Option<Finished>> = runs
            .iter()
            .map(|p| (p.seed <= 3).then(|| finished(1.0)))
            .collect();
        let md = markdown(&sweep, &runs, &three, "`test`");
        assert!(md.contains("averaged over 3 seeds."), "{md}");
        let none = vec![None; runs.len()];
        assert!(markdown(&sweep, &runs, &none, "`test`").contains("averaged over 0 seeds."));
        assert!(statistics_markdown(&sweep, &runs, &none).contains("With 0 seeds"));

        // Twenty seeds: no resample count to overflow, and no coarseness warning.
        let big = Sweep { seeds: 20, ..sweep };
        let runs = big.plan();
        let all: Vec<Option<Finished>> = runs.iter().map(|_| Some(finished(1.0))).collect();
        assert!(markdown(&big, &runs, &all, "`test`").contains("averaged over 20 seeds."));
        assert!(!statistics_markdown(&big, &runs, &all).contains("distinct resamples"));
    }
}
