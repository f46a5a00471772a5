//! The phase-functioned multi-layer perceptron (and its plain special case), evaluated over a
//! policy file's bytes into a caller-owned [`Workspace`].

use phaserl_export::{Activation, GateLayout, LayerLayout, LayerSpec, PolicyFile, Variant};

use crate::gru::GruWeights;
use crate::layers::DenseWeights;
use crate::phase::{self, PhaseFunction};
use crate::{Error, Result};

/// The runtime's only RAM: two activation buffers of `N` values each, used in turn by the layers.
///
/// `N` must be at least the policy's widest layer (see [`Mlp::required_capacity`]); a policy
/// that needs more is refused with [`Error::Capacity`], never overrun. A workspace is plain data:
/// put it in a `static`, on the stack, or anywhere else.
#[derive(Debug, Clone)]
pub struct Workspace<const N: usize> {
    pub(crate) front: [f32; N],
    pub(crate) back: [f32; N],
}

impl<const N: usize> Workspace<N> {
    /// A zeroed workspace; `const`, so it can initialise a `static`.
    pub const fn new() -> Self {
        Workspace {
            front: [0.0; N],
            back: [0.0; N],
        }
    }

    /// Values each buffer holds.
    pub const fn capacity(&self) -> usize {
        N
    }
}

impl<const N: usize> Default for Workspace<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// A feed-forward network over the weights of a parsed policy file.
#[derive(Debug, Clone)]
pub struct Mlp<'a> {
    file: PolicyFile<'a>,
    phase: Option<PhaseFunction>,
}

impl<'a> Mlp<'a> {
    /// The network a checked policy file describes.
    pub fn new(file: PolicyFile<'a>) -> Result<Self> {
        let phase = match file.header().variant {
            Variant::Functioned { control_points } => {
                Some(PhaseFunction::new(usize::from(control_points))?)
            }
            _ => None,
        };
        Ok(Mlp { file, phase })
    }

    /// The policy file behind the network.
    pub fn file(&self) -> &PolicyFile<'a> {
        &self.file
    }

    /// Values each workspace buffer must hold for this network.
    pub fn required_capacity(&self) -> usize {
        self.file.header().max_width()
    }

    /// Observation entries the network expects.
    pub fn observation_dim(&self) -> usize {
        self.file.header().observation_dim as usize
    }

    /// Outputs the network produces.
    pub fn output_dim(&self) -> usize {
        self.file.header().network_outputs()
    }

    /// Checks that `workspace` is wide enough for this network.
    pub fn check_capacity<const N: usize>(&self, _workspace: &Workspace<N>) -> Result<()> {
        let needed = self.required_capacity();
        if needed > N {
            return Err(Error::Capacity {
                needed,
                capacity: N,
            });
        }
        Ok(())
    }

    /// Hidden-state values the network keeps between steps (0 for a feed-forward network).
    pub fn state_len(&self) -> usize {
        self.file.header().state_len()
    }

    fn gate(
        &self,
        g: &GateLayout,
        inputs: usize,
        outputs: usize,
        activation: Activation,
    ) -> DenseWeights<'a> {
        DenseWeights {
            weights: self.file.array(&g.weights),
            bias: self.file.array(&g.bias),
            inputs,
            outputs,
            activation,
        }
    }

    fn layer(&self, i: usize) -> Option<Layer<'a>> {
        let spec = self.file.header().layers.get(i)?;
        let layout = self.file.layout().layers.get(i)?;
        Some(match (spec, layout) {
            (LayerSpec::Dense(d), LayerLayout::Dense(g)) => {
                Layer::Dense(self.gate(g, d.inputs as usize, d.outputs as usize, d.activation))
            }
            (LayerSpec::Gru(s), LayerLayout::Gru { z, r, h }) => {
                let (hw, iw) = (s.hidden as usize, s.inputs as usize);
                let [za, ra, ha] = GruWeights::GATES;
                Layer::Gru(GruWeights {
                    z: self.gate(z, hw + iw, hw, za),
                    r: self.gate(r, hw + iw, hw, ra),
                    h: self.gate(h, hw + iw, hw, ha),
                    inputs: iw,
                    hidden: hw,
                })
            }
            // The layout is computed from the header, so the kinds always agree.
            _ => return None,
        })
    }

    /// Writes the network's input (normalised observation, then the variant's phase inputs)
    /// into `buf` and returns its width.
    fn stage_input(&self, obs: &[f32], phase: f32, buf: &mut [f32]) -> Result<usize> {
        let expected = self.observation_dim();
        if obs.len() != expected {
            return Err(Error::ObservationLength {
                expected,
                got: obs.len(),
            });
        }
        if let Some(index) = obs.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFiniteObservation { index });
        }
        let layout = self.file.layout();
        match (&layout.observation_mean, &layout.observation_std) {
            (Some(mean), Some(std)) => {
                let (mean, std) = (self.file.array(mean), self.file.array(std));
                for ((dst, &x), (m, s)) in buf.iter_mut().zip(obs).zip(mean.iter().zip(std.iter()))
                {
                    *dst = normalise(x, m, s);
                }
            }
            _ => buf[..expected].copy_from_slice(obs),
        }
        let (extra, n) = phase::phase_inputs(self.file.header().variant, phase)?;
        buf[expected..expected + n].copy_from_slice(&extra[..n]);
        Ok(expected + n)
    }

    /// Runs a feed-forward network on `obs` at `phase` and returns its outputs, which live in
    /// `workspace`. A recurrent network needs [`step`](Self::step).
    pub fn forward<'w, const N: usize>(
        &self,
        workspace: &'w mut Workspace<N>,
        obs: &[f32],
        phase: f32,
    ) -> Result<&'w [f32]> {
        self.forward_with_spare(workspace, &mut [], obs, phase)
            .map(|(out, _)| out)
    }

    /// One step of a recurrent (or feed-forward) network: like [`forward`](Self::forward), and
    /// the GRU layers read and update `state` (zero it at an episode's start).
    pub fn step<'w, const N: usize>(
        &self,
        workspace: &'w mut Workspace<N>,
        state: &mut [f32],
        obs: &[f32],
        phase: f32,
    ) -> Result<&'w [f32]> {
        self.forward_with_spare(workspace, state, obs, phase)
            .map(|(out, _)| out)
    }

    /// [`forward`](Self::forward), also handing back the workspace buffer the outputs are not in.
    pub(crate) fn forward_with_spare<'w, const N: usize>(
        &self,
        workspace: &'w mut Workspace<N>,
        state: &mut [f32],
        obs: &[f32],
        phase: f32,
    ) -> Result<(&'w [f32], &'w mut [f32; N])> {
        self.check_capacity(workspace)?;
        let needed = self.state_len();
        if state.len() < needed {
            return Err(Error::StateCapacity {
                needed,
                capacity: state.len(),
            });
        }
        let cps = match &self.phase {
            Some(pf) => Some(pf.eval(phase)?),
            None => None,
        };
        let Workspace { front, back } = workspace;
        let mut width = self.stage_input(obs, phase, front)?;
        let (mut src, mut dst) = (front, back);
        let (mut i, mut state_at) = (0, 0);
        while let Some(layer) = self.layer(i) {
            match layer {
                Layer::Dense(l) => {
                    let (x, y) = (&src[..width], &mut dst[..l.outputs]);
                    match &cps {
                        Some(cps) => l.forward_phase(cps, x, y),
                        None => l.forward(x, y),
                    }
                    width = l.outputs;
                }
                Layer::Gru(g) => {
                    let (x, spare) = src.split_at_mut(width);
                    let h = &mut state[state_at..state_at + g.hidden];
                    g.step(cps.as_ref(), x, h, &mut dst[..], spare);
                    state_at += g.hidden;
                    width = g.hidden;
                }
            }
            core::mem::swap(&mut src, &mut dst);
            i += 1;
        }
        let out = &src[..width];
        if out.iter().any(|v| !v.is_finite()) {
            return Err(Error::NonFiniteOutput);
        }
        Ok((out, dst))
    }
}

/// One layer, as the forward pass reads it.
enum Layer<'a> {
    Dense(DenseWeights<'a>),
    Gru(GruWeights<'a>),
}

/// Observation normalisation, `(x - mean) / std`: the one definition the trainer uses too.
#[inline]
pub fn normalise(x: f32, mean: f32, std: f32) -> f32 {
    (x - mean) / std
}
