//! `results/ft-study.md` from the study's finished runs: the branches paired by seed, the
//! soundness check, the actor-only column, the 1M phase run, the phase occupancy, and TD3-NP
//! at 200k, 500k and 1M; and the evaluation curves. Runs not finished yet are listed, not
//! guessed at.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::{Arm, BRANCH_STEPS, LONG_STEPS, Planned, TD3_NP_L, TD3_PHASE_L};
use crate::Result;
use crate::envs::{Body, MAX_STEPS};
use crate::experiments::grid_tables::{EvalRecord, read_eval};
use crate::experiments::locomotion_table::{BODIES, LAST_EVALS};
use crate::experiments::logs::{self, EvalPoint};
use crate::experiments::plot;
use crate::experiments::stats::{self, BOOTSTRAP_SEED, Estimate, RESAMPLES};

/// A run read back: its final evaluation (when it has finished) and its evaluations during
/// training so far.
struct Run<'p> {
    planned: &'p Planned,
    eval: Option<EvalRecord>,
    evals: Vec<EvalPoint>,
}

impl Run<'_> {
    /// The mean of the last [`LAST_EVALS`] evaluations at or before `step`, when the run has
    /// reached `step`.
    fn last_evals_at(&self, step: u64) -> Option<f64> {
        let upto: Vec<f64> = self
            .evals
            .iter()
            .filter(|e| e.env_step <= step)
            .map(|e| e.mean_return)
            .collect();
        let reached = self.evals.iter().any(|e| e.env_step >= step);
        (reached && upto.len() >= LAST_EVALS).then(|| stats::mean(&upto[upto.len() - LAST_EVALS..]))
    }

    /// The evaluation at `step` exactly.
    fn eval_at(&self, step: u64) -> Option<f64> {
        self.evals
            .iter()
            .find(|e| e.env_step == step)
            .map(|e| e.mean_return)
    }

    fn last(&self) -> Option<f64> {
        self.last_evals_at(self.planned.arm.total_steps())
    }

    fn last_step(&self) -> u64 {
        self.evals.last().map_or(0, |e| e.env_step)
    }
}

fn read<'p>(dir: &Path, runs: &'p [Planned]) -> Result<Vec<Run<'p>>> {
    runs.iter()
        .map(|p| {
            let folder = dir.join(&p.folder);
            let eval = folder.join("eval.json");
            let evals = folder.join("eval.csv");
            Ok(Run {
                planned: p,
                eval: eval.exists().then(|| read_eval(&eval)).transpose()?,
                evals: if evals.exists() {
                    logs::read_evals(&evals)?
                } else {
                    Vec::new()
                },
            })
        })
        .collect()
}

fn find<'r, 'p>(runs: &'r [Run<'p>], body: Body, arm: Arm, seed: u64) -> Option<&'r Run<'p>> {
    runs.iter()
        .find(|r| r.planned.body == body && r.planned.arm == arm && r.planned.seed == seed)
}

fn cell(v: Option<f64>) -> String {
    v.map_or("-".into(), |v| format!("{v:.1}"))
}

fn estimate(e: Estimate) -> String {
    format!("{:.1} [{:.1}, {:.1}]", e.point, e.low, e.high)
}

fn probability(e: Estimate) -> String {
    format!("{:.2} [{:.2}, {:.2}]", e.point, e.low, e.high)
}

/// Final and last-evaluation figures of `arms` per body and seed, then per arm the IQM over
/// the seeds that finished, and for each pair of arms (in `arms`' order) the seed-paired
/// differences and `P(X > Y)`; `seeds` of each.
fn comparison(out: &mut String, runs: &[Run<'_>], bodies: &[Body], arms: &[Arm], seeds: u64) {
    let _ = writeln!(
        out,
        "| Environment | Seed | {} |",
        arms.iter()
            .map(|a| format!("{} final / last {LAST_EVALS}", a.label()))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(out, "|---|---|{}", "---:|".repeat(arms.len()));
    for &body in bodies {
        for seed in 1..=seeds {
            let row: Vec<String> = arms
                .iter()
                .map(|&a| match find(runs, body, a, seed) {
                    Some(r) => format!(
                        "{} / {}",
                        cell(r.eval.as_ref().map(|e| e.mean_return)),
                        cell(r.last())
                    ),
                    None => "-".into(),
                })
                .collect();
            let _ = writeln!(out, "| {} | {seed} | {} |", body.name(), row.join(" | "));
        }
    }
    let finals = |body: Body, arm: Arm| -> Vec<(u64, f64, f64)> {
        (1..=seeds)
            .filter_map(|s| {
                let r = find(runs, body, arm, s)?;
                Some((s, r.eval.as_ref()?.mean_return, r.last()?))
            })
            .collect()
    };
    let _ = writeln!(
        out,
        "\n| Environment | Arm | seeds | IQM final [95% CI] | IQM last {LAST_EVALS} [95% CI] |\n|---|---|---:|---|---|"
    );
    for &body in bodies {
        for &arm in arms {
            let f = finals(body, arm);
            if f.is_empty() {
                continue;
            }
            let fin: Vec<f64> = f.iter().map(|x| x.1).collect();
            let last: Vec<f64> = f.iter().map(|x| x.2).collect();
            let iqm = |v: &[f64]| stats::stratified(&[v], stats::iqm, RESAMPLES, BOOTSTRAP_SEED);
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} |",
                body.name(),
                arm.label(),
                f.len(),
                estimate(iqm(&fin)),
                estimate(iqm(&last))
            );
        }
    }
    let _ = writeln!(
        out,
        "\n| Environment | X vs Y | paired seeds | X - Y per seed (final; last {LAST_EVALS}) | P(X > Y) final [95% CI] | P(X > Y) last {LAST_EVALS} [95% CI] |\n|---|---|---:|---|---|---|"
    );
    let pairs: Vec<(Arm, Arm)> = arms
        .iter()
        .enumerate()
        .flat_map(|(i, &x)| arms[i + 1..].iter().map(move |&y| (x, y)))
        .collect();
    let pick = |v: &[(u64, f64, f64)], last: bool| -> Vec<f64> {
        v.iter().map(|t| if last { t.2 } else { t.1 }).collect()
    };
    for &body in bodies {
        for &(first, other) in &pairs {
            let (x, y) = (finals(body, first), finals(body, other));
            let paired: Vec<String> = x
                .iter()
                .filter_map(|a| {
                    let b = y.iter().find(|b| b.0 == a.0)?;
                    Some(format!("{}: {:+.1}; {:+.1}", a.0, a.1 - b.1, a.2 - b.2))
                })
                .collect();
            if paired.is_empty() {
                continue;
            }
            let poi = |last: bool| {
                let (a, b) = (pick(&x, last), pick(&y, last));
                stats::probability_of_improvement(&[&a], &[&b], RESAMPLES, BOOTSTRAP_SEED)
            };
            let _ = writeln!(
                out,
                "| {} | {} vs {} | {} | {} | {} | {} |",
                body.name(),
                first.label(),
                other.label(),
                paired.len(),
                paired.join(", "),
                probability(poi(false)),
                probability(poi(true))
            );
        }
    }
}

/// Mean steps per episode under which an evaluation counts as short: some of its 10
/// episodes ended in a fall well before the time limit.
const SHORT_EVALUATION: f64 = 0.95 * MAX_STEPS as f64;

/// Per body and seed, how many of each branch's own evaluations (those after
/// [`LONG_STEPS`]) were short, of how many it has.
fn short_evaluations(out: &mut String, runs: &[Run<'_>], seeds: u64) {
    let _ = writeln!(
        out,
        "\nEvaluations during the branch whose 10 episodes average under {SHORT_EVALUATION:.0} \
         steps (the limit is {MAX_STEPS}), so that the agent fell in some of them; of the \
         branch's evaluations so far.\n\n| Environment | Seed | {} |\n|---|---|{}",
        Arm::BRANCHES
            .iter()
            .map(|a| a.label())
            .collect::<Vec<_>>()
            .join(" | "),
        "---:|".repeat(Arm::BRANCHES.len())
    );
    for body in BODIES {
        for seed in 1..=seeds {
            let row: Vec<String> = Arm::BRANCHES
                .iter()
                .map(|&a| {
                    let own: Vec<&EvalPoint> = find(runs, body, a, seed)
                        .map(|r| r.evals.iter().filter(|e| e.env_step > LONG_STEPS).collect())
                        .unwrap_or_default();
                    if own.is_empty() {
                        return "-".into();
                    }
                    let short = own.iter().filter(|e| e.mean_steps < SHORT_EVALUATION);
                    format!("{} of {}", short.count(), own.len())
                })
                .collect();
            let _ = writeln!(out, "| {} | {seed} | {} |", body.name(), row.join(" | "));
        }
    }
}

/// The study's report (markdown), with the curves it draws into `results`; `header` says how
/// it was made.
pub fn markdown(dir: &Path, runs: &[Planned], results: &Path, header: &str) -> Result<String> {
    let read = read(dir, runs)?;
    let mut md = String::from("# The fine-tuning study (TD3, Hopper-v5 and Walker2d-v5)\n\n");
    let _ = writeln!(md, "{header}\n");
    let done = read.iter().filter(|r| r.eval.is_some()).count();
    let _ = writeln!(
        md,
        "**{done} of {} runs finished.** Unfinished runs show `-`, or their evaluations so far \
         where a figure needs only those. **final**: mean return over 100 greedy episodes of \
         the final policy through the runtime (seed 54321). **last {LAST_EVALS}**: the mean of \
         the last {LAST_EVALS} evaluations during training (10 episodes every 10,000 steps), \
         for a branch all after its start at {LONG_STEPS} steps. Intervals: 95% percentile \
         bootstrap over seeds ({RESAMPLES} resamples, seed {BOOTSTRAP_SEED}); with 3 seeds, \
         coarse. **X - Y per seed** pairs the runs of one seed (a branch and its control share \
         their parent); **P(X > Y)** is over every pair of a run of X and a run of Y, the \
         same seed's or not (ties count half), so while an arm is unfinished it also counts \
         the other arm's seeds that have no partner yet.\n",
        read.len()
    );
    let _ = writeln!(
        md,
        "## 1. Fine-tuning an agent that hops: 200,000-step branches of the 1M TD3-NP agents\n"
    );
    comparison(&mut md, &read, &BODIES, &Arm::BRANCHES, super::SEEDS);
    short_evaluations(&mut md, &read, super::SEEDS);
    let _ = writeln!(
        md,
        "\n## 2. The soundness check: phase with a constant phase, against TD3-NP (L)\n"
    );
    let hopper = [Body::Hopper];
    comparison(
        &mut md,
        &read,
        &hopper,
        &[Arm::ConstantPhase, Arm::Table3(TD3_NP_L)],
        super::SEEDS,
    );
    let _ = writeln!(md, "\n## 3. Phase in the actor only\n");
    comparison(
        &mut md,
        &read,
        &hopper,
        &[
            Arm::ActorOnly,
            Arm::Table3(TD3_PHASE_L),
            Arm::Table3(TD3_NP_L),
        ],
        super::SEEDS,
    );
    let _ = writeln!(
        md,
        "\n## 4. Phase-TD3 from scratch to 1M beside TD3-NP (seed 1)\n\n| Environment | Run | \
         eval at 200k | 500k | 1M | last {LAST_EVALS} to 200k | to 500k | to 1M | final |\n|---|---|---:|---:|---:|---:|---:|---:|---:|"
    );
    let marks = [200_000, 500_000, LONG_STEPS];
    for body in BODIES {
        for arm in [Arm::PhaseLong, Arm::Parent] {
            if let Some(r) = find(&read, body, arm, 1) {
                let at: Vec<String> = marks.iter().map(|&s| cell(r.eval_at(s))).collect();
                let last: Vec<String> = marks.iter().map(|&s| cell(r.last_evals_at(s))).collect();
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} |",
                    body.name(),
                    arm.label(),
                    at.join(" | "),
                    last.join(" | "),
                    cell(r.eval.as_ref().map(|e| e.mean_return))
                );
            }
        }
    }
    let _ = writeln!(
        md,
        "\n## 5. TD3-NP at 200k, 500k and 1M steps (the parents)\n\nPer seed, the mean of the \
         last {LAST_EVALS} evaluations up to each point (10 episodes each); then the mean, \
         median and IQM over seeds.\n\n| Environment | seed | to 200k | to 500k | to 1M | final (1M, 100 episodes) |\n|---|---|---:|---:|---:|---:|"
    );
    for body in BODIES {
        let mut per_mark: Vec<Vec<f64>> = vec![Vec::new(); marks.len()];
        for seed in 1..=super::SEEDS {
            if let Some(r) = find(&read, body, Arm::Parent, seed) {
                let v: Vec<Option<f64>> = marks.iter().map(|&s| r.last_evals_at(s)).collect();
                for (m, x) in per_mark.iter_mut().zip(&v) {
                    m.extend(x);
                }
                let _ = writeln!(
                    md,
                    "| {} | {seed} | {} | {} |",
                    body.name(),
                    v.iter().map(|&x| cell(x)).collect::<Vec<_>>().join(" | "),
                    cell(r.eval.as_ref().map(|e| e.mean_return))
                );
            }
        }
        let summary = |f: fn(&[f64]) -> f64| {
            per_mark
                .iter()
                .map(|m| {
                    if m.is_empty() {
                        "-".into()
                    } else {
                        format!("{:.1} ({})", f(m), m.len())
                    }
                })
                .collect::<Vec<_>>()
                .join(" | ")
        };
        for (name, f) in [
            ("mean", stats::mean as fn(&[f64]) -> f64),
            ("median", median),
            ("IQM", stats::iqm),
        ] {
            let _ = writeln!(
                md,
                "| {} | {name} (seeds) | {} | |",
                body.name(),
                summary(f)
            );
        }
    }
    md.push_str(PUBLISHED);
    let _ = writeln!(
        md,
        "\n## 6. Phase occupancy\n\nThe share of the final policy's 100 evaluation episodes' \
         steps at each of its estimator's phases (`2 pi i / n`), from `eval --json`.\n\n| Run | seed | share of steps at phase 0, 2pi/n, ... |\n|---|---|---|"
    );
    for r in &read {
        if let Some(shares) = r.eval.as_ref().and_then(|e| e.phase_occupancy.as_ref()) {
            let s: Vec<String> = shares
                .iter()
                .map(|x| format!("{:.1}%", 100.0 * x))
                .collect();
            let _ = writeln!(
                md,
                "| {} {} | {} | {} |",
                r.planned.body.name(),
                r.planned.arm.label(),
                r.planned.seed,
                s.join(", ")
            );
        }
    }
    let pngs = curves(&read, results)?;
    md.push_str("\n## Curves\n\nEvaluation return during training, the IQM across seeds and its 95% bootstrap band (at 3 seeds: the mean, and the band from the lowest seed to the highest), over the steps every seed of a curve has reached.\n\n");
    for p in pngs {
        if let Some(name) = p.file_name() {
            let _ = writeln!(md, "![{0}]({0})", name.to_string_lossy());
        }
    }
    let unfinished: Vec<String> = read
        .iter()
        .filter(|r| r.eval.is_none())
        .map(|r| {
            format!(
                "`{}` (at step {})",
                r.planned.folder.display(),
                r.last_step()
            )
        })
        .collect();
    if !unfinished.is_empty() {
        let _ = writeln!(md, "\n## Not finished yet\n\n{}", unfinished.join(", "));
    }
    Ok(md)
}

/// The published TD3 figures beside section 5 (sources, versions and what each measures:
/// `results/td3-published.md`).
const PUBLISHED: &str = "
Published TD3 figures (`td3-published.md` gives the sources). Fujimoto et al.'s learning \
curves (sfujim/TD3 `learning_curves/`, Hopper-v1 and Walker2d-v1 on mujoco-py, 10 seeds, 10 \
noise-free episodes every 5,000 steps): per seed the mean of the last 5 evaluations up to each \
point, then mean / median / IQM over the seeds (their evaluations come twice as often as ours, \
so their last 5 span 20,000 steps, ours 40,000). The 1M figures of the TD3 paper's Table 1 \
(the best point of the seed-mean curve, not a final return), CleanRL (`td3_continuous_action`, \
v4, 3 seeds, the last 100 training episodes, exploration on) and the RL Zoo (v3, one agent, \
150 episodes) measure other things and stand beside ours for scale only. Ours: Hopper-v5 and \
Walker2d-v5 on MuJoCo 3.17.0.

| Environment | source | to 200k | to 500k | to 1M |
|---|---|---:|---:|---:|
| Hopper | Fujimoto et al., last 5, mean / median / IQM | 2165.1 / 2263.0 / 2263.8 | 3015.3 / 3111.5 / 3066.3 | 3254.4 / 3424.6 / 3340.6 |
| Hopper | TD3 paper, Table 1 (v1, max of the mean curve) | | | 3564.1 +- 114.7 |
| Hopper | CleanRL (v4, 3 seeds) | | | 3134.6 +- 360.2 |
| Hopper | RL Zoo (v3, 1 agent) | | | 3606.4 +- 4.0 |
| Walker2d | Fujimoto et al., last 5, mean / median / IQM | 2023.9 / 2083.5 / 2044.2 | 4165.4 / 4149.5 / 4148.5 | 4579.0 / 4553.5 / 4590.7 |
| Walker2d | TD3 paper, Table 1 (v1, max of the mean curve) | | | 4682.8 +- 539.6 |
| Walker2d | CleanRL (v4, 3 seeds) | | | 4057.6 +- 658.8 |
| Walker2d | RL Zoo (v3, 1 agent) | | | 4717.8 +- 46.3 |
";

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Per body: the branches' evaluation curves from the branch point on, and the 1M runs'
/// (np's three seeds, phase's one), into `results`.
fn curves(runs: &[Run<'_>], results: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for body in BODIES {
        let series = |arm: Arm, from: u64| -> Vec<plot::StepCurve> {
            runs.iter()
                .filter(|r| r.planned.body == body && r.planned.arm == arm && !r.evals.is_empty())
                .map(|r| {
                    r.evals
                        .iter()
                        .filter(|e| e.env_step >= from)
                        .map(|e| (e.env_step, e.mean_return))
                        .collect()
                })
                .collect()
        };
        let figures = [
            (
                "branches",
                Arm::BRANCHES
                    .iter()
                    .map(|&a| (a.label(), series(a, LONG_STEPS)))
                    .collect::<Vec<_>>(),
            ),
            (
                "1m",
                vec![
                    (Arm::Parent.label(), series(Arm::Parent, 0)),
                    (Arm::PhaseLong.label(), series(Arm::PhaseLong, 0)),
                ],
            ),
        ];
        for (name, curves) in figures {
            // Section 4 sets three `np` seeds beside one phase seed: the legend says so.
            let curves: Vec<_> = curves
                .into_iter()
                .filter(|c| !c.1.is_empty())
                .map(|(label, seeds)| {
                    let n = seeds.len();
                    let label = format!("{label}, {n} seed{}", if n == 1 { "" } else { "s" });
                    (label, seeds)
                })
                .collect();
            if curves.is_empty() {
                continue;
            }
            let path = results.join(format!("ft-study_{}_{name}.png", body.name()));
            let title = match name {
                "branches" => format!(
                    "{}: {BRANCH_STEPS}-step branches of the 1M TD3-NP agents",
                    body.name()
                ),
                _ => format!("{}: TD3-NP and Phase-TD3 to 1M steps", body.name()),
            };
            plot::evaluation_curves(&path, &title, &curves)?;
            written.push(path);
        }
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Writes a finished branch of Hopper seed 1: its final return and 20 evaluations after
    /// the parent's last, `short` of them averaging `steps` per episode and the rest 1000.
    fn branch(dir: &Path, arm: Arm, final_return: f64, short: usize, steps: f64) {
        let p = super::super::plan()
            .into_iter()
            .find(|p| p.body == Body::Hopper && p.arm == arm && p.seed == 1)
            .unwrap();
        let folder = dir.join(&p.folder);
        std::fs::create_dir_all(&folder).unwrap();
        // The parent's evaluation at 1M is in a branch's file too; short, it must not count.
        let mut csv = format!("env_step,mean_return,mean_steps\n{LONG_STEPS},0,10\n");
        for i in 1..=20u64 {
            let s = if (i as usize) <= short { steps } else { 1000.0 };
            let _ = writeln!(
                csv,
                "{},{},{s}",
                LONG_STEPS + 10_000 * i,
                final_return + i as f64
            );
        }
        std::fs::write(folder.join("eval.csv"), csv).unwrap();
        let json = format!(
            r#"{{"policy":"p","env":"hopper-v5","episodes":100,"mean_steps":1000.0,"steps_ci95":0.0,"mean_return":{final_return},"return_ci95":0.0}}"#
        );
        std::fs::write(folder.join("eval.json"), json).unwrap();
    }

    #[test]
    fn section_1_pairs_every_two_branches_and_counts_their_short_evaluations() {
        let dir = std::env::temp_dir().join(format!("phaserl-ft-report-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let [a, b, c] = Arm::BRANCHES;
        branch(&dir, a, 300.0, 0, 1000.0);
        branch(&dir, b, 200.0, 1, 950.0);
        branch(&dir, c, 100.0, 3, 949.9);
        let md = markdown(&dir, &super::super::plan(), &dir, "header").unwrap();
        // The last 5 evaluations are final + 16..=20, so their differences are the finals'.
        for (x, y, d) in [(a, b, "+100.0"), (a, c, "+200.0"), (b, c, "+100.0")] {
            let row = format!(
                "| hopper-v5 | {} vs {} | 1 | 1: {d}; {d} |",
                x.label(),
                y.label()
            );
            assert!(md.contains(&row), "{row}\n{md}");
        }
        // 950 steps is not short; 949.9 is.
        assert!(
            md.contains("| hopper-v5 | 1 | 0 of 20 | 0 of 20 | 3 of 20 |\n"),
            "{md}"
        );
        assert!(md.contains("| hopper-v5 | 2 | - | - | - |\n"), "{md}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
