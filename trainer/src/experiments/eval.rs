//! Greedy evaluation through the runtime crate: the numbers reported are the ones a device
//! running the exported bytes would produce.

use phaserl_runtime::probe::LayerInput;
use phaserl_runtime::{Action, Observation, PhaseEstimator, Policy, SliceWorkspace};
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

impl EvalStats {
    /// From every episode's steps and return, and the steps counted at each of the policy's
    /// estimator phases (empty without one).
    fn of(steps: &[f64], returns: &[f64], at_phase: &[u64]) -> Self {
        let total: u64 = at_phase.iter().sum();
        EvalStats {
            episodes: steps.len(),
            steps: Interval::of(steps),
            ret: Interval::of(returns),
            phase_occupancy: (total > 0)
                .then(|| at_phase.iter().map(|&c| c as f64 / total as f64).collect()),
        }
    }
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
///
/// Without a log, a feed-forward policy on an environment whose episodes depend only on the
/// seed and their index ([`Environment::draws_only_at_reset`]) runs its episodes side by side,
/// its decisions batched through [`Policy::act_many`]: the same decisions, bit for bit, so the
/// same results as one episode after another (anything that goes wrong there runs them again
/// one after another, which reports it as always). Either way `env` is left mid-evaluation:
/// reset it before using it again.
pub fn evaluate_recorded<E: Environment + ?Sized>(
    env: &mut E,
    policy: Option<&Policy<'_>>,
    episodes: usize,
    seed: u64,
    log: Option<&mut Recorder>,
) -> Result<EvalStats> {
    if let (None, Some(p)) = (&log, policy)
        && episodes > 1
        && !p.is_recurrent()
        && env.draws_only_at_reset()
        && p.observation_dim() == env.observation_dim()
        && let Ok(stats) = evaluate_side_by_side(env, p, episodes, seed)
    {
        return Ok(stats);
    }
    evaluate_probed(env, policy, episodes, seed, log, |_, _| {})
}

/// The phase the policy's own estimator gives `obs`, counted in `at_phase` (a slot per
/// estimator phase: they are `2 pi i / n` exactly as it computes them).
fn counted_phase(est: &mut PhaseEstimator, obs: &[f32], at_phase: &mut [u64]) -> Result<f32> {
    let phase = est.phase(obs)?;
    let n = at_phase.len();
    let i = (phase / phaserl_runtime::math::CYCLE * n as f32).round() as usize;
    at_phase[i % n] += 1;
    Ok(phase)
}

/// Episodes a side-by-side evaluation keeps running at once: four passes of `act_many`.
const SIDE_BY_SIDE: usize = 4 * Policy::BATCH_ROWS;

/// One episode of a side-by-side evaluation.
struct Running {
    /// The environment's state, between steps.
    state: Vec<u8>,
    /// The policy's own phase estimator, if it carries one.
    estimator: Option<PhaseEstimator>,
    observation: Vec<f32>,
    phase: f32,
    index: usize,
    steps: u32,
    ret: f64,
    done: bool,
}

/// [`evaluate`] of a feed-forward `policy` with up to 64 episodes running at
/// once, each in its own saved environment state, for an environment that
/// [draws only at reset](Environment::draws_only_at_reset): episode `e` starts from the state
/// after `e + 1` resets from `seed`, as it does one after another, and its steps are the same
/// decisions of the same policy. An environment that cannot save its state, or a policy whose
/// actions do not fit it, is an error ([`evaluate_recorded`] then runs the episodes one after
/// another).
pub fn evaluate_side_by_side<E: Environment + ?Sized>(
    env: &mut E,
    policy: &Policy<'_>,
    episodes: usize,
    seed: u64,
) -> Result<EvalStats> {
    let space = env.action_space();
    let estimator = policy.estimator()?;
    let mut at_phase = vec![0u64; estimator.map_or(0, |e| e.spec().phases as usize)];
    env.reset(Some(seed));
    checked(env)?;
    let mut next_start = env.save_state()?;
    let (mut started, mut results) = (0usize, Vec::new());
    let mut running: Vec<Running> = Vec::new();
    let mut scratch = vec![0.0f32; policy.batch_scratch_len()];
    let (mut rows, mut phases, mut actions) = (Vec::new(), Vec::new(), Vec::new());
    let width = policy.output_dim();
    loop {
        while running.len() < SIDE_BY_SIDE && started < episodes {
            if started > 0 {
                env.load_state(&next_start)?;
                env.reset(None);
                checked(env)?;
                next_start = env.save_state()?;
            }
            // `env` is in the state `next_start` holds: just reset (and saved) there.
            let mut estimator = estimator;
            if let Some(e) = &mut estimator {
                e.reset();
            }
            running.push(Running {
                state: next_start.clone(),
                estimator,
                observation: env.observation().to_vec(),
                phase: env.phase(),
                index: started,
                steps: 0,
                ret: 0.0,
                done: false,
            });
            results.push((0.0, 0.0));
            started += 1;
        }
        if running.is_empty() {
            break;
        }
        rows.clear();
        phases.clear();
        for r in &mut running {
            let phase = match &mut r.estimator {
                Some(est) => counted_phase(est, &r.observation, &mut at_phase)?,
                None => r.phase,
            };
            rows.extend_from_slice(&r.observation);
            phases.push(phase);
        }
        actions.clear();
        let mut fits = true;
        let mut take = |_: usize, d: phaserl_runtime::Decision<'_>| match (d.action, &space) {
            (Action::Continuous(a), ActionSpace::Continuous { low, .. })
                if a.len() == low.len() =>
            {
                actions.extend_from_slice(a)
            }
            _ => fits = false,
        };
        act_many(policy, &mut scratch, &rows, &phases, &mut take)?;
        if !fits || actions.len() != running.len() * width {
            return Err(Error::Mismatch(
                "the policy's actions do not fit the task's action space".into(),
            ));
        }
        for (r, action) in running.iter_mut().zip(actions.chunks_exact(width.max(1))) {
            env.load_state(&r.state)?;
            let s = env.step(Action::Continuous(action));
            checked(env)?;
            r.steps += 1;
            r.ret += f64::from(s.reward);
            if s.terminated || s.truncated {
                results[r.index] = (f64::from(r.steps), r.ret);
                r.done = true;
            } else {
                r.state = env.save_state()?;
                r.observation.clear();
                r.observation.extend_from_slice(env.observation());
                r.phase = env.phase();
            }
        }
        running.retain(|r| !r.done);
    }
    let (steps, returns): (Vec<f64>, Vec<f64>) = results.into_iter().unzip();
    Ok(EvalStats::of(&steps, &returns, &at_phase))
}

/// [`Policy::act_many`] on this host's widest registers: compiled for AVX where the CPU has
/// it (the same bits either way). What every batch of decisions on a host goes through.
pub fn act_many(
    policy: &Policy<'_>,
    scratch: &mut [f32],
    obs: &[f32],
    phases: &[f32],
    each: impl FnMut(usize, phaserl_runtime::Decision<'_>),
) -> std::result::Result<(), phaserl_runtime::Error> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: the CPU has AVX, checked on the line above.
        return unsafe { policy.act_many_avx(scratch, obs, phases, each) };
    }
    policy.act_many(scratch, obs, phases, each)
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
                Some(est) => counted_phase(est, obs, &mut at_phase)?,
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
    Ok(EvalStats::of(&steps, &returns, &at_phase))
}
