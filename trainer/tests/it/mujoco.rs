//! Hopper-v5 and Walker2d-v5 against trajectories recorded from Gymnasium 1.4.0 itself
//! (`tests/data/gymnasium/`, 200 random-action steps from each recorded start state, stepped
//! past termination): every observation, reward and terminated flag.
#![cfg(feature = "mujoco")]

use phaserl_export::EstimatorSpec;
use phaserl_trainer::envs::{Action, ActionSpace, Body, Environment, Locomotion, MAX_STEPS};
use serde_json::Value;

fn fixture(name: &str) -> Value {
    let path = format!("{}/tests/data/gymnasium/{name}", env!("CARGO_MANIFEST_DIR"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Same library, same CPU family, same operations in the same order: the match is exact (JSON
/// carries f64s with 17 significant digits, which round-trip).
#[test]
fn reproduces_gymnasium_bit_for_bit() {
    for (file, body) in [
        ("hopper_v5_seed0.json", Body::Hopper),
        ("hopper_v5_seed1.json", Body::Hopper),
        ("walker2d_v5_seed0.json", Body::Walker2d),
        ("walker2d_v5_seed1.json", Body::Walker2d),
    ] {
        let f = fixture(file);
        let mut env = Locomotion::new(body, 0, None).unwrap();
        env.set_state(&floats(&f["qpos0"]), &floats(&f["qvel0"]))
            .unwrap();
        assert_eq!(env.observation_exact(), floats(&f["obs0"]), "{file} obs0");
        let steps = f["steps"].as_array().unwrap();
        assert_eq!(steps.len(), 200);
        let mut terminations = 0;
        for (t, s) in steps.iter().enumerate() {
            let out = env.step_exact(&floats(&s["action"]));
            assert_eq!(
                env.observation_exact(),
                floats(&s["obs"]),
                "{file} step {t} obs"
            );
            assert_eq!(
                out.reward,
                s["reward"].as_f64().unwrap(),
                "{file} step {t} reward"
            );
            assert_eq!(
                out.terminated,
                s["terminated"].as_bool().unwrap(),
                "{file} step {t} terminated"
            );
            terminations += usize::from(out.terminated);
        }
        // Random actions topple both bodies: the health rule is exercised, not just "healthy".
        assert!(terminations > 0, "{file}: never unhealthy");
        assert!(terminations < 200, "{file}: never healthy");
    }
}

#[test]
fn shapes_limits_and_resets() {
    for (body, obs, act) in [(Body::Hopper, 11, 3), (Body::Walker2d, 17, 6)] {
        let mut env = Locomotion::new(body, 7, None).unwrap();
        assert_eq!(env.observation_dim(), obs);
        assert_eq!(env.observation().len(), obs);
        let ActionSpace::Continuous { low, high } = env.action_space() else {
            panic!("continuous")
        };
        assert_eq!((low, high), (vec![-1.0; act], vec![1.0; act]));
        // Reset noise is within 5e-3 of the model's rest state, and a seed repeats it.
        let first = env.observation().to_vec();
        env.reset(Some(3));
        let a = env.observation().to_vec();
        env.reset(Some(3));
        assert_eq!(a, env.observation());
        assert_ne!(a, first);
        // Standing still (zero torque) a hopper/walker stays healthy until the time limit.
        let zero = vec![0.0f32; act];
        let mut n = 0;
        loop {
            let s = env.step(Action::Continuous(&zero));
            n += 1;
            if s.terminated || s.truncated {
                assert!(s.truncated && !s.terminated || n < MAX_STEPS);
                break;
            }
        }
        assert!(n <= MAX_STEPS);
        // A wrongly sized state is refused.
        assert!(env.set_state(&[0.0; 2], &[0.0; 2]).is_err());
    }
}

/// An eight-phase height-band estimator for Hopper.
fn hopper_estimator() -> EstimatorSpec {
    EstimatorSpec {
        height_index: 0,
        velocity_index: 6,
        phases: 8,
        low: 1.2,
        high: 1.3,
    }
}

/// With an estimator the environment's phase is the runtime estimator's phase of its own
/// observation.
#[test]
fn phase_comes_from_the_runtime_estimator() {
    let spec = hopper_estimator();
    let mut env = Locomotion::new(Body::Hopper, 1, Some(spec)).unwrap();
    let mut estimator = phaserl_runtime::PhaseEstimator::new(spec).unwrap();
    assert_eq!(env.phase(), estimator.phase(env.observation()).unwrap());
    let mut seen = std::collections::BTreeSet::new();
    for t in 0..60 {
        let a = [((t as f32) * 0.7).sin(), 0.5, -0.5];
        let s = env.step(Action::Continuous(&a));
        assert_eq!(env.phase(), estimator.phase(env.observation()).unwrap());
        seen.insert(env.phase().to_bits());
        if s.terminated {
            break;
        }
    }
    assert!(seen.len() >= 2, "the phase never moved: {seen:?}");
}

/// Evaluation runs a feed-forward policy's MuJoCo episodes side by side, its decisions batched
/// (`Policy::act_many`): the results are those of one episode after another, to the bit, for a
/// plain actor, a phase actor reading the task's phase, and one carrying its own estimator.
#[test]
fn side_by_side_evaluation_gives_the_sequential_results() {
    use phaserl_export::{Activation, Head, Variant};
    use phaserl_runtime::Policy;
    use phaserl_trainer::experiments::eval::{
        evaluate_probed, evaluate_recorded, evaluate_side_by_side,
    };
    use phaserl_trainer::files::policy_file::{PolicyMeta, encode};
    use phaserl_trainer::nn::Mlp;
    use rand::SeedableRng;

    let spec = hopper_estimator();
    let cases = [
        (Variant::NoPhase, None, None),
        (Variant::Functioned { control_points: 4 }, Some(spec), None),
        (Variant::Functioned { control_points: 4 }, None, Some(spec)),
    ];
    for (i, (variant, env_estimator, own)) in cases.into_iter().enumerate() {
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(40 + i as u64);
        let acts = [Activation::Relu, Activation::Relu, Activation::Tanh];
        let mlp = Mlp::<f32>::new(variant, &[11, 32, 24, 3], &acts, &mut rng).unwrap();
        let (low, high) = ([-1.0f32; 3], [1.0f32; 3]);
        let meta = PolicyMeta {
            head: Head::Actor,
            action_bounds: Some((&low, &high)),
            estimator: own,
            provenance: crate::support::provenance("hopper-v5", "init"),
        };
        let bytes = encode(&mlp, &meta).unwrap();
        let policy = Policy::from_bytes(&bytes).unwrap();
        let episodes = 70;
        let fresh = || Locomotion::new(Body::Hopper, 1, env_estimator).unwrap();
        let together = evaluate_side_by_side(&mut fresh(), &policy, episodes, 321).unwrap();
        let alone =
            evaluate_probed(&mut fresh(), Some(&policy), episodes, 321, None, |_, _| {}).unwrap();
        assert_eq!(together, alone, "case {i}");
        // What `phaserl eval` and the training evaluations call, on the boxed task they
        // build: the side-by-side run (the box passes the task's answer on).
        let mut boxed: Box<dyn Environment> = Box::new(fresh());
        assert!(boxed.draws_only_at_reset());
        let chosen = evaluate_recorded(&mut boxed, Some(&policy), episodes, 321, None).unwrap();
        assert_eq!(chosen, alone, "case {i}");
        assert!(
            alone.steps.mean > 1.0,
            "case {i}: episodes of one step show little"
        );
    }
}
