//! The README's tour runs as written: every line of its first shell block that starts with
//! `phaserl init`, `inspect`, `act`, `export` or `footprint` is run by `sh` (comments and
//! quoting as a user's shell sees them) in a fresh folder, in order, and must exit 0. The
//! training, evaluation and sweep lines take minutes and are run by other tests.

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
    let lines: Vec<&str> = tour
        .lines()
        .filter(|l| {
            l.strip_prefix("phaserl ")
                .and_then(|rest| rest.split_whitespace().next())
                .is_some_and(|cmd| quick.contains(&cmd))
        })
        .collect();
    assert!(
        lines.len() >= 10,
        "only {} runnable lines: {lines:?}",
        lines.len()
    );
    let dir = std::env::temp_dir().join(format!("phaserl-readme-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bin = env!("CARGO_BIN_EXE_phaserl");
    for line in &lines {
        let command = format!("'{bin}'{}", &line["phaserl".len()..]);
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
            let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert!(j.get("phase").is_some() && j.get("action").is_some(), "{j}");
        }
    }
    let _ = std::fs::remove_dir_all(dir);
}
