//! DRQN: sequence sampling from episodic replay, learning a task that needs memory, and the
//! trained agent acting exactly as its exported policy does on the runtime.

use phaserl_export::{Head, Variant};
use phaserl_runtime::{Action, Policy, RecurrentState, Workspace};
use phaserl_trainer::algos::dqn::{self, DqnConfig, DqnTraining, QAgent};
use phaserl_trainer::algos::drqn::{Drqn, SequenceConfig};
use phaserl_trainer::algos::replay::{ReplayBuffer, SequenceBatch, Transition};
use phaserl_trainer::envs::{ActionSpace, Environment, Step};
use phaserl_trainer::files::policy_file::PolicyMeta;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

/// Pushes episodes of the given lengths; step `s` of episode `e` has observation `[e, s]`,
/// next observation `[e, s + 1]`, reward `100 e + s`. The last step of each episode
/// terminates (even episodes) or is truncated (odd ones).
fn fill(buffer: &mut ReplayBuffer, lengths: &[usize]) {
    for (e, &len) in lengths.iter().enumerate() {
        for s in 0..len {
            let (ef, sf) = (e as f32, s as f32);
            let last = s + 1 == len;
            buffer.push(Transition {
                obs: &[ef, sf],
                phase: sf,
                action: &[ef],
                reward: 100.0 * ef + sf,
                next_obs: &[ef, sf + 1.0],
                next_phase: sf + 1.0,
                terminated: last && e % 2 == 0,
                truncated: last && e % 2 == 1,
            });
        }
    }
}

#[test]
fn sequences_are_consecutive_steps_of_one_episode() {
    let lengths = [3, 9, 1, 6, 12, 2, 7, 5];
    let total: usize = lengths.iter().sum();
    // Capacity below the total: the ring has overwritten the first episodes' steps.
    let capacity = 30;
    let mut buffer = ReplayBuffer::new(capacity, 2, 1);
    fill(&mut buffer, &lengths);
    let held: std::collections::BTreeSet<(usize, usize)> = lengths
        .iter()
        .enumerate()
        .flat_map(|(e, &len)| (0..len).map(move |s| (e, s)))
        .skip(total - capacity)
        .collect();
    let (n, steps) = (3000, 5);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
    let mut batch = SequenceBatch::default();
    buffer.sample_sequences(&mut rng, n, steps, &mut batch);
    assert_eq!((batch.sequences, batch.steps), (n, steps));
    assert_eq!(batch.obs.len(), steps + 1);
    let mut starts = std::collections::BTreeSet::new();
    for i in 0..n {
        let (e, s0) = (
            batch.obs[0][2 * i] as usize,
            batch.obs[0][2 * i + 1] as usize,
        );
        assert!(held.contains(&(e, s0)), "({e}, {s0}) is not held");
        starts.insert((e, s0));
        // Real steps are a prefix, running to `steps`, the episode's end or the newest step.
        let real = (0..steps).take_while(|&t| batch.mask[t][i] == 1.0).count();
        let newest = (lengths.len() - 1, lengths[lengths.len() - 1] - 1);
        let expected = steps.min(lengths[e] - s0).min(if e == newest.0 {
            newest.1 - s0 + 1
        } else {
            steps
        });
        assert_eq!(real, expected, "sequence from ({e}, {s0})");
        for t in 0..steps {
            if t < real {
                let s = s0 + t;
                assert_eq!(batch.obs[t][2 * i..2 * i + 2], [e as f32, s as f32]);
                assert_eq!(
                    batch.obs[t + 1][2 * i..2 * i + 2],
                    [e as f32, s as f32 + 1.0]
                );
                assert_eq!(batch.phases[t][i], s as f32);
                assert_eq!(batch.phases[t + 1][i], s as f32 + 1.0);
                assert_eq!(batch.actions[t][i], e as f32);
                assert_eq!(batch.rewards[t][i], 100.0 * e as f32 + s as f32);
                let terminal = s + 1 == lengths[e] && e % 2 == 0;
                assert_eq!(batch.done[t][i], if terminal { 1.0 } else { 0.0 });
            } else {
                assert_eq!(batch.mask[t][i], 0.0);
                assert_eq!(batch.rewards[t][i], 0.0, "padding is zero");
            }
        }
    }
    assert_eq!(starts, held, "every held step starts some sequence");
}

#[test]
fn an_empty_buffer_samples_nothing() {
    let buffer = ReplayBuffer::new(10, 2, 1);
    let mut batch = SequenceBatch::default();
    buffer.sample_sequences(&mut Xoshiro256PlusPlus::seed_from_u64(1), 4, 3, &mut batch);
    assert_eq!(batch.sequences, 0);
}

/// A cue shown at the first step only, then two blank steps; at the fourth step the action
/// matching the cue pays 1. Only a network with memory can do better than guessing.
struct Cue {
    t: u32,
    cue: usize,
    rng: Xoshiro256PlusPlus,
    obs: [f32; 3],
}

impl Cue {
    fn new(seed: u64) -> Self {
        let mut c = Cue {
            t: 0,
            cue: 0,
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            obs: [0.0; 3],
        };
        c.reset(None);
        c
    }
}

impl Environment for Cue {
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(2)
    }
    fn reset(&mut self, seed: Option<u64>) {
        if let Some(s) = seed {
            self.rng = Xoshiro256PlusPlus::seed_from_u64(s);
        }
        self.t = 0;
        self.cue = self.rng.random_range(0..2);
        self.obs = [0.0; 3];
        self.obs[self.cue] = 1.0;
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn phase(&self) -> f32 {
        0.0
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        self.t += 1;
        if self.t == 4 {
            let right = matches!(action, Action::Discrete(a) if a == self.cue);
            return Step {
                reward: if right { 1.0 } else { 0.0 },
                terminated: true,
                truncated: false,
            };
        }
        // Blank steps say "wait"; the decision step shows nothing at all.
        self.obs = if self.t < 3 {
            [0.0, 0.0, 1.0]
        } else {
            [0.0; 3]
        };
        Step {
            reward: 0.0,
            terminated: false,
            truncated: false,
        }
    }
}

fn small(steps: u64) -> DqnConfig {
    DqnConfig {
        steps,
        hidden: vec![16],
        lr: 3e-3,
        learning_starts: 200,
        epsilon_decay: steps / 2,
        target_period: 100,
        ..DqnConfig::drqn()
    }
}

fn meta() -> PolicyMeta<'static> {
    PolicyMeta {
        head: Head::QValues,
        action_bounds: None,
        estimator: None,
        provenance: crate::support::provenance("cue", "drqn"),
    }
}

/// Greedy reward rate through the runtime over `episodes` cue episodes, and the share of the
/// more frequent cue (the best any memoryless policy can do on exactly these episodes).
fn cue_accuracy(bytes: &[u8], episodes: usize) -> (f32, f32) {
    let policy = Policy::from_bytes(bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    let mut state = RecurrentState::<32>::new();
    let mut env = Cue::new(99);
    let (mut got, mut cues) = (0.0, [0usize; 2]);
    for _ in 0..episodes {
        env.reset(None);
        state.reset();
        cues[env.cue] += 1;
        loop {
            let d = if policy.is_recurrent() {
                policy.step(&mut ws, &mut state, env.observation(), 0.0)
            } else {
                policy.act(&mut ws, env.observation(), 0.0)
            };
            let s = env.step(d.unwrap().action);
            got += s.reward;
            if s.terminated {
                break;
            }
        }
    }
    let n = episodes as f32;
    (got / n, cues[0].max(cues[1]) as f32 / n)
}

#[test]
fn drqn_remembers_what_a_feed_forward_network_cannot() {
    let episodes = 400;
    let mut env = Cue::new(1);
    let mut training = DqnTraining::with_agent(&mut env, 5, |obs, actions, rng| {
        Drqn::new(
            Variant::NoPhase,
            obs,
            actions,
            small(6000),
            SequenceConfig::default(),
            rng,
        )
    })
    .unwrap();
    training.run(&mut env, u64::MAX, |_| {}).unwrap();
    let drqn = training.agent().policy_bytes(&meta()).unwrap();
    let (recurrent, _) = cue_accuracy(&drqn, episodes);
    assert!(recurrent >= 0.95, "DRQN: {recurrent}");

    let mut env = Cue::new(1);
    let dqn = dqn::train(&mut env, Variant::NoPhase, small(6000), 5, |_| {}).unwrap();
    let (feed_forward, best_guess) = cue_accuracy(&dqn.policy_bytes(&meta()).unwrap(), episodes);
    eprintln!("cue task: DRQN {recurrent}, DQN {feed_forward}, best memoryless {best_guess}");
    assert!(
        feed_forward <= best_guess + 1e-6,
        "a memoryless policy cannot beat always guessing the commoner cue: {feed_forward} > {best_guess}"
    );
}

#[test]
fn a_trained_agent_acts_as_its_exported_policy() {
    // Phase-DRQN on the grid, after some learning: the trainer's step-by-step acting (which
    // training uses for exploration) and the runtime on the exported bytes agree at every step.
    use phaserl_trainer::experiments::run::EnvSpec;
    let spec = EnvSpec::Wind {
        p_wind: 0.6,
        directions: 8,
    };
    let mut env = spec.build(None, 3, 1).unwrap();
    let config = DqnConfig {
        steps: 3000,
        ..DqnConfig::drqn()
    };
    let mut training = DqnTraining::with_agent(&mut env, 3, |obs, actions, rng| {
        Drqn::new(
            Variant::Functioned { control_points: 4 },
            obs,
            actions,
            config,
            SequenceConfig::default(),
            rng,
        )
    })
    .unwrap();
    training.run(&mut env, u64::MAX, |_| {}).unwrap();
    let mut agent = training.agent().clone();
    let bytes = agent.policy_bytes(&meta()).unwrap();
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<64>::new();
    let mut state = RecurrentState::<32>::new();
    let mut env = spec.build(Some((5, 0)), 11, 1).unwrap();
    let mut steps = 0;
    for episode in 0..5 {
        env.reset(if episode == 0 { Some(11) } else { None });
        agent.begin_episode();
        state.reset();
        for _ in 0..200 {
            let ours = agent.greedy(env.observation(), env.phase()).unwrap();
            let device = policy
                .step(&mut ws, &mut state, env.observation(), env.phase())
                .unwrap()
                .action;
            assert_eq!(device, Action::Discrete(ours), "step {steps}");
            steps += 1;
            let s = env.step(device);
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    assert!(steps >= 50, "only {steps} steps compared");
}
