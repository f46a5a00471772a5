//! The sweep engine: the same folders whatever the worker count, and a `--plan` run through
//! `xargs -P 2` that `--collect` turns into the table.

use std::path::{Path, PathBuf};
use std::process::Command;

use phaserl_trainer::experiments::grid_tables::{Family, SweepSize, Table, collect, execute_all};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phaserl-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn tiny() -> SweepSize {
    SweepSize {
        seeds: 1,
        recurrent_seeds: 1,
        steps: 1500,
        episodes: 20,
    }
}

fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "phrl" || x == "csv") {
                out.push((
                    p.strip_prefix(dir).unwrap().display().to_string(),
                    std::fs::read(&p).unwrap(),
                ));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn worker_count_does_not_change_any_run() {
    let runs = Table::Two.plan(tiny(), &Family::ALL);
    // The first row: four DQN and four DRQN runs.
    let runs = &runs[..8];
    assert_eq!(
        runs.iter().filter(|r| r.spec.recurrent.is_some()).count(),
        4
    );
    let (one, two) = (tmp("one"), tmp("two"));
    execute_all(&one, runs, tiny().episodes, 1, |_| {}).unwrap();
    execute_all(&two, runs, tiny().episodes, 2, |_| {}).unwrap();
    let (a, b) = (files(&one), files(&two));
    assert_eq!(a.len(), 16);
    assert_eq!(a, b, "logs and policy bytes depend on the worker count");
    assert_eq!(collect(&one, runs).unwrap().len(), 8);
}

#[test]
fn a_plan_runs_through_xargs_and_collects_into_the_table() {
    let exe = env!("CARGO_BIN_EXE_phaserl");
    let both = Command::new(exe)
        .args(["reproduce", "table2", "--quick", "--plan"])
        .output()
        .unwrap();
    let both = String::from_utf8(both.stdout).unwrap();
    assert_eq!(
        both.lines().count(),
        6 * 2 * 4 * 2,
        "6 rows x 2 families x 4 variants x 2 seeds"
    );
    assert_eq!(
        both.lines().filter(|l| l.contains("--algo drqn")).count(),
        48
    );
    // The rest runs the DQN half, to keep the test short.
    let dir = tmp("plan");
    let plan = Command::new(exe)
        .args([
            "reproduce",
            "table1",
            "--quick",
            "--seeds",
            "1",
            "--algo",
            "dqn",
            "--plan",
            "--out",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        plan.status.success(),
        "{}",
        String::from_utf8_lossy(&plan.stderr)
    );
    let lines = String::from_utf8(plan.stdout).unwrap();
    assert_eq!(
        lines.lines().count(),
        16,
        "4 settings x 4 variants x 1 seed"
    );
    let mut xargs = Command::new("xargs")
        .args(["-d", "\n", "-P", "2", "-I", "CMD", "sh", "-c", "CMD"])
        .stdin(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    xargs
        .stdin
        .take()
        .unwrap()
        .write_all(lines.as_bytes())
        .unwrap();
    assert!(xargs.wait().unwrap().success(), "a planned command failed");
    // A run's config.toml (its RunSpec) trains what its plan line trained, bit for bit.
    for run in ["row0/phase/seed1", "row3/ip/seed1"] {
        same_run_from_config(
            &dir.join(run),
            &tmp(&format!("again-{}", run.replace('/', "-"))),
        );
    }
    let results = tmp("plan-results");
    let collect = || {
        Command::new(exe)
            .args([
                "reproduce",
                "table1",
                "--quick",
                "--seeds",
                "1",
                "--algo",
                "dqn",
                "--collect",
            ])
            .arg(&dir)
            .arg("--results")
            .arg(&results)
            .output()
            .unwrap()
    };
    let out = collect();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(results.join("table1.md")).unwrap();
    for row in ["R 8:8,pi:0", "R 4:8,0:0", "R 4:8,pi:0", "R 8:8,0:0"] {
        assert!(
            md.contains(&format!("| {row} |")),
            "{row} missing from\n{md}"
        );
    }
    assert!(md.contains("collected from finished runs"));
    for row in 0..4 {
        assert!(results.join(format!("table1_row{row}.png")).exists());
    }
    // Collecting a folder with a run missing names the missing file.
    std::fs::remove_file(dir.join("row2/phase/seed1/eval.json")).unwrap();
    let out = collect();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("row2/phase/seed1/eval.json"));
}

/// Table 3's plan comes in two stages with every path quoted: a stage-2 line whose stage-1
/// input is missing fails naming the run it waits for; a stage-1 line runs through `sh` into a
/// folder whose name has a space and a quote, and running it again does nothing.
#[test]
fn table3_plan_is_staged_quoted_and_skips_finished_runs() {
    let exe = env!("CARGO_BIN_EXE_phaserl");
    let dir = tmp("t3 it's");
    let plan = |extra: &[&str]| {
        let out = Command::new(exe)
            .args([
                "reproduce",
                "table3",
                "--quick",
                "--seeds",
                "1",
                "--plan",
                "--out",
            ])
            .arg(&dir)
            .args(extra)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8(out.stdout).unwrap()
    };
    let all = plan(&[]);
    let stage_lines = |n: &str| -> Vec<String> {
        let s = plan(&["--stage", n]);
        assert!(s.lines().all(|l| l.starts_with("test -f '")), "{s}");
        s.lines().map(str::to_owned).collect()
    };
    let (one, two) = (stage_lines("1"), stage_lines("2"));
    assert_eq!(
        (one.len(), two.len()),
        (2, 12),
        "2 bodies x (1 + 6) columns"
    );
    assert!(all.contains("# stage 1: 2 runs\n") && all.contains("# stage 2: 12 runs\n"));
    assert!(
        all.lines().next().unwrap().contains("about"),
        "the estimate: {all}"
    );
    let commands: Vec<&str> = all.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(
        commands,
        one.iter()
            .chain(&two)
            .map(String::as_str)
            .collect::<Vec<_>>()
    );
    assert!(one.iter().all(|l| !l.contains("--estimator-from")));
    let sh = |line: &str| Command::new("sh").args(["-c", line]).output().unwrap();

    // A stage-2 line that reads a threshold source before stage 1 ran.
    let waiting = two.iter().find(|l| l.contains("--estimator-from")).unwrap();
    let out = sh(waiting);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("must finish first") && err.contains("ddpg-np-s/seed1"),
        "{err}"
    );

    // The hopper stage-1 run, through sh, then again (skipped: it has its eval.json).
    let line = one.iter().find(|l| l.contains("hopper-v5")).unwrap();
    let out = sh(line);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let run = dir.join("hopper-v5/ddpg-np-s/seed1");
    for f in [
        "policy.phrl",
        "log.csv",
        "eval.csv",
        "eval.json",
        "checkpoint.bin",
    ] {
        assert!(run.join(f).exists(), "{f}");
    }
    let eval = std::fs::read_to_string(run.join("eval.csv")).unwrap();
    assert_eq!(
        eval.lines().count(),
        3,
        "evaluations at 1000 and 2000 steps: {eval}"
    );
    let before = std::fs::metadata(run.join("policy.phrl"))
        .unwrap()
        .modified()
        .unwrap();
    let again = std::time::Instant::now();
    assert!(sh(line).status.success());
    assert!(
        again.elapsed().as_secs_f64() < 2.0,
        "a finished run is skipped"
    );
    let after = std::fs::metadata(run.join("policy.phrl"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after);
    // Its config.toml trains the same run, bit for bit (DDPG's, with its evaluations).
    same_run_from_config(&run, &tmp("t3-again"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `train --config RUN/config.toml` into `again` writes `RUN`'s files byte for byte: what a
/// run's folder records is the run its plan line made.
fn same_run_from_config(run: &Path, again: &Path) {
    let _ = std::fs::remove_dir_all(again);
    let out = Command::new(env!("CARGO_BIN_EXE_phaserl"))
        .arg("train")
        .arg("--config")
        .arg(run.join("config.toml"))
        .arg("--quiet")
        .arg("--out")
        .arg(again)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in [
        "config.toml",
        "policy.phrl",
        "log.csv",
        "eval.csv",
        "checkpoint.bin",
    ] {
        let (a, b) = (run.join(f), again.join(f));
        assert_eq!(a.exists(), b.exists(), "{f} in one folder only");
        if a.exists() {
            assert!(
                std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
                "{} and {} differ",
                a.display(),
                b.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(again);
}

/// Every `--out`, `--branch-from` or `--estimator-from` path in a plan line, unquoted.
fn paths_after(line: &str, flag: &str) -> Vec<String> {
    line.split(&format!("{flag} '"))
        .skip(1)
        .map(|rest| rest.split('\'').next().unwrap().to_owned())
        .collect()
}

#[test]
fn ft_study_plan_is_staged_and_each_stage_2_line_reads_a_stage_1_run() {
    let exe = env!("CARGO_BIN_EXE_phaserl");
    let dir = tmp("ft");
    let plan = |extra: &[&str]| {
        Command::new(exe)
            .args(["reproduce", "ft-study", "--plan", "--out"])
            .arg(&dir)
            .arg("--results")
            .arg(dir.join("results"))
            .args(extra)
            .output()
            .unwrap()
    };
    let text = |o: std::process::Output| {
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let all = text(plan(&[]));
    let (one, two) = (text(plan(&["--stage", "1"])), text(plan(&["--stage", "2"])));
    // Stage 1: 6 parents, 6 TD3-NP (L), 3 constant-phase; stage 2: 18 branches, 3 actor-only,
    // 2 Phase-TD3 (1M), 6 Phase-TD3 (L), 6 Phase-TD3 (FT, L).
    assert_eq!(
        (one.lines().count(), two.lines().count()),
        (15, 35),
        "{all}"
    );
    assert!(all.contains("# stage 1: 15 runs\n") && all.contains("# stage 2: 35 runs\n"));
    assert!(all.lines().next().unwrap().contains("core-hours"), "{all}");
    assert!(
        all.lines()
            .nth(1)
            .unwrap()
            .starts_with("# left to train: 50 runs, "),
        "nothing finished in an empty folder: {all}"
    );
    for arm in [
        "TD3-NP (1M)",
        "(a) FT",
        "(b) np",
        "(c) np",
        "actor only",
        "constant phase",
    ] {
        assert!(
            all.lines()
                .any(|l| l.starts_with("#   ") && l.contains(arm)),
            "each arm's cost in the header: {arm}"
        );
    }
    assert!(
        one.lines()
            .chain(two.lines())
            .all(|l| l.starts_with("test -f '") && l.contains("--resume") && l.contains("--quiet"))
    );
    let stage_1_runs: Vec<String> = one.lines().flat_map(|l| paths_after(l, "--out")).collect();
    let mut read = 0;
    for line in two.lines() {
        for parent in paths_after(line, "--branch-from") {
            assert!(stage_1_runs.contains(&parent), "{parent}");
            read += 1;
        }
        for policy in paths_after(line, "--estimator-from") {
            let run = policy.trim_end_matches("/policy.phrl").to_owned();
            assert!(stage_1_runs.contains(&run), "{policy}");
            read += 1;
        }
    }
    assert_eq!(
        read,
        18 + 3 + 2 + 6,
        "every stage-2 line reads one stage-1 run"
    );
    assert!(!plan(&["--stage", "3"]).status.success());
    // A branch line run before its parent exists fails, naming what is missing.
    let branch = two.lines().find(|l| l.contains("--branch-from")).unwrap();
    let out = Command::new("sh").args(["-c", branch]).output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("config.toml") && err.contains("td3-np-1m"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A stand-in for `phaserl` in the study's plan lines: `train ... --out F` writes a run's files
/// from F's last three path parts, `eval P ... --out J` an `eval.json`; each call is logged
/// beside the script as "train|eval BODY/ARM/SEED".
#[cfg(feature = "mujoco")]
const FAKE_PHASERL: &str = r#"#!/bin/sh
out=""; prev=""
for a in "$@"; do [ "$prev" = "--out" ] && out=$a; prev=$a; done
run=$(echo "${out%/eval.json}" | awk -F/ '{print $(NF-2)"/"$(NF-1)"/"$NF}')
echo "$1 $run" >> "$(dirname "$0")/calls"
case $1 in
  train) mkdir -p "$out"; for f in config.toml log.csv eval.csv; do echo "$run" > "$out/$f"; done ;;
  eval) echo '{"policy":"p","env":"e","episodes":100,"mean_steps":9.0,"steps_ci95":0.0,"mean_return":2.5,"return_ci95":0.0}' > "$out" ;;
esac
"#;

#[cfg(feature = "mujoco")]
#[test]
fn ft_study_resumes_on_a_new_machine_from_its_archive_training_only_what_a_remaining_run_reads() {
    use phaserl_trainer::experiments::ft_study::{self, archive};
    use std::sync::atomic::{AtomicUsize, Ordering};
    let root = tmp("ft-archive");
    std::fs::create_dir_all(&root).unwrap();
    let exe = root.join("phaserl");
    std::fs::write(&exe, FAKE_PHASERL).unwrap();
    let status = Command::new("chmod").arg("+x").arg(&exe).status().unwrap();
    assert!(status.success());
    // The runs trained since the last call, in the order they started.
    let calls_in_order = || -> Vec<String> {
        let text = std::fs::read_to_string(root.join("calls")).unwrap_or_default();
        let _ = std::fs::remove_file(root.join("calls"));
        text.lines()
            .filter_map(|l| l.strip_prefix("train "))
            .map(str::to_owned)
            .collect()
    };
    let calls = || {
        let mut v = calls_in_order();
        v.sort();
        v
    };
    let plan = ft_study::plan();
    let kept = root.join("results");
    let study = |machine: &str| {
        let done = AtomicUsize::new(0);
        let r = ft_study::execute_all(
            &exe.display().to_string(),
            &root.join(machine),
            &kept,
            &plan,
            2,
            || "2026-12-18".into(),
            |_| {
                done.fetch_add(1, Ordering::Relaxed);
            },
        );
        (r, done.into_inner())
    };
    let (r, done) = study("first");
    r.unwrap();
    assert_eq!((done, calls().len()), (50, 50));
    let index = std::fs::read_to_string(kept.join("README.md")).unwrap();
    assert_eq!(index.lines().count(), 52, "{index}");
    assert!(index.contains("| `hopper-v5/td3-np-1m/seed2` | 2026-12-18 | 2.5 | 9.0 |\n"));
    for p in &plan {
        assert!(archive::has(&kept, p), "{}", p.folder.display());
        for name in archive::KEPT {
            assert!(kept.join(&p.folder).join(name).exists());
        }
    }

    // A new machine: nothing in its run folders, the archive short of a branch and an
    // actor-only run. It trains those and the two stage-1 runs they read, nothing else.
    for lost in [
        "hopper-v5/branch-np-lr1/seed2",
        "hopper-v5/td3-phase-actor-only/seed3",
    ] {
        std::fs::remove_dir_all(kept.join(lost)).unwrap();
    }
    let to_train = ft_study::to_train(&root.join("second"), &kept, &plan);
    assert_eq!(to_train.len(), 4, "{to_train:?}");
    let header = ft_study::plan_header(&plan, 2, &to_train);
    assert!(header.contains("\n# left to train: 4 runs, "), "{header}");
    let (r, done) = study("second");
    r.unwrap();
    assert_eq!(done, 2, "only the two lost runs are new");
    assert_eq!(
        calls(),
        [
            "hopper-v5/branch-np-lr1/seed2",
            "hopper-v5/td3-np-1m/seed2",
            "hopper-v5/td3-np-l/seed3",
            "hopper-v5/td3-phase-actor-only/seed3",
        ]
    );
    let index = std::fs::read_to_string(kept.join("README.md")).unwrap();
    assert_eq!(
        index.lines().count(),
        52,
        "a row per run, none twice: {index}"
    );

    // Run again where nothing is missing, it trains nothing.
    let (r, done) = study("second");
    r.unwrap();
    assert_eq!((done, calls().len()), (0, 0));
    assert!(ft_study::to_train(&root.join("second"), &kept, &plan).is_empty());
    let header = ft_study::plan_header(&plan, 2, &[]);
    assert!(
        header.contains("\n# left to train: 0 runs, 0.0 core-hours, about 0.0 h "),
        "{header}"
    );

    // A run finished in the run folders but missing from the archive (its `--plan` line run by
    // hand) is archived, not trained.
    let by_hand = "hopper-v5/td3-phase-actor-only/seed3";
    std::fs::remove_dir_all(kept.join(by_hand)).unwrap();
    let (r, done) = study("second");
    r.unwrap();
    assert_eq!((done, calls().len()), (1, 0));
    for name in archive::KEPT {
        assert_eq!(
            std::fs::read(kept.join(by_hand).join(name)).unwrap(),
            std::fs::read(root.join("second").join(by_hand).join(name)).unwrap()
        );
    }

    // On one worker the order shows the schedule: each parent trained again is followed by its
    // branch, not by the next parent (a session that ends mid-study keeps finished pairs).
    for lost in [
        "hopper-v5/branch-np-lr1/seed2",
        "walker2d-v5/branch-np-lr1/seed1",
    ] {
        std::fs::remove_dir_all(kept.join(lost)).unwrap();
    }
    ft_study::execute_all(
        &exe.display().to_string(),
        &root.join("fourth"),
        &kept,
        &plan,
        1,
        || "2026-12-18".into(),
        |_| {},
    )
    .unwrap();
    assert_eq!(
        calls_in_order(),
        [
            "walker2d-v5/td3-np-1m/seed1",
            "walker2d-v5/branch-np-lr1/seed1",
            "hopper-v5/td3-np-1m/seed2",
            "hopper-v5/branch-np-lr1/seed2",
        ]
    );

    // A stage-1 run trained again that does not reproduce its archived log stops the study.
    std::fs::write(kept.join("hopper-v5/td3-np-1m/seed2/log.csv"), "other\n").unwrap();
    std::fs::remove_dir_all(kept.join("hopper-v5/branch-np-lr1/seed2")).unwrap();
    let (r, _) = study("third");
    let e = r.unwrap_err().to_string();
    assert!(
        e.contains("td3-np-1m/seed2") && e.contains("log.csv differs"),
        "{e}"
    );
    assert!(
        !archive::has(
            &kept,
            plan.iter()
                .find(|p| p.folder.ends_with("branch-np-lr1/seed2"))
                .unwrap()
        ),
        "the branch of a parent that differs is not archived"
    );
}
