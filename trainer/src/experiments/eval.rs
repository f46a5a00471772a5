//! Greedy evaluation through the runtime crate: the numbers reported are the ones a device
//! running the exported bytes would produce.

use phaserl_runtime::probe::LayerInput;
use phaserl_runtime::{Action, Observation, Policy, SliceWorkspace};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::envs::{ActionSpace, Environment, checked};
use crate::files::replay_log::Recorder;
use crate::{Error, Result};

/// A mean with the half-width of its 95% interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// The mean.
    pub mean: f64,
    /// Half-width of the 95% interval: `t_{0.975, n-1} * sd / sqrt(n)`.
    pub ci95: f64,
}

/// Student's t quantile `t_{0.975, df}`: exact for small `df`, the normal 1.96 beyond 30.
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    if df == 0 {
        f64::NAN
    } else {
        T.get(df - 1).copied().unwrap_or(1.96)
    }
}

impl Interval {
    /// The mean of `values` and its 95% interval (NaN width for fewer than two values).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
        Interval {
            mean,
            ci95: t975(values.len().saturating_sub(1)) * (var / n).sqrt(),
        }
    }
}

/// What an evaluation measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EvalStats {
    /// Episodes run.
    pub episodes: usize,
    /// Steps per episode.
    pub steps: Interval,
    /// Return per episode.
    pub ret: Interval,
    /// For a policy that carries a phase estimator, the share of all steps at each of its `n`
    /// phases (`2 pi i / n`, `i` from 0): which bands of the motion the policy's steps spend
    /// their time in.
    pub phase_occupancy: Option<Vec<f64>>,
}

/// Runs `episodes` episodes of `env`, acting greedily with `policy` through the runtime, or
/// uniformly at random (seeded by `seed`) without one. A policy that carries a phase estimator
/// computes its own phase from each observation, as a device does (reset at every episode's
/// start); any other reads the environment's.
pub fn evaluate<E: Environment + ?Sized>(
    env: &mut E,
    policy: Option<&Policy<'_>>,
    episodes: usize,
    seed: u64,
) -> Result<EvalStats> {
    evaluate_recorded(env, policy, episodes, seed, None)
}

/// [`evaluate`], recording every step of the policy into `log` when one is given.
pub fn evaluate_recorded<E: Environment + ?Sized>(
    env: &mut E,
    policy: Option<&Policy<'_>>,
    episodes: usize,
    seed: u64,
    log: Option<&mut Recorder>,
) -> Result<EvalStats> {
    evaluate_probed(env, policy, episodes, seed, log, |_, _| {})
}

/// [`evaluate_recorded`], showing `probe` every layer's input at every step
/// ([`Policy::decide_probed`]): what an integer export calibrates its activation ranges from.
pub fn evaluate_probed<E: Environment + ?Sized>(
    env: &mut E,
    policy: Option<&Policy<'_>>,
    episodes: usize,
    seed: u64,
    mut log: Option<&mut Recorder>,
    mut probe: impl FnMut(usize, LayerInput<'_>),
) -> Result<EvalStats> {
    if episodes == 0 {
        return Err(Error::Usage("evaluate at least one episode".into()));
    }
    let space = env.action_space();
    if let Some(p) = policy {
        let want = p.observation_dim();
        if want != env.observation_dim() {
            return Err(Error::Mismatch(format!(
                "the policy reads {want} observation values, the environment gives {}",
                env.observation_dim()
            )));
        }
    }
    let mut estimator = policy.map(Policy::estimator).transpose()?.flatten();
    // Buffers sized from the policy itself: whatever width it has, it fits.
    let mut memory = vec![0.0f32; 2 * policy.map_or(1, |p| p.required_capacity())];
    let mut ws = SliceWorkspace::new(&mut memory);
    let mut state = vec![0.0f32; policy.map_or(0, |p| p.state_len())];
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    let mut random_action = Vec::new();
    env.reset(Some(seed));
    checked(env)?;
    // Grown as episodes finish: nothing is reserved up front from a count a user typed.
    let (mut steps, mut returns) = (Vec::new(), Vec::new());
    let mut at_phase = vec![0u64; estimator.map_or(0, |e| e.spec().phases as usize)];
    for e in 0..episodes {
        if e > 0 {
            env.reset(None);
            checked(env)?;
        }
        // A recurrent policy starts every episode from a zero state, as after a device's reset.
        state.fill(0.0);
        if let Some(est) = &mut estimator {
            est.reset();
        }
        let (mut n, mut ret) = (0u32, 0.0f64);
        loop {
            let obs = env.observation();
            let phase = match &mut estimator {
                Some(est) => {
                    let phase = est.phase(obs)?;
                    // The estimator's phases are 2 pi i / n exactly as it computed them.
                    let n = at_phase.len();
                    let i = (phase / phaserl_runtime::math::CYCLE * n as f32).round() as usize;
                    at_phase[i % n] += 1;
                    phase
                }
                None => env.phase(),
            };
            let decision = match policy {
                Some(p) => Some(p.decide_probed(
                    &mut ws,
                    &mut state,
                    Observation::Values(obs),
                    phase,
                    &mut probe,
                )?),
                None => None,
            };
            if let (Some(log), Some(d)) = (log.as_deref_mut(), &decision) {
                log.push(n == 0, obs, phase, d)?;
            }
            let action = match (decision, &space) {
                (Some(d), ActionSpace::Discrete(_)) if matches!(d.action, Action::Discrete(_)) => {
                    d.action
                }
                (Some(d), ActionSpace::Continuous { low, .. }) if matches!(d.action, Action::Continuous(a) if a.len() == low.len()) => {
                    d.action
                }
                (Some(_), _) => {
                    return Err(Error::Mismatch(
                        "the policy's actions do not fit the task's action space".into(),
                    ));
                }
                (None, ActionSpace::Discrete(actions)) => {
                    Action::Discrete(rng.random_range(0..*actions))
                }
                (None, ActionSpace::Continuous { low, high }) => {
                    random_action.clear();
                    random_action
                        .extend(low.iter().zip(high).map(|(&l, &h)| rng.random_range(l..=h)));
                    Action::Continuous(&random_action)
                }
            };
            let s = env.step(action);
            checked(env)?;
            n += 1;
            ret += f64::from(s.reward);
            if s.terminated || s.truncated {
                break;
            }
        }
        steps.push(f64::from(n));
        returns.push(ret);
    }
    let total: u64 = at_phase.iter().sum();
    Ok(EvalStats {
        episodes,
        steps: Interval::of(&steps),
        ret: Interval::of(&returns),
        phase_occupancy: (total > 0)
            .then(|| at_phase.iter().map(|&c| c as f64 / total as f64).collect()),
    })
}
