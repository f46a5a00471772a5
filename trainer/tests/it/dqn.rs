//! DQN: the epsilon schedule, target-network sync, learning on tiny known tasks (one that needs
//! the phase), and bit-identical runs.

use phaserl_export::Variant;
use phaserl_runtime::{Action, Policy, Workspace};
use phaserl_trainer::algos::dqn::{self, Dqn, DqnConfig, QAgent};
use phaserl_trainer::algos::drqn::SequenceConfig;
use phaserl_trainer::algos::replay::{ReplayBuffer, Transition};
use phaserl_trainer::envs::{ActionSpace, Environment, Step};
use phaserl_trainer::experiments::logs;
use phaserl_trainer::experiments::run::{self, EnvSpec, GridSpec};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use std::f32::consts::PI;

#[test]
fn epsilon_decays_linearly_then_stays() {
    let c = DqnConfig {
        epsilon_start: 1.0,
        epsilon_end: 0.1,
        epsilon_decay: 1000,
        ..DqnConfig::default()
    };
    assert_eq!(c.epsilon(0), 1.0);
    assert!((c.epsilon(500) - 0.55).abs() < 1e-6);
    assert!((c.epsilon(1000) - 0.1).abs() < 1e-6);
    assert!((c.epsilon(50_000) - 0.1).abs() < 1e-6);
}

#[test]
fn target_network_changes_only_on_sync() {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let config = DqnConfig {
        batch: 8,
        ..DqnConfig::default()
    };
    let mut agent = Dqn::new(
        Variant::Functioned { control_points: 4 },
        3,
        2,
        config,
        &mut rng,
    )
    .unwrap();
    let mut replay = ReplayBuffer::new(100, 3, 1);
    for i in 0..50 {
        let v = i as f32 / 50.0;
        replay.push(Transition {
            obs: &[v, 1.0 - v, 0.5],
            phase: v * 6.0,
            action: &[(i % 2) as f32],
            reward: v,
            next_obs: &[v, v, v],
            next_phase: v,
            terminated: i % 5 == 0,
            truncated: false,
        });
    }
    let before = agent.target_network().params().to_vec();
    assert_eq!(before, agent.network().params());
    for _ in 0..20 {
        agent.update(&replay, &mut rng).unwrap();
    }
    assert_eq!(
        agent.target_network().params(),
        &before[..],
        "the target moved between syncs"
    );
    assert_ne!(
        agent.network().params(),
        &before[..],
        "the online network did not learn"
    );
    agent.sync_target();
    assert_eq!(agent.target_network().params(), agent.network().params());
}

/// A corridor of `n` cells: left/right, -0.1 a step, +1 and the end at the right wall.
struct Corridor {
    n: usize,
    at: usize,
    obs: Vec<f32>,
}

impl Corridor {
    fn new(n: usize) -> Self {
        let mut c = Corridor {
            n,
            at: 0,
            obs: vec![0.0; n],
        };
        c.reset(None);
        c
    }
}

impl Environment for Corridor {
    fn observation_dim(&self) -> usize {
        self.n
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(2)
    }
    fn reset(&mut self, _seed: Option<u64>) {
        self.at = 0;
        self.obs.fill(0.0);
        self.obs[0] = 1.0;
    }
    fn observation(&self) -> &[f32] {
        &self.obs
    }
    fn phase(&self) -> f32 {
        0.0
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        let right = matches!(action, Action::Discrete(1));
        self.at = if right {
            (self.at + 1).min(self.n - 1)
        } else {
            self.at.saturating_sub(1)
        };
        self.obs.fill(0.0);
        self.obs[self.at] = 1.0;
        let done = self.at == self.n - 1;
        Step {
            reward: if done { 1.0 } else { -0.1 },
            terminated: done,
            truncated: false,
        }
    }
}

/// One state; the rewarded action is 0 in the first half of the cycle and 1 in the second. The
/// phase steps through the cycle, so only a network that uses it can do better than chance.
struct PhaseBandit {
    t: u32,
}

impl Environment for PhaseBandit {
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(2)
    }
    fn reset(&mut self, _seed: Option<u64>) {}
    fn observation(&self) -> &[f32] {
        &[1.0]
    }
    fn phase(&self) -> f32 {
        (self.t % 16) as f32 * PI / 8.0 + PI / 16.0
    }
    fn step(&mut self, action: Action<'_>) -> Step {
        let want = usize::from(self.phase() > PI);
        self.t += 1;
        let got = matches!(action, Action::Discrete(a) if a == want);
        Step {
            reward: if got { 1.0 } else { 0.0 },
            terminated: true,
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
        ..DqnConfig::default()
    }
}

fn export(agent: &Dqn) -> Vec<u8> {
    use phaserl_export::Head;
    use phaserl_trainer::files::policy_file::{PolicyMeta, encode};
    let meta = PolicyMeta {
        head: Head::QValues,
        action_bounds: None,
        estimator: None,
        provenance: crate::support::provenance("test", "dqn"),
    };
    encode(agent.network(), &meta).unwrap()
}

#[test]
fn dqn_learns_a_corridor() {
    let mut env = Corridor::new(6);
    let agent = dqn::train(&mut env, Variant::NoPhase, small(4000), 3, |_| {}).unwrap();
    let bytes = export(&agent);
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<32>::new();
    env.reset(None);
    let mut steps = 0;
    while steps < 20 {
        let a = policy.act(&mut ws, env.observation(), 0.0).unwrap().action;
        steps += 1;
        if env.step(a).terminated {
            break;
        }
    }
    assert_eq!(steps, 5, "the greedy policy walks straight to the goal");
}

/// Greedy reward rate of a trained bandit agent, through the runtime, over one cycle.
fn bandit_accuracy(variant: Variant) -> f32 {
    let mut env = PhaseBandit { t: 0 };
    let agent = dqn::train(&mut env, variant, small(3000), 5, |_| {}).unwrap();
    let bytes = export(&agent);
    let policy = Policy::from_bytes(&bytes).unwrap();
    let mut ws = Workspace::<32>::new();
    let mut got = 0.0;
    for _ in 0..64 {
        let a = policy
            .act(&mut ws, env.observation(), env.phase())
            .unwrap()
            .action;
        got += env.step(a).reward;
    }
    got / 64.0
}

#[test]
fn only_phase_aware_networks_solve_a_phase_bandit() {
    let np = bandit_accuracy(Variant::NoPhase);
    let phase = bandit_accuracy(Variant::Functioned { control_points: 4 });
    let ip = bandit_accuracy(Variant::InputSinCos);
    assert!(
        np <= 0.5 + 1e-6,
        "without the phase at most half can be right, got {np}"
    );
    assert!(phase >= 0.95, "phase network: {phase}");
    assert!(ip >= 0.95, "sin/cos input network: {ip}");
}

/// A wind run of `steps` steps, feed-forward DQN or (with `recurrent`) DRQN.
fn wind_run(
    variant: Variant,
    seed: u64,
    steps: u64,
    recurrent: Option<SequenceConfig>,
) -> GridSpec {
    let base = match recurrent {
        Some(_) => DqnConfig::drqn(),
        None => DqnConfig::default(),
    };
    GridSpec {
        env: EnvSpec::Wind {
            p_wind: 0.6,
            directions: 8,
        },
        variant,
        seed,
        dqn: DqnConfig { steps, ..base },
        recurrent,
        frames: if recurrent.is_some() { 1 } else { 3 },
    }
}

#[test]
fn identical_runs_give_identical_logs_and_policy_bytes() {
    identical_runs(wind_run(
        Variant::Functioned { control_points: 4 },
        7,
        3000,
        None,
    ));
}

#[test]
fn identical_drqn_runs_give_identical_logs_and_policy_bytes() {
    identical_runs(wind_run(
        Variant::Functioned { control_points: 4 },
        7,
        2000,
        Some(SequenceConfig::default()),
    ));
}

fn identical_runs(spec: GridSpec) {
    let a = run::train(&spec, |_| {}).unwrap();
    let b = run::train(&spec, |_| {}).unwrap();
    assert!(!a.episodes.is_empty());
    assert_eq!(
        logs::episodes_csv(&a.episodes),
        logs::episodes_csv(&b.episodes)
    );
    assert_eq!(a.policy, b.policy);
    let c = run::train(&GridSpec { seed: 8, ..spec }, |_| {}).unwrap();
    assert_ne!(
        a.policy, c.policy,
        "a different seed must give a different run"
    );
}

#[test]
fn resuming_from_a_checkpoint_equals_never_stopping() {
    resume_equals_whole(wind_run(Variant::InputSinCos, 3, 4000, None));
}

#[test]
fn resuming_a_drqn_run_equals_never_stopping() {
    // The acting hidden state at the checkpoint is mid-episode: it must be saved too.
    resume_equals_whole(wind_run(
        Variant::Functioned { control_points: 4 },
        3,
        4000,
        Some(SequenceConfig {
            length: 6,
            burn_in: 2,
        }),
    ));
}

fn resume_equals_whole(spec: GridSpec) {
    use phaserl_trainer::experiments::run::{Checkpointing, train_checkpointed};
    let whole = run::train(&spec, |_| {}).unwrap();
    // Stop after the first checkpoint (1,500 steps), as a killed process would, then resume.
    let dir = std::env::temp_dir().join(format!(
        "phaserl-resume-{}-{}",
        spec.algorithm(),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    let short = GridSpec {
        dqn: DqnConfig {
            steps: 1500,
            ..spec.dqn.clone()
        },
        ..spec.clone()
    };
    train_checkpointed(
        &short,
        Some(Checkpointing {
            dir: &dir,
            every: 1500,
            resume: false,
        }),
        |_| {},
    )
    .unwrap();
    // The short run's checkpoint belongs to another run (fewer steps): refused, not misused.
    let refused = train_checkpointed(
        &spec,
        Some(Checkpointing {
            dir: &dir,
            every: 1000,
            resume: true,
        }),
        |_| {},
    );
    assert!(matches!(
        refused,
        Err(phaserl_trainer::Error::Checkpoint(_))
    ));
    // A real interruption: a checkpoint at 2,000 of 4,000 steps, then resume.
    let _ = std::fs::remove_dir_all(&dir);
    let mut seen = 0;
    let first_half = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        train_checkpointed(
            &spec,
            Some(Checkpointing {
                dir: &dir,
                every: 2000,
                resume: false,
            }),
            |e| {
                seen += 1;
                if e.env_step > 2000 {
                    panic!("interrupted");
                }
            },
        )
    }));
    assert!(first_half.is_err(), "the run was meant to be interrupted");
    assert!(seen > 0);
    let resumed = train_checkpointed(
        &spec,
        Some(Checkpointing {
            dir: &dir,
            every: 2000,
            resume: true,
        }),
        |_| {},
    )
    .unwrap();
    assert_eq!(
        logs::episodes_csv(&resumed.episodes),
        logs::episodes_csv(&whole.episodes)
    );
    assert_eq!(resumed.policy, whole.policy, "resumed policy bytes differ");
    assert_eq!(resumed.resumed_at, Some(2000));
}
