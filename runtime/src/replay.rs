//! Bit-exact replay of an episode log (see `phaserl_export::log`): the policy runs again on
//! every logged observation and phase, and its outputs and action are compared with the logged
//! ones bit for bit. A device can run this over a log in flash; the trainer's `phaserl replay`
//! is this function.

use phaserl_export::log::{Log, LoggedAction};

use crate::network::{Buffers, Observation};
use crate::policy::{Action, Policy};
use crate::{Error, Result};

/// What differed at the first mismatching step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Difference {
    /// Output `index` has other bits.
    Output {
        /// Which output.
        index: usize,
        /// The logged bits.
        logged: u32,
        /// The bits the policy gives now.
        replayed: u32,
    },
    /// The outputs agree but the action does not (a corrupted action field).
    Action,
    /// The policy's phase estimator gives another phase than the logged one.
    Phase {
        /// The logged bits.
        logged: u32,
        /// The bits the estimator gives now.
        replayed: u32,
    },
    /// The policy refuses the logged inputs now (it acted on them when the log was made).
    Refused(Error),
    /// The step's bytes cannot be decoded.
    Undecodable,
}

/// The first step where the replay and the log part ways.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mismatch {
    /// The step, counted from 0 over the whole log.
    pub step: usize,
    /// What differed.
    pub difference: Difference,
}

/// The outcome of a replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Replay {
    /// Steps that matched.
    pub matched: usize,
    /// The first mismatch, if any.
    pub mismatch: Option<Mismatch>,
}

impl Replay {
    /// Whether every step matched bit for bit.
    pub fn is_exact(&self) -> bool {
        self.mismatch.is_none()
    }
}

/// Replays `log` through `policy`, stopping at the first step that differs. The log must be
/// the policy's (same file checksum) and the buffers wide enough; otherwise nothing is
/// replayed and the error says why. A policy with a phase estimator recomputes every step's
/// phase from the logged observation and checks it against the logged phase too.
pub fn replay<W: Buffers + ?Sized>(
    policy: &Policy<'_>,
    log: &Log<'_>,
    workspace: &mut W,
    state: &mut [f32],
) -> Result<Replay> {
    let h = log.header();
    let file = policy.file();
    if h.policy_crc != file.checksum() {
        return Err(Error::LogPolicy {
            logged: h.policy_crc,
            loaded: file.checksum(),
        });
    }
    if h.observation_dim as usize != policy.observation_dim()
        || h.output_dim as usize != policy.output_dim()
    {
        return Err(Error::LogShape);
    }
    policy.check_capacity(workspace)?;
    let needed = policy.state_len();
    let Some(state) = state.get_mut(..needed) else {
        return Err(Error::StateCapacity {
            needed,
            capacity: state.len(),
        });
    };
    state.fill(0.0);
    let mut estimator = policy.estimator()?;
    let mut matched = 0;
    for (step, logged) in log.steps().enumerate() {
        let mismatch = |difference| {
            Ok(Replay {
                matched,
                mismatch: Some(Mismatch { step, difference }),
            })
        };
        let Ok(logged) = logged else {
            return mismatch(Difference::Undecodable);
        };
        if logged.reset {
            state.fill(0.0);
            if let Some(e) = &mut estimator {
                e.reset();
            }
        }
        let obs = Observation::Bytes(logged.observation());
        if let Some(e) = &mut estimator {
            let phase = match e.observe(obs) {
                Ok(p) => p,
                Err(err) => return mismatch(Difference::Refused(err)),
            };
            if phase.to_bits() != logged.phase {
                return mismatch(Difference::Phase {
                    logged: logged.phase,
                    replayed: phase.to_bits(),
                });
            }
        }
        let decision = match policy.decide(workspace, state, obs, logged.phase()) {
            Ok(d) => d,
            Err(e) => return mismatch(Difference::Refused(e)),
        };
        let want = logged.output_values();
        for (index, (w, &got)) in want.iter().zip(decision.outputs).enumerate() {
            if w.to_bits() != got.to_bits() {
                return mismatch(Difference::Output {
                    index,
                    logged: w.to_bits(),
                    replayed: got.to_bits(),
                });
            }
        }
        let same_action = match (decision.action, logged.action) {
            (Action::Discrete(a), LoggedAction::Discrete(b)) => a as u64 == u64::from(b),
            (Action::Continuous(a), LoggedAction::Continuous(b)) => {
                let b = phaserl_export::F32s::new(b);
                a.len() == b.len()
                    && a.iter()
                        .zip(b.iter())
                        .all(|(x, y)| x.to_bits() == y.to_bits())
            }
            _ => false,
        };
        if !same_action {
            return mismatch(Difference::Action);
        }
        matched += 1;
    }
    Ok(Replay {
        matched,
        mismatch: None,
    })
}
