//! Policies: what turns network outputs into an action.

use phaserl_export::{Head, PolicyFile};

use crate::batch::{LANES, Vector};
use crate::estimator::PhaseEstimator;
use crate::gru::RecurrentState;
use crate::network::{Buffers, LayerInput, Network, Observation, SliceWorkspace};
use crate::{Error, Result};

/// An action chosen by a policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action<'w> {
    /// The index of a discrete action.
    Discrete(usize),
    /// A continuous action within the policy's bounds.
    Continuous(&'w [f32]),
}

/// A policy's decision: the network's raw outputs and the action they give.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision<'w> {
    /// Q-values (Q policy) or the pre-scaling actor outputs in `[-1, 1]` (actor).
    pub outputs: &'w [f32],
    /// The chosen action.
    pub action: Action<'w>,
}

/// An actor output `y` in `[-1, 1]` as an action in `[low, high]`: `mid + half * y`, clamped.
/// The trainer explores through this same map, so what it stores is what a device would do.
pub fn to_bounds(y: f32, low: f32, high: f32) -> f32 {
    let (mid, half) = ((high + low) * 0.5, (high - low) * 0.5);
    let a = mid + half * y;
    // `f32::clamp`'s result for ordered bounds, without its panic on unordered ones.
    if a < low {
        low
    } else if a > high {
        high
    } else {
        a
    }
}

/// The index of the largest value; ties go to the lowest index.
pub fn argmax(values: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in values.iter().enumerate() {
        if v > values[best] {
            best = i;
        }
    }
    best
}

/// A policy: a file's network and its head. A Q policy (`Head::QValues`) acts greedily on
/// its Q-values; an actor (`Head::Actor`) maps its outputs `y` in `[-1, 1]` onto the file's
/// action bounds, `a = mid + half * y` with `mid = (high + low) / 2`, `half = (high - low) / 2`,
/// clamped into the bounds.
#[derive(Debug, Clone)]
pub struct Policy<'a> {
    network: Network<'a>,
    head: Head,
}

impl<'a> Policy<'a> {
    /// Parses, checks and loads a policy from `bytes`, which it borrows (no copy is made).
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Self> {
        let file = PolicyFile::parse(bytes)?;
        let head = file.header().head;
        Ok(Policy {
            network: Network::new(file)?,
            head,
        })
    }

    /// [`from_bytes`](Self::from_bytes), also checking that `workspace` is wide enough.
    pub fn load<W: Buffers + ?Sized>(bytes: &'a [u8], workspace: &W) -> Result<Self> {
        let policy = Self::from_bytes(bytes)?;
        policy.check_capacity(workspace)?;
        Ok(policy)
    }

    /// The policy file it reads its weights from (header, layout, checksum).
    pub fn file(&self) -> &PolicyFile<'a> {
        self.network.file()
    }

    /// Entries an observation has.
    pub fn observation_dim(&self) -> usize {
        self.network.observation_dim()
    }

    /// Outputs the network gives: Q-values, or an actor's action dimensions.
    pub fn output_dim(&self) -> usize {
        self.network.output_dim()
    }

    /// The width each of a workspace's two buffers needs (the widest layer's).
    pub fn required_capacity(&self) -> usize {
        self.network.required_capacity()
    }

    /// Refuses `workspace` with [`Error::Capacity`] when its buffers are narrower than
    /// [`required_capacity`](Self::required_capacity).
    pub fn check_capacity<W: Buffers + ?Sized>(&self, workspace: &W) -> Result<()> {
        self.network.check_capacity(workspace)
    }

    /// Hidden-state values a recurrent policy keeps between steps (0 for a feed-forward one).
    pub fn state_len(&self) -> usize {
        self.network.state_len()
    }

    /// What its outputs are: Q-values or an actor's.
    pub fn head(&self) -> Head {
        self.head
    }

    /// The decision for `obs` at `phase`, with `state` carrying a recurrent policy's memory
    /// from the previous step (empty for a feed-forward one) and the observation as values or
    /// little-endian bytes: the one forward pass that [`act`](Self::act) and
    /// [`step`](Self::step) wrap, for callers that hold the state in a slice (the C interface,
    /// replay).
    pub fn decide<'w, W: Buffers + ?Sized>(
        &self,
        workspace: &'w mut W,
        state: &mut [f32],
        obs: Observation<'_>,
        phase: f32,
    ) -> Result<Decision<'w>> {
        self.decide_probed(workspace, state, obs, phase, |_, _| {})
    }

    /// [`decide`](Self::decide), showing `probe` every layer's input (layer index, values)
    /// before the layer runs: to calibrate an integer export from f32 activations, or to compare
    /// an integer network's int8 activations with another implementation's.
    pub fn decide_probed<'w, W: Buffers + ?Sized>(
        &self,
        workspace: &'w mut W,
        state: &mut [f32],
        obs: Observation<'_>,
        phase: f32,
        probe: impl FnMut(usize, LayerInput<'_>),
    ) -> Result<Decision<'w>> {
        let (y, spare) = self.network.forward(workspace, state, obs, phase, probe)?;
        self.decision(y, spare)
    }

    /// The network's outputs `y` as a decision: the greedy action, or the actor's outputs
    /// mapped onto the bounds (written into `spare`). Always inlined: called out of line, it
    /// cost the Freeway DQN's integer action 1,560 instructions (10%) on the Cortex-M4F.
    #[inline(always)]
    fn decision<'w>(&self, y: &'w [f32], spare: &'w mut [f32]) -> Result<Decision<'w>> {
        match self.head {
            Head::QValues => Ok(Decision {
                outputs: y,
                action: Action::Discrete(argmax(y)),
            }),
            Head::Actor => {
                let file = self.network.file();
                let layout = file.layout();
                let (Some(low), Some(high)) = (&layout.action_low, &layout.action_high) else {
                    return Err(Error::WrongHead {
                        found: "q-values",
                        wanted: "actor",
                    });
                };
                let (low, high) = (file.array(low), file.array(high));
                let action = &mut spare[..y.len()];
                for ((a, &y), (l, h)) in action.iter_mut().zip(y).zip(low.iter().zip(high.iter())) {
                    *a = to_bounds(y, l, h);
                }
                Ok(Decision {
                    outputs: y,
                    action: Action::Continuous(action),
                })
            }
        }
    }

    /// The decision of a feed-forward policy for `obs` at `phase`. A recurrent policy refuses
    /// with [`Error::StateCapacity`]: it needs [`step`](Self::step).
    pub fn act<'w, W: Buffers + ?Sized>(
        &self,
        workspace: &'w mut W,
        obs: &[f32],
        phase: f32,
    ) -> Result<Decision<'w>> {
        self.decide(workspace, &mut [], Observation::Values(obs), phase)
    }

    /// Observations [`act_many`](Self::act_many) takes a pass.
    pub const BATCH_ROWS: usize = LANES;

    /// Values of scratch memory [`act_many`](Self::act_many) needs: two activation buffers
    /// for [`BATCH_ROWS`](Self::BATCH_ROWS) observations, and two for one observation.
    pub fn batch_scratch_len(&self) -> usize {
        let width = self.required_capacity();
        2 * LANES * width + 2 * width
    }

    /// The decisions of a feed-forward policy for many observations: `obs` holds one
    /// [`observation_dim`](Self::observation_dim) row per entry of `phases`, and `each` is
    /// handed every row's index and decision, in order. Each decision is bit for bit what
    /// [`act`](Self::act) gives that row, but a wide network runs several times faster:
    /// [`BATCH_ROWS`](Self::BATCH_ROWS) rows a pass, laid out side by side, share each
    /// weight the pass reads, and each row's sums keep the documented order.
    ///
    /// `scratch` holds at least [`batch_scratch_len`](Self::batch_scratch_len) values (else
    /// [`Error::Capacity`]). Rows sorted by [`weight_sets`](Self::weight_sets) run fastest
    /// through a phase table or a spline over more than four control points. On an error,
    /// `each` has seen every row before the first that has one, and the error is the one
    /// `act` gives that row. Networks with integer or GRU layers run one row at a time.
    pub fn act_many(
        &self,
        scratch: &mut [f32],
        obs: &[f32],
        phases: &[f32],
        each: impl FnMut(usize, Decision<'_>),
    ) -> Result<()> {
        self.many::<wide::f32x8>(scratch, obs, phases, each)
    }

    /// [`act_many`](Self::act_many) compiled for AVX's 256-bit registers, with the same bits,
    /// about twice as fast as the baseline x86-64 build.
    ///
    /// # Safety
    ///
    /// The CPU must have AVX (`is_x86_feature_detected!("avx")`): the function runs its
    /// instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    pub fn act_many_avx(
        &self,
        scratch: &mut [f32],
        obs: &[f32],
        phases: &[f32],
        each: impl FnMut(usize, Decision<'_>),
    ) -> Result<()> {
        self.many::<crate::batch::avx::Avx>(scratch, obs, phases, each)
    }

    /// Which weight sets a phase layer uses at `phase` (`None` for a policy without phase
    /// layers): rows whose phases use the same sets share their work in
    /// [`act_many`](Self::act_many).
    pub fn weight_sets(&self, phase: f32) -> Result<Option<[u16; 4]>> {
        match &self.network.phase {
            Some(mixer) => Ok(Some(mixer.eval(phase)?.indices)),
            None => Ok(None),
        }
    }

    /// The body of [`act_many`](Self::act_many), inlined into both entry points so that each
    /// compiles it for its own registers.
    #[inline(always)]
    fn many<V: Vector>(
        &self,
        scratch: &mut [f32],
        obs: &[f32],
        phases: &[f32],
        mut each: impl FnMut(usize, Decision<'_>),
    ) -> Result<()> {
        let needed = self.batch_scratch_len();
        if scratch.len() < needed {
            return Err(Error::Capacity {
                needed,
                capacity: scratch.len(),
            });
        }
        let d = self.observation_dim();
        if obs.len() != phases.len() * d {
            return Err(Error::ObservationLength {
                expected: phases.len() * d,
                got: obs.len(),
            });
        }
        let width = self.required_capacity();
        let (lanes, one) = scratch[..needed].split_at_mut(2 * LANES * width);
        let (front, back) = lanes.as_chunks_mut::<LANES>().0.split_at_mut(width);
        let batches = self.network.batches();
        for (c, p) in phases.chunks(LANES).enumerate() {
            let first = c * LANES;
            let o = &obs[first * d..(first + p.len()) * d];
            let (row, spare) = one.split_at_mut(width);
            if batches && let Ok(n) = self.network.forward_lanes::<V>(front, back, row, o, p) {
                for lane in 0..p.len() {
                    for (v, x) in row[..n].iter_mut().zip(front.iter()) {
                        *v = x[lane];
                    }
                    each(first + lane, self.decision(&row[..n], spare)?);
                }
                continue;
            }
            // One row at a time: a network the lanes do not serve, or a pass that met an
            // error, which `act` then finds in its row.
            let mut ws = SliceWorkspace::new(one);
            for (r, &phase) in p.iter().enumerate() {
                each(first + r, self.act(&mut ws, &o[r * d..r * d + d], phase)?);
            }
        }
        Ok(())
    }

    /// One step of a recurrent policy (feed-forward ones work too and ignore `state`): the
    /// decision for `obs` at `phase`, with `state` carrying the GRU's memory from the previous
    /// step. [`RecurrentState::reset`] it at an episode's start.
    pub fn step<'w, W: Buffers + ?Sized, const H: usize>(
        &self,
        workspace: &'w mut W,
        state: &mut RecurrentState<H>,
        obs: &[f32],
        phase: f32,
    ) -> Result<Decision<'w>> {
        self.decide(
            workspace,
            &mut state.values,
            Observation::Values(obs),
            phase,
        )
    }

    /// The phase estimator the file carries, at phase 0: for policies whose phase the device
    /// computes from its own observation (`None` when the caller supplies the phase).
    pub fn estimator(&self) -> Result<Option<PhaseEstimator>> {
        self.network
            .file()
            .header()
            .estimator
            .map(PhaseEstimator::new)
            .transpose()
    }

    /// Whether the policy keeps a hidden state between steps.
    pub fn is_recurrent(&self) -> bool {
        self.network.state_len() > 0
    }
}
