//! The README's tour runs as written: every line of its first shell block whose command is
//! `phaserl init`, `inspect`, `act`, `export` or `footprint` (at the line's start, or after a
//! `printf ... |` that feeds it) is run by `sh` (comments and quoting as a user's shell sees
//! them) in a fresh folder, in order, and must exit 0. The training, evaluation, plotting and
//! sweep lines take minutes and are run by other tests. The guides in `docs/` are run, and every
//! link between the documents checked, by `docs.rs`.

use std::process::Command;

#[test]
fn the_readme_tour_runs_as_written() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("README.md");
    let tour = readme
        .split("## A tour of the command line")
        .nth(1)
        .and_then(|rest| rest.split("```sh\n").nth(1))
        .and_then(|block| block.split("```").next())
        .expect("the tour's shell block");
    let quick = ["init", "inspect", "act", "export", "footprint"];
    // Where the line's phaserl command starts: the line's start, or after a feeding printf.
    let command_at = |l: &str| -> Option<usize> {
        let at = if l.starts_with("phaserl ") {
            0
        } else if l.starts_with("printf ") {
            l.find("| phaserl ")? + 2
        } else {
            return None;
        };
        let cmd = l[at + "phaserl ".len()..].split_whitespace().next()?;
        quick.contains(&cmd).then_some(at)
    };
    let lines: Vec<(&str, usize)> = tour
        .lines()
        .filter_map(|l| command_at(l).map(|at| (l, at)))
        .collect();
    assert!(
        lines.len() >= 10,
        "only {} runnable lines: {lines:?}",
        lines.len()
    );
    let dir = std::env::temp_dir().join(format!("phaserl-readme-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_phaserl");
    assert!(
        lines
            .iter()
            .any(|(l, at)| *at > 0 && l.contains("--obs-file -")),
        "the tour feeds act --obs-file from a pipe"
    );
    for &(line, at) in &lines {
        let command = format!("{}'{bin}'{}", &line[..at], &line[at + "phaserl".len()..]);
        let out = Command::new("sh")
            .arg("-c")
            .arg(&command)
            .current_dir(&dir)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{line}\n{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        if line.contains("--json") && line.contains("act ") {
            for json in String::from_utf8_lossy(&out.stdout).lines() {
                let j: serde_json::Value = serde_json::from_str(json).unwrap();
                assert!(j.get("phase").is_some() && j.get("action").is_some(), "{j}");
            }
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}
