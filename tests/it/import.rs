//! Policies imported from ONNX and Stable-Baselines3 (`tests/data/import/`, made by its
//! `make.py`) run through the runtime as their source framework ran them on the recorded
//! observations: onnxruntime's outputs, or SB3's `model.predict(obs, deterministic=True)`.
//!
//! The tolerance is float32's, not bit-exactness: onnxruntime and PyTorch sum a layer's
//! products in their own order (with FMA), the runtime in its documented one, and SB3
//! normalises in float64. Every output must be within `ATOL + RTOL * |expected|`.

use std::path::{Path, PathBuf};

use phaserl::export::Head;
use phaserl::runtime::{Action, Policy, Workspace};
use phaserl::trainer::import::{ImportedMlp, Sb3Options, from_onnx, from_sb3};

const ATOL: f32 = 2e-6;
const RTOL: f32 = 2e-6;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/import")
        .join(name)
}

struct Recorded {
    observations: Vec<Vec<f32>>,
    outputs: Vec<Vec<f32>>,
    actions: Option<Vec<usize>>,
}

fn recorded(name: &str) -> Recorded {
    let text = std::fs::read_to_string(data(name)).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rows = |key: &str| -> Vec<Vec<f32>> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| match r {
                serde_json::Value::Array(xs) => {
                    xs.iter().map(|x| x.as_f64().unwrap() as f32).collect()
                }
                x => vec![x.as_f64().unwrap() as f32],
            })
            .collect()
    };
    Recorded {
        observations: rows("observations"),
        outputs: rows("outputs"),
        actions: v.get("actions").map(|a| {
            a.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_u64().unwrap() as usize)
                .collect()
        }),
    }
}

/// The largest error over every recorded row, in units of the tolerance (at most 1 passes);
/// `actor_actions` compares the bounded actions, otherwise the raw outputs.
fn check(mlp: &ImportedMlp, expected: &Recorded, actor_actions: bool) -> f32 {
    let bytes = mlp.encode().unwrap();
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    let mut worst = 0.0f32;
    for (i, (obs, want)) in expected
        .observations
        .iter()
        .zip(&expected.outputs)
        .enumerate()
    {
        let d = policy.act(&mut ws, obs, 0.0).unwrap();
        let got: Vec<f32> = match (actor_actions, d.action) {
            (true, Action::Continuous(a)) => a.to_vec(),
            (true, Action::Discrete(_)) => panic!("an actor was expected"),
            (false, Action::Discrete(a)) => {
                if let Some(actions) = &expected.actions {
                    assert_eq!(a, actions[i], "row {i}: the greedy action");
                }
                d.outputs.to_vec()
            }
            (false, Action::Continuous(_)) => d.outputs.to_vec(),
        };
        assert_eq!(got.len(), want.len(), "row {i}");
        for (g, w) in got.iter().zip(want) {
            worst = worst.max((g - w).abs() / (ATOL + RTOL * w.abs()));
        }
    }
    assert!(worst <= 1.0, "outputs differ by {worst} tolerances");
    worst
}

#[test]
fn onnx_graphs_from_torch_and_onnx_helper_match_onnxruntime() {
    for (model, head) in [
        ("actor_torch", Head::Actor),
        ("q_torch_dynamo", Head::QValues),
        ("q_helper", Head::QValues),
    ] {
        let mlp = from_onnx(&data(&format!("{model}.onnx")), None, &[], &[]).unwrap();
        assert_eq!(mlp.head, head, "{model}: the head inferred from the graph");
        let expected = recorded(&format!("{model}.json"));
        // An actor's onnxruntime output is the tanh output, before any bounds: compare the
        // network's outputs.
        check(&mlp, &expected, false);
    }
}

#[test]
fn onnx_actor_bounds_scale_the_tanh_output() {
    let mlp = from_onnx(&data("actor_torch.onnx"), None, &[-2.0], &[4.0, 6.0]).unwrap();
    let b = mlp.bounds.as_ref().unwrap();
    assert_eq!(
        (b.low.clone(), b.high.clone()),
        (vec![-2.0; 2], vec![4.0, 6.0])
    );
    let expected = recorded("actor_torch.json");
    let bytes = mlp.encode().unwrap();
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    for (obs, y) in expected.observations.iter().zip(&expected.outputs) {
        let d = policy.act(&mut ws, obs, 0.0).unwrap();
        let Action::Continuous(a) = d.action else {
            panic!("an actor")
        };
        for ((&a, &y), (lo, hi)) in a.iter().zip(y).zip([(-2.0f32, 4.0f32), (-2.0, 6.0)]) {
            let want = (hi + lo) / 2.0 + (hi - lo) / 2.0 * y;
            assert!((a - want).abs() <= 1e-4, "{a} against {want}");
        }
    }
}

#[test]
fn sb3_models_match_their_recorded_predictions() {
    let td3 = Sb3Options {
        vecnormalize: Some(data("sb3_td3_pendulum_vecnormalize.pkl")),
        ..Sb3Options::default()
    };
    let zip = from_sb3(&data("sb3_td3_pendulum.zip"), &td3).unwrap();
    assert!(zip.norm.is_some());
    check(&zip, &recorded("sb3_td3_pendulum.json"), true);

    // The same actor from its safetensors state dict, with the bounds given as flags: the
    // same policy file.
    let st = Sb3Options {
        action_low: vec![-2.0],
        action_high: vec![2.0],
        ..td3
    };
    let from_state_dict = from_sb3(&data("sb3_td3_pendulum.safetensors"), &st).unwrap();
    assert_eq!(from_state_dict.encode().unwrap(), zip.encode().unwrap());

    let sac = from_sb3(&data("sb3_sac_pendulum.zip"), &Sb3Options::default()).unwrap();
    assert_eq!(sac.layers[0].activation, phaserl::export::Activation::Tanh);
    check(&sac, &recorded("sb3_sac_pendulum.json"), true);

    let dqn = from_sb3(&data("sb3_dqn_cartpole.zip"), &Sb3Options::default()).unwrap();
    assert_eq!(dqn.head, Head::QValues);
    check(&dqn, &recorded("sb3_dqn_cartpole.json"), false);
}

#[test]
fn unsupported_models_are_refused_in_one_line_that_names_what() {
    for (file, names) in [
        (
            "refuse_conv.onnx",
            "node 'conv1' (Conv): unsupported operator",
        ),
        (
            "refuse_float64_input.onnx",
            "input 'x': element type float64",
        ),
        (
            "refuse_float64_weights.onnx",
            "node 'fc' (MatMul): tensor 'w' is float64",
        ),
        (
            "refuse_dynamic.onnx",
            "input 'x': dynamic shape (dimension 'features')",
        ),
    ] {
        let e = from_onnx(&data(file), None, &[], &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains(names) && !e.contains('\n'), "{file}: {e}");
    }
    let e = from_sb3(&data("refuse_sb3_cnn.zip"), &Sb3Options::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("'q_net.features_extractor.cnn.0.weight'") && e.contains("CNN"),
        "{e}"
    );
    // A Q graph cannot be an actor; a truncated or foreign file is refused, not panicked on.
    let e = from_onnx(&data("q_helper.onnx"), Some(Head::Actor), &[], &[]).unwrap_err();
    assert!(e.to_string().contains("ends in Tanh"), "{e}");
    for model in [
        "q_helper.onnx",
        "sb3_dqn_cartpole.zip",
        "sb3_td3_pendulum.safetensors",
    ] {
        let bytes = std::fs::read(data(model)).unwrap();
        let dir = std::env::temp_dir().join(format!("phaserl-import-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for cut in [0, 1, bytes.len() / 3, bytes.len() / 2, bytes.len() - 1] {
            let p = dir.join(model);
            std::fs::write(&p, &bytes[..cut]).unwrap();
            let r = if model.ends_with(".onnx") {
                from_onnx(&p, None, &[], &[]).map(|_| ())
            } else {
                from_sb3(&p, &Sb3Options::default()).map(|_| ())
            };
            assert!(r.is_err(), "{model} cut at {cut} bytes was accepted");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// Random single-byte changes of real model files are imported or refused; nothing panics,
/// and whatever imports encodes (or is refused by the encoder) without panicking either.
#[test]
fn corrupted_models_never_panic() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(11);
    let dir = std::env::temp_dir().join(format!("phaserl-import-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for model in [
        "q_helper.onnx",
        "actor_torch.onnx",
        "sb3_td3_pendulum.safetensors",
        "sb3_td3_pendulum_vecnormalize.pkl",
    ] {
        let bytes = std::fs::read(data(model)).unwrap();
        let p = dir.join(model);
        for _ in 0..300 {
            let mut b = bytes.clone();
            for _ in 0..rng.random_range(1..4) {
                let at = rng.random_range(0..b.len());
                b[at] = rng.random();
            }
            std::fs::write(&p, &b).unwrap();
            let imported = if model.ends_with(".onnx") {
                from_onnx(&p, None, &[], &[])
            } else if model.ends_with(".pkl") {
                let o = Sb3Options {
                    vecnormalize: Some(p.clone()),
                    ..Sb3Options::default()
                };
                from_sb3(&data("sb3_td3_pendulum.zip"), &o)
            } else {
                from_sb3(&p, &Sb3Options::default())
            };
            if let Ok(m) = imported {
                let _ = m.encode();
            }
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
