//! Bad input gets one clear error line and a non-zero exit, never a panic; outputs are checked before the work; flags that would do nothing are refused; a closed pipe is a normal end; counts a user types reserve nothing up front.

use std::process::Command;

use super::{fails_cleanly, ok, phaserl, scratch, tmp};

#[test]
fn bad_input_is_one_clear_error() {
    let _scratch = scratch();
    let p = tmp("bad.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init",
        "--arch",
        "3,4,2",
        "--variant",
        "phase",
        "--out",
        ps,
    ]));
    assert!(
        fails_cleanly(&phaserl(&["act", ps, "--obs", "1,2", "--phase", "0"])).contains("expects 3")
    );
    assert!(
        fails_cleanly(&phaserl(&["act", ps, "--obs", "1,nan,2", "--phase", "0"]))
            .contains("not a finite")
    );
    assert!(
        fails_cleanly(&phaserl(&["act", ps, "--obs", "1,2,3", "--phase", "inf"])).contains("phase")
    );
    fails_cleanly(&phaserl(&["act", ps, "--obs", "1,x,3"]));
    // Counts of zero did nothing (or printed nothing) and exited 0.
    for zero in [
        &["reproduce", "table1", "--seeds", "0", "--plan"][..],
        &["reproduce", "table3", "--plan", "--threads", "0"],
        &["train", "--env", "wind", "--steps", "0", "--out", ps],
        &[
            "train",
            "--env",
            "hopper-v5",
            "--algo",
            "ddpg",
            "--threads",
            "0",
            "--out",
            ps,
        ],
    ] {
        assert!(
            fails_cleanly(&phaserl(zero)).contains("invalid value '0'"),
            "{zero:?}"
        );
    }
    // A NaN or infinite Freeway setting is refused before anything runs.
    for setting in ["8:8,inf:0", "nan:8,pi:0", "8:inf,0:0"] {
        for cmd in [
            &["eval", "--random", "--env", "freeway", "--setting", setting][..],
            &[
                "train",
                "--env",
                "freeway",
                "--setting",
                setting,
                "--out",
                ps,
            ],
        ] {
            assert!(
                fails_cleanly(&phaserl(cmd)).contains("expected omega1:omega2"),
                "{cmd:?}"
            );
        }
    }
    // Two phases for one step were silently cut to the first.
    assert!(
        fails_cleanly(&phaserl(&["act", ps, "--obs", "1,2,3", "--phase", "1,2"]))
            .contains("one phase per step")
    );
    fails_cleanly(&phaserl(&["init", "--arch", "3", "--out", ps]));
    fails_cleanly(&phaserl(&[
        "init",
        "--arch",
        "3,4",
        "--variant",
        "phase",
        "--k",
        "2",
        "--out",
        ps,
    ]));
    fails_cleanly(&phaserl(&["inspect", "/nonexistent/policy.phrl"]));
    let bytes = std::fs::read(&p).unwrap();
    let cut = tmp("cut.phrl");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    assert!(fails_cleanly(&phaserl(&["inspect", cut.to_str().unwrap()])).contains("truncated"));
    let mut flipped = bytes.clone();
    flipped[bytes.len() - 9] ^= 0x10;
    std::fs::write(&cut, &flipped).unwrap();
    assert!(
        fails_cleanly(&phaserl(&["act", cut.to_str().unwrap(), "--obs", "1,2,3"]))
            .contains("checksum")
    );
    // A failed init leaves the previous file untouched.
    fails_cleanly(&phaserl(&["init", "--arch", "3,0,2", "--out", ps]));
    assert_eq!(std::fs::read(&p).unwrap(), bytes);
}

/// A reader that goes away (`phaserl inspect P --json | head -c 100`) ends the output quietly
/// with status 0, never a panic (status 101).
#[test]
fn a_closed_pipe_is_a_normal_end() {
    let _scratch = scratch();
    use std::io::Read;
    let p = tmp("wide.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&["init", "--arch", "300,300,300,5", "--out", ps]));
    let mut child = Command::new(env!("CARGO_BIN_EXE_phaserl"))
        .args(["inspect", ps, "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 100];
    child
        .stdout
        .as_mut()
        .unwrap()
        .read_exact(&mut first)
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A huge `--episodes` is work to do, not an allocation made up front: the evaluation runs
/// (here stopped after a moment) instead of panicking on "capacity overflow" or aborting on a
/// 32 TB request.
#[test]
fn huge_episode_counts_reserve_nothing_up_front() {
    let _scratch = scratch();
    let p = tmp("huge.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init",
        "--arch",
        "30,8,8,5",
        "--variant",
        "ip",
        "--out",
        ps,
    ]));
    for count in ["18446744073709551615", "4000000000000"] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_phaserl"))
            .args(["eval", ps, "--env", "freeway", "--episodes", count])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(500));
        let early = child.try_wait().unwrap();
        child.kill().unwrap();
        child.wait().unwrap();
        assert!(
            early.is_none(),
            "--episodes {count}: ended at once with {early:?}"
        );
    }
}

/// Messages that name what is wrong and where: a table's sample range, an episode log given as
/// a policy and the other way round, a log version, the path of a bad file, the flag of a bad
/// bound, thresholds whose difference overflows; control characters in a file's strings are
/// escaped; a policy wider than any fixed buffer acts.
#[test]
fn messages_name_what_is_wrong() {
    let _scratch = scratch();
    let p = tmp("msg.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init",
        "--arch",
        "3,4,2",
        "--variant",
        "phase",
        "--out",
        ps,
    ]));
    let t = tmp("msg-t.phrl");
    let err = fails_cleanly(&phaserl(&[
        "export",
        ps,
        "--table",
        "1",
        "--out",
        t.to_str().unwrap(),
    ]));
    assert!(err.contains("2 to 1024 samples, not 1"), "{err}");
    let log = tmp("msg.log");
    let ls = log.to_str().unwrap();
    ok(&phaserl(&["act", ps, "--obs", "1,2,3", "--record", ls]));
    let err = fails_cleanly(&phaserl(&["inspect", ls]));
    assert!(
        err.contains(&format!("{ls}: this is an episode log, not a policy file")),
        "{err}"
    );
    let err = fails_cleanly(&phaserl(&["replay", ps, "--policy", ps]));
    assert!(
        err.contains("this is a policy file, not an episode log"),
        "{err}"
    );
    let mut newer = std::fs::read(&log).unwrap();
    newer[8] = 7;
    let newer_log = tmp("msg-v7.log");
    std::fs::write(&newer_log, newer).unwrap();
    let err = fails_cleanly(&phaserl(&[
        "replay",
        newer_log.to_str().unwrap(),
        "--policy",
        ps,
    ]));
    assert!(
        err.contains("episode log version 7 (this reader reads version 1)"),
        "{err}"
    );
    let mut corrupt = std::fs::read(&p).unwrap();
    let n = corrupt.len();
    corrupt[n / 2] ^= 1;
    let c = tmp("msg-corrupt.phrl");
    std::fs::write(&c, corrupt).unwrap();
    let err = fails_cleanly(&phaserl(&["act", c.to_str().unwrap(), "--obs", "1,2,3"]));
    let cs = c.to_str().unwrap();
    assert!(err.contains(&format!("{cs}: checksum mismatch")), "{err}");
    let a = tmp("msg-actor.phrl");
    let err = fails_cleanly(&phaserl(&[
        "init",
        "--arch",
        "3,2",
        "--head",
        "actor",
        "--action-low",
        "nan",
        "--out",
        a.to_str().unwrap(),
    ]));
    assert!(err.contains("--action-low NaN"), "{err}");
    let err = fails_cleanly(&phaserl(&[
        "init",
        "--arch",
        "3,2",
        "--estimator",
        "0,1,8,-3e38,3e38",
        "--out",
        a.to_str().unwrap(),
    ]));
    assert!(err.contains("finite difference"), "{err}");

    // Control characters in the provenance reach the terminal escaped.
    let bytes = std::fs::read(&p).unwrap();
    let file = phaserl_export::PolicyFile::parse(&bytes).unwrap();
    let mut header = file.header().clone();
    header.provenance.environment = "\u{1b}[31mred\nline";
    let values: Vec<f32> = file.values().collect();
    let e = tmp("msg-escape.phrl");
    std::fs::write(&e, phaserl_export::encode_to_vec(&header, &values).unwrap()).unwrap();
    let shown = ok(&phaserl(&["inspect", e.to_str().unwrap()]));
    assert!(shown.contains("env \\u{1b}[31mred\\nline,"), "{shown}");
    assert!(!shown.contains('\u{1b}'), "{shown}");

    // A layer wider than any fixed buffer the command line once had (4096 values) acts.
    let w = tmp("msg-wide.phrl");
    let ws = w.to_str().unwrap();
    ok(&phaserl(&["init", "--arch", "5000,3", "--out", ws]));
    let obs = vec!["0.5"; 5000].join(",");
    ok(&phaserl(&["act", ws, "--obs", &obs]));
}

/// An output that is the command's own input is refused (the policy would be overwritten), and
/// an output that cannot be created fails before any work.
#[test]
fn outputs_are_checked_before_the_work() {
    let _scratch = scratch();
    let p = tmp("out-check.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&["init", "--arch", "30,8,5", "--out", ps]));
    let before = std::fs::read(&p).unwrap();
    let freeway = [
        "--env",
        "freeway",
        "--setting",
        "8:8,pi:0",
        "--episodes",
        "2",
    ];
    for args in [
        vec![
            "act",
            ps,
            "--obs",
            &vec!["0.5"; 30].join(","),
            "--record",
            ps,
        ],
        [&["eval", ps][..], &freeway, &["--out", ps]].concat(),
        [&["eval", ps][..], &freeway, &["--record", ps]].concat(),
        vec!["export", ps, "--weights", "i8", "--out", ps],
    ] {
        let err = fails_cleanly(&phaserl(&args));
        assert!(
            err.contains("is a file this command reads"),
            "{args:?}: {err}"
        );
    }
    assert_eq!(
        std::fs::read(&p).unwrap(),
        before,
        "the policy was overwritten"
    );
    let missing = tmp("no-such-folder").join("e.json");
    let err = fails_cleanly(&phaserl(
        &[
            &["eval", ps][..],
            &freeway,
            &["--out", missing.to_str().unwrap()],
        ]
        .concat(),
    ));
    assert!(
        err.contains("--out") && err.contains("no-such-folder"),
        "{err}"
    );
}

/// Flags that would do nothing are refused, each naming what it is for.
#[test]
fn flags_that_would_do_nothing_are_refused() {
    let _scratch = scratch();
    let p = tmp("nothing.phrl");
    let ps = p.to_str().unwrap();
    for (args, says) in [
        (
            &["eval", "--random", "--env", "freeway", "--p-wind", "0.3"][..],
            "--p-wind and --directions: only for Flying with Wind, not --env freeway",
        ),
        (
            &["eval", "--random", "--env", "wind", "--setting", "8:8,pi:0"],
            "--setting: only for Freeway, not --env wind",
        ),
        (
            &["eval", "--random", "--env", "hopper-v5", "--start", "5,0"],
            "--start is a grid world's",
        ),
        (
            &[
                "init",
                "--arch",
                "3,2",
                "--variant",
                "np",
                "--k",
                "8",
                "--out",
                ps,
            ],
            "k (control points) is for the phase variant",
        ),
        // Above 65,535 once wrapped into a u16 and passed; 3 and 65 never reached the file.
        (
            &[
                "init",
                "--arch",
                "3,2",
                "--variant",
                "phase",
                "--k",
                "65539",
                "--out",
                ps,
            ],
            "needs between 4 and 64 control points, not 65539",
        ),
        (
            &[
                "init",
                "--arch",
                "3,2",
                "--variant",
                "phase",
                "--k",
                "3",
                "--out",
                ps,
            ],
            "needs between 4 and 64 control points, not 3",
        ),
        (
            &["init", "--arch", "3,2", "--action-low", "-2", "--out", ps],
            "--action-low and --action-high are an actor's",
        ),
    ] {
        let err = fails_cleanly(&phaserl(args));
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!p.exists());
    // Their defaults still apply where they belong.
    ok(&phaserl(&[
        "eval",
        "--random",
        "--env",
        "wind",
        "--episodes",
        "3",
        "--start",
        "5,0",
    ]));
}

/// `import-onnx` and `import-sb3` refuse what they cannot import in one line naming it, and
/// write what they can as a policy the other commands take.
#[test]
fn imports_write_policies_or_refuse_in_one_line() {
    let _scratch = scratch();
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/import");
    let d = |f: &str| data.join(f).to_str().unwrap().to_owned();
    let out = tmp("imported.phrl");
    let o = out.to_str().unwrap();
    for (args, words) in [
        (
            vec!["import-onnx", &d("refuse_conv.onnx")],
            "node 'conv1' (Conv)",
        ),
        (
            vec!["import-onnx", &d("refuse_dynamic.onnx")],
            "dynamic shape",
        ),
        (
            vec!["import-onnx", &d("refuse_float64_input.onnx")],
            "float64",
        ),
        (
            vec!["import-onnx", &d("q_helper.onnx"), "--action-low", "-1"],
            "an actor's",
        ),
        (
            vec![
                "import-onnx",
                &d("actor_torch.onnx"),
                "--action-low",
                "-1,-1,-1",
            ],
            "one per action dimension (2)",
        ),
        (vec!["import-sb3", &d("refuse_sb3_cnn.zip")], "CNN"),
        (vec!["import", &d("refuse_sb3_cnn.zip")], "CNN"),
        (
            vec!["import", &d("refuse_conv.onnx")],
            "node 'conv1' (Conv)",
        ),
        (
            vec!["import", &d("q_helper.onnx"), "--vecnormalize", "x.pkl"],
            "Stable-Baselines3",
        ),
        (
            vec!["import", &d("sb3_dqn_cartpole.zip"), "--head", "q"],
            "ONNX graph's",
        ),
        (vec!["import-sb3", &d("q_helper.onnx")], "safetensors"),
    ] {
        let mut args = args;
        args.extend(["--out", o]);
        let err = fails_cleanly(&phaserl(&args));
        assert!(
            err.contains(words) && err.trim_end().lines().count() == 1,
            "{args:?}: {err}"
        );
        assert!(!out.exists(), "{args:?} wrote a file");
    }
    ok(&phaserl(&[
        "import-sb3",
        &d("sb3_td3_pendulum.zip"),
        "--vecnormalize",
        &d("sb3_td3_pendulum_vecnormalize.pkl"),
        "--out",
        o,
    ]));
    let shown = ok(&phaserl(&["inspect", o]));
    assert!(shown.contains("sb3-td3"), "{shown}");
    // `import` picks the importer by the file: the same policy as `import-sb3`'s.
    let via_import = tmp("via-import.phrl");
    let v = via_import.to_str().unwrap();
    ok(&phaserl(&[
        "import",
        &d("sb3_td3_pendulum.zip"),
        "--vecnormalize",
        &d("sb3_td3_pendulum_vecnormalize.pkl"),
        "--out",
        v,
    ]));
    assert_eq!(
        std::fs::read(&via_import).unwrap(),
        std::fs::read(&out).unwrap()
    );
    ok(&phaserl(&["import", &d("q_helper.onnx"), "--out", v]));
    assert!(ok(&phaserl(&["inspect", v])).contains("algorithm onnx"));
    ok(&phaserl(&["act", o, "--obs", "1,0,0.5"]));
}
