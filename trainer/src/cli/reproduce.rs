//! `phaserl reproduce`: the paper's tables, run, planned or collected.

use std::path::PathBuf;

use clap::ValueEnum;

use crate::cli::args::AlgoArg;
use crate::{Error, Result, files::policy_file};

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TableArg {
    /// Freeway On-Ramp (the paper's Table 1).
    Table1,
    /// Flying with Wind (the paper's Table 2).
    Table2,
    /// Hopper and Walker with DDPG under the S, L and FT protocols (the paper's Table 3), or
    /// with --algo td3 TD3's table.
    Table3,
    /// Fine-tuning 1M-step TD3 agents with phase, against its learning-rate controls; the
    /// soundness check of the phase path, phase in the actor only, Phase-TD3 to 1M
    /// (results/ft-study.md).
    FtStudy,
}

#[derive(clap::Args, Debug)]
pub(super) struct ReproduceArgs {
    /// Which table.
    #[arg(value_enum)]
    table: TableArg,
    /// A reduced sweep (2 seeds, 5,000 steps, 100 evaluation episodes) for smoke tests.
    #[arg(long)]
    quick: bool,
    /// Seeds per cell (default: tables 1 and 2 20 per DQN cell and 10 per DRQN cell, table3 3;
    /// 2 with --quick). Given, every cell gets this many.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: Option<u64>,
    /// Print every run as one shell command per line instead of running them (table3: in
    /// stages, each headed by a `# stage N` line).
    #[arg(long, conflicts_with = "collect")]
    plan: bool,
    /// With --plan, table3: only stage N's lines, with no comment lines (for a job array).
    #[arg(long, requires = "plan", value_name = "N")]
    stage: Option<u32>,
    /// Build the table from the finished run folders under DIR instead of running anything.
    #[arg(long, value_name = "DIR")]
    collect: Option<PathBuf>,
    /// Folder for the runs (default runs/TABLE, or runs/TABLE-quick).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder for TABLE.md and the curve PNGs (default results, or the runs folder with --quick).
    /// ft-study also keeps each finished run's small outputs in its ft-study/ folder, and counts
    /// a run found there as finished.
    #[arg(long)]
    results: Option<PathBuf>,
    /// Worker threads (default: every core).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    threads: Option<usize>,
    /// Only this family's columns (default: both DQN and DRQN).
    #[arg(long, value_enum)]
    algo: Option<AlgoArg>,
    /// Adam learning rate for every run of the sweep (default: each family's own, 1e-4).
    #[arg(long)]
    lr: Option<f64>,
    /// Table 3: the short budget S in environment steps (L is 4 S; default 50,000; 2,000 with
    /// --quick).
    #[arg(long)]
    short_steps: Option<u64>,
}

pub(super) fn reproduce(a: ReproduceArgs) -> Result<()> {
    use crate::experiments::{grid_tables, plot};
    let table = match a.table {
        TableArg::Table1 => grid_tables::Table::One,
        TableArg::Table2 => grid_tables::Table::Two,
        TableArg::Table3 => return reproduce_table3(a),
        TableArg::FtStudy => return reproduce_ft_study(a),
    };
    if a.short_steps.is_some() {
        return Err(Error::Usage("--short-steps is table3's".into()));
    }
    let mut size = if a.quick {
        grid_tables::SweepSize::QUICK
    } else {
        grid_tables::SweepSize::FULL
    };
    if let Some(n) = a.seeds {
        (size.seeds, size.recurrent_seeds) = (n, n);
    }
    let families: Vec<grid_tables::Family> = match a.algo {
        None => grid_tables::Family::ALL.to_vec(),
        Some(AlgoArg::Dqn) => vec![grid_tables::Family::FeedForward],
        Some(AlgoArg::Drqn) => vec![grid_tables::Family::Recurrent],
        Some(AlgoArg::Ddpg | AlgoArg::Td3) => {
            return Err(Error::Usage(
                "tables 1 and 2 are DQN's and DRQN's (--algo dqn or drqn)".into(),
            ));
        }
    };
    let mut runs = table.plan(size, &families);
    if let Some(lr) = a.lr {
        runs.iter_mut().for_each(|r| r.spec.dqn.lr = lr);
    }
    let suffix = if a.quick { "-quick" } else { "" };
    let dir = a
        .collect
        .clone()
        .or(a.out.clone())
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}{suffix}", table.name())));
    if a.plan {
        let exe = exe_name();
        for r in &runs {
            outln!(
                "{}",
                grid_tables::command_line(&exe, &dir, r, size.episodes)
            );
        }
        return Ok(());
    }
    let start = std::time::Instant::now();
    let done_before = done_count(&dir, runs.iter().map(|r| r.folder.as_path()));
    if a.collect.is_none() {
        let bar = runs_bar(runs.len(), done_before)?;
        grid_tables::execute_all(&dir, &runs, size.episodes, workers(&a), |_| bar.inc(1))?;
        bar.finish();
    }
    let finished = grid_tables::collect(&dir, &runs)?;
    let results = results_dir(&a, &dir)?;
    let mut header = format!("Made by {}.", made_by(&a, &dir, start, done_before));
    let mut curves_md = String::from("\n## Learning curves\n\n");
    for (row, env) in table.rows().iter().enumerate() {
        for &family in &families {
            // Feed-forward curves keep their original names; recurrent ones add `_drqn`.
            let (png, title) = match family {
                grid_tables::Family::FeedForward => {
                    (format!("{}_row{row}.png", table.name()), env.name())
                }
                grid_tables::Family::Recurrent => (
                    format!("{}_row{row}_drqn.png", table.name()),
                    format!("{} (DRQN)", env.name()),
                ),
            };
            let per_variant: Vec<(String, Vec<Vec<f64>>)> = grid_tables::VARIANTS
                .iter()
                .map(|&v| {
                    let seeds = finished
                        .iter()
                        .filter(|f| {
                            f.planned.row == row
                                && f.planned.spec.variant == v
                                && grid_tables::Family::of(&f.planned.spec) == family
                        })
                        .map(|f| f.returns.clone())
                        .collect();
                    (v.name().to_owned(), seeds)
                })
                .collect();
            plot::learning_curves(&results.join(&png), &title, &per_variant)?;
            curves_md.push_str(&format!("![{title}]({png})\n"));
        }
    }
    curves_md.push_str("\n## Performance profiles\n\nPer family, the share of all runs (every row's, pooled) whose final return is above each threshold, per variant, with its 95% bootstrap band (Agarwal et al. 2021's score distributions).\n\n");
    for &family in &families {
        let per_variant = grid_tables::profile_runs(&finished, family);
        let (png, what) = match family {
            grid_tables::Family::FeedForward => (format!("{}_profile.png", table.name()), "DQN"),
            grid_tables::Family::Recurrent => {
                (format!("{}_profile_drqn.png", table.name()), "DRQN")
            }
        };
        plot::performance_profiles(
            &results.join(&png),
            &format!(
                "{} ({what}): performance profile of the final policies",
                table.name()
            ),
            "mean return over the evaluation episodes",
            &per_variant,
        )?;
        curves_md.push_str(&format!("![{png}]({png})\n"));
    }
    header.push_str(&format!(" The curves show the mean return over the previous {} training episodes (random start cells): the interquartile mean across seeds and its 95% bootstrap band over seeds.", plot::WINDOW));
    let md = grid_tables::markdown(table, &finished, size, &header)? + &curves_md;
    let path = results.join(format!("{}.md", table.name()));
    policy_file::write_atomic(&path, md.as_bytes())?;
    out!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// How many of a sweep's run folders have finished already (a resumed sweep skips them).
fn done_count<'a>(
    dir: &std::path::Path,
    folders: impl Iterator<Item = &'a std::path::Path>,
) -> usize {
    folders
        .filter(|f| crate::experiments::finished(dir, f))
        .count()
}

/// Worker threads of a sweep: `--threads`, else every core.
fn workers(a: &ReproduceArgs) -> usize {
    a.threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// A sweep's progress bar over `len` runs, `done` of them already finished.
fn runs_bar(len: usize, done: usize) -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .map_err(|e| Error::Template(e.to_string()))?,
    );
    bar.set_position(done as u64);
    Ok(bar)
}

/// Where a table and its curves go (`--results`, else `results/`, or the runs folder with
/// `--quick`), created.
fn results_dir(a: &ReproduceArgs, dir: &std::path::Path) -> Result<PathBuf> {
    let results = results_path(a, dir);
    std::fs::create_dir_all(&results).map_err(Error::io(&results))?;
    Ok(results)
}

/// Where [`results_dir`] is, without making it.
fn results_path(a: &ReproduceArgs, dir: &std::path::Path) -> PathBuf {
    a.results.clone().unwrap_or_else(|| {
        if a.quick {
            dir.to_path_buf()
        } else {
            PathBuf::from("results")
        }
    })
}

/// A table's provenance: "`phaserl ARGS` on MACHINE (wall time), DATE; runs in `DIR`".
/// `done_before` counts the runs that were finished before this invocation started: a resumed
/// sweep's wall time is this invocation's alone, and the line says so rather than pass it off
/// as the sweep's.
fn made_by(
    a: &ReproduceArgs,
    dir: &std::path::Path,
    start: std::time::Instant,
    done_before: usize,
) -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let secs = start.elapsed().as_secs_f64();
    format!(
        "`phaserl {}` on {} ({}), {}; runs in `{}`",
        args.join(" "),
        machine(),
        if a.collect.is_some() {
            "collected from finished runs".to_owned()
        } else if done_before > 0 {
            format!(
                "wall time of this invocation {secs:.0} s; {done_before} runs had finished \
                 before it started"
            )
        } else {
            format!("wall time {secs:.0} s")
        },
        format_date(),
        dir.display()
    )
}

/// This program's path as plan lines name it.
fn exe_name() -> String {
    std::env::current_exe().map_or("phaserl".into(), |p| p.display().to_string())
}

/// A staged sweep's `--plan`: with `--stage N` only stage N's lines (for a job array), else the
/// header, then each stage's lines under a `# stage N: K runs` line.
fn print_staged_plan(
    sweep: &str,
    header: &str,
    stages: &[Vec<String>],
    only: Option<u32>,
) -> Result<()> {
    let mut out = String::new();
    match only {
        Some(n) => {
            let stage = (n as usize)
                .checked_sub(1)
                .and_then(|i| stages.get(i))
                .ok_or_else(|| {
                    let range = match stages.len() {
                        2 => "1 and 2".to_owned(),
                        k => format!("1 to {k}"),
                    };
                    Error::Usage(format!("--stage {n}: {sweep} has stages {range}"))
                })?;
            for line in stage {
                out.push_str(line);
                out.push('\n');
            }
        }
        None => {
            out.push_str(header);
            for (i, stage) in stages.iter().enumerate() {
                out.push_str(&format!("# stage {}: {} runs\n", i + 1, stage.len()));
                for line in stage {
                    out.push_str(line);
                    out.push('\n');
                }
            }
        }
    }
    out!("{out}");
    Ok(())
}

/// `reproduce table3`: the DDPG (or TD3) sweep on Hopper and Walker.
fn reproduce_table3(a: ReproduceArgs) -> Result<()> {
    use crate::algos::actor_critic::Learner;
    use crate::experiments::locomotion_table::{self, Sweep};
    if a.lr.is_some() {
        return Err(Error::Usage(
            "--lr is DQN's; table3 keeps DDPG's own rates".into(),
        ));
    }
    let learner = match a.algo {
        None | Some(AlgoArg::Ddpg) => Learner::Ddpg,
        Some(AlgoArg::Td3) => Learner::Td3,
        Some(AlgoArg::Dqn | AlgoArg::Drqn) => {
            return Err(Error::Usage("table3 is DDPG's (or --algo td3)".into()));
        }
    };
    let mut sweep = Sweep {
        learner,
        ..Sweep::default()
    };
    if a.quick {
        (sweep.short_steps, sweep.seeds, sweep.eval_episodes) = (2_000, 2, 5);
        (sweep.periodic.every, sweep.periodic.episodes) = (1_000, 2);
    }
    sweep.short_steps = a.short_steps.unwrap_or(sweep.short_steps);
    sweep.seeds = a.seeds.unwrap_or(sweep.seeds);
    let runs = sweep.plan();
    let suffix = match (learner, a.quick) {
        (Learner::Ddpg, false) => String::new(),
        (l, q) => format!("-{}{}", l.name(), if q { "-quick" } else { "" }),
    };
    let dir = a
        .collect
        .clone()
        .or(a.out.clone())
        .unwrap_or_else(|| PathBuf::from(format!("runs/table3{suffix}")));
    if a.plan {
        let exe = exe_name();
        let stages = sweep.stages(&runs).map(|s| {
            s.iter()
                .map(|p| sweep.command_line(&exe, &dir, p))
                .collect()
        });
        return print_staged_plan(
            "table3",
            &sweep.plan_header(&runs, workers(&a)),
            &stages,
            a.stage,
        );
    }
    let start = std::time::Instant::now();
    let done_before = done_count(&dir, runs.iter().map(|p| p.folder.as_path()));
    if a.collect.is_none() {
        let bar = runs_bar(runs.len(), done_before)?;
        sweep.execute_all(&dir, &runs, workers(&a), |_| bar.inc(1))?;
        bar.finish();
    }
    let finished = locomotion_table::collect(&dir, &runs)?;
    let results = results_dir(&a, &dir)?;
    let command = made_by(&a, &dir, start, done_before);
    let mut md = locomotion_table::markdown(&sweep, &runs, &finished, &command);
    md.push_str(&locomotion_table::statistics_markdown(
        &sweep, &runs, &finished,
    ));
    let pngs = locomotion_table::curves(&sweep, &runs, &finished, &results)?;
    md.push_str("
## Learning curves

`*_eval.png`: the evaluation return during training (greedy, through the runtime), and `*_train.png`: the training return (exploration noise on), over environment steps; the IQM across seeds and its 95% bootstrap band (at 3 seeds: the seed mean and the band from the lowest to the highest seed).

");
    for p in &pngs {
        if let Some(name) = p.file_name() {
            md.push_str(&format!("![{0}]({0})\n", name.to_string_lossy()));
        }
    }
    let name = if learner == Learner::Ddpg {
        "table3.md".to_owned()
    } else {
        format!("table3-{}.md", learner.name())
    };
    let path = results.join(name);
    policy_file::write_atomic(&path, md.as_bytes())?;
    out!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// `reproduce ft-study`: the fine-tuning study, planned, run (its plan's lines, stage by
/// stage) or collected.
fn reproduce_ft_study(a: ReproduceArgs) -> Result<()> {
    use crate::experiments::ft_study;
    if a.quick || a.seeds.is_some() || a.lr.is_some() || a.short_steps.is_some() || a.algo.is_some()
    {
        return Err(Error::Usage(
            "ft-study is one fixed study (TD3, 3 seeds): --quick, --seeds, --lr, --short-steps \
             and --algo are the tables'"
                .into(),
        ));
    }
    let runs = ft_study::plan();
    let dir = a
        .collect
        .clone()
        .or(a.out.clone())
        .unwrap_or_else(|| PathBuf::from("runs/ft-study"));
    let exe = exe_name();
    if a.plan {
        let stages = ft_study::stages(&runs).map(|s| {
            s.iter()
                .map(|p| ft_study::command_line(&exe, &dir, p))
                .collect()
        });
        let todo = ft_study::to_train(&dir, &results_path(&a, &dir).join("ft-study"), &runs);
        let header = ft_study::plan_header(&runs, workers(&a), &todo);
        return print_staged_plan("ft-study", &header, &stages, a.stage);
    }
    let start = std::time::Instant::now();
    let results = results_dir(&a, &dir)?;
    // Running, the report reads the archive, which holds every finished run even where this
    // machine's run folders are newer than the study.
    let archive = results.join("ft-study");
    let read_from = if a.collect.is_some() { &dir } else { &archive };
    let done_before = runs
        .iter()
        .filter(|p| {
            crate::experiments::finished(&dir, &p.folder) || ft_study::archive::has(&archive, p)
        })
        .count();
    if a.collect.is_none() {
        let bar = runs_bar(runs.len(), done_before)?;
        ft_study::execute_all(
            &exe,
            &dir,
            &archive,
            &runs,
            workers(&a),
            format_date,
            |_| bar.inc(1),
        )?;
        bar.finish();
    }
    let header = format!("Made by {}.", made_by(&a, read_from, start, done_before));
    let md = ft_study::markdown(read_from, &runs, &results, &header)?;
    let path = results.join("ft-study.md");
    policy_file::write_atomic(&path, md.as_bytes())?;
    out!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// The machine a table was made on, for its header.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cores} cores, {cpu}")
}

/// Today's date (UTC) as YYYY-MM-DD, from the system clock.
fn format_date() -> String {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}
