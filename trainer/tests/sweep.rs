//! The sweep engine: the same folders whatever the worker count, and a `--plan` run through
//! `xargs -P 2` that `--collect` turns into the table.

use std::path::{Path, PathBuf};
use std::process::Command;

use phaserl_trainer::experiments::tables::{Family, SweepSize, Table, collect, execute_all};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("phaserl-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn tiny() -> SweepSize {
    SweepSize {
        seeds: 1,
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
