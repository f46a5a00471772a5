//! Tables 1 and 2 from the finished runs: the cells, the paper's numbers beside them, the
//! statistics (IQM, probability of improvement, failed runs) and the markdown.

use std::fmt::Write as _;

use phaserl_export::Variant;

use super::{EVAL_SEED, Family, Finished, SweepSize, Table, VARIANTS};
use crate::Result;
use crate::envs::EVAL_START;
use crate::experiments::eval::{EvalStats, Interval, evaluate};
use crate::experiments::run::EnvSpec;
use crate::experiments::stats;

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
        "Each cell: mean steps, mean return of {} greedy episodes from (5, 0), evaluated through the runtime on the exported policy, averaged over {} seeds per DQN cell and {} per DRQN cell, each ± its 95% interval across seeds (Student's t). Training: {} environment steps per run; DQN with the defaults of `DqnConfig::default()` on the current and two previous frames, DRQN with `DqnConfig::drqn()` and `SequenceConfig::default()` on the current frame only (identical for every variant within a family). Random: a uniformly random policy, {} episodes, ± the 95% interval across episodes.\n",
        size.episodes, size.seeds, size.recurrent_seeds, size.steps, size.episodes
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
             `trainer/tests/it/stats.rs`): each cell's interquartile mean of the runs' returns with \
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
