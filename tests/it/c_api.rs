//! The C interface: `capi` builds into a `no_std` static library, `examples/c/main.c` compiles
//! against `capi/include/phaserl.h` with the system's `cc`, links it, and prints the same
//! actions and output bits as the Rust runtime for a Q policy, a recurrent Q policy and an
//! actor that computes its phase with its estimator; bad input gives named statuses, and
//! committed logs replay from C.

use std::path::{Path, PathBuf};
use std::process::Command;

use phaserl_runtime::{Action, Policy, RecurrentState, Workspace};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Builds the static library and the C example once; returns the example's path.
fn c_example() -> PathBuf {
    let target = root().join("target/capi");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["build", "--release", "--manifest-path"])
        .arg(root().join("capi/Cargo.toml"))
        .arg("--target-dir")
        .arg(&target)
        .output()
        .expect("cargo runs");
    assert!(
        out.status.success(),
        "capi build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let exe = target.join(format!("c_example-{}", std::process::id()));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(cc);
    cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-g"]);
    // Every out-of-bounds access or undefined behaviour in the example fails the run.
    if cfg!(all(target_os = "linux", target_arch = "x86_64")) {
        cmd.args(["-fsanitize=address,undefined", "-fno-sanitize-recover=all"]);
    }
    let out = cmd
        .arg("-I")
        .arg(root().join("capi/include"))
        .arg(root().join("examples/c/main.c"))
        .arg(target.join("release/libphaserl_capi.a"))
        // The precompiled `core` references an unwinding personality that nothing calls.
        .arg("-Wl,--gc-sections")
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("cc runs");
    assert!(
        out.status.success(),
        "cc failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// What `main.c` prints for its 40 steps, computed with the Rust runtime.
fn rust_lines(bytes: &[u8]) -> Vec<String> {
    let policy = Policy::from_bytes(bytes).unwrap();
    let mut ws = Box::new(Workspace::<512>::new());
    let mut state = RecurrentState::<64>::new();
    let n_obs = policy.observation_dim();
    let mut estimator = policy.estimator().unwrap();
    (0..40)
        .map(|t: i32| {
            let obs: Vec<f32> = (0..n_obs as i32)
                .map(|i| ((t * 7 + i * 3) % 11) as f32 / 4.0 - 1.0)
                .collect();
            let phase = match &mut estimator {
                Some(e) => e.phase(&obs).unwrap(),
                None => t as f32 * 0.375 - 3.0,
            };
            let d = policy.step(&mut *ws, &mut state, &obs, phase).unwrap();
            let mut line = match d.action {
                Action::Discrete(i) => i.to_string(),
                Action::Continuous(a) => a
                    .iter()
                    .map(|v| format!("{:08x}", v.to_bits()))
                    .collect::<Vec<_>>()
                    .join(","),
            };
            for v in d.outputs {
                line.push_str(&format!(" {:08x}", v.to_bits()));
            }
            line
        })
        .collect()
}

#[test]
fn the_c_example_acts_like_rust_and_names_every_failure() {
    let exe = c_example();
    for name in [
        "q_phase",
        "drqn_phase",
        "actor_phase",
        "q_phase_int",
        "drqn_phase_int",
        "actor_phase_int",
    ] {
        let policy = root().join(format!("tests/data/{name}.phrl"));
        let log = root().join(format!("tests/data/{name}.log"));
        let out = Command::new(&exe).arg(&policy).arg(&log).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let lines: Vec<&str> = stdout.lines().collect();
        assert!(lines[0].starts_with("memory "), "{name}: {}", lines[0]);
        let bytes = std::fs::read(&policy).unwrap();
        let expected = rust_lines(&bytes);
        assert_eq!(lines[1..41], expected[..], "{name}: C and Rust differ");
        // The batch: every row phaserl_act's bits; buffers refused before any row, a bad row
        // after the rows before it. A recurrent policy is refused by name.
        let batch = if name.starts_with("drqn") {
            [
                "act_many: PHASERL_RECURRENT".to_string(),
                "act_many, short outputs: PHASERL_RECURRENT after 0 rows".into(),
                "act_many, nan in row 20: PHASERL_RECURRENT after 0 rows".into(),
            ]
        } else {
            [
                "act_many: 40 of 40 rows equal".to_string(),
                "act_many, short outputs: PHASERL_BUFFER_TOO_SMALL after 0 rows".into(),
                "act_many, nan in row 20: PHASERL_NON_FINITE_OBSERVATION after 20 rows".into(),
            ]
        };
        assert_eq!(lines[41..44], batch, "{name}");
        let lines = [&lines[..41], &lines[44..]].concat();
        assert_eq!(
            lines[41..45],
            [
                "short output buffer: PHASERL_BUFFER_TOO_SMALL",
                "nan observation: PHASERL_NON_FINITE_OBSERVATION",
                "short observation: PHASERL_OBSERVATION_LENGTH",
                "corrupted policy: PHASERL_FILE_CHECKSUM",
            ],
            "{name}"
        );
        let steps = phaserl_export::log::Log::parse(&std::fs::read(&log).unwrap())
            .unwrap()
            .steps()
            .count();
        assert_eq!(
            lines[45],
            format!("replay: PHASERL_OK, {steps} steps matched"),
            "{name}"
        );
        assert_eq!(
            lines[46],
            format!(
                "replay of a flipped log: PHASERL_REPLAY_MISMATCH at step {}",
                steps - 1
            ),
            "{name}: a flip in the last step's bytes"
        );
    }
    bad_files_fail_cleanly(&exe);
    let _ = std::fs::remove_file(exe);
}

/// A missing or short log, a log of another policy and a policy too large for the example's
/// buffer each exit non-zero with a message, under AddressSanitizer and UBSan.
fn bad_files_fail_cleanly(exe: &Path) {
    let dir = std::env::temp_dir().join(format!("phaserl-c-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let policy = root().join("tests/data/q_phase.phrl");
    let short = dir.join("short.log");
    std::fs::write(&short, b"PHR").unwrap();
    let huge = dir.join("huge.phrl");
    std::fs::write(&huge, vec![0u8; (4 << 20) + 1]).unwrap();
    let other = root().join("tests/data/drqn_phase.log");
    for (args, says) in [
        (vec![policy.clone(), dir.join("missing.log")], "missing.log"),
        (vec![policy.clone(), short], "replay: PHASERL_"),
        (vec![policy.clone(), other], "replay: PHASERL_"),
        (vec![huge], "larger than this example's"),
    ] {
        let out = Command::new(exe).args(&args).output().unwrap();
        let all = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert_eq!(out.status.code(), Some(1), "{args:?}: {all}");
        assert!(all.contains(says), "{args:?}: {all}");
        assert!(!all.contains("Sanitizer"), "{args:?}: {all}");
    }
    let _ = std::fs::remove_dir_all(dir);
}
