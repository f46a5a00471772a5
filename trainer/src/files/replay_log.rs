//! Recording what the runtime did, step by step, into an episode log (the format lives in
//! `phaserl_export::log`; the bit-exact check in `phaserl_runtime::replay`).

use phaserl_export::log::f32_bytes;
use phaserl_export::log::{ActionKind, LogHeader, LogStep, LogWriter, LoggedAction};
use phaserl_runtime::{Action, Decision, Policy};

use crate::{Error, Result};

/// A log being recorded for one policy.
#[derive(Debug, Clone)]
pub struct Recorder {
    writer: LogWriter,
    steps: usize,
    limit: usize,
}

impl Recorder {
    /// A log of `policy` acting on `environment` (seeded with `seed`).
    pub fn new(policy: &Policy<'_>, environment: &str, seed: u64) -> Result<Self> {
        let header = policy.file().header();
        let dim =
            |v: usize| u32::try_from(v).map_err(|_| Error::Mismatch("width too large".into()));
        let action = match header.head {
            phaserl_export::Head::QValues => ActionKind::Discrete,
            phaserl_export::Head::Actor => ActionKind::Continuous {
                dim: dim(policy.output_dim())?,
            },
        };
        let writer = LogWriter::new(&LogHeader {
            policy_crc: policy.file().checksum(),
            environment,
            seed,
            observation_dim: dim(policy.observation_dim())?,
            output_dim: dim(policy.output_dim())?,
            action,
        })?;
        Ok(Recorder {
            writer,
            steps: 0,
            limit: usize::MAX,
        })
    }

    /// Records only the first `limit` steps (the log is then a prefix of the run, short
    /// enough for a device's flash); later steps are dropped.
    pub fn with_limit(self, limit: usize) -> Self {
        Recorder { limit, ..self }
    }

    /// Records one step: the inputs the policy got and its decision. `reset` marks an
    /// episode's first step (the recurrent state was zeroed before it).
    pub fn push(
        &mut self,
        reset: bool,
        obs: &[f32],
        phase: f32,
        decision: &Decision<'_>,
    ) -> Result<()> {
        if self.steps >= self.limit {
            return Ok(());
        }
        let (obs, outputs) = (f32_bytes(obs), f32_bytes(decision.outputs));
        let continuous;
        let action = match decision.action {
            Action::Discrete(a) => LoggedAction::Discrete(
                u32::try_from(a).map_err(|_| Error::Mismatch("action index too large".into()))?,
            ),
            Action::Continuous(values) => {
                continuous = f32_bytes(values);
                LoggedAction::Continuous(&continuous)
            }
        };
        self.writer.push(&LogStep {
            reset,
            phase: phase.to_bits(),
            obs: &obs,
            outputs: &outputs,
            action,
        })?;
        self.steps += 1;
        Ok(())
    }

    /// Steps recorded.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The log's bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.writer.into_bytes()
    }
}

/// What a replay's first mismatch was, in words (`phaserl replay` and the Python package's
/// `replay` say it alike).
pub fn difference_text(difference: &phaserl_runtime::replay::Difference) -> String {
    use phaserl_runtime::replay::Difference;
    match *difference {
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
    }
}
