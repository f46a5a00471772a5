//! What the command-line tests share: running the `phaserl` binary cargo built, the files a
//! run leaves, and a run killed with SIGKILL at its first checkpoint.

use phaserl_export::Provenance;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `phaserl` binary this test build came with.
pub fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_phaserl"))
}

/// Runs `phaserl ARGS` to the end.
pub fn run(args: &[&str]) -> Output {
    exe().args(args).output().expect("phaserl runs")
}

/// `out`'s stdout, after checking that it succeeded (its stderr in the message if not).
pub fn ok(out: &Output) -> String {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The files a DDPG or TD3 run leaves, by name (empty where missing).
pub fn outputs(dir: &Path) -> Vec<(&'static str, Vec<u8>)> {
    ["policy.phrl", "log.csv", "eval.csv"]
        .into_iter()
        .map(|f| (f, std::fs::read(dir.join(f)).unwrap_or_default()))
        .collect()
}

/// `phaserl ARGS --out dir`, killed (SIGKILL) as soon as its first checkpoint exists.
pub fn run_and_kill(args: &[&str], dir: &Path) {
    let mut child = exe()
        .args(args)
        .args(["--out", dir.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join("checkpoint.bin").exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        assert!(start.elapsed() < Duration::from_secs(300), "no checkpoint");
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
}

/// The provenance of a test policy: untrained, made by this test suite.
pub fn provenance(environment: &'static str, algorithm: &'static str) -> Provenance<'static> {
    Provenance {
        environment,
        algorithm,
        seed: 0,
        training_steps: 0,
        trainer_version: "test",
    }
}
