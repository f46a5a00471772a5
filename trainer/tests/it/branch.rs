//! `train --branch-from`: a branch that changes nothing ends with the bytes of its parent
//! trained for longer (and so does one killed with SIGKILL and resumed); an `np` -> `phase`
//! branch starts out acting as its parent does, to the spline's rounding; a corrupted or
//! mismatched parent is refused with one line.

use std::path::PathBuf;
use std::process::Output;

use phaserl_runtime::{Action, Policy, Workspace};

use crate::support::{ok, outputs, run, run_and_kill};

/// A fresh folder under the system's temporary one, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("phaserl-branch-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }

    fn at(&self, name: &str) -> String {
        self.0.join(name).to_str().unwrap().to_owned()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Exit 1 and one line on stderr, which contains `what`.
fn refused(out: &Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(what), "{what:?} in {err}");
}

/// A TD3 np run on Hopper of `steps` steps into `out`: evaluations every 500 steps,
/// checkpoints every 500.
fn td3_np(steps: &str, out: &str) -> Vec<String> {
    [
        "train",
        "--env",
        "hopper-v5",
        "--algo",
        "td3",
        "--variant",
        "np",
        "--steps",
        steps,
        "--learning-starts",
        "300",
        "--eval-every",
        "500",
        "--eval-episodes",
        "2",
        "--checkpoint-every",
        "500",
        "--seed",
        "4",
        "--quiet",
        "--out",
        out,
    ]
    .map(String::from)
    .into()
}

fn args(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn a_branch_that_changes_nothing_is_the_parent_trained_longer() {
    let s = Scratch::new("same");
    ok(&run(&args(&td3_np("1500", &s.at("parent")))));
    ok(&run(&args(&td3_np("2500", &s.at("longer")))));
    let want = outputs(&s.0.join("longer"));
    assert!(want.iter().all(|(_, b)| !b.is_empty()));
    // A finished run keeps its final checkpoint, which is what is branched.
    assert!(s.0.join("parent/checkpoint.bin").exists());

    let branch = |out: &str| {
        vec![
            "train",
            "--branch-from",
            &s.at("parent"),
            "--steps",
            "1000",
            "--checkpoint-every",
            "500",
            "--quiet",
            "--out",
            out,
        ]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>()
    };
    let said = ok(&run(&args(&branch(&s.at("branch")))));
    assert!(said.contains("at step 1500"), "{said}");
    assert_eq!(
        outputs(&s.0.join("branch")),
        want,
        "the branch differs from the longer run"
    );
    let config = std::fs::read_to_string(s.0.join("branch/config.toml")).unwrap();
    for key in [
        "branch_from = ",
        "parent_step = 1500",
        "parent_crc32 = ",
        "steps = 1000",
    ] {
        assert!(config.contains(key), "{key} in {config}");
    }

    // The same branch again from its own config.toml (which checks the parent's step and
    // checksum), killed with SIGKILL after its first checkpoint and resumed at two threads.
    let killed = s.0.join("killed");
    run_and_kill(&["train", "--config", &s.at("branch/config.toml")], &killed);
    let mut resume = branch(killed.to_str().unwrap());
    resume.extend(["--resume", "--threads", "2"].map(String::from));
    let out = run(&args(&resume));
    ok(&out);
    assert!(String::from_utf8_lossy(&out.stderr).contains("resumed at step"));
    assert_eq!(outputs(&killed), want, "the resumed branch differs");

    // Refusals, each one line: a parent checkpoint with a flipped byte (it names the file), one
    // that another run wrote (the parent's config.toml no longer describes it), and a recorded
    // checksum that does not match.
    let ck = s.0.join("parent/checkpoint.bin");
    let good = std::fs::read(&ck).unwrap();
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x01;
    std::fs::write(&ck, &bad).unwrap();
    refused(&run(&args(&branch(&s.at("b1")))), ck.to_str().unwrap());
    std::fs::write(&ck, &good).unwrap();
    let config_path = s.0.join("parent/config.toml");
    let parent_config = std::fs::read_to_string(&config_path).unwrap();
    std::fs::write(&config_path, parent_config.replace("seed = 4", "seed = 5")).unwrap();
    refused(&run(&args(&branch(&s.at("b2")))), "belongs to another run");
    std::fs::write(&config_path, parent_config).unwrap();
    let mut wrong = branch(&s.at("b3"));
    wrong.extend(["--parent-crc32", "00000000"].map(String::from));
    refused(&run(&args(&wrong)), "--parent-crc32");
    // A change a branch cannot make, refused before any work.
    let mut ip = branch(&s.at("b5"));
    ip.extend(["--variant", "ip"].map(String::from));
    refused(&run(&args(&ip)), "cannot go from np to ip");
    assert!(!s.0.join("b5").exists(), "nothing was created");
    // A folder that holds no run.
    refused(
        &run(&[
            "train",
            "--branch-from",
            &s.at("b3"),
            "--steps",
            "1",
            "--out",
            &s.at("b4"),
        ]),
        "config.toml",
    );
}

#[test]
fn an_np_to_phase_branch_acts_as_its_parent_at_its_first_step() {
    let s = Scratch::new("phase");
    ok(&run(&args(&td3_np("800", &s.at("parent")))));
    let said = ok(&run(&[
        "train",
        "--branch-from",
        &s.at("parent"),
        "--steps",
        "0",
        "--variant",
        "phase",
        "--lr-scale",
        "0.1",
        "--quiet",
        "--out",
        &s.at("branch"),
    ]));
    assert!(said.contains("phase estimator in the policy"), "{said}");
    let config = std::fs::read_to_string(s.0.join("branch/config.toml")).unwrap();
    assert!(config.contains("lr_scale = 0.1") && config.contains("estimator = "));
    let parent = std::fs::read(s.0.join("parent/policy.phrl")).unwrap();
    let branch = std::fs::read(s.0.join("branch/policy.phrl")).unwrap();
    let (parent, branch) = (
        Policy::from_bytes(&parent).unwrap(),
        Policy::from_bytes(&branch).unwrap(),
    );
    let variant = |p: &Policy| p.file().header().variant.control_points();
    assert_eq!((variant(&parent), variant(&branch)), (1, 4));
    assert!(branch.estimator().unwrap().is_some());
    // Every control point holds the parent's weights and the spline's four weights sum to one,
    // so each blended weight is the parent's to within a few float32 roundings: the actions
    // (tanh outputs scaled to Hopper's bounds of +-1) agree to 1e-5 at every phase.
    let mut ws = Box::new(Workspace::<1024>::new());
    let mut worst = 0.0f32;
    let mut state = 12345u32;
    for i in 0..64 {
        let obs: Vec<f32> = (0..11)
            .map(|_| {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (state >> 8) as f32 / (1u32 << 24) as f32 * 4.0 - 2.0
            })
            .collect();
        let want: Vec<f32> = match parent.act(&mut *ws, &obs, 0.0).unwrap().action {
            Action::Continuous(a) => a.to_vec(),
            Action::Discrete(_) => unreachable!("an actor"),
        };
        let phase = i as f32 * std::f32::consts::TAU / 64.0;
        let Action::Continuous(got) = branch.act(&mut *ws, &obs, phase).unwrap().action else {
            unreachable!("an actor")
        };
        for (g, w) in got.iter().zip(&want) {
            worst = worst.max((g - w).abs());
        }
    }
    eprintln!("np -> phase branch: largest action difference {worst:e}");
    assert!(worst <= 1e-5, "largest action difference {worst}");

    // `eval --json` gives a phase policy's occupancy of its estimator's phases (summing to
    // one), and a plain policy's none.
    let occupancy = |policy: &str| -> Option<Vec<f64>> {
        let out = ok(&run(&[
            "eval",
            policy,
            "--env",
            "hopper-v5",
            "--episodes",
            "2",
            "--json",
        ]));
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        v.get("phase_occupancy").map(|o| {
            o.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
    };
    let shares = occupancy(&s.at("branch/policy.phrl")).expect("a phase policy's occupancy");
    assert_eq!(shares.len(), 8, "{shares:?}");
    assert!(
        (shares.iter().sum::<f64>() - 1.0).abs() < 1e-9,
        "{shares:?}"
    );
    assert!(
        shares.iter().filter(|&&x| x > 0.0).count() >= 2,
        "{shares:?}"
    );
    assert_eq!(occupancy(&s.at("parent/policy.phrl")), None);
}
