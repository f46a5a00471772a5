//! What 16- and 8-bit weights cost a trained policy: each encoding against the f32 file on the
//! observations and phases of an episode log the f32 policy recorded (real rollouts), through
//! the runtime: bytes, time per action, and how far outputs and actions move.

use phaserl_export::WeightEncoding;

use phaserl_export::log::Log;
use phaserl_runtime::{Action, Decision, Observation, Policy, SliceWorkspace};
use serde::Serialize;

use super::{BenchArgs, emit, median_rate};
use crate::files::policy_file;
use crate::{Error, Result};

/// One logged step's inputs.
struct Input {
    reset: bool,
    obs: Vec<f32>,
    phase: f32,
}

/// What a policy answered at one step.
struct Answer {
    outputs: Vec<f32>,
    action: std::result::Result<Vec<f32>, usize>,
}

/// A policy with its own buffers, stepped over logged inputs as a device would.
struct Runner<'a> {
    policy: Policy<'a>,
    memory: Vec<f32>,
    state: Vec<f32>,
}

impl<'a> Runner<'a> {
    fn new(bytes: &'a [u8]) -> Result<Self> {
        let policy = Policy::from_bytes(bytes)?;
        let memory = vec![0.0f32; 2 * policy.required_capacity()];
        let state = vec![0.0f32; policy.state_len()];
        Ok(Runner {
            policy,
            memory,
            state,
        })
    }

    /// The decision at `input` (the recurrent state zeroed first where the log did), read by
    /// `read` while it lives in the buffers.
    fn step<R>(&mut self, input: &Input, read: impl FnOnce(&Decision<'_>) -> R) -> Result<R> {
        if input.reset {
            self.state.fill(0.0);
        }
        let mut ws = SliceWorkspace::new(&mut self.memory);
        let obs = Observation::Values(&input.obs);
        let d = self
            .policy
            .decide(&mut ws, &mut self.state, obs, input.phase)?;
        Ok(read(&d))
    }

    /// What the policy answers at every input, in order.
    fn answers(&mut self, inputs: &[Input]) -> Result<Vec<Answer>> {
        inputs
            .iter()
            .map(|i| {
                self.step(i, |d| Answer {
                    outputs: d.outputs.to_vec(),
                    action: match d.action {
                        Action::Continuous(a) => Ok(a.to_vec()),
                        Action::Discrete(k) => Err(k),
                    },
                })
            })
            .collect()
    }
}

#[derive(Serialize)]
struct Row {
    weights: String,
    file_bytes: usize,
    weight_bytes: usize,
    us_per_action: f64,
    steps: usize,
    max_output_error: f32,
    mean_output_error: f64,
    /// Continuous actions only.
    max_action_error: Option<f32>,
    mean_action_error: Option<f64>,
    /// Q policies only: the share of steps whose greedy action is the f32 policy's.
    greedy_agreement: Option<f64>,
}

/// Largest and mean absolute difference over paired values.
fn errors<'a>(pairs: impl Iterator<Item = (&'a f32, &'a f32)>) -> (f32, f64) {
    let (mut max, mut sum, mut n) = (0.0f32, 0.0f64, 0usize);
    for (a, b) in pairs {
        let e = (a - b).abs();
        max = max.max(e);
        sum += f64::from(e);
        n += 1;
    }
    (max, sum / n.max(1) as f64)
}

/// `phaserl bench --what quantization --policy P.phrl --log L.log`.
pub(super) fn run(a: &BenchArgs) -> Result<()> {
    let (Some(policy), Some(log_path)) = (&a.policy, &a.log) else {
        return Err(Error::Usage(
            "--what quantization needs --policy P.phrl (f32) and --log L.log (recorded by that policy)"
                .into(),
        ));
    };
    let reference = policy_file::read_policy(policy)?;
    let log_bytes = policy_file::read_log(log_path)?;
    let log = Log::parse(&log_bytes)?;
    let inputs = log
        .steps()
        .map(|s| {
            let s = s?;
            Ok(Input {
                reset: s.reset,
                obs: s.observation().iter().collect(),
                phase: s.phase(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if inputs.is_empty() {
        return Err(Error::Usage(format!("{} has no steps", log_path.display())));
    }
    let base = Runner::new(&reference)?.answers(&inputs)?;
    if !a.json {
        outln!(
            "Quantized weights of {} on the {} steps of {}, {} timing rounds of 1000 actions",
            policy.display(),
            inputs.len(),
            log_path.display(),
            a.rounds
        );
        outln!(
            "| weights | file bytes | weight bytes | us per action | largest / mean output error | largest / mean action error | greedy agreement |"
        );
        outln!("|---|---:|---:|---:|---:|---:|---:|");
    }
    let mut candidates = Vec::new();
    for encoding in [WeightEncoding::F32, WeightEncoding::F16, WeightEncoding::I8] {
        candidates.push((
            encoding.name().to_string(),
            policy_file::reencode(&reference, encoding)?,
        ));
    }
    for path in &a.with {
        let bytes = policy_file::read_policy(path)?;
        let file = phaserl_export::PolicyFile::parse(&bytes)?;
        let mut label = match (file.encoding(), file.integer().is_some()) {
            (WeightEncoding::I8, true) => "i8, integer".to_string(),
            (encoding, _) => encoding.name().to_string(),
        };
        let variant = file.header().variant;
        if variant.name()
            != phaserl_export::PolicyFile::parse(&reference)?
                .header()
                .variant
                .name()
        {
            label = format!("{label}, {}", variant.name());
        }
        candidates.push((label, bytes));
    }
    for (label, bytes) in candidates {
        let mut runner = Runner::new(&bytes)?;
        let got = runner.answers(&inputs)?;
        let (max_output_error, mean_output_error) = errors(
            got.iter()
                .zip(&base)
                .flat_map(|(g, b)| g.outputs.iter().zip(&b.outputs)),
        );
        let continuous: Vec<(&Vec<f32>, &Vec<f32>)> = got
            .iter()
            .zip(&base)
            .filter_map(|(g, b)| g.action.as_ref().ok().zip(b.action.as_ref().ok()))
            .collect();
        let (max_action_error, mean_action_error) = if continuous.is_empty() {
            (None, None)
        } else {
            let (m, mean) = errors(continuous.iter().flat_map(|(g, b)| g.iter().zip(b.iter())));
            (Some(m), Some(mean))
        };
        let discrete: Vec<bool> = got
            .iter()
            .zip(&base)
            .filter_map(|(g, b)| match (&g.action, &b.action) {
                (Err(x), Err(y)) => Some(x == y),
                _ => None,
            })
            .collect();
        let greedy_agreement = (!discrete.is_empty())
            .then(|| discrete.iter().filter(|&&x| x).count() as f64 / discrete.len() as f64);
        let weight_bytes = runner.policy.file().payload().len();
        let mut i = 0;
        let rate = median_rate(
            a.rounds,
            1000,
            || Ok(()),
            |_| {
                let input = &inputs[i % inputs.len()];
                i += 1;
                runner.step(input, |d| {
                    std::hint::black_box(d.outputs[0]);
                })
            },
        )?;
        let row = Row {
            weights: label,
            file_bytes: bytes.len(),
            weight_bytes,
            us_per_action: 1e6 / rate,
            steps: inputs.len(),
            max_output_error,
            mean_output_error,
            max_action_error,
            mean_action_error,
            greedy_agreement,
        };
        emit(a.json, &row, || {
            let pair = |m: Option<f32>, mean: Option<f64>| match (m, mean) {
                (Some(m), Some(mean)) => format!("{m:.2e} / {mean:.2e}"),
                _ => "-".into(),
            };
            outln!(
                "| {} | {} | {} | {:.2} | {:.2e} / {:.2e} | {} | {} |",
                row.weights,
                row.file_bytes,
                row.weight_bytes,
                row.us_per_action,
                row.max_output_error,
                row.mean_output_error,
                pair(row.max_action_error, row.mean_action_error),
                row.greedy_agreement
                    .map_or("-".into(), |g| format!("{:.2}%", 100.0 * g))
            );
        })?;
    }
    Ok(())
}
