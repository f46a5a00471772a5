//! `phaserl act`: one observation (or a sequence) through the runtime.

use super::*;

#[derive(clap::Args, Debug)]
pub(super) struct ActArgs {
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
        check_output("--record", record, &[&a.policy])?;
    }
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
