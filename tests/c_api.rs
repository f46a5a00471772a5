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
    let out = Command::new(cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-I"])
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
    let n_obs = policy.network().observation_dim();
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
    for name in ["q_phase", "drqn_phase", "actor_phase"] {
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
        assert_eq!(
            lines[41..44],
            [
                "nan observation: PHASERL_NON_FINITE_OBSERVATION",
                "short observation: PHASERL_OBSERVATION_LENGTH",
                "corrupted policy: PHASERL_FILE_CHECKSUM",
            ],
            "{name}"
        );
        let steps = phaserl_export::Log::parse(&std::fs::read(&log).unwrap())
            .unwrap()
            .steps()
            .count();
        assert_eq!(
            lines[44],
            format!("replay: PHASERL_OK, {steps} steps matched"),
            "{name}"
        );
        assert_eq!(
            lines[45],
            format!(
                "replay of a flipped log: PHASERL_REPLAY_MISMATCH at step {}",
                steps - 1
            ),
            "{name}: a flip in the last step's bytes"
        );
    }
    let _ = std::fs::remove_file(exe);
}
