//! The `phaserl` command line: every command, its flags and its output formats.

use std::ffi::OsString;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use phaserl_export::{Activation, Head, LayerLayout, LayerSpec, PolicyFile, Provenance, Variant};
use phaserl_runtime::{Action, Observation, Policy, SliceWorkspace};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::nn::{Mlp, RecurrentNet};
use crate::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use crate::{Error, Result};

/// `print!` for command output, through [`write_out`].
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_out(format_args!($($t)*)) };
}

/// `println!` for command output, through [`write_out`].
macro_rules! outln {
    () => { $crate::cli::write_out(format_args!("\n")) };
    ($($t:tt)*) => { $crate::cli::write_out(format_args!("{}\n", format_args!($($t)*))) };
}
pub(crate) use outln;

#[derive(Parser, Debug)]
#[command(
    name = "phaserl",
    version,
    about = "Train, export, inspect and run phase-functioned policies",
    args_override_self = true,
    after_help = "Any command takes --config FILE.toml: each key = value becomes --key value (true adds a bare --key), placed before the command line's own flags, which therefore win."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Write a randomly initialised policy (a dry run for firmware before any training).
    Init(InitArgs),
    /// Summarise a policy file; --json prints everything, weights included.
    Inspect(InspectArgs),
    /// Run a policy through the runtime on one observation and phase.
    Act(ActArgs),
    /// Train a policy on a task and export it to OUT/policy.phrl, with a CSV log of every episode.
    Train(Box<TrainArgs>),
    /// Evaluate a policy greedily through the runtime (or a uniformly random policy).
    Eval(EvalArgs),
    /// Train and evaluate every cell of one of the paper's tables; write the table and curves.
    Reproduce(ReproduceArgs),
    /// The main job: train `phase` and `ip` DQN on Freeway briefly and compare them through the
    /// runtime.
    Demo(DemoArgs),
    /// Measure the trainer's DDPG update throughput against faer's GEMM rate on the same shapes.
    Bench(crate::bench::BenchArgs),
    /// Re-run the runtime over an episode log (from eval or act --record) and report the first
    /// step whose outputs or action differ bit for bit; exit 0 only on a perfect match.
    Replay(ReplayArgs),
    /// What a policy costs a device: flash bytes, the RAM the runtime needs for it, and the
    /// stack depth of one action.
    Footprint(FootprintArgs),
    /// Step a MuJoCo task from a given state through the actions in a CSV file and print one
    /// JSON line per step (obs, reward, terminated), to compare against another simulator.
    Rollout(RolloutArgs),
    /// Re-export a `phase` policy as a precomputed phase table (N weight sets around the cycle,
    /// served by nearest sample or linear interpolation).
    Export(ExportArgs),
}

#[derive(clap::Args, Debug)]
struct RolloutArgs {
    /// The task: hopper-v5 or walker2d-v5.
    #[arg(long, value_enum)]
    env: EnvArg,
    /// Start positions, every qpos entry, comma-separated (with --qvel); default: the task's
    /// own reset with --seed.
    #[arg(long, allow_hyphen_values = true, requires = "qvel")]
    qpos: Option<String>,
    /// Start velocities, every qvel entry, comma-separated (with --qpos).
    #[arg(long, allow_hyphen_values = true, requires = "qpos")]
    qvel: Option<String>,
    /// CSV file with one action per line (comma-separated; blank lines and lines starting with
    /// # are skipped). Stepping goes on past termination, as an unwrapped Gymnasium env does.
    #[arg(long)]
    actions: PathBuf,
    /// Seed of the reset when no start state is given.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum InterpArg {
    /// The nearest sample's weights: a plain network's cost per action.
    Nearest,
    /// Linear interpolation between the two samples around the phase.
    Linear,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum WeightsArg {
    /// IEEE binary32, 4 bytes a weight.
    F32,
    /// IEEE binary16, 2 bytes a weight.
    F16,
    /// A signed byte a weight, with one f32 scale per output row.
    I8,
}

#[derive(clap::Args, Debug)]
struct ExportArgs {
    /// The policy file (a `phase` policy for `--table`).
    policy: PathBuf,
    /// Weight sets to sample around the cycle: a precomputed phase table.
    #[arg(long, value_name = "N", required_unless_present = "weights")]
    table: Option<usize>,
    /// How a phase between samples is served.
    #[arg(long, value_enum, default_value = "linear", requires = "table")]
    interp: InterpArg,
    /// How to store the weights (default: as the input does). f16 and i8 files are format
    /// version 4.
    #[arg(long, value_enum)]
    weights: Option<WeightsArg>,
    /// Where to write the table policy (atomically).
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct FootprintArgs {
    /// The policy file.
    policy: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct ReplayArgs {
    /// The episode log.
    log: PathBuf,
    /// The policy file that made it.
    #[arg(long)]
    policy: PathBuf,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum VariantArg {
    Np,
    Ip,
    IpSincos,
    Phase,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum HeadArg {
    /// Discrete Q-values; the action is the argmax.
    Q,
    /// A continuous actor with tanh outputs scaled to the action bounds.
    Actor,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ActivationArg {
    Linear,
    Relu,
    Tanh,
}

impl From<ActivationArg> for Activation {
    fn from(a: ActivationArg) -> Self {
        match a {
            ActivationArg::Linear => Activation::Linear,
            ActivationArg::Relu => Activation::Relu,
            ActivationArg::Tanh => Activation::Tanh,
        }
    }
}

/// Replaces `--config FILE` by the flags the TOML file holds: `key = value` becomes
/// `--key value`, `key = true` a bare `--key` (false leaves it out), arrays join with commas.
/// They go right after the command name, so flags written on the command line override them.
fn expand_config(args: Vec<OsString>) -> Result<Vec<OsString>> {
    let Some(at) = args.iter().position(|a| a == "--config") else {
        return Ok(args);
    };
    let path = args
        .get(at + 1)
        .ok_or_else(|| Error::Usage("--config needs a file".into()))?;
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_string_lossy().into_owned(),
        source,
    })?;
    let table: toml::Table = text
        .parse()
        .map_err(|e| Error::Usage(format!("{}: {e}", path.to_string_lossy())))?;
    let scalar = |v: &toml::Value| match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        _ => None,
    };
    let mut flags = Vec::new();
    for (key, value) in &table {
        let flag = OsString::from(format!("--{}", key.replace('_', "-")));
        match value {
            toml::Value::Boolean(true) => flags.push(flag),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                let parts: Option<Vec<String>> = items.iter().map(scalar).collect();
                let joined = parts.ok_or_else(|| {
                    Error::Usage(format!(
                        "config key {key}: arrays of strings or numbers only"
                    ))
                })?;
                flags.extend([flag, OsString::from(joined.join(","))]);
            }
            v => {
                let s = scalar(v)
                    .ok_or_else(|| Error::Usage(format!("config key {key}: unsupported value")))?;
                flags.extend([flag, OsString::from(s)]);
            }
        }
    }
    let mut out: Vec<OsString> = args[..at].to_vec();
    out.extend(args[at + 2..].iter().cloned());
    // After the program name and the command.
    let split = 2.min(out.len());
    out.splice(split..split, flags);
    Ok(out)
}

/// A grid cell written `x,y`.
fn parse_cell(s: &str) -> std::result::Result<(i32, i32), String> {
    let (x, y) = s
        .split_once(',')
        .ok_or_else(|| format!("expected x,y, got {s:?}"))?;
    let int = |v: &str| v.trim().parse::<i32>().map_err(|e| format!("{v:?}: {e}"));
    Ok((int(x)?, int(y)?))
}

/// The phase variant a command-line choice and `k` stand for.
fn variant_of(v: VariantArg, k: usize) -> Result<Variant> {
    Ok(match v {
        VariantArg::Np => Variant::NoPhase,
        VariantArg::Ip => Variant::InputPhase,
        VariantArg::IpSincos => Variant::InputSinCos,
        VariantArg::Phase => {
            let control_points = u16::try_from(k)
                .ok()
                .filter(|k| (4..=phaserl_export::MAX_CONTROL_POINTS).contains(k))
                .ok_or_else(|| Error::Usage(format!("--k must be between 4 and 64, not {k}")))?;
            Variant::Functioned { control_points }
        }
    })
}

#[derive(clap::Args, Debug)]
struct InitArgs {
    /// Layer widths: observation, hidden..., output (e.g. 30,8,8,5).
    #[arg(long, value_delimiter = ',', required = true)]
    arch: Vec<usize>,
    /// How the phase enters the network.
    #[arg(long, value_enum, default_value = "phase")]
    variant: VariantArg,
    /// Control points of a `phase` network.
    #[arg(long, default_value_t = 4)]
    k: usize,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// What the outputs mean.
    #[arg(long, value_enum, default_value = "q")]
    head: HeadArg,
    /// Activation of the hidden layers.
    #[arg(long, value_enum, default_value = "relu")]
    hidden_activation: ActivationArg,
    /// Action bounds of an actor (one value for every action dimension).
    #[arg(long, default_value_t = -1.0, allow_hyphen_values = true)]
    action_low: f32,
    /// Upper action bound of an actor.
    #[arg(long, default_value_t = 1.0, allow_hyphen_values = true)]
    action_high: f32,
    /// A phase estimator for the device, `HEIGHT,VELOCITY,N,LOW,HIGH`: the observation entries
    /// of height and vertical velocity, the number of phases and the two height thresholds.
    #[arg(long, value_name = "H,V,N,LOW,HIGH")]
    estimator: Option<String>,
    /// Make the first hidden layer a GRU (a recurrent policy, as Phase-DRQN's).
    #[arg(long)]
    recurrent: bool,
    /// Where to write the policy.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum EnvArg {
    /// Freeway On-Ramp (cyclic reward); see --setting.
    Freeway,
    /// Flying with Wind (cyclic dynamics); see --p-wind and --directions.
    Wind,
    /// Gymnasium's Hopper-v5 on MuJoCo 3.17.0 (11 observations, 3 actions).
    #[value(name = "hopper-v5")]
    HopperV5,
    /// Gymnasium's Walker2d-v5 on MuJoCo 3.17.0 (17 observations, 6 actions).
    #[value(name = "walker2d-v5")]
    Walker2dV5,
}

impl EnvArg {
    /// The MuJoCo body, for the locomotion tasks.
    fn body(self) -> Option<crate::envs::Body> {
        match self {
            EnvArg::HopperV5 => Some(crate::envs::Body::Hopper),
            EnvArg::Walker2dV5 => Some(crate::envs::Body::Walker2d),
            EnvArg::Freeway | EnvArg::Wind => None,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum AlgoArg {
    /// DQN (Mnih et al. 2015) on the current and two previous frames.
    Dqn,
    /// DRQN (Hausknecht and Stone 2015): a GRU first hidden layer, the current frame only.
    Drqn,
    /// DDPG (Lillicrap et al. 2015), as the paper ran it: the MuJoCo tasks.
    Ddpg,
    /// TD3 (Fujimoto et al. 2018): DDPG with twin critics, a delayed actor and target noise.
    Td3,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum ProtocolArg {
    /// Short: --steps environment steps.
    S,
    /// Long: 4 x --steps.
    L,
    /// Fine-tune: np for 70% of --steps, then phase from its weights at a tenth of the learning
    /// rates for the rest, thresholds from the np agent's own motion.
    Ft,
}

/// The task a command runs on.
#[derive(clap::Args, Debug, Clone)]
struct EnvArgs {
    /// The task.
    #[arg(long, value_enum)]
    env: EnvArg,
    /// Freeway reward setting omega1:omega2,phi1:phi2.
    #[arg(long, default_value = "8:8,pi:0")]
    setting: String,
    /// Flying with Wind: probability that the wind pushes.
    #[arg(long, default_value_t = 0.6)]
    p_wind: f32,
    /// Flying with Wind: number of wind directions.
    #[arg(long, default_value_t = 8)]
    directions: u32,
}

impl EnvArgs {
    fn spec(&self) -> Result<crate::experiments::run::EnvSpec> {
        use crate::experiments::run::EnvSpec;
        Ok(match self.env {
            EnvArg::Freeway => {
                crate::envs::FreewaySetting::parse(&self.setting)?;
                EnvSpec::Freeway {
                    setting: self.setting.clone(),
                }
            }
            EnvArg::Wind => EnvSpec::Wind {
                p_wind: self.p_wind,
                directions: self.directions,
            },
            EnvArg::HopperV5 | EnvArg::Walker2dV5 => EnvSpec::Locomotion {
                body: self
                    .env
                    .body()
                    .ok_or_else(|| Error::Usage("not a body".into()))?,
            },
        })
    }
}

#[derive(clap::Args, Debug)]
struct TrainArgs {
    #[command(flatten)]
    task: EnvArgs,
    /// The learning algorithm.
    #[arg(long, value_enum, default_value = "dqn")]
    algo: AlgoArg,
    /// How the phase enters the network.
    #[arg(long, value_enum, default_value = "phase")]
    variant: VariantArg,
    /// Control points of a `phase` network.
    #[arg(long, default_value_t = 4)]
    k: usize,
    /// Seed of everything random in the run.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Environment steps (default: the paper's 50,000). With --algo ddpg or td3 the short
    /// budget S, which --protocol scales (default: Table 3's S, 50,000, so L is 200,000).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    steps: Option<u64>,
    #[command(flatten)]
    dqn: DqnArgs,
    #[command(flatten)]
    actor_critic: ActorCriticArgs,
    /// Folder for log.csv and policy.phrl.
    #[arg(long)]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Continue from OUT/checkpoint.bin (same flags as the run that wrote it); with no
    /// checkpoint there yet, start from scratch.
    #[arg(long)]
    resume: bool,
    /// Steps between checkpoints written to OUT/checkpoint.bin (0: none).
    #[arg(long, default_value_t = 10_000)]
    checkpoint_every: u64,
}

/// DDPG's and TD3's options; each hyperparameter defaults to the learner's own.
#[derive(clap::Args, Debug, Default)]
struct ActorCriticArgs {
    /// DDPG/TD3: the paper's training protocol.
    #[arg(long, value_enum)]
    protocol: Option<ProtocolArg>,
    /// DDPG/TD3: the phase estimator HEIGHT,VELOCITY,N,LOW,HIGH for ip, ip-sincos and phase
    /// under S and L.
    #[arg(long, conflicts_with = "estimator_from")]
    estimator: Option<String>,
    /// DDPG/TD3: derive the estimator's thresholds from this trained np policy's motion.
    #[arg(long, value_name = "NP_POLICY")]
    estimator_from: Option<PathBuf>,
    /// DDPG/TD3: actor learning rate.
    #[arg(long)]
    actor_lr: Option<f64>,
    /// DDPG/TD3: critic learning rate.
    #[arg(long)]
    critic_lr: Option<f64>,
    /// DDPG/TD3: soft target update rate.
    #[arg(long)]
    tau: Option<f32>,
    /// DDPG/TD3: 2 runs each update's independent passes side by side on a second core (the
    /// results are the same bits at any count).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    threads: usize,
    /// DDPG/TD3: where the critic takes the action in (default: first-layer for DDPG, as its
    /// paper and this one did; input for TD3, as Fujimoto et al. did).
    #[arg(long, value_enum)]
    critic_action: Option<CriticActionArg>,
    /// DDPG/TD3: evaluate the current actor through the runtime every N environment steps,
    /// appending `env_step,mean_return,mean_steps` to OUT/eval.csv (default 10,000; 0: never).
    #[arg(long, value_name = "N")]
    eval_every: Option<u64>,
    /// DDPG/TD3: greedy episodes per evaluation during training (default 10).
    #[arg(long, value_name = "M")]
    eval_episodes: Option<usize>,
    /// DDPG/TD3: seed of the evaluation environment during training (default 54321).
    #[arg(long)]
    eval_seed: Option<u64>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum CriticActionArg {
    /// Beside the first hidden layer's output (Lillicrap et al.; this paper).
    FirstLayer,
    /// With the observation at the critic's input (Fujimoto et al.'s TD3).
    Input,
}

/// DQN's hyperparameters; each defaults to `DqnConfig::default()`.
#[derive(clap::Args, Debug, Default)]
struct DqnArgs {
    /// Adam learning rate.
    #[arg(long)]
    lr: Option<f64>,
    /// Discount.
    #[arg(long)]
    gamma: Option<f32>,
    /// Minibatch size.
    #[arg(long)]
    batch: Option<usize>,
    /// Steps between target-network copies.
    #[arg(long)]
    target_period: Option<u64>,
    /// Steps over which epsilon decays to its final value.
    #[arg(long)]
    epsilon_decay: Option<u64>,
    /// Final exploration rate.
    #[arg(long)]
    epsilon_end: Option<f32>,
    /// Steps of exploration before learning starts.
    #[arg(long)]
    learning_starts: Option<u64>,
    /// Gradient updates per environment step.
    #[arg(long)]
    updates_per_step: Option<u32>,
    /// Huber loss (delta 1) instead of the paper's squared error.
    #[arg(long)]
    huber: bool,
    /// DRQN: steps per training sequence (default 8).
    #[arg(long)]
    sequence_length: Option<usize>,
    /// DRQN: leading steps of each sequence left out of the loss (default 0).
    #[arg(long)]
    burn_in: Option<usize>,
}

impl DqnArgs {
    fn apply(&self, c: &mut crate::algos::dqn::DqnConfig) {
        c.lr = self.lr.unwrap_or(c.lr);
        c.gamma = self.gamma.unwrap_or(c.gamma);
        c.batch = self.batch.unwrap_or(c.batch);
        c.target_period = self.target_period.unwrap_or(c.target_period);
        c.epsilon_decay = self.epsilon_decay.unwrap_or(c.epsilon_decay);
        c.epsilon_end = self.epsilon_end.unwrap_or(c.epsilon_end);
        c.learning_starts = self.learning_starts.unwrap_or(c.learning_starts);
        c.updates_per_step = self.updates_per_step.unwrap_or(c.updates_per_step);
        c.huber |= self.huber;
    }

    fn sequence(&self) -> crate::algos::drqn::SequenceConfig {
        let d = crate::algos::drqn::SequenceConfig::default();
        crate::algos::drqn::SequenceConfig {
            length: self.sequence_length.unwrap_or(d.length),
            burn_in: self.burn_in.unwrap_or(d.burn_in),
        }
    }
}

#[derive(clap::Args, Debug)]
struct EvalArgs {
    /// The policy file (omit with --random).
    policy: Option<PathBuf>,
    #[command(flatten)]
    task: EnvArgs,
    /// Episodes to run (default 1000 on the grid worlds, 100 on the MuJoCo tasks).
    #[arg(long)]
    episodes: Option<usize>,
    /// Start cell x,y (the paper's evaluation start is 5,0); random free cells if omitted.
    #[arg(long, value_parser = parse_cell)]
    start: Option<(i32, i32)>,
    /// Evaluate a uniformly random policy instead.
    #[arg(long)]
    random: bool,
    /// Seed of the evaluation environment (and of the random policy).
    #[arg(long, default_value_t = 12345)]
    seed: u64,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
    /// Also write the JSON line to this file (atomically).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Record every step (observation, phase, outputs, action) into this episode log.
    #[arg(long, value_name = "LOG")]
    record: Option<PathBuf>,
    /// Record only the first N steps (a prefix of the evaluation, short enough for a device).
    #[arg(long, value_name = "N", requires = "record", value_parser = clap::value_parser!(u64).range(1..))]
    record_steps: Option<u64>,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum TableArg {
    /// Freeway On-Ramp (the paper's Table 1).
    Table1,
    /// Flying with Wind (the paper's Table 2).
    Table2,
    /// Hopper and Walker with DDPG under the S, L and FT protocols (the paper's Table 3), or
    /// with --algo td3 TD3's table.
    Table3,
}

#[derive(clap::Args, Debug)]
struct ReproduceArgs {
    /// Which table.
    #[arg(value_enum)]
    table: TableArg,
    /// A reduced sweep (2 seeds, 5,000 steps, 100 evaluation episodes) for smoke tests.
    #[arg(long)]
    quick: bool,
    /// Seeds per cell (default 5, table3 3; 2 with --quick).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: Option<u64>,
    /// Print every run as one shell command per line instead of running them (table3: in
    /// stages, each headed by a `# stage N` line).
    #[arg(long, conflicts_with = "collect")]
    plan: bool,
    /// With --plan, table3: only stage N's lines, with no comment lines (for a job array).
    #[arg(long, requires = "plan", value_name = "N")]
    stage: Option<u32>,
    /// Build the table from the finished run folders under DIR instead of running anything.
    #[arg(long, value_name = "DIR")]
    collect: Option<PathBuf>,
    /// Folder for the runs (default runs/TABLE, or runs/TABLE-quick).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder for TABLE.md and the curve PNGs (default results, or the runs folder with --quick).
    #[arg(long)]
    results: Option<PathBuf>,
    /// Worker threads (default: every core).
    #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    threads: Option<usize>,
    /// Only this family's columns (default: both DQN and DRQN).
    #[arg(long, value_enum)]
    algo: Option<AlgoArg>,
    /// Adam learning rate for every run of the sweep (default: each family's own, 1e-4).
    #[arg(long)]
    lr: Option<f64>,
    /// Table 3: the short budget S in environment steps (L is 4 S; default 50,000; 2,000 with
    /// --quick).
    #[arg(long)]
    short_steps: Option<u64>,
}

#[derive(clap::Args, Debug)]
struct DemoArgs {
    /// Training steps per policy.
    #[arg(long, default_value_t = 50_000)]
    steps: u64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Folder for the two runs.
    #[arg(long, default_value = "runs/demo")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
struct InspectArgs {
    /// The policy file.
    policy: PathBuf,
    /// Print everything, weights included, as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args, Debug)]
struct ActArgs {
    /// The policy file.
    policy: PathBuf,
    /// The observation, comma-separated; several steps separated by `;` run as one sequence
    /// from a zero hidden state ("0.1,0.2;0.3,0.4").
    #[arg(long, allow_hyphen_values = true)]
    obs: String,
    /// The phase in radians; with several steps, one per step separated by `;` (or one for all).
    /// Default 0; a policy with a phase estimator computes its phase itself and takes none.
    #[arg(long, allow_hyphen_values = true)]
    phase: Option<String>,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
    /// Record the steps into this episode log (for `phaserl replay`).
    #[arg(long, value_name = "LOG")]
    record: Option<PathBuf>,
}

/// Parses `args` (program name first) and runs the command.
pub fn run<I, T>(args: I) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let args = expand_config(args.into_iter().map(Into::into).collect())?;
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            // clap's message starts with its own "error: "; main adds one.
            let text = e.render().to_string();
            return Err(Error::Usage(
                text.trim_start_matches("error: ").trim_end().to_owned(),
            ));
        }
        Err(e) => {
            out!("{}", e.render());
            return Ok(());
        }
    };
    match cli.command {
        Command::Init(a) => init(a),
        Command::Inspect(a) => inspect(a),
        Command::Act(a) => act(a),
        Command::Train(a) => train(*a),
        Command::Eval(a) => eval(a),
        Command::Reproduce(a) => reproduce(a),
        Command::Demo(a) => demo(a),
        Command::Bench(a) => crate::bench::run(a),
        Command::Replay(a) => replay(a),
        Command::Footprint(a) => footprint(a),
        Command::Rollout(a) => rollout(a),
        Command::Export(a) => export(a),
    }
}

/// `HEIGHT,VELOCITY,N,LOW,HIGH` as estimator parameters.
fn parse_estimator(s: &str) -> Result<phaserl_export::EstimatorSpec> {
    let bad = || {
        Error::Usage(format!(
            "--estimator {s:?}: give HEIGHT,VELOCITY,N,LOW,HIGH"
        ))
    };
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let [h, v, n, low, high] = parts[..] else {
        return Err(bad());
    };
    let spec = phaserl_export::EstimatorSpec {
        height_index: h.parse().map_err(|_| bad())?,
        velocity_index: v.parse().map_err(|_| bad())?,
        phases: n.parse().map_err(|_| bad())?,
        low: low.parse().map_err(|_| bad())?,
        high: high.parse().map_err(|_| bad())?,
    };
    spec.validate()
        .map_err(|e| Error::Usage(format!("--estimator {s:?}: {e}")))?;
    Ok(spec)
}

fn init(a: InitArgs) -> Result<()> {
    let variant = variant_of(a.variant, a.k)?;
    if a.arch.len() < 2 {
        return Err(Error::Usage(
            "--arch needs at least an input and an output width".into(),
        ));
    }
    let (head, last) = match a.head {
        HeadArg::Q => (Head::QValues, Activation::Linear),
        HeadArg::Actor => (Head::Actor, Activation::Tanh),
    };
    let mut activations = vec![Activation::from(a.hidden_activation); a.arch.len() - 2];
    activations.push(last);
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(a.seed);
    let outputs = a.arch[a.arch.len() - 1];
    if head == Head::Actor
        && !(a.action_low.is_finite() && a.action_high.is_finite() && a.action_low <= a.action_high)
    {
        return Err(Error::Usage(format!(
            "--action-low {} --action-high {}: the bounds must be finite with low <= high",
            a.action_low, a.action_high
        )));
    }
    let (low, high) = (vec![a.action_low; outputs], vec![a.action_high; outputs]);
    let estimator = a.estimator.as_deref().map(parse_estimator).transpose()?;
    let meta = PolicyMeta {
        head,
        action_bounds: matches!(head, Head::Actor).then_some((low.as_slice(), high.as_slice())),
        estimator,
        provenance: Provenance {
            environment: "none",
            algorithm: "init",
            seed: a.seed,
            training_steps: 0,
            trainer_version: TRAINER_VERSION,
        },
    };
    let (bytes, parameters) = if a.recurrent {
        if a.arch.len() < 3 {
            return Err(Error::Usage(
                "--recurrent needs a hidden layer to make the GRU (e.g. --arch 10,8,8,5)".into(),
            ));
        }
        let net = RecurrentNet::<f32>::new(
            variant,
            a.arch[0],
            a.arch[1],
            &a.arch[2..],
            &activations[1..],
            &mut rng,
        )?;
        (
            policy_file::encode_recurrent(&net, &meta)?,
            net.params().len(),
        )
    } else {
        let mlp = Mlp::<f32>::new(variant, &a.arch, &activations, &mut rng)?;
        (policy_file::encode(&mlp, &meta)?, mlp.params().len())
    };
    policy_file::write_atomic(&a.out, &bytes)?;
    outln!(
        "wrote {} ({} bytes, {parameters} parameters)",
        a.out.display(),
        bytes.len()
    );
    Ok(())
}

/// `weights[control point][out][in]` of one weight set.
type Weights = Vec<Vec<Vec<f32>>>;

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum LayerJson {
    Dense {
        #[serde(rename = "in")]
        inputs: u32,
        out: u32,
        activation: &'static str,
        weights: Weights,
        bias: Vec<Vec<f32>>,
    },
    /// Each `w*` is `[control point][hidden][hidden + in]`, acting on `[h, x]`.
    Gru {
        #[serde(rename = "in")]
        inputs: u32,
        hidden: u32,
        wz: Weights,
        wr: Weights,
        wh: Weights,
        bz: Vec<Vec<f32>>,
        br: Vec<Vec<f32>>,
        bh: Vec<Vec<f32>>,
    },
}

/// A layer's name in summaries and in `activations`: its activation, or `gru`.
fn layer_name(l: &LayerSpec) -> &'static str {
    match l {
        LayerSpec::Dense(d) => d.activation.name(),
        LayerSpec::Gru(_) => "gru",
    }
}

#[derive(Serialize)]
struct NormJson {
    mean: Vec<f32>,
    std: Vec<f32>,
}

#[derive(Serialize)]
struct BoundsJson {
    low: Vec<f32>,
    high: Vec<f32>,
}

#[derive(Serialize)]
struct EstimatorJson {
    height_index: u32,
    velocity_index: u32,
    phases: u32,
    low: f32,
    high: f32,
}

#[derive(Serialize)]
struct ProvenanceJson<'a> {
    environment: &'a str,
    algorithm: &'a str,
    variant: &'static str,
    seed: u64,
    training_steps: u64,
    trainer_version: &'a str,
}

#[derive(Serialize)]
struct InspectJson<'a> {
    format_version: u16,
    /// How the weights are stored: `f32`, `f16` or `i8` (`i8` weights are shown decoded).
    weights: &'static str,
    variant: &'static str,
    k: usize,
    head: &'static str,
    observation_dim: u32,
    activations: Vec<&'static str>,
    layers: Vec<LayerJson>,
    obs_norm: Option<NormJson>,
    action_bounds: Option<BoundsJson>,
    estimator: Option<EstimatorJson>,
    provenance: ProvenanceJson<'a>,
    crc32: u32,
    bytes: usize,
}

/// `s` with its control characters escaped (`\n`, `\u{1b}`, ...): a file's strings must not
/// move the cursor or recolour a terminal.
fn printable(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

fn head_name(h: Head) -> &'static str {
    match h {
        Head::QValues => "q",
        Head::Actor => "actor",
    }
}

fn rows(v: impl Iterator<Item = f32>, width: usize) -> Vec<Vec<f32>> {
    v.collect::<Vec<_>>()
        .chunks(width.max(1))
        .map(<[f32]>::to_vec)
        .collect()
}

fn inspect(a: InspectArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let file = PolicyFile::parse(&bytes)?;
    let h = file.header();
    let k = h.variant.control_points();
    if !a.json {
        outln!(
            "{}: phaserl policy, format version {}",
            a.policy.display(),
            file.version()
        );
        outln!("  {} bytes, CRC-32 {:#010x}", bytes.len(), file.checksum());
        let sets = if matches!(h.variant, Variant::Table { .. }) {
            "precomputed weight set"
        } else {
            "control point"
        };
        outln!(
            "  variant {} with {} {sets}{}",
            h.variant.name(),
            k,
            if k == 1 { "" } else { "s" }
        );
        outln!(
            "  head {}, observation {} values{}",
            head_name(h.head),
            h.observation_dim,
            if h.observation_norm {
                " (normalised)"
            } else {
                ""
            }
        );
        let widths: Vec<String> = std::iter::once(h.network_inputs().to_string())
            .chain(
                h.layers
                    .iter()
                    .map(|l| format!("{} {}", l.outputs(), layer_name(l))),
            )
            .collect();
        outln!("  layers {}", widths.join(" -> "));
        outln!(
            "  parameters {}, weights stored as {}",
            file.layout().parameters(),
            file.encoding().name()
        );
        if let Some(e) = &h.estimator {
            outln!(
                "  phase estimator: height obs[{}], velocity obs[{}], {} phases, thresholds {} .. {}",
                e.height_index,
                e.velocity_index,
                e.phases,
                e.low,
                e.high
            );
        }
        let p = &h.provenance;
        outln!(
            "  provenance: env {}, algorithm {}, seed {}, {} training steps, trainer {}",
            printable(p.environment),
            printable(p.algorithm),
            p.seed,
            p.training_steps,
            printable(p.trainer_version)
        );
        return Ok(());
    }
    let layout = file.layout();
    let layers = h
        .layers
        .iter()
        .zip(&layout.layers)
        .map(|(spec, l)| {
            let (inputs, outputs) = (spec.inputs(), spec.outputs());
            let weights = |g: &phaserl_export::GateLayout, cols: usize| -> Weights {
                rows(file.weights(g).iter(), outputs * cols)
                    .into_iter()
                    .map(|cp| cp.chunks(cols).map(<[f32]>::to_vec).collect())
                    .collect()
            };
            match (spec, l) {
                (LayerSpec::Gru(g), LayerLayout::Gru { z, r, h }) => {
                    let cols = outputs + inputs;
                    LayerJson::Gru {
                        inputs: g.inputs,
                        hidden: g.hidden,
                        wz: weights(z, cols),
                        wr: weights(r, cols),
                        wh: weights(h, cols),
                        bz: rows(file.array(&z.bias).iter(), outputs),
                        br: rows(file.array(&r.bias).iter(), outputs),
                        bh: rows(file.array(&h.bias).iter(), outputs),
                    }
                }
                (_, LayerLayout::Dense(g) | LayerLayout::Gru { z: g, .. }) => LayerJson::Dense {
                    inputs: inputs as u32,
                    out: outputs as u32,
                    activation: layer_name(spec),
                    weights: weights(g, inputs),
                    bias: rows(file.array(&g.bias).iter(), outputs),
                },
            }
        })
        .collect();
    let vec_of = |r: &Option<std::ops::Range<usize>>| {
        r.as_ref().map(|r| file.array(r).iter().collect::<Vec<_>>())
    };
    let out = InspectJson {
        format_version: file.version(),
        weights: file.encoding().name(),
        variant: h.variant.name(),
        k,
        head: head_name(h.head),
        observation_dim: h.observation_dim,
        activations: h.layers.iter().map(layer_name).collect(),
        layers,
        obs_norm: vec_of(&layout.observation_mean)
            .zip(vec_of(&layout.observation_std))
            .map(|(mean, std)| NormJson { mean, std }),
        action_bounds: vec_of(&layout.action_low)
            .zip(vec_of(&layout.action_high))
            .map(|(low, high)| BoundsJson { low, high }),
        estimator: h.estimator.map(|e| EstimatorJson {
            height_index: e.height_index,
            velocity_index: e.velocity_index,
            phases: e.phases,
            low: e.low,
            high: e.high,
        }),
        provenance: ProvenanceJson {
            environment: h.provenance.environment,
            algorithm: h.provenance.algorithm,
            variant: h.variant.name(),
            seed: h.provenance.seed,
            training_steps: h.provenance.training_steps,
            trainer_version: h.provenance.trainer_version,
        },
        crc32: file.checksum(),
        bytes: bytes.len(),
    };
    outln!(
        "{}",
        serde_json::to_string(&out).map_err(|e| Error::Usage(e.to_string()))?
    );
    Ok(())
}

#[derive(Serialize)]
#[serde(untagged)]
enum ActionJson<'a> {
    Discrete(usize),
    Continuous(&'a [f32]),
}

#[derive(Serialize)]
struct ActJson<'a> {
    outputs: &'a [f32],
    action: ActionJson<'a>,
    /// The phase the policy acted at (its estimator's, for a policy that carries one).
    phase: f32,
}

fn act(a: ActArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let policy = Policy::from_bytes(&bytes)?;
    // Buffers sized from the policy: any width it has fits.
    let mut memory = vec![0.0f32; 2 * policy.network().required_capacity()];
    let mut ws = SliceWorkspace::new(&mut memory);
    let numbers = |s: &str, what: &str| -> Result<Vec<f32>> {
        s.split(',')
            .map(|v| {
                v.trim()
                    .parse::<f32>()
                    .map_err(|e| Error::Usage(format!("--{what}: {v:?}: {e}")))
            })
            .collect()
    };
    let obs = a
        .obs
        .split(';')
        .map(|s| numbers(s, "obs"))
        .collect::<Result<Vec<_>>>()?;
    let mut estimator = policy.estimator()?;
    if estimator.is_some() && a.phase.is_some() {
        return Err(Error::Usage(
            "this policy computes its phase with its estimator: leave out --phase".into(),
        ));
    }
    let mut phases = match (&mut estimator, &a.phase) {
        (Some(e), _) => obs
            .iter()
            .map(|o| e.phase(o))
            .collect::<std::result::Result<Vec<_>, _>>()?,
        (None, Some(p)) => p
            .split(';')
            .map(|s| match numbers(s, "phase")?[..] {
                [phase] => Ok(phase),
                ref several => Err(Error::Usage(format!(
                    "--phase takes one phase per step (steps separated by ';'), not {} values in \
                     {s:?}",
                    several.len()
                ))),
            })
            .collect::<Result<Vec<_>>>()?,
        (None, None) => vec![0.0],
    };
    if phases.len() == 1 {
        phases = vec![phases[0]; obs.len()];
    }
    if phases.len() != obs.len() {
        return Err(Error::Usage(format!(
            "{} steps of --obs but {} of --phase",
            obs.len(),
            phases.len()
        )));
    }
    let mut state = vec![0.0f32; policy.network().state_len()];
    let mut log = match &a.record {
        Some(_) => Some(crate::replay_log::Recorder::new(&policy, "sequence", 0)?),
        None => None,
    };
    for (t, (o, &p)) in obs.iter().zip(&phases).enumerate() {
        let d = policy.step_with(&mut ws, &mut state, Observation::Values(o), p)?;
        if let Some(log) = &mut log {
            log.push(t == 0, o, p, &d)?;
        }
        let action = match d.action {
            Action::Discrete(i) => ActionJson::Discrete(i),
            Action::Continuous(v) => ActionJson::Continuous(v),
        };
        let line = ActJson {
            outputs: d.outputs,
            action,
            phase: p,
        };
        if a.json {
            outln!(
                "{}",
                serde_json::to_string(&line).map_err(|e| Error::Usage(e.to_string()))?
            );
        } else {
            if estimator.is_some() {
                outln!("phase: {} (from the policy's estimator)", line.phase);
            }
            outln!("outputs: {:?}", line.outputs);
            match line.action {
                ActionJson::Discrete(i) => outln!("action: {i}"),
                ActionJson::Continuous(v) => outln!("action: {v:?}"),
            }
        }
    }
    if let (Some(path), Some(log)) = (&a.record, log) {
        policy_file::write_atomic(path, &log.into_bytes())?;
    }
    Ok(())
}

fn train(a: TrainArgs) -> Result<()> {
    use crate::algos::dqn::DqnConfig;
    use crate::experiments::run::{self, RunSpec};
    if a.task.env.body().is_some() {
        return train_locomotion(a);
    }
    let ac = &a.actor_critic;
    if ac.protocol.is_some()
        || ac.estimator.is_some()
        || ac.estimator_from.is_some()
        || ac.actor_lr.is_some()
        || ac.critic_lr.is_some()
        || ac.tau.is_some()
        || ac.critic_action.is_some()
        || ac.eval_every.is_some()
        || ac.eval_episodes.is_some()
        || ac.eval_seed.is_some()
    {
        return Err(Error::Usage(
            "--protocol, --estimator, --estimator-from, --actor-lr, --critic-lr, --tau, \
             --critic-action and --eval-* are DDPG's and TD3's (add --algo ddpg or td3 and a \
             MuJoCo --env)"
                .into(),
        ));
    }
    let (mut dqn, recurrent, frames) = match a.algo {
        AlgoArg::Dqn => (DqnConfig::default(), None, 3),
        AlgoArg::Drqn => (DqnConfig::drqn(), Some(a.dqn.sequence()), 1),
        AlgoArg::Ddpg | AlgoArg::Td3 => return train_locomotion(a),
    };
    if recurrent.is_none() && (a.dqn.sequence_length.is_some() || a.dqn.burn_in.is_some()) {
        return Err(Error::Usage(
            "--sequence-length and --burn-in are DRQN's (add --algo drqn)".into(),
        ));
    }
    if let Some(steps) = a.steps {
        dqn.steps = steps;
    }
    a.dqn.apply(&mut dqn);
    let spec = RunSpec {
        env: a.task.spec()?,
        variant: variant_of(a.variant, a.k)?,
        seed: a.seed,
        dqn,
        recurrent,
        frames,
    };
    let (bar, on_episode) = training_progress(spec.dqn.steps, a.quiet, 100)?;
    let ck = run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every,
        resume: a.resume,
    };
    let out = run::train_checkpointed(&spec, Some(ck), on_episode)?;
    bar.finish();
    run::write(&a.out, &out)?;
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}

/// What `train` leaves in its folder.
fn print_wrote(out: &std::path::Path, episodes: usize) {
    outln!(
        "wrote {} ({episodes} episodes) and {}",
        out.join("log.csv").display(),
        out.join("policy.phrl").display()
    );
}

/// Comma-separated f64s (exact: the digits round-trip).
fn parse_floats(flag: &str, s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            let v = v.trim();
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| Error::Usage(format!("{flag}: {v:?} is not a finite number")))
        })
        .collect()
}

fn rollout(a: RolloutArgs) -> Result<()> {
    use crate::envs::{Environment, Locomotion};
    let body = a.env.body().ok_or_else(|| {
        Error::Usage("rollout steps a MuJoCo task: --env hopper-v5 or walker2d-v5".into())
    })?;
    let text = std::fs::read_to_string(&a.actions).map_err(|source| Error::Io {
        path: a.actions.display().to_string(),
        source,
    })?;
    let mut actions = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        actions.push(parse_floats(
            &format!("{} line {}", a.actions.display(), i + 1),
            line,
        )?);
    }
    let mut env = Locomotion::new(body, a.seed, None)?;
    if let (Some(qpos), Some(qvel)) = (&a.qpos, &a.qvel) {
        env.set_state(
            &parse_floats("--qpos", qpos)?,
            &parse_floats("--qvel", qvel)?,
        )?;
    }
    let width = match env.action_space() {
        crate::envs::ActionSpace::Continuous { low, .. } => low.len(),
        crate::envs::ActionSpace::Discrete(_) => 0,
    };
    let mut out = std::io::stdout().lock();
    for (t, action) in actions.iter().enumerate() {
        if action.len() != width {
            return Err(Error::Usage(format!(
                "{}: action {} has {} values, {} takes {width}",
                a.actions.display(),
                t + 1,
                action.len(),
                body.name()
            )));
        }
        let s = env.step_exact(action);
        let line = serde_json::json!({
            "step": t + 1,
            "obs": env.observation_exact(),
            "reward": s.reward,
            "terminated": s.terminated,
            "truncated": s.truncated,
        });
        std::io::Write::write_fmt(&mut out, format_args!("{line}\n")).map_err(|source| {
            Error::Io {
                path: "stdout".into(),
                source,
            }
        })?;
    }
    Ok(())
}

/// A training progress bar over `total` steps (hidden with `--quiet`) and the callback that
/// moves it after every episode, showing the mean return of the last `window` episodes.
fn training_progress(
    total: u64,
    quiet: bool,
    window: usize,
) -> Result<(
    indicatif::ProgressBar,
    impl FnMut(&crate::algos::dqn::EpisodeRecord),
)> {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} steps {per_sec} | {msg}")
            .map_err(|e| Error::Usage(e.to_string()))?,
    );
    let shown = bar.clone();
    let mut recent = std::collections::VecDeque::new();
    let on_episode = move |e: &crate::algos::dqn::EpisodeRecord| {
        recent.push_back(e.ret);
        if recent.len() > window {
            recent.pop_front();
        }
        shown.set_position(e.env_step);
        let mean = recent.iter().sum::<f32>() / recent.len() as f32;
        shown.set_message(format!(
            "{} episodes, mean return (last {window}) {mean:.1}",
            e.index + 1
        ));
    };
    Ok((bar, on_episode))
}

/// The evaluation during training that `--eval-every`, `--eval-episodes` and `--eval-seed`
/// ask for (Table 3's by default).
fn periodic_eval(
    ac: &ActorCriticArgs,
) -> Result<Option<crate::experiments::locomotion::PeriodicEval>> {
    let d = crate::experiments::table3::PERIODIC_EVAL;
    let every = ac.eval_every.unwrap_or(d.every);
    let episodes = ac.eval_episodes.unwrap_or(d.episodes);
    if every == 0 {
        if ac.eval_episodes.is_some() || ac.eval_seed.is_some() {
            return Err(Error::Usage(
                "--eval-episodes and --eval-seed need evaluations (--eval-every is 0)".into(),
            ));
        }
        return Ok(None);
    }
    if episodes == 0 {
        return Err(Error::Usage("--eval-episodes must be at least 1".into()));
    }
    Ok(Some(crate::experiments::locomotion::PeriodicEval {
        every,
        episodes,
        seed: ac.eval_seed.unwrap_or(d.seed),
    }))
}

/// `train` for DDPG and TD3 on the MuJoCo tasks.
fn train_locomotion(a: TrainArgs) -> Result<()> {
    use crate::algos::actor_critic::{ActorCriticConfig, Learner};
    use crate::experiments::locomotion::{self, LocomotionSpec, Protocol};
    let (Some(body), learner) = (
        a.task.env.body(),
        match a.algo {
            AlgoArg::Ddpg => Learner::Ddpg,
            AlgoArg::Td3 => Learner::Td3,
            AlgoArg::Dqn | AlgoArg::Drqn => {
                return Err(Error::Usage(
                    "the MuJoCo tasks have continuous actions: use --algo ddpg or td3".into(),
                ));
            }
        },
    ) else {
        return Err(Error::Usage(
            "DDPG and TD3 train on the MuJoCo tasks: --env hopper-v5 or walker2d-v5".into(),
        ));
    };
    let d = &a.dqn;
    if d.lr.is_some()
        || d.target_period.is_some()
        || d.epsilon_decay.is_some()
        || d.epsilon_end.is_some()
        || d.updates_per_step.is_some()
        || d.huber
        || d.sequence_length.is_some()
        || d.burn_in.is_some()
    {
        return Err(Error::Usage(
            "that flag is DQN's; DDPG and TD3 take --actor-lr, --critic-lr, --tau, --batch, \
             --gamma and --learning-starts"
                .into(),
        ));
    }
    let ac = &a.actor_critic;
    let mut config = ActorCriticConfig::of(learner);
    config.batch = d.batch.unwrap_or(config.batch);
    config.learning_starts = d.learning_starts.unwrap_or(config.learning_starts);
    config.nets.gamma = d.gamma.unwrap_or(config.nets.gamma);
    config.nets.actor_lr = ac.actor_lr.unwrap_or(config.nets.actor_lr);
    config.nets.critic_lr = ac.critic_lr.unwrap_or(config.nets.critic_lr);
    config.nets.tau = ac.tau.unwrap_or(config.nets.tau);
    if let Some(c) = ac.critic_action {
        config.nets.critic_action = match c {
            CriticActionArg::FirstLayer => crate::algos::ddpg::CriticAction::FirstLayer,
            CriticActionArg::Input => crate::algos::ddpg::CriticAction::Input,
        };
    }
    let estimator = match (&ac.estimator, &ac.estimator_from) {
        (Some(e), _) => Some(parse_estimator(e)?),
        (None, Some(path)) => {
            if !path.exists() {
                return Err(Error::Usage(format!(
                    "--estimator-from {}: no such policy yet; it is written by the run in {}, \
                     which must finish first (an earlier stage of a sweep's plan)",
                    path.display(),
                    path.parent()
                        .map_or(".".into(), |p| p.display().to_string())
                )));
            }
            let e = locomotion::derive_estimator(body, &policy_file::read_policy(path)?)?;
            outln!(
                "estimator from {}: height obs[{}], velocity obs[{}], {} phases, {} .. {}",
                path.display(),
                e.height_index,
                e.velocity_index,
                e.phases,
                e.low,
                e.high
            );
            Some(e)
        }
        (None, None) => None,
    };
    let protocol = match ac.protocol.unwrap_or(ProtocolArg::S) {
        ProtocolArg::S => Protocol::Short,
        ProtocolArg::L => Protocol::Long,
        ProtocolArg::Ft => Protocol::FineTune,
    };
    let spec = LocomotionSpec {
        body,
        variant: variant_of(a.variant, a.k)?,
        protocol,
        short_steps: a.steps.unwrap_or(crate::experiments::table3::SHORT_STEPS),
        seed: a.seed,
        estimator,
        config,
        threads: ac.threads,
        eval: periodic_eval(ac)?,
    };
    let total = protocol.total_steps(spec.short_steps);
    let (bar, on_episode) = training_progress(total, a.quiet, 20)?;
    let shown = bar.clone();
    let on_eval = move |p: &crate::experiments::run::EvalPoint| {
        shown.println(format!(
            "step {}: evaluation return {:.1} ({:.0} steps per episode)",
            p.env_step, p.mean_return, p.mean_steps
        ));
    };
    let ck = crate::experiments::run::Checkpointing {
        dir: &a.out,
        every: a.checkpoint_every,
        resume: a.resume,
    };
    let out = locomotion::train(&spec, Some(ck), on_episode, on_eval)?;
    bar.finish();
    if let Some(step) = out.resumed_at {
        eprintln!(
            "resumed at step {step} from {}",
            a.out.join("checkpoint.bin").display()
        );
    }
    out.write(&a.out, spec.eval.is_some())?;
    if let Some(e) = out.estimator {
        outln!(
            "phase estimator in the policy: height obs[{}], velocity obs[{}], {} phases, {} .. {}",
            e.height_index,
            e.velocity_index,
            e.phases,
            e.low,
            e.high
        );
    }
    print_wrote(&a.out, out.episodes.len());
    Ok(())
}

fn eval(a: EvalArgs) -> Result<()> {
    let start = a.start;
    let spec = a.task.spec()?;
    let bytes = match (&a.policy, a.random) {
        (Some(p), false) => Some(policy_file::read_policy(p)?),
        (None, true) => None,
        (Some(_), true) => {
            return Err(Error::Usage(
                "give a policy file or --random, not both".into(),
            ));
        }
        (None, false) => return Err(Error::Usage("give a policy file, or --random".into())),
    };
    let policy = bytes.as_deref().map(Policy::from_bytes).transpose()?;
    let frames = policy.as_ref().map_or(1, |p| {
        (p.network().observation_dim() / crate::experiments::run::GRID_FRAME).max(1)
    });
    let mut env = spec.build(start, a.seed, frames)?;
    let mut log = match (&a.record, &policy) {
        (Some(_), Some(p)) => {
            let recorder = crate::replay_log::Recorder::new(p, &spec.name(), a.seed)?;
            let limit = a
                .record_steps
                .map_or(usize::MAX, |n| usize::try_from(n).unwrap_or(usize::MAX));
            Some(recorder.with_limit(limit))
        }
        (Some(_), None) => {
            return Err(Error::Usage(
                "--record needs a policy file (a random policy has nothing to replay)".into(),
            ));
        }
        (None, _) => None,
    };
    let stats = crate::experiments::eval::evaluate_recorded(
        &mut env,
        policy.as_ref(),
        a.episodes.unwrap_or(if a.task.env.body().is_some() {
            100
        } else {
            1000
        }),
        a.seed,
        log.as_mut(),
    )?;
    if let (Some(path), Some(log)) = (&a.record, log) {
        policy_file::write_atomic(path, &log.into_bytes())?;
    }
    let name = a
        .policy
        .as_ref()
        .map_or("random".to_owned(), |p| p.display().to_string());
    let record = crate::experiments::tables::EvalRecord::new(&name, &spec, &stats);
    let line = serde_json::to_string(&record).map_err(|e| Error::Usage(e.to_string()))?;
    if let Some(out) = &a.out {
        policy_file::write_atomic(out, line.as_bytes())?;
    }
    if a.json {
        outln!("{line}");
    } else {
        outln!(
            "{name} on {} over {} episodes:",
            spec.name(),
            stats.episodes
        );
        outln!(
            "  steps  {:.1} +- {:.1}",
            stats.steps.mean,
            stats.steps.ci95
        );
        outln!("  return {:.1} +- {:.1}", stats.ret.mean, stats.ret.ci95);
    }
    Ok(())
}

fn replay(a: ReplayArgs) -> Result<()> {
    use phaserl_runtime::Difference;
    let bytes = policy_file::read_policy(&a.policy)?;
    let log_bytes = policy_file::read_log(&a.log)?;
    let policy = Policy::from_bytes(&bytes)?;
    let mut memory = vec![0.0f32; 2 * policy.network().required_capacity()];
    let log = phaserl_export::Log::parse(&log_bytes).map_err(|source| Error::File {
        path: a.log.display().to_string(),
        source,
    })?;
    let mut state = vec![0.0f32; policy.network().state_len()];
    let r = phaserl_runtime::replay(
        &policy,
        &log,
        &mut SliceWorkspace::new(&mut memory),
        &mut state,
    )?;
    let (step, what) = match r.mismatch {
        None => (None, None),
        Some(m) => (
            Some(m.step),
            Some(match m.difference {
                Difference::Output {
                    index,
                    logged,
                    replayed,
                } => format!(
                    "output {index}: logged {logged:#010x} ({}), replayed {replayed:#010x} ({})",
                    f32::from_bits(logged),
                    f32::from_bits(replayed)
                ),
                Difference::Action => "the action (the outputs agree)".to_owned(),
                Difference::Phase { logged, replayed } => format!(
                    "the estimated phase: logged {}, the estimator gives {}",
                    f32::from_bits(logged),
                    f32::from_bits(replayed)
                ),
                Difference::Refused(e) => format!("the runtime refuses the logged inputs: {e}"),
                Difference::Undecodable => "the step's bytes cannot be decoded".to_owned(),
                _ => "unknown difference".to_owned(),
            }),
        ),
    };
    if a.json {
        let line = serde_json::json!({
            "matched": r.matched,
            "exact": r.is_exact(),
            "first_mismatch": step,
            "difference": what,
        });
        outln!("{line}");
    } else if r.is_exact() {
        outln!("{} steps replayed bit for bit", r.matched);
    } else {
        outln!(
            "{} steps match; step {} differs: {}",
            r.matched,
            step.unwrap_or(0),
            what.clone().unwrap_or_default()
        );
    }
    if r.is_exact() {
        Ok(())
    } else {
        Err(Error::Usage(format!(
            "replay differs from the log at step {}",
            step.unwrap_or(0)
        )))
    }
}

fn export(a: ExportArgs) -> Result<()> {
    use phaserl_export::{Interpolation, WeightEncoding};
    let mut bytes = policy_file::read_policy(&a.policy)?;
    let interpolation = match a.interp {
        InterpArg::Nearest => Interpolation::Nearest,
        InterpArg::Linear => Interpolation::Linear,
    };
    if let Some(samples) = a.table {
        bytes = crate::phase_table::tabulate(&bytes, samples, interpolation)?;
    }
    if let Some(w) = a.weights {
        let encoding = match w {
            WeightsArg::F32 => WeightEncoding::F32,
            WeightsArg::F16 => WeightEncoding::F16,
            WeightsArg::I8 => WeightEncoding::I8,
        };
        bytes = policy_file::reencode(&bytes, encoding)?;
    }
    let file = PolicyFile::parse(&bytes)?;
    policy_file::write_atomic(&a.out, &bytes)?;
    outln!(
        "wrote {} ({} bytes: {}, {} weight set{}, weights {}, format version {})",
        a.out.display(),
        bytes.len(),
        file.header().variant.name(),
        file.header().variant.control_points(),
        if file.header().variant.control_points() == 1 {
            ""
        } else {
            "s"
        },
        file.encoding().name(),
        file.version()
    );
    Ok(())
}

fn footprint(a: FootprintArgs) -> Result<()> {
    let bytes = policy_file::read_policy(&a.policy)?;
    let f = crate::footprint::of(&bytes)?;
    if a.json {
        outln!(
            "{}",
            serde_json::to_string(&f).map_err(|e| Error::Usage(e.to_string()))?
        );
        return Ok(());
    }
    outln!("{}:", a.policy.display());
    outln!(
        "  flash  {:>9} bytes  (the policy file, read in place; {} of them weights and constants)",
        f.flash_bytes,
        f.payload_bytes
    );
    outln!(
        "  RAM    {:>9} bytes  = Workspace<{}> {} + RecurrentState {} + estimator {}",
        f.ram_bytes,
        f.workspace_values,
        f.workspace_bytes,
        f.recurrent_state_bytes,
        f.estimator_state_bytes
    );
    outln!(
        "  stack  {:>9} bytes  (deepest use by one step, measured by stack painting on this build: {})",
        f.stack_bytes,
        std::env::consts::ARCH
    );
    outln!(
        "  All three are measured on this host ({}), weights stored as {}. For a Cortex-M core \
         (flash with the runtime's code, stack and instructions on the emulated core), see the \
         README's firmware table and firmware/budgets.sh.",
        f.measured_on,
        f.weights
    );
    Ok(())
}

/// The machine a table was made on, for its header.
fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_owned())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{cores} cores, {cpu}")
}

fn reproduce(a: ReproduceArgs) -> Result<()> {
    use crate::experiments::{plot, tables};
    let table = match a.table {
        TableArg::Table1 => tables::Table::One,
        TableArg::Table2 => tables::Table::Two,
        TableArg::Table3 => return reproduce_table3(a),
    };
    if a.short_steps.is_some() {
        return Err(Error::Usage("--short-steps is table3's".into()));
    }
    let mut size = if a.quick {
        tables::SweepSize::QUICK
    } else {
        tables::SweepSize::FULL
    };
    size.seeds = a.seeds.unwrap_or(size.seeds);
    let families: Vec<tables::Family> = match a.algo {
        None => tables::Family::ALL.to_vec(),
        Some(AlgoArg::Dqn) => vec![tables::Family::FeedForward],
        Some(AlgoArg::Drqn) => vec![tables::Family::Recurrent],
        Some(AlgoArg::Ddpg | AlgoArg::Td3) => {
            return Err(Error::Usage(
                "tables 1 and 2 are DQN's and DRQN's (--algo dqn or drqn)".into(),
            ));
        }
    };
    let mut runs = table.plan(size, &families);
    if let Some(lr) = a.lr {
        runs.iter_mut().for_each(|r| r.spec.dqn.lr = lr);
    }
    let suffix = if a.quick { "-quick" } else { "" };
    let dir = a
        .collect
        .clone()
        .or(a.out.clone())
        .unwrap_or_else(|| PathBuf::from(format!("runs/{}{suffix}", table.name())));
    if a.plan {
        let exe = std::env::current_exe().map_or("phaserl".into(), |p| p.display().to_string());
        for r in &runs {
            outln!("{}", tables::command_line(&exe, &dir, r, size.episodes));
        }
        return Ok(());
    }
    let start = std::time::Instant::now();
    if a.collect.is_none() {
        let bar = runs_bar(runs.len(), 0)?;
        tables::execute_all(&dir, &runs, size.episodes, workers(&a), |_| bar.inc(1))?;
        bar.finish();
    }
    let finished = tables::collect(&dir, &runs)?;
    let results = results_dir(&a, &dir)?;
    let mut header = format!("Made by {}.", made_by(&a, &dir, start));
    let mut curves_md = String::from("\n## Learning curves\n\n");
    for (row, env) in table.rows().iter().enumerate() {
        for &family in &families {
            // Feed-forward curves keep their original names; recurrent ones add `_drqn`.
            let (png, title) = match family {
                tables::Family::FeedForward => {
                    (format!("{}_row{row}.png", table.name()), env.name())
                }
                tables::Family::Recurrent => (
                    format!("{}_row{row}_drqn.png", table.name()),
                    format!("{} (DRQN)", env.name()),
                ),
            };
            let per_variant: Vec<(String, Vec<Vec<f64>>)> = tables::VARIANTS
                .iter()
                .map(|&v| {
                    let seeds = finished
                        .iter()
                        .filter(|f| {
                            f.planned.row == row
                                && f.planned.spec.variant == v
                                && tables::Family::of(&f.planned.spec) == family
                        })
                        .map(|f| f.returns.clone())
                        .collect();
                    (v.name().to_owned(), seeds)
                })
                .collect();
            plot::learning_curves(&results.join(&png), &title, &per_variant)?;
            curves_md.push_str(&format!("![{title}]({png})\n"));
        }
    }
    curves_md.push_str("\n## Performance profiles\n\nPer family, the share of all runs (every row's, pooled) whose final return is above each threshold, per variant, with its 95% bootstrap band (Agarwal et al. 2021's score distributions).\n\n");
    for &family in &families {
        let per_variant = tables::profile_runs(&finished, family);
        let (png, what) = match family {
            tables::Family::FeedForward => (format!("{}_profile.png", table.name()), "DQN"),
            tables::Family::Recurrent => (format!("{}_profile_drqn.png", table.name()), "DRQN"),
        };
        plot::performance_profiles(
            &results.join(&png),
            &format!(
                "{} ({what}): performance profile of the final policies",
                table.name()
            ),
            "mean return over the evaluation episodes",
            &per_variant,
        )?;
        curves_md.push_str(&format!("![{png}]({png})\n"));
    }
    header.push_str(&format!(" The curves show the mean return over the previous {} training episodes (random start cells); the band spans the seeds.", plot::WINDOW));
    let md = tables::markdown(table, &finished, size, &header)? + &curves_md;
    let path = results.join(format!("{}.md", table.name()));
    policy_file::write_atomic(&path, md.as_bytes())?;
    out!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// Worker threads of a sweep: `--threads`, else every core.
fn workers(a: &ReproduceArgs) -> usize {
    a.threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// A sweep's progress bar over `len` runs, `done` of them already finished.
fn runs_bar(len: usize, done: usize) -> Result<indicatif::ProgressBar> {
    let bar = indicatif::ProgressBar::new(len as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} runs, {elapsed} elapsed, eta {eta}",
        )
        .map_err(|e| Error::Usage(e.to_string()))?,
    );
    bar.set_position(done as u64);
    Ok(bar)
}

/// Where a table and its curves go (`--results`, else `results/`, or the runs folder with
/// `--quick`), created.
fn results_dir(a: &ReproduceArgs, dir: &std::path::Path) -> Result<PathBuf> {
    let results = a.results.clone().unwrap_or_else(|| {
        if a.quick {
            dir.to_path_buf()
        } else {
            PathBuf::from("results")
        }
    });
    std::fs::create_dir_all(&results).map_err(|source| Error::Io {
        path: results.display().to_string(),
        source,
    })?;
    Ok(results)
}

/// A table's provenance: "`phaserl ARGS` on MACHINE (wall time), DATE; runs in `DIR`".
fn made_by(a: &ReproduceArgs, dir: &std::path::Path, start: std::time::Instant) -> String {
    let args: Vec<String> = std::env::args().skip(1).collect();
    format!(
        "`phaserl {}` on {} ({}), {}; runs in `{}`",
        args.join(" "),
        machine(),
        if a.collect.is_some() {
            "collected from finished runs".to_owned()
        } else {
            format!("wall time {:.0} s", start.elapsed().as_secs_f64())
        },
        format_date(),
        dir.display()
    )
}

/// `reproduce table3`: the DDPG (or TD3) sweep on Hopper and Walker.
fn reproduce_table3(a: ReproduceArgs) -> Result<()> {
    use crate::algos::actor_critic::Learner;
    use crate::experiments::table3::{self, Sweep};
    if a.lr.is_some() {
        return Err(Error::Usage(
            "--lr is DQN's; table3 keeps DDPG's own rates".into(),
        ));
    }
    let learner = match a.algo {
        None | Some(AlgoArg::Ddpg) => Learner::Ddpg,
        Some(AlgoArg::Td3) => Learner::Td3,
        Some(AlgoArg::Dqn | AlgoArg::Drqn) => {
            return Err(Error::Usage("table3 is DDPG's (or --algo td3)".into()));
        }
    };
    let mut sweep = Sweep {
        learner,
        ..Sweep::default()
    };
    if a.quick {
        (sweep.short_steps, sweep.seeds, sweep.eval_episodes) = (2_000, 2, 5);
        (sweep.periodic.every, sweep.periodic.episodes) = (1_000, 2);
    }
    sweep.short_steps = a.short_steps.unwrap_or(sweep.short_steps);
    sweep.seeds = a.seeds.unwrap_or(sweep.seeds);
    let runs = sweep.plan();
    let suffix = match (learner, a.quick) {
        (Learner::Ddpg, false) => String::new(),
        (l, q) => format!("-{}{}", l.name(), if q { "-quick" } else { "" }),
    };
    let dir = a
        .collect
        .clone()
        .or(a.out.clone())
        .unwrap_or_else(|| PathBuf::from(format!("runs/table3{suffix}")));
    if a.plan {
        let exe = std::env::current_exe().map_or("phaserl".into(), |p| p.display().to_string());
        let stages = sweep.stages(&runs);
        let mut out = String::new();
        match a.stage {
            Some(n) => {
                let stage = (n as usize)
                    .checked_sub(1)
                    .and_then(|i| stages.get(i))
                    .ok_or_else(|| {
                        Error::Usage(format!("--stage {n}: table3 has stages 1 and 2"))
                    })?;
                for p in stage {
                    out.push_str(&sweep.command_line(&exe, &dir, p));
                    out.push('\n');
                }
            }
            None => {
                out.push_str(&sweep.plan_header(&runs, workers(&a)));
                for (i, stage) in stages.iter().enumerate() {
                    out.push_str(&format!("# stage {}: {} runs\n", i + 1, stage.len()));
                    for p in stage {
                        out.push_str(&sweep.command_line(&exe, &dir, p));
                        out.push('\n');
                    }
                }
            }
        }
        out!("{out}");
        return Ok(());
    }
    let start = std::time::Instant::now();
    if a.collect.is_none() {
        let done = runs
            .iter()
            .filter(|p| dir.join(&p.folder).join("eval.json").exists())
            .count();
        let bar = runs_bar(runs.len(), done)?;
        sweep.execute_all(&dir, &runs, workers(&a), |_| bar.inc(1))?;
        bar.finish();
    }
    let finished = table3::collect(&dir, &runs)?;
    let results = results_dir(&a, &dir)?;
    let command = made_by(&a, &dir, start);
    let mut md = table3::markdown(&sweep, &runs, &finished, &command);
    md.push_str(&table3::statistics_markdown(&sweep, &runs, &finished));
    let pngs = table3::curves(&sweep, &runs, &finished, &results)?;
    md.push_str("
## Learning curves

`*_eval.png`: the evaluation return during training (greedy, through the runtime), and `*_train.png`: the training return (exploration noise on), over environment steps; the seed mean and the band between the lowest and highest seed.

");
    for p in &pngs {
        if let Some(name) = p.file_name() {
            md.push_str(&format!("![{0}]({0})\n", name.to_string_lossy()));
        }
    }
    let name = if learner == Learner::Ddpg {
        "table3.md".to_owned()
    } else {
        format!("table3-{}.md", learner.name())
    };
    let path = results.join(name);
    policy_file::write_atomic(&path, md.as_bytes())?;
    out!("{md}");
    eprintln!("wrote {}", path.display());
    Ok(())
}

/// Writes command output to standard output. A reader that has gone away (a closed pipe, as
/// with `| head`) ends the program at once, quietly and successfully, as Unix tools do; any
/// other write error ends it with one line and status 1.
pub fn write_out(args: std::fmt::Arguments<'_>) {
    use std::io::Write as _;
    if let Err(e) = std::io::stdout().lock().write_fmt(args) {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("error: stdout: {e}");
        std::process::exit(1);
    }
}

/// Today's date (UTC) as YYYY-MM-DD, from the system clock.
fn format_date() -> String {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn demo(a: DemoArgs) -> Result<()> {
    use crate::experiments::run::{self, EnvSpec, RunSpec};
    use crate::experiments::tables::evaluate_policy;
    let env = EnvSpec::Freeway {
        setting: "8:8,pi:0".into(),
    };
    outln!(
        "Freeway On-Ramp R 8:8,pi:0: training DQN for {} steps per variant (seed {}), then 1000 greedy episodes from (5, 0) through the runtime",
        a.steps,
        a.seed
    );
    let mut rows = Vec::new();
    for (variant, name) in [
        (Variant::Functioned { control_points: 4 }, "phase"),
        (Variant::InputPhase, "ip"),
    ] {
        let dqn = crate::algos::dqn::DqnConfig {
            steps: a.steps,
            ..Default::default()
        };
        let spec = RunSpec {
            env: env.clone(),
            variant,
            seed: a.seed,
            dqn,
            recurrent: None,
            frames: 3,
        };
        let t = std::time::Instant::now();
        let out = run::train(&spec, |_| {})?;
        let dir = a.out.join(name);
        run::write(&dir, &out)?;
        let stats = evaluate_policy(&env, &out.policy, 1000)?;
        rows.push((
            name,
            stats,
            t.elapsed().as_secs_f64(),
            dir.join("policy.phrl"),
        ));
    }
    outln!(
        "{:>8} {:>16} {:>18} {:>9}  policy",
        "variant",
        "steps",
        "return",
        "seconds"
    );
    for (name, s, secs, path) in rows {
        outln!(
            "{name:>8} {:>8.1} ± {:<5.1} {:>9.1} ± {:<6.1} {secs:>9.1}  {}",
            s.steps.mean,
            s.steps.ci95,
            s.ret.mean,
            s.ret.ci95,
            path.display()
        );
    }
    outln!(
        "(Paper, Table 1 feed-forward: Phase-DQN 24 steps, -18 return; DQN-IP 19 steps, -31.5.)"
    );
    Ok(())
}
