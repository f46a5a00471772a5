//! The network a policy file describes: dense layers and GRU layers, phase-functioned or plain,
//! evaluated over the file's bytes into a caller-owned [`Workspace`].

use phaserl_export::{Activation, F32s, LayerSpec, PolicyFile};

use phaserl_export::layout::{GateLayout, LayerLayout};

use crate::gru::GruWeights;
use crate::integer::{self, IntegerLayer, Output};
use crate::layers::DenseWeights;
use crate::phase::{self, PhaseMixer};
use crate::{Error, Result};

/// The runtime's only RAM: two activation buffers of `N` values each, used in turn by the layers.
///
/// `N` must be at least the policy's widest layer (see [`Policy::required_capacity`](crate::Policy::required_capacity)); a policy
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

/// Two equal activation buffers a forward pass works in: a [`Workspace`], or a
/// [`SliceWorkspace`] over memory handed in at run time (as the C interface does).
pub trait Buffers {
    /// Values each buffer holds.
    fn width(&self) -> usize;
    /// The two buffers.
    fn split(&mut self) -> (&mut [f32], &mut [f32]);
}

impl<const N: usize> Buffers for Workspace<N> {
    fn width(&self) -> usize {
        N
    }
    fn split(&mut self) -> (&mut [f32], &mut [f32]) {
        (&mut self.front, &mut self.back)
    }
}

/// A workspace over a caller's slice, split into two halves.
#[derive(Debug)]
pub struct SliceWorkspace<'b> {
    front: &'b mut [f32],
    back: &'b mut [f32],
}

impl<'b> SliceWorkspace<'b> {
    /// Two buffers of `memory.len() / 2` values each.
    pub fn new(memory: &'b mut [f32]) -> Self {
        let half = memory.len() / 2;
        let (front, rest) = memory.split_at_mut(half);
        SliceWorkspace {
            front,
            back: &mut rest[..half],
        }
    }
}

impl Buffers for SliceWorkspace<'_> {
    fn width(&self) -> usize {
        self.front.len()
    }
    fn split(&mut self) -> (&mut [f32], &mut [f32]) {
        (self.front, self.back)
    }
}

/// An observation as the runtime reads it: values, or little-endian bytes (from a log or a
/// C buffer of unknown alignment).
#[derive(Debug, Clone, Copy)]
pub enum Observation<'o> {
    /// f32 values.
    Values(&'o [f32]),
    /// Little-endian f32 bytes.
    Bytes(F32s<'o>),
}

impl Observation<'_> {
    pub(crate) fn len(&self) -> usize {
        match self {
            Observation::Values(v) => v.len(),
            Observation::Bytes(b) => b.len(),
        }
    }

    pub(crate) fn get(&self, i: usize) -> f32 {
        match self {
            Observation::Values(v) => v[i],
            Observation::Bytes(b) => b.get(i).unwrap_or(f32::NAN),
        }
    }
}

/// One layer's input as a probe ([`Policy::decide_probed`](crate::Policy::decide_probed))
/// sees it.
#[derive(Debug, Clone, Copy)]
pub enum LayerInput<'s> {
    /// f32 values: the network's input, or the output of a layer with f32 activations.
    Values(&'s [f32]),
    /// An integer layer's int8 outputs, as the next layer reads them.
    Quantized(Quantized<'s>),
}

/// An int8 activation vector in the workspace (stored staged, as `FORMAT.md` describes).
#[derive(Debug, Clone, Copy)]
pub struct Quantized<'s> {
    words: &'s [f32],
    len: usize,
    zero_point: i8,
}

impl Quantized<'_> {
    /// Values in the vector.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the vector is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Value `j` as the int8 `q` (`x = scale * (q - zero_point)`), or `None` past the end.
    pub fn get(&self, j: usize) -> Option<i32> {
        (j < self.len).then(|| integer::get(self.words, j, self.len) + i32::from(self.zero_point))
    }
}

/// A policy file's network (dense layers, and GRU layers for recurrent policies) over the
/// file's weights, read in place.
#[derive(Debug, Clone)]
pub(crate) struct Network<'a> {
    file: PolicyFile<'a>,
    pub(crate) phase: Option<PhaseMixer>,
}

impl<'a> Network<'a> {
    /// The network a checked policy file describes.
    pub(crate) fn new(file: PolicyFile<'a>) -> Result<Self> {
        let encoding = file.encoding();
        if !crate::layers::serves(encoding) {
            return Err(Error::Encoding(encoding.name()));
        }
        let phase = PhaseMixer::of(file.header().variant)?;
        Ok(Network { file, phase })
    }

    /// The policy file behind the network.
    pub(crate) fn file(&self) -> &PolicyFile<'a> {
        &self.file
    }

    /// Values each workspace buffer must hold for this network.
    pub(crate) fn required_capacity(&self) -> usize {
        self.file.header().max_width()
    }

    /// Observation entries the network expects.
    pub(crate) fn observation_dim(&self) -> usize {
        self.file.header().observation_dim as usize
    }

    /// Outputs the network produces.
    pub(crate) fn output_dim(&self) -> usize {
        self.file.header().network_outputs()
    }

    /// Checks that `workspace` is wide enough for this network.
    pub(crate) fn check_capacity<W: Buffers + ?Sized>(&self, workspace: &W) -> Result<()> {
        let needed = self.required_capacity();
        if needed > workspace.width() {
            return Err(Error::Capacity {
                needed,
                capacity: workspace.width(),
            });
        }
        Ok(())
    }

    /// Hidden-state values the network keeps between steps (0 for a feed-forward network).
    pub(crate) fn state_len(&self) -> usize {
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
            weights: self.file.weights(g),
            bias: self.file.array(&g.bias),
            inputs,
            outputs,
            activation,
        }
    }

    pub(crate) fn layer(&self, i: usize) -> Option<Layer<'a>> {
        let spec = self.file.header().layers.get(i)?;
        let layout = self.file.layout().layers.get(i)?;
        if let (LayerSpec::Dense(d), Some(arrays)) = (spec, self.file.integer_dense(i)) {
            return Some(Layer::Integer(IntegerLayer {
                arrays,
                inputs: d.inputs as usize,
                outputs: d.outputs as usize,
                activation: d.activation,
            }));
        }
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
    pub(crate) fn stage_input(
        &self,
        obs: Observation<'_>,
        phase: f32,
        buf: &mut [f32],
    ) -> Result<usize> {
        let expected = self.observation_dim();
        if obs.len() != expected {
            return Err(Error::ObservationLength {
                expected,
                got: obs.len(),
            });
        }
        for (index, dst) in buf[..expected].iter_mut().enumerate() {
            *dst = obs.get(index);
            if !dst.is_finite() {
                return Err(Error::NonFiniteObservation { index });
            }
        }
        let layout = self.file.layout();
        if let (Some(mean), Some(std)) = (&layout.observation_mean, &layout.observation_std) {
            let (mean, std) = (self.file.array(mean), self.file.array(std));
            for (dst, (m, s)) in buf.iter_mut().zip(mean.iter().zip(std.iter())) {
                *dst = normalise(*dst, m, s);
            }
        }
        let (extra, n) = phase::phase_inputs(self.file.header().variant, phase)?;
        buf[expected..expected + n].copy_from_slice(&extra[..n]);
        Ok(expected + n)
    }

    /// Runs the network on `obs` at `phase`, the GRU layers reading and updating `state`
    /// (empty for a feed-forward network), and returns the outputs and the workspace buffer
    /// they are not in (where an actor writes its action).
    pub(crate) fn forward<'w, W: Buffers + ?Sized>(
        &self,
        workspace: &'w mut W,
        state: &mut [f32],
        obs: Observation<'_>,
        phase: f32,
        mut probe: impl FnMut(usize, LayerInput<'_>),
    ) -> Result<(&'w [f32], &'w mut [f32])> {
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
        let (front, back) = workspace.split();
        let mut width = self.stage_input(obs, phase, front)?;
        let (mut src, mut dst) = (front, back);
        let (mut i, mut state_at) = (0, 0);
        // Whether `src` holds staged integers (an integer layer's requantized outputs) rather
        // than f32 values.
        let mut staged = false;
        let mut zero_point = 0;
        while let Some(layer) = self.layer(i) {
            probe(
                i,
                if staged {
                    LayerInput::Quantized(Quantized {
                        words: &src[..integer::staged_words(width)],
                        len: width,
                        zero_point,
                    })
                } else {
                    LayerInput::Values(&src[..width])
                },
            );
            match layer {
                Layer::Integer(l) => {
                    if !staged {
                        let (q, bits) = (l.arrays.input, l.arrays.input_bits);
                        integer::stage(&src[..width], q, bits, dst);
                        core::mem::swap(&mut src, &mut dst);
                    }
                    let xs = &src[..integer::staged_words(width)];
                    staged = l.arrays.output.is_some();
                    zero_point = l.arrays.output.map_or(0, |q| q.zero_point);
                    let out = if staged {
                        Output::Staged(&mut dst[..])
                    } else {
                        Output::Values(&mut dst[..l.outputs])
                    };
                    if !l.forward(cps.as_ref(), xs, out) {
                        return Err(Error::NonFiniteOutput);
                    }
                    width = l.outputs;
                }
                Layer::Dense(l) => {
                    let (x, y) = (&src[..width], &mut dst[..l.outputs]);
                    let finite = match &cps {
                        Some(cps) => l.forward_phase(cps, x, y),
                        None => l.forward(x, y),
                    };
                    if !finite {
                        return Err(Error::NonFiniteOutput);
                    }
                    width = l.outputs;
                }
                Layer::Gru(g) => {
                    let (x, spare) = src.split_at_mut(width);
                    let h = &mut state[state_at..state_at + g.hidden];
                    if !g.step(cps.as_ref(), x, h, &mut dst[..], spare) {
                        return Err(Error::NonFiniteOutput);
                    }
                    state_at += g.hidden;
                    width = g.hidden;
                }
            }
            core::mem::swap(&mut src, &mut dst);
            i += 1;
        }
        // Every pre-activation was finite, and so is every output.
        Ok((&src[..width], dst))
    }
}

/// One layer, as the forward pass reads it.
pub(crate) enum Layer<'a> {
    Integer(IntegerLayer<'a>),
    Dense(DenseWeights<'a>),
    Gru(GruWeights<'a>),
}

/// Observation normalisation, `(x - mean) / std`: the one definition the trainer uses too.
#[inline]
pub fn normalise(x: f32, mean: f32, std: f32) -> f32 {
    (x - mean) / std
}
