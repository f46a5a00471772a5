//! `eval --record`, `replay`, `export` (phase tables, 16- and 8-bit weights) and `footprint`.

use super::{fails_cleanly, ok, phaserl, scratch, tmp};

#[test]
fn record_replay_export_and_footprint() {
    let _scratch = scratch();
    let p = tmp("rec-policy.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init",
        "--arch",
        "30,8,8,5",
        "--variant",
        "phase",
        "--seed",
        "3",
        "--out",
        ps,
    ]));
    let log = tmp("rec.log");
    let ls = log.to_str().unwrap();
    ok(&phaserl(&[
        "eval",
        ps,
        "--env",
        "freeway",
        "--episodes",
        "2",
        "--start",
        "5,0",
        "--record",
        ls,
    ]));
    let out = ok(&phaserl(&["replay", ls, "--policy", ps]));
    assert!(out.contains("steps replayed bit for bit"), "{out}");
    let json: serde_json::Value =
        serde_json::from_str(&ok(&phaserl(&["replay", ls, "--policy", ps, "--json"]))).unwrap();
    assert_eq!(json["exact"], true);
    assert!(json["matched"].as_u64().unwrap() >= 2);
    // A flipped bit in the last step: exit 1, the step named.
    let mut bytes = std::fs::read(&log).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0x01;
    let bad = tmp("rec-bad.log");
    std::fs::write(&bad, &bytes).unwrap();
    let o = phaserl(&["replay", bad.to_str().unwrap(), "--policy", ps, "--json"]);
    let err = fails_cleanly(&o);
    assert!(err.contains("differs from the log at step"), "{err}");
    let line: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        line["first_mismatch"],
        json["matched"].as_u64().unwrap() - 1
    );
    // Another policy's log is refused.
    let other = tmp("rec-other.phrl");
    ok(&phaserl(&[
        "init",
        "--arch",
        "30,8,8,5",
        "--seed",
        "4",
        "--out",
        other.to_str().unwrap(),
    ]));
    let err = fails_cleanly(&phaserl(&[
        "replay",
        ls,
        "--policy",
        other.to_str().unwrap(),
    ]));
    assert!(err.contains("log was made by policy"), "{err}");

    // A phase table of it.
    let t = tmp("rec-table.phrl");
    let ts = t.to_str().unwrap();
    ok(&phaserl(&[
        "export", ps, "--table", "20", "--interp", "nearest", "--out", ts,
    ]));
    let j: serde_json::Value =
        serde_json::from_str(&ok(&phaserl(&["inspect", ts, "--json"]))).unwrap();
    assert_eq!(j["variant"], "phase-table-nearest");
    assert_eq!(j["k"], 20);
    assert_eq!(j["format_version"], 3);
    ok(&phaserl(&[
        "act",
        ts,
        "--obs",
        &vec!["0.5"; 30].join(","),
        "--phase",
        "2.0",
    ]));
    let np = tmp("rec-np.phrl");
    ok(&phaserl(&[
        "init",
        "--arch",
        "30,8,5",
        "--variant",
        "np",
        "--out",
        np.to_str().unwrap(),
    ]));
    let err = fails_cleanly(&phaserl(&[
        "export",
        np.to_str().unwrap(),
        "--table",
        "20",
        "--out",
        ts,
    ]));
    assert!(err.contains("from a `phase` policy"), "{err}");

    // Footprint: flash is the file, RAM the two buffers plus the GRU state.
    let r = tmp("rec-recurrent.phrl");
    ok(&phaserl(&[
        "init",
        "--arch",
        "10,16,8,5",
        "--recurrent",
        "--out",
        r.to_str().unwrap(),
    ]));
    for (file, state) in [(&p, 0), (&r, 16 * 4)] {
        let f: serde_json::Value = serde_json::from_str(&ok(&phaserl(&[
            "footprint",
            file.to_str().unwrap(),
            "--json",
        ])))
        .unwrap();
        let u = |k: &str| f[k].as_u64().unwrap();
        assert_eq!(u("flash_bytes"), std::fs::metadata(file).unwrap().len());
        assert_eq!(u("recurrent_state_bytes"), state);
        assert_eq!(u("workspace_bytes"), 8 * u("workspace_values"));
        assert_eq!(u("ram_bytes"), u("workspace_bytes") + state);
        assert!(u("stack_bytes") > 0 && u("stack_bytes") < 65536, "{f}");
    }
}

/// `export --weights f16|i8`: a version 4 file half or about a quarter the size, that inspect
/// names, footprint measures, act and eval run through the runtime, that records a log (a
/// prefix with `--record-steps`) which replays bit for bit; `bench --what quantization` compares
/// the encodings on a log of the f32 policy; without `--table` or `--weights` export refuses.
#[test]
fn quantized_exports_act_replay_and_are_measured() {
    let _scratch = scratch();
    let p = tmp("quant-f32.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init", "--arch", "30,16,5", "--seed", "2", "--out", ps,
    ]));
    let f32_len = std::fs::metadata(&p).unwrap().len();
    let log = tmp("quant-f32.log");
    ok(&phaserl(&[
        "eval",
        ps,
        "--env",
        "freeway",
        "--setting",
        "8:8,pi:0",
        "--episodes",
        "3",
        "--record",
        log.to_str().unwrap(),
    ]));
    for (w, at_most) in [("f16", 0.6), ("i8", 0.4)] {
        let q = tmp(&format!("quant-{w}.phrl"));
        let qs = q.to_str().unwrap();
        let said = ok(&phaserl(&["export", ps, "--weights", w, "--out", qs]));
        assert!(
            said.contains(&format!("weights {w}, activations f32, format version 4")),
            "{said}"
        );
        let len = std::fs::metadata(&q).unwrap().len();
        assert!(
            (len as f64) < at_most * f32_len as f64,
            "{w}: {len} of {f32_len}"
        );
        let j: serde_json::Value =
            serde_json::from_str(&ok(&phaserl(&["inspect", qs, "--json"]))).unwrap();
        assert_eq!(j["weights"], w);
        assert_eq!(j["format_version"], 4);
        assert!(ok(&phaserl(&["inspect", qs])).contains(&format!("weights stored as {w}")));
        let f: serde_json::Value =
            serde_json::from_str(&ok(&phaserl(&["footprint", qs, "--json"]))).unwrap();
        assert_eq!(f["weights"], w);
        assert_eq!(f["flash_bytes"].as_u64().unwrap(), len);
        let ql = tmp(&format!("quant-{w}.log"));
        let qls = ql.to_str().unwrap();
        ok(&phaserl(&[
            "eval",
            qs,
            "--env",
            "freeway",
            "--setting",
            "8:8,pi:0",
            "--episodes",
            "3",
            "--record",
            qls,
            "--record-steps",
            "7",
        ]));
        let replayed: serde_json::Value =
            serde_json::from_str(&ok(&phaserl(&["replay", qls, "--policy", qs, "--json"])))
                .unwrap();
        assert_eq!(replayed["matched"], 7, "{replayed}");
    }
    let rows = ok(&phaserl(&[
        "bench",
        "--what",
        "quantization",
        "--policy",
        ps,
        "--log",
        log.to_str().unwrap(),
        "--rounds",
        "1",
        "--json",
    ]));
    let rows: Vec<serde_json::Value> = rows
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(rows.len(), 3);
    assert_eq!(rows[0]["weights"], "f32");
    assert_eq!(rows[0]["max_output_error"], 0.0);
    assert_eq!(rows[0]["greedy_agreement"], 1.0);
    for r in &rows[1..] {
        let e = r["max_output_error"].as_f64().unwrap();
        assert!(e > 0.0 && e < 0.5, "{r}");
        assert!(r["greedy_agreement"].as_f64().unwrap() > 0.5, "{r}");
    }
    let err = fails_cleanly(&phaserl(&["export", ps, "--out", ps]));
    assert!(
        err.contains("--table") || err.contains("--weights"),
        "{err}"
    );
}

/// `export --weights i8 --activations i8 --calibrate-episodes N --env freeway`: a version 5 file
/// calibrated on that task's greedy rollouts, that inspect describes layer by layer,
/// that acts and records a log which replays bit for bit, and that `bench --with` measures
/// beside the re-encodings; the integer flags are refused where they cannot apply, before any
/// work.
#[test]
fn integer_exports_calibrate_replay_and_refuse_what_cannot_apply() {
    let _scratch = scratch();
    let p = tmp("int-f32.phrl");
    let ps = p.to_str().unwrap();
    ok(&phaserl(&[
        "init",
        "--arch",
        "30,16,5",
        "--variant",
        "phase",
        "--seed",
        "4",
        "--out",
        ps,
    ]));
    let q = tmp("int.phrl");
    let qs = q.to_str().unwrap();
    let export = |out: &str, extra: &[&str]| {
        let base = [
            "export",
            ps,
            "--weights",
            "i8",
            "--activations",
            "i8",
            "--calibrate-episodes",
            "3",
            "--env",
            "freeway",
            "--out",
            out,
        ];
        ok(&phaserl(&[&base[..], extra].concat()))
    };
    let said = export(qs, &[]);
    assert!(
        said.contains("calibrated on freeway:8:8,pi:0 over 3 greedy episodes (seed 2026"),
        "{said}"
    );
    assert!(said.contains("activations i8, format version 5"), "{said}");
    // The same export again gives the same bytes (GPTQ and the bias correction included); each
    // rounding choice off gives other ones.
    let again = tmp("int-again.phrl");
    let first = std::fs::read(&q).unwrap();
    for (extra, same) in [
        (&[][..], true),
        (&["--weight-rounding", "nearest"][..], false),
        (&["--bias-correction", "off"][..], false),
    ] {
        export(again.to_str().unwrap(), extra);
        assert_eq!(std::fs::read(&again).unwrap() == first, same, "{extra:?}");
    }
    let j: serde_json::Value =
        serde_json::from_str(&ok(&phaserl(&["inspect", qs, "--json"]))).unwrap();
    assert_eq!(j["format_version"], 5);
    let integer = j["integer"].as_array().unwrap();
    assert_eq!(integer.len(), 2);
    assert!(
        integer.iter().all(|q| q["scale"].as_f64().unwrap() > 0.0),
        "{j}"
    );
    let text = ok(&phaserl(&["inspect", qs]));
    assert!(
        text.contains("layer 0: int8 input") && text.contains("requantized into the next layer")
    );
    assert!(text.contains("layer 1: int8 input") && text.contains("dequantized to f32"));
    let wide = tmp("int16.phrl");
    let said = export(wide.to_str().unwrap(), &["--input-bits", "16"]);
    assert!(said.contains("format version 5"), "{said}");
    let text = ok(&phaserl(&["inspect", wide.to_str().unwrap()]));
    assert!(
        text.contains("layer 0: int16 input") && text.contains("zero point 0"),
        "{text}"
    );
    assert!(text.contains("layer 1: int8 input"), "{text}");
    let log = tmp("int.log");
    let ls = log.to_str().unwrap();
    ok(&phaserl(&[
        "eval",
        qs,
        "--env",
        "freeway",
        "--episodes",
        "3",
        "--record",
        ls,
    ]));
    let replayed: serde_json::Value =
        serde_json::from_str(&ok(&phaserl(&["replay", ls, "--policy", qs, "--json"]))).unwrap();
    assert!(replayed["matched"].as_u64().unwrap() > 0, "{replayed}");
    assert_eq!(replayed["exact"], true, "{replayed}");
    let f32_log = tmp("int-f32.log");
    ok(&phaserl(&[
        "eval",
        ps,
        "--env",
        "freeway",
        "--episodes",
        "3",
        "--record",
        f32_log.to_str().unwrap(),
    ]));
    let rows = ok(&phaserl(&[
        "bench",
        "--what",
        "quantization",
        "--policy",
        ps,
        "--log",
        f32_log.to_str().unwrap(),
        "--with",
        qs,
        "--rounds",
        "1",
        "--json",
    ]));
    let last: serde_json::Value = serde_json::from_str(rows.lines().last().unwrap()).unwrap();
    assert_eq!(last["weights"], "i8, integer");
    let e = last["max_output_error"].as_f64().unwrap();
    assert!(e > 0.0 && e < 0.5, "{last}");
    let out = tmp("never.phrl");
    let os = out.to_str().unwrap();
    for (args, says) in [
        (
            vec!["--activations", "i8", "--calibrate-episodes", "3"],
            "--weights i8",
        ),
        (
            vec![
                "--weights",
                "f16",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "3",
            ],
            "--weights i8",
        ),
        (
            vec!["--weights", "i8", "--activations", "i8"],
            "--calibrate-episodes",
        ),
        (
            vec![
                "--weights",
                "i8",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "0",
            ],
            "at least 1",
        ),
        (
            vec!["--weights", "i8", "--calibrate-episodes", "3"],
            "--activations i8",
        ),
        (
            vec!["--weights", "i8", "--bias-correction", "off"],
            "--activations i8",
        ),
        (
            vec![
                "--weights",
                "i8",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "3",
                "--setting",
                "8:8,pi:0",
            ],
            "need --env",
        ),
        (
            vec![
                "--weights",
                "i8",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "3",
                "--env",
                "hopper-v5",
            ],
            "observation",
        ),
        (
            vec![
                "--weights",
                "i8",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "3",
                "--env",
                "freeway",
                "--input-bits",
                "12",
            ],
            "give 8 or 16",
        ),
        (
            vec!["--weights", "i8", "--input-bits", "16"],
            "--activations i8",
        ),
        // An untrained policy names no task to calibrate on.
        (
            vec![
                "--weights",
                "i8",
                "--activations",
                "i8",
                "--calibrate-episodes",
                "3",
            ],
            "give --env",
        ),
    ] {
        let mut all = vec!["export", ps];
        all.extend(&args);
        all.extend(["--out", os]);
        let err = fails_cleanly(&phaserl(&all));
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?} wrote a file");
    }
}
