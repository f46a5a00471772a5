//! DDPG and TD3 end to end: they learn a tiny continuous task, the fine-tuning start computes
//! the plain networks at every phase, and identical runs are bit-identical.
#![cfg(feature = "mujoco")]

use phaserl_export::Variant;
use phaserl_runtime::{Policy, Workspace};
use phaserl_trainer::algos::actor_critic::{ActorCriticConfig, ActorCriticTraining, Learner};
use phaserl_trainer::algos::ddpg::Ddpg;
use phaserl_trainer::envs::{Action, ActionSpace, Body, Environment, Step};
use phaserl_trainer::experiments::eval::evaluate;
use phaserl_trainer::experiments::locomotion::{self, LocomotionSpec, PeriodicEval, Protocol};
use phaserl_trainer::experiments::run::Checkpointing;
use phaserl_trainer::nn::Par;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// A point on a line, pushed by the action: `x += 0.25 a`, reward `-x^2`, 10 steps from
/// `x ~ U(-1, 1)`. The best policy drives `x` to 0 at full speed; doing nothing scores about
/// -3.3. The phase is the step count around the cycle (so `phase` variants have one).
struct PointMass {
    x: f32,
    t: u32,
    obs: [f32; 1],
    rng: Xoshiro256PlusPlus,
}

impl PointMass {
    fn new(seed: u64) -> Self {
        let mut p = PointMass {
            x: 0.0,
            t: 0,
            obs: [0.0],
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
        };
        p.reset(None);
        p
    }
}

impl Environment for PointMass {
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0],
            high: vec![1.0],
        }
    }
    fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(s);
        }
        self.x = self.rng.random_range(-1.0..1.0);
        self.t = 0;
        self.obs = [self.x];
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn phase(&self) -> f32 {
        std::f32::consts::TAU * self.t as f32 / 10.0
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        let Action::Continuous(a) = action else {
            panic!("continuous actions only")
        };
        self.x = (self.x + 0.25 * a[0]).clamp(-2.0, 2.0);
        self.t += 1;
        self.obs = [self.x];
        Step {
            reward: -self.x * self.x,
            terminated: false,
            truncated: self.t >= 10,
        }
    }
}

fn small(learner: Learner) -> ActorCriticConfig {
    let mut c = ActorCriticConfig::of(learner);
    c.nets.hidden = [32, 32];
    c.learning_starts = 200;
    c.batch = 32;
    c
}

fn train_point_mass(
    learner: Learner,
    variant: Variant,
    seed: u64,
    steps: u64,
) -> (Vec<u8>, String) {
    let mut env = PointMass::new(seed + 100);
    let mut t =
        ActorCriticTraining::new(&mut env, variant, variant, small(learner), seed, Par::Seq)
            .unwrap();
    t.run(&mut env, steps, |_| {}).unwrap();
    let log = format!("{:?}", t.episodes());
    (
        t.policy_bytes(crate::support::provenance("point-mass", "test"), None)
            .unwrap(),
        log,
    )
}

/// Greedy return through the runtime over 200 evaluation episodes.
fn greedy_return(policy: &[u8]) -> f64 {
    let p = Policy::from_bytes(policy).unwrap();
    evaluate(&mut PointMass::new(9), Some(&p), 200, 9)
        .unwrap()
        .ret
        .mean
}

#[test]
fn ddpg_and_td3_learn_a_point_mass() {
    // The reference points: doing nothing, and the best policy (full speed to 0, then stay).
    let mut env = PointMass::new(9);
    env.reset(Some(9));
    let (mut idle, mut best) = (0.0, 0.0);
    for _ in 0..200 {
        let x0 = env.x;
        for t in 1..=10 {
            idle -= f64::from(x0 * x0);
            let left = (x0.abs() - 0.25 * t as f32).max(0.0);
            best -= f64::from(left * left);
        }
        env.reset(None);
    }
    let (idle, best) = (idle / 200.0, best / 200.0);
    for learner in [Learner::Ddpg, Learner::Td3] {
        for variant in [Variant::NoPhase, Variant::Functioned { control_points: 4 }] {
            let (policy, _) = train_point_mass(learner, variant, 1, 3_000);
            let got = greedy_return(&policy);
            eprintln!("{learner:?} {variant:?}: {got:.3} (idle {idle:.3}, best {best:.3})");
            // Most of the way from doing nothing to the best policy.
            assert!(
                got > idle + 0.8 * (best - idle),
                "{learner:?} {variant:?}: {got} (idle {idle}, best {best})"
            );
        }
    }
}

#[test]
fn identical_runs_are_bit_identical() {
    for learner in [Learner::Ddpg, Learner::Td3] {
        let a = train_point_mass(learner, Variant::InputPhase, 3, 800);
        let b = train_point_mass(learner, Variant::InputPhase, 3, 800);
        assert_eq!(a, b, "{learner:?}");
        let c = train_point_mass(learner, Variant::InputPhase, 4, 800);
        assert_ne!(a.0, c.0, "{learner:?}: another seed, the same policy");
    }
}

/// The fine-tuning start: every control point holds the plain weights, so the `phase` actor
/// and critics compute the plain ones at every phase (to f32 rounding of the spline's mix).
#[test]
fn fine_tune_start_equals_the_plain_networks_at_every_phase() {
    for learner in [Learner::Ddpg, Learner::Td3] {
        let mut config = small(learner).nets;
        config.hidden = [24, 16];
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(2);
        let np = Ddpg::new(Variant::NoPhase, Variant::NoPhase, 5, 2, config, &mut rng).unwrap();
        let phase = np.to_phase(4, config).unwrap();
        let n = 400;
        let obs: Vec<f32> = (0..n * 5)
            .map(|i| ((i * 37) % 23) as f32 / 11.5 - 1.0)
            .collect();
        let actions: Vec<f32> = (0..n * 2)
            .map(|i| ((i * 13) % 17) as f32 / 8.5 - 1.0)
            .collect();
        // Phases across several cycles, both signs, and every knot.
        let phases: Vec<f32> = (0..n)
            .map(|i| (i as f32 - 100.0) * std::f32::consts::TAU / 97.0)
            .collect();
        let mut c1 = Default::default();
        let mut c2 = Default::default();
        let a = np
            .actor()
            .forward(&obs, &phases, n, &mut c1, Par::Seq)
            .unwrap()
            .to_vec();
        let b = phase
            .actor()
            .forward(&obs, &phases, n, &mut c2, Par::Seq)
            .unwrap()
            .to_vec();
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{learner:?} actor: {worst}");
        let qa = np.q_values(&obs, &actions, &phases).unwrap();
        let qb = phase.q_values(&obs, &actions, &phases).unwrap();
        let worst = qa
            .iter()
            .zip(&qb)
            .map(|(x, y)| (x - y).abs() / x.abs().max(1.0))
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{learner:?} critic: {worst}");
        assert_eq!(
            phase.actor().variant(),
            Variant::Functioned { control_points: 4 }
        );
        // Only a plain agent replicates.
        assert!(phase.to_phase(4, config).is_err());
    }
}

/// The whole fine-tune protocol on Hopper, shrunk: np, thresholds from its motion (stored in the
/// policy), the switch, the phase part. Twice with the same seed, on one thread and on two: the
/// same bytes and log.
#[test]
fn hopper_fine_tune_runs_are_deterministic_and_carry_their_estimator() {
    let spec = |seed, threads| {
        let mut config = small(Learner::Ddpg);
        config.learning_starts = 100;
        LocomotionSpec {
            body: Body::Hopper,
            variant: Variant::Functioned { control_points: 4 },
            critic_variant: None,
            protocol: Protocol::FineTune,
            short_steps: 500,
            seed,
            estimator: None,
            config,
            threads,
            eval: None,
        }
    };
    let a = locomotion::train(&spec(5, 1), None, |_| {}, |_| {}).unwrap();
    let b = locomotion::train(&spec(5, 2), None, |_| {}, |_| {}).unwrap();
    assert_eq!(a.policy, b.policy);
    assert_eq!(a.episodes, b.episodes);
    // Episodes end on both sides of the switch at 350 steps, none after the 500th.
    let last = a.episodes.last().unwrap().env_step;
    assert!(last > 350 && last <= 500, "{last}");
    let est = a.estimator.expect("fine-tuning derives an estimator");
    assert_eq!(
        (est.height_index, est.velocity_index, est.phases),
        (0, 6, 8)
    );
    assert!(est.low < est.high);
    let policy = Policy::from_bytes(&a.policy).unwrap();
    assert_eq!(policy.estimator().unwrap().map(|e| *e.spec()), Some(est));
    // The exported actor acts on Hopper through the runtime, phase from its own estimator.
    let mut ws = Box::new(Workspace::<64>::new());
    let mut env = phaserl_trainer::envs::Locomotion::new(Body::Hopper, 1, None).unwrap();
    let mut e = policy.estimator().unwrap().unwrap();
    let phase = e.phase(env.observation()).unwrap();
    let d = policy.act(&mut *ws, env.observation(), phase).unwrap();
    let Action::Continuous(a) = d.action else {
        panic!("an actor acts continuously")
    };
    assert_eq!(a.len(), 3);
    let s = env.step(Action::Continuous(a));
    assert!(s.reward.is_finite());
    // S and L need thresholds for the variants that read the phase.
    let mut s = spec(5, 1);
    s.protocol = Protocol::Short;
    assert!(locomotion::train(&s, None, |_| {}, |_| {}).is_err());
}

/// A run resumed from any of its checkpoints (one copied away part-way, as a killed run would
/// leave it) ends with the same policy, log and evaluations as the run that never stopped: DDPG
/// and TD3, `np`, `ip` and `phase`, and fine-tuning across its switch; resumed at two threads.
#[test]
fn runs_resumed_from_a_checkpoint_end_with_the_same_bytes() {
    let estimator = phaserl_export::EstimatorSpec {
        height_index: 0,
        velocity_index: 6,
        phases: 8,
        low: 1.1,
        high: 1.3,
    };
    let base = std::env::temp_dir().join(format!("phaserl-ac-resume-{}", std::process::id()));
    let cases = [
        (Learner::Ddpg, Variant::NoPhase, Protocol::Short),
        (Learner::Ddpg, Variant::InputPhase, Protocol::Short),
        (
            Learner::Td3,
            Variant::Functioned { control_points: 4 },
            Protocol::Short,
        ),
        (Learner::Td3, Variant::NoPhase, Protocol::Short),
        (
            Learner::Ddpg,
            Variant::Functioned { control_points: 4 },
            Protocol::FineTune,
        ),
    ];
    for (learner, variant, protocol) in cases {
        let mut config = small(learner);
        config.learning_starts = 100;
        let spec = LocomotionSpec {
            body: Body::Hopper,
            variant,
            critic_variant: None,
            protocol,
            short_steps: 600,
            seed: 3,
            estimator: Some(estimator),
            config,
            threads: 1,
            eval: Some(PeriodicEval {
                every: 150,
                episodes: 2,
                seed: 9,
            }),
        };
        let name = format!("{}-{}-{}", learner.name(), variant.name(), protocol.name());
        let (whole, part) = (
            base.join(format!("{name}-whole")),
            base.join(format!("{name}-part")),
        );
        let _ = std::fs::remove_dir_all(&whole);
        std::fs::create_dir_all(&part).unwrap();
        let ck = |dir| Checkpointing {
            dir,
            every: 100,
            resume: true,
        };
        // Keep the checkpoint of step 300 (FT switches at 420) as an interruption would.
        let mut kept = false;
        let a = locomotion::train(
            &spec,
            Some(ck(&whole)),
            |e| {
                if !kept && e.env_step > 300 {
                    std::fs::copy(whole.join("checkpoint.bin"), part.join("checkpoint.bin"))
                        .unwrap();
                    kept = true;
                }
            },
            |_| {},
        )
        .unwrap();
        assert!(kept, "{name}: an episode ended after step 300");
        let resumed = LocomotionSpec {
            threads: 2,
            ..spec.clone()
        };
        let b = locomotion::train(&resumed, Some(ck(&part)), |_| {}, |_| {}).unwrap();
        assert_eq!(b.resumed_at, Some(300), "{name}");
        assert!(a.policy == b.policy, "{name}: the policies differ");
        assert_eq!(a.episodes, b.episodes, "{name}: episodes");
        assert_eq!(a.evals, b.evals, "{name}: evaluations");
        assert_eq!(
            a.evals.len(),
            4,
            "{name}: evaluations at 150, 300, 450, 600"
        );
        for f in ["log.csv", "eval.csv"] {
            assert_eq!(
                std::fs::read(whole.join(f)).unwrap(),
                std::fs::read(part.join(f)).unwrap(),
                "{name}: {f} as it grew"
            );
        }
        // A spec that differs in one setting does not take the checkpoint.
        let other = LocomotionSpec {
            seed: 4,
            ..spec.clone()
        };
        let e = locomotion::train(&other, Some(ck(&part)), |_| {}, |_| {}).unwrap_err();
        assert!(e.to_string().contains("another run"), "{name}: {e}");
    }
    let _ = std::fs::remove_dir_all(&base);
}
