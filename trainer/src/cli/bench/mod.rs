//! `phaserl bench`: what the trainer's work costs, one benchmark per module: the DDPG update
//! against faer's GEMM rate (`update`), DQN and DRQN training on Freeway (`grid_train`), DDPG
//! and TD3 training on MuJoCo (`actor_critic_train`), phase tables against the exact spline
//! (`phase_table`), and 16- and 8-bit weights against f32 (`quantization`). This module holds
//! the flags and the harness they share: random batches, the median over timed rounds, and
//! output as a table or JSON lines.

use std::time::Instant;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::Result;
use crate::algos::replay::Batch;

mod actor_critic_train;
mod grid_train;
mod phase_table;
mod quantization;
mod update;

/// What `phaserl bench` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchWhat {
    /// One DDPG update (actor 400-300 and critic), against faer's GEMM rate.
    Update,
    /// DQN training on Freeway On-Ramp: environment steps per second with learning.
    DqnTrain,
    /// DRQN training on Freeway On-Ramp: environment steps per second with learning.
    DrqnTrain,
    /// Precomputed phase tables against the exact spline on a Hopper-sized phase actor:
    /// bytes, time per action and the largest action error over 10,000 phases.
    PhaseTable,
    /// DDPG and TD3 training on hopper-v5 (or --env walker2d-v5): environment steps per
    /// second with learning, every variant, after the 1,000 random warm-up steps.
    DdpgTrain,
    /// f16 and i8 weights against f32 on a trained policy (--policy) over the steps of a log it
    /// recorded (--log): bytes, time per action, output and action errors, greedy agreement.
    Quantization,
}

/// Flags of `phaserl bench`.
#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// The benchmark.
    #[arg(long, value_enum, default_value = "update")]
    what: BenchWhat,
    /// dqn-train, drqn-train and ddpg-train: environment steps per timed run.
    #[arg(long, default_value_t = 20_000)]
    steps: u64,
    /// Batch sizes.
    #[arg(long, value_delimiter = ',', default_value = "64,256")]
    batch: Vec<usize>,
    /// Thread counts (update and ddpg-train: 2 runs the passes side by side on a helper thread).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    threads: Vec<usize>,
    /// Observation width (Hopper: 11).
    #[arg(long, default_value_t = 11)]
    obs: usize,
    /// Action width (Hopper: 3).
    #[arg(long, default_value_t = 3)]
    act: usize,
    /// Updates per timing round; every round starts from freshly initialised networks, so all
    /// rounds (and `bench/peers/ddpg_update_torch.py`, which does the same) time the same work.
    #[arg(long, default_value_t = 100)]
    updates: usize,
    /// Timing rounds per measurement, after one discarded warm-up round; the median is reported.
    #[arg(long, default_value_t = 5)]
    rounds: usize,
    /// ddpg-train: the task (hopper-v5 or walker2d-v5).
    #[arg(long, default_value = "hopper-v5")]
    env: String,
    /// ddpg-train: only these learners and variants (names as `train` takes them; default
    /// all), so one row can be timed between a peer's runs.
    #[arg(long, value_delimiter = ',')]
    only: Vec<String>,
    /// quantization: the trained f32 policy.
    #[arg(long)]
    policy: Option<std::path::PathBuf>,
    /// quantization: an episode log the policy recorded (`eval --record`).
    #[arg(long)]
    log: Option<std::path::PathBuf>,
    /// quantization: further exports of the same policy to measure beside the re-encodings
    /// (an integer export, `export --activations i8`), one row each.
    #[arg(long = "with", value_name = "FILE")]
    with: Vec<std::path::PathBuf>,
    /// Print one JSON line per measurement instead of a table.
    #[arg(long)]
    json: bool,
}

/// A batch of `n` uniformly random transitions (seeded), for timing updates.
fn random_batch(n: usize, obs: usize, act: usize, seed: u64) -> Batch {
    let mut r = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut v = |len: usize, lo: f32, hi: f32| {
        (0..len)
            .map(|_| r.random_range(lo..hi))
            .collect::<Vec<f32>>()
    };
    Batch {
        obs: v(n * obs, -1.0, 1.0),
        actions: v(n * act, -1.0, 1.0),
        rewards: v(n, -1.0, 1.0),
        next_obs: v(n * obs, -1.0, 1.0),
        done: vec![0.0; n],
        phases: v(n, 0.0, std::f32::consts::TAU),
        next_phases: v(n, 0.0, std::f32::consts::TAU),
    }
}

/// Prints `row` as one JSON line, or as text by `text`.
fn emit<T: Serialize>(json: bool, row: &T, text: impl FnOnce()) -> Result<()> {
    if json {
        let line = serde_json::to_string(row)?;
        outln!("{line}");
    } else {
        text();
    }
    Ok(())
}

/// Median over `rounds` timed rounds (after one discarded warm-up round) of `calls` calls per
/// second of the closure `round` returns; `setup` builds a fresh state for every round.
fn median_rate<S>(
    rounds: usize,
    calls: usize,
    mut setup: impl FnMut() -> Result<S>,
    mut call: impl FnMut(&mut S) -> Result<()>,
) -> Result<f64> {
    let mut rates = Vec::new();
    for r in 0..=rounds.max(1) {
        let mut state = setup()?;
        let start = Instant::now();
        for _ in 0..calls {
            call(&mut state)?;
        }
        if r > 0 {
            rates.push(calls as f64 / start.elapsed().as_secs_f64());
        }
    }
    rates.sort_by(f64::total_cmp);
    Ok(rates[rates.len() / 2])
}

/// One training-speed measurement (`dqn-train`, `drqn-train`, `ddpg-train`).
#[derive(Debug, Serialize)]
struct TrainRow {
    algorithm: &'static str,
    variant: &'static str,
    env: String,
    steps: u64,
    updates_per_step: u32,
    threads: usize,
    steps_per_s: f64,
}

/// Runs the benchmark and prints a table (or JSON lines).
pub fn run(a: BenchArgs) -> Result<()> {
    match a.what {
        BenchWhat::Update => update::run(&a),
        BenchWhat::DqnTrain => grid_train::run(&a, false),
        BenchWhat::DrqnTrain => grid_train::run(&a, true),
        BenchWhat::PhaseTable => phase_table::run(&a),
        BenchWhat::DdpgTrain => actor_critic_train::run(&a),
        BenchWhat::Quantization => quantization::run(&a),
    }
}
