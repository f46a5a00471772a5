//! The `phaserl` command line: every command, its flags and its output formats.

use std::ffi::OsString;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use phaserl_export::{Activation, F32s, Head, PolicyFile, Provenance, Variant};
use phaserl_runtime::{Action, Policy, Workspace};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::nn::Mlp;
use crate::policy_file::{self, PolicyMeta, TRAINER_VERSION};
use crate::{Error, Result};

/// Activation buffers the command line's runtime uses: wide enough for any network the
/// trainer builds (a policy wider than this is refused with a clear error).
pub const CLI_CAPACITY: usize = 4096;

#[derive(Parser, Debug)]
#[command(
    name = "phaserl",
    version,
    about = "Train, export, inspect and run phase-functioned policies"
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
    /// Measure the trainer's DDPG update throughput against faer's GEMM rate on the same shapes.
    Bench(crate::bench::BenchArgs),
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
    /// Where to write the policy.
    #[arg(long)]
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
    /// The observation, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        allow_hyphen_values = true,
        required = true
    )]
    obs: Vec<f32>,
    /// The phase in radians.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    phase: f32,
    /// Print one JSON line.
    #[arg(long)]
    json: bool,
}

/// Parses `args` (program name first) and runs the command.
pub fn run<I, T>(args: I) -> Result<()>
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) if e.use_stderr() => {
            return Err(Error::Usage(e.render().to_string().trim_end().to_owned()));
        }
        Err(e) => {
            print!("{}", e.render());
            return Ok(());
        }
    };
    match cli.command {
        Command::Init(a) => init(a),
        Command::Inspect(a) => inspect(a),
        Command::Act(a) => act(a),
        Command::Bench(a) => crate::bench::run(a),
    }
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
    let mlp = Mlp::<f32>::new(variant, &a.arch, &activations, &mut rng)?;
    let outputs = mlp.output_dim();
    let (low, high) = (vec![a.action_low; outputs], vec![a.action_high; outputs]);
    let meta = PolicyMeta {
        head,
        action_bounds: matches!(head, Head::Actor).then_some((low.as_slice(), high.as_slice())),
        estimator: None,
        provenance: Provenance {
            environment: "none",
            algorithm: "init",
            seed: a.seed,
            training_steps: 0,
            trainer_version: TRAINER_VERSION,
        },
    };
    let bytes = policy_file::encode(&mlp, &meta)?;
    policy_file::write_atomic(&a.out, &bytes)?;
    println!(
        "wrote {} ({} bytes, {} parameters)",
        a.out.display(),
        bytes.len(),
        mlp.params().len()
    );
    Ok(())
}

#[derive(Serialize)]
struct LayerJson {
    #[serde(rename = "in")]
    inputs: u32,
    out: u32,
    activation: &'static str,
    weights: Vec<Vec<Vec<f32>>>,
    bias: Vec<Vec<f32>>,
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

fn head_name(h: Head) -> &'static str {
    match h {
        Head::QValues => "q",
        Head::Actor => "actor",
    }
}

fn rows(v: F32s<'_>, width: usize) -> Vec<Vec<f32>> {
    v.iter()
        .collect::<Vec<_>>()
        .chunks(width.max(1))
        .map(<[f32]>::to_vec)
        .collect()
}

fn inspect(a: InspectArgs) -> Result<()> {
    let bytes = policy_file::read(&a.policy)?;
    let file = PolicyFile::parse(&bytes)?;
    let h = file.header();
    let k = h.variant.control_points();
    if !a.json {
        println!(
            "{}: phaserl policy, format version {}",
            a.policy.display(),
            phaserl_export::FORMAT_VERSION
        );
        println!("  {} bytes, CRC-32 {:#010x}", bytes.len(), file.checksum());
        println!(
            "  variant {} with {} control point{}",
            h.variant.name(),
            k,
            if k == 1 { "" } else { "s" }
        );
        println!(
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
                    .map(|l| format!("{} {}", l.outputs, l.activation.name())),
            )
            .collect();
        println!("  layers {}", widths.join(" -> "));
        println!("  parameters {}", file.layout().len);
        if let Some(e) = &h.estimator {
            println!(
                "  phase estimator: height obs[{}], velocity obs[{}], {} phases, thresholds {} .. {}",
                e.height_index, e.velocity_index, e.phases, e.low, e.high
            );
        }
        let p = &h.provenance;
        println!(
            "  provenance: env {}, algorithm {}, seed {}, {} training steps, trainer {}",
            p.environment, p.algorithm, p.seed, p.training_steps, p.trainer_version
        );
        return Ok(());
    }
    let layout = file.layout();
    let layers = h
        .layers
        .iter()
        .zip(&layout.layers)
        .map(|(spec, l)| {
            let (inputs, outputs) = (spec.inputs as usize, spec.outputs as usize);
            LayerJson {
                inputs: spec.inputs,
                out: spec.outputs,
                activation: spec.activation.name(),
                weights: rows(file.array(&l.weights), outputs * inputs)
                    .into_iter()
                    .map(|cp| cp.chunks(inputs).map(<[f32]>::to_vec).collect())
                    .collect(),
                bias: rows(file.array(&l.bias), outputs),
            }
        })
        .collect();
    let vec_of = |r: &Option<std::ops::Range<usize>>| {
        r.as_ref().map(|r| file.array(r).iter().collect::<Vec<_>>())
    };
    let out = InspectJson {
        format_version: phaserl_export::FORMAT_VERSION,
        variant: h.variant.name(),
        k,
        head: head_name(h.head),
        observation_dim: h.observation_dim,
        activations: h.layers.iter().map(|l| l.activation.name()).collect(),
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
    println!(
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
}

fn act(a: ActArgs) -> Result<()> {
    let bytes = policy_file::read(&a.policy)?;
    let mut ws = Box::new(Workspace::<CLI_CAPACITY>::new());
    let policy = Policy::load(&bytes, &ws)?;
    let d = policy.act(&mut ws, &a.obs, a.phase)?;
    let action = match d.action {
        Action::Discrete(i) => ActionJson::Discrete(i),
        Action::Continuous(v) => ActionJson::Continuous(v),
    };
    let line = ActJson {
        outputs: d.outputs,
        action,
    };
    if a.json {
        println!(
            "{}",
            serde_json::to_string(&line).map_err(|e| Error::Usage(e.to_string()))?
        );
    } else {
        println!("outputs: {:?}", line.outputs);
        match line.action {
            ActionJson::Discrete(i) => println!("action: {i}"),
            ActionJson::Continuous(v) => println!("action: {v:?}"),
        }
    }
    Ok(())
}
