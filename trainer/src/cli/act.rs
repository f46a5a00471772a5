//! `phaserl act`: one observation (or a sequence) through the runtime.

use std::path::PathBuf;

use phaserl_runtime::{Action, Observation, Policy, SliceWorkspace};
use serde::Serialize;

use crate::cli::output::check_output;
use crate::{Error, Result, files::policy_file};

#[derive(clap::Args, Debug)]
pub(super) struct ActArgs {
    /// The policy file.
    policy: PathBuf,
    /// The observation, comma-separated; several steps separated by `;` run as one sequence
    /// from a zero hidden state ("0.1,0.2;0.3,0.4").
    #[arg(long, allow_hyphen_values = true, required_unless_present = "obs_file")]
    obs: Option<String>,
    /// The observations as CSV, one step a line (`-`: standard input), run as one sequence. An
    /// optional header names the columns; a column named `phase` gives each step's phase.
    /// Blank lines and lines starting with `#` are skipped.
    #[arg(long, value_name = "FILE", conflicts_with = "obs")]
    obs_file: Option<PathBuf>,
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

pub(super) fn act(a: ActArgs) -> Result<()> {
    if let Some(record) = &a.record {
        let mut inputs = vec![a.policy.as_path()];
        inputs.extend(a.obs_file.as_deref());
        check_output("--record", record, &inputs)?;
    }
    let bytes = policy_file::read_policy(&a.policy)?;
    let policy = Policy::from_bytes(&bytes)?;
    // Buffers sized from the policy: any width it has fits.
    let mut memory = vec![0.0f32; 2 * policy.required_capacity()];
    let mut ws = SliceWorkspace::new(&mut memory);
    let (obs, file_phases) = match (&a.obs, &a.obs_file) {
        (Some(text), _) => (
            text.split(';')
                .map(|s| numbers(s, "--obs"))
                .collect::<Result<Vec<_>>>()?,
            None,
        ),
        (None, Some(path)) => read_obs_file(path)?,
        (None, None) => return Err(Error::Usage("give --obs or --obs-file".into())),
    };
    let mut estimator = policy.estimator()?;
    if estimator.is_some() && (a.phase.is_some() || file_phases.is_some()) {
        return Err(Error::Usage(
            "this policy computes its phase with its estimator: leave out --phase (and the \
             phase column)"
                .into(),
        ));
    }
    if a.phase.is_some() && file_phases.is_some() {
        return Err(Error::Usage(
            "--phase and the --obs-file's phase column both give the phase: keep one".into(),
        ));
    }
    let mut phases = match (&mut estimator, &a.phase, file_phases) {
        (Some(e), _, _) => obs
            .iter()
            .map(|o| e.phase(o))
            .collect::<std::result::Result<Vec<_>, _>>()?,
        (None, Some(p), _) => p
            .split(';')
            .map(|s| match numbers(s, "--phase")?[..] {
                [phase] => Ok(phase),
                ref several => Err(Error::Usage(format!(
                    "--phase takes one phase per step (steps separated by ';'), not {} values in \
                     {s:?}",
                    several.len()
                ))),
            })
            .collect::<Result<Vec<_>>>()?,
        (None, None, Some(from_file)) => from_file,
        (None, None, None) => vec![0.0],
    };
    if obs.is_empty() {
        return Err(Error::Usage("no observation to act on".into()));
    }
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
    let mut state = vec![0.0f32; policy.state_len()];
    let mut log = match &a.record {
        Some(_) => Some(crate::files::replay_log::Recorder::new(
            &policy, "sequence", 0,
        )?),
        None => None,
    };
    for (t, (o, &p)) in obs.iter().zip(&phases).enumerate() {
        let d = policy.decide(&mut ws, &mut state, Observation::Values(o), p)?;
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
            outln!("{}", serde_json::to_string(&line)?);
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

/// Comma-separated numbers; an error names `what` (a flag, or a file and line) and the value.
fn numbers(s: &str, what: &str) -> Result<Vec<f32>> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f32>()
                .map_err(|e| Error::Usage(format!("{what}: {v:?}: {e}")))
        })
        .collect()
}

/// Each step's observation and, where given, each step's phase.
type Steps = (Vec<Vec<f32>>, Option<Vec<f32>>);

/// The steps of an `--obs-file`: each line's observation and, where the header names a `phase`
/// column, each line's phase.
fn read_obs_file(path: &std::path::Path) -> Result<Steps> {
    let (text, name) = if path.as_os_str() == "-" {
        let stdin = std::path::Path::new("stdin");
        let text = std::io::read_to_string(std::io::stdin()).map_err(Error::io(stdin))?;
        (text, "stdin".to_owned())
    } else {
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        (text, path.display().to_string())
    };
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
        .peekable();
    // A first line that is not all numbers is the header.
    let mut phase_column = None;
    if let Some((_, first)) = lines.peek()
        && first.split(',').any(|v| v.trim().parse::<f32>().is_err())
    {
        let columns: Vec<&str> = first.split(',').map(str::trim).collect();
        phase_column = columns.iter().position(|c| *c == "phase");
        lines.next();
    }
    let mut obs = Vec::new();
    let mut phases = phase_column.map(|_| Vec::new());
    for (number, line) in lines {
        let mut values = numbers(line, &format!("--obs-file {name} line {number}"))?;
        if let (Some(at), Some(phases)) = (phase_column, &mut phases) {
            if at >= values.len() {
                return Err(Error::Usage(format!(
                    "--obs-file {name} line {number}: no phase column (it is column {})",
                    at + 1
                )));
            }
            phases.push(values.remove(at));
        }
        obs.push(values);
    }
    Ok((obs, phases))
}
