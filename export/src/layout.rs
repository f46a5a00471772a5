//! Where each array sits in the payload. The payload is a run of arrays whose order follows
//! from the header alone, so the file stores no offsets.
//!
//! A [`Layout`] counts in values: it is the payload as f32s, the order a writer hands values in
//! and the way a version 2 or 3 file stores them. A version 4 file may store the weight arrays
//! narrower ([`WeightEncoding`]); [`Layout::stored`] maps a value range to its bytes.

use core::ops::Range;

use crate::{Error, Head, Header, IntegerMode, LayerSpec, MAX_LAYERS, Result, WeightEncoding};

/// Ranges (in values) of one weight set's arrays inside the payload: a dense layer, or one
/// gate of a GRU.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GateLayout {
    /// `weights[control point][output][input]`, row-major.
    pub weights: Range<usize>,
    /// `bias[control point][output]`.
    pub bias: Range<usize>,
}

/// Where one layer's arrays sit.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LayerLayout {
    /// A dense layer.
    Dense(GateLayout),
    /// A GRU: its update, reset and candidate gates, each over `[h, x]`.
    Gru {
        /// Update gate `z`.
        z: GateLayout,
        /// Reset gate `r`.
        r: GateLayout,
        /// Candidate `h~`.
        h: GateLayout,
    },
}

/// Ranges (in values) of every array in the payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    /// Per-entry observation mean, when the header says the observation is normalised.
    pub observation_mean: Option<Range<usize>>,
    /// Per-entry observation standard deviation, likewise.
    pub observation_std: Option<Range<usize>>,
    /// Lower action bounds, for an actor.
    pub action_low: Option<Range<usize>>,
    /// Upper action bounds, for an actor.
    pub action_high: Option<Range<usize>>,
    /// The layers, input to output.
    pub layers: heapless::Vec<LayerLayout, MAX_LAYERS>,
    /// Total values in the payload.
    pub len: usize,
    /// Bit `l` set: layer `l` runs in integers (version 5), so its arrays are stored as
    /// [`Array::IntegerWeights`] and [`Array::IntegerBias`].
    integer: u32,
    /// Bit `l` set: integer layer `l` requantizes (stores a multiplier and shift per output).
    requantizes: u32,
    /// Weight sets per layer (`K`).
    sets: usize,
}

impl LayerLayout {
    /// The layer's weight sets: one for a dense layer, the gates `z`, `r`, `h` for a GRU.
    pub fn gates(&self) -> impl Iterator<Item = &GateLayout> {
        match self {
            LayerLayout::Dense(g) => [Some(g), None, None],
            LayerLayout::Gru { z, r, h } => [Some(z), Some(r), Some(h)],
        }
        .into_iter()
        .flatten()
    }
}

/// One array of the payload as stored: f32 values, or weight rows in the file's encoding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Array {
    /// Little-endian f32s.
    Plain,
    /// `rows` rows of weights in the file's encoding; for `i8`, followed by `rows` f32 scales.
    Weights {
        /// Output rows over all control points.
        rows: usize,
    },
    /// An integer layer's weights (version 5): signed bytes, then one f32 scale per output,
    /// shared by every weight set.
    IntegerWeights {
        /// The layer's outputs.
        outputs: usize,
        /// The layer's index.
        layer: usize,
    },
    /// An integer layer's biases: little-endian i32s, then, when the layer requantizes, one
    /// i32 multiplier per output and one i32 shift per output.
    IntegerBias {
        /// Outputs with a multiplier and a shift (0 for a layer that dequantizes).
        requantized: usize,
        /// The layer's index.
        layer: usize,
    },
}

impl Array {
    /// Bytes the array of `len` values takes in `encoding` (saturating: a size that does not
    /// fit in memory never matches a real file's).
    pub(crate) fn stored_len(self, len: usize, encoding: WeightEncoding) -> usize {
        match self {
            Array::Plain => len.saturating_mul(4),
            Array::Weights { rows } => {
                let scales = if encoding == WeightEncoding::I8 {
                    rows
                } else {
                    0
                };
                (encoding.bytes().saturating_mul(len)).saturating_add(scales.saturating_mul(4))
            }
            Array::IntegerWeights { outputs, .. } => len.saturating_add(outputs.saturating_mul(4)),
            Array::IntegerBias { requantized, .. } => len
                .saturating_add(requantized.saturating_mul(2))
                .saturating_mul(4),
        }
    }
}

/// Where a weight array sits in the bytes of the payload.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct StoredWeights {
    /// The weights, `encoding.bytes()` each.
    pub weights: Range<usize>,
    /// The per-row f32 scales (empty unless the encoding is `i8`).
    pub scales: Range<usize>,
}

impl Layout {
    /// Every array in storage order, with its value range and kind.
    pub(crate) fn arrays(&self) -> impl Iterator<Item = (Range<usize>, Array)> + '_ {
        let plain = [
            &self.observation_mean,
            &self.observation_std,
            &self.action_low,
            &self.action_high,
        ]
        .into_iter()
        .flatten()
        .map(|r| (r.clone(), Array::Plain));
        let gates = self.layers.iter().enumerate().flat_map(move |(l, layer)| {
            let integer = self.integer & (1 << l) != 0;
            let requantizes = self.requantizes & (1 << l) != 0;
            layer.gates().flat_map(move |g| {
                let outputs = g.bias.len() / self.sets.max(1);
                if integer {
                    [
                        (
                            g.weights.clone(),
                            Array::IntegerWeights { outputs, layer: l },
                        ),
                        (
                            g.bias.clone(),
                            Array::IntegerBias {
                                requantized: if requantizes { outputs } else { 0 },
                                layer: l,
                            },
                        ),
                    ]
                } else {
                    [
                        (g.weights.clone(), Array::Weights { rows: g.bias.len() }),
                        (g.bias.clone(), Array::Plain),
                    ]
                }
            })
        });
        plain.chain(gates)
    }

    /// Bytes the payload takes in `encoding`.
    pub fn stored_len(&self, encoding: WeightEncoding) -> usize {
        self.arrays()
            .map(|(r, a)| a.stored_len(r.len(), encoding))
            .fold(0, usize::saturating_add)
    }

    /// The bytes of `values` in `encoding`: a part of an f32 array, or a whole weight array
    /// (its weights only). `None` for a range that is neither.
    pub fn stored(&self, encoding: WeightEncoding, values: &Range<usize>) -> Option<Range<usize>> {
        if encoding == WeightEncoding::F32 {
            return Some(values.start.checked_mul(4)?..values.end.checked_mul(4)?);
        }
        let mut at = 0;
        for (r, a) in self.arrays() {
            if r.start <= values.start && values.end <= r.end {
                return match a {
                    Array::Plain => {
                        Some(at + 4 * (values.start - r.start)..at + 4 * (values.end - r.start))
                    }
                    Array::Weights { .. } if r == *values => {
                        Some(at..at + encoding.bytes() * r.len())
                    }
                    Array::IntegerWeights { .. } if r == *values => Some(at..at + r.len()),
                    Array::IntegerBias { .. } if r == *values => Some(at..at + 4 * r.len()),
                    Array::Weights { .. }
                    | Array::IntegerWeights { .. }
                    | Array::IntegerBias { .. } => None,
                };
            }
            at += a.stored_len(r.len(), encoding);
        }
        None
    }

    /// Where a gate's weight array and its scales sit in `encoding`.
    pub fn stored_weights(&self, encoding: WeightEncoding, gate: &GateLayout) -> StoredWeights {
        let weights = self.stored(encoding, &gate.weights).unwrap_or(0..0);
        let scales = if encoding == WeightEncoding::I8 {
            weights.end..weights.end + 4 * gate.bias.len()
        } else {
            weights.end..weights.end
        };
        StoredWeights { weights, scales }
    }

    /// Where integer layer `layer`'s arrays sit in the payload's bytes: weights, scales,
    /// biases, multipliers, shifts (the last two empty for a layer that dequantizes). `None`
    /// for a layer that does not run in integers.
    pub fn stored_integer(&self, layer: usize) -> Option<[Range<usize>; 5]> {
        let mut at = 0;
        let mut weights = None;
        for (r, a) in self.arrays() {
            let n = a.stored_len(r.len(), WeightEncoding::I8);
            match a {
                Array::IntegerWeights { outputs, layer: l } if l == layer => {
                    weights = Some((at..at + r.len(), at + r.len()..at + r.len() + 4 * outputs));
                }
                Array::IntegerBias {
                    requantized,
                    layer: l,
                } if l == layer => {
                    let (w, s) = weights?;
                    let b = at..at + 4 * r.len();
                    let m = b.end..b.end + 4 * requantized;
                    let sh = m.end..m.end + 4 * requantized;
                    return Some([w, s, b, m, sh]);
                }
                _ => {}
            }
            at += n;
        }
        None
    }

    /// Weight sets each layer stores (`K`: control points, table samples, or 1).
    pub fn sets(&self) -> usize {
        self.sets
    }

    /// Trained parameters: every weight and bias, without normalisation or action bounds.
    pub fn parameters(&self) -> usize {
        self.layers
            .iter()
            .flat_map(LayerLayout::gates)
            .map(|g| g.weights.len() + g.bias.len())
            .sum()
    }
}

struct Cursor(usize);

impl Cursor {
    fn take(&mut self, n: usize) -> Result<Range<usize>> {
        let end = self
            .0
            .checked_add(n)
            .ok_or(Error::Shape("payload too large"))?;
        let r = self.0..end;
        self.0 = end;
        Ok(r)
    }
}

fn product(a: usize, b: usize) -> Result<usize> {
    a.checked_mul(b).ok_or(Error::Shape("payload too large"))
}

impl Layout {
    /// The layout a (validated) header implies, for a file with f32 activations.
    pub fn of(header: &Header<'_>) -> Result<Self> {
        Layout::with_integer(header, None)
    }

    /// The layout of a file whose layers run as `integer` says (version 5), or with f32
    /// activations (`None`). The value ranges are the same either way; only the stored
    /// arrays differ.
    pub fn with_integer(header: &Header<'_>, integer: Option<&IntegerMode>) -> Result<Self> {
        let mut at = Cursor(0);
        let obs = header.observation_dim as usize;
        let (observation_mean, observation_std) = if header.observation_norm {
            (Some(at.take(obs)?), Some(at.take(obs)?))
        } else {
            (None, None)
        };
        let (action_low, action_high) = match header.head {
            Head::Actor => {
                let n = header.network_outputs();
                (Some(at.take(n)?), Some(at.take(n)?))
            }
            Head::QValues => (None, None),
        };
        let cps = header.variant.control_points();
        let mut gate = |outputs: usize, inputs: usize| -> Result<GateLayout> {
            let weights = at.take(product(cps, product(outputs, inputs)?)?)?;
            let bias = at.take(product(cps, outputs)?)?;
            Ok(GateLayout { weights, bias })
        };
        let mut layers = heapless::Vec::new();
        for l in &header.layers {
            let layout = match l {
                LayerSpec::Dense(d) => {
                    LayerLayout::Dense(gate(d.outputs as usize, d.inputs as usize)?)
                }
                LayerSpec::Gru(g) => {
                    let (h, i) = (g.hidden as usize, g.inputs as usize);
                    let joined = h.checked_add(i).ok_or(Error::Shape("payload too large"))?;
                    LayerLayout::Gru {
                        z: gate(h, joined)?,
                        r: gate(h, joined)?,
                        h: gate(h, joined)?,
                    }
                }
            };
            layers
                .push(layout)
                .map_err(|_| Error::Shape("too many layers"))?;
        }
        let (mut int_bits, mut requant_bits) = (0, 0);
        if let Some(mode) = integer {
            for l in 0..header.layers.len() {
                if mode.input(l).is_some() {
                    int_bits |= 1 << l;
                }
                if mode.output(l).is_some() {
                    requant_bits |= 1 << l;
                }
            }
        }
        Ok(Layout {
            observation_mean,
            observation_std,
            action_low,
            action_high,
            layers,
            len: at.0,
            integer: int_bits,
            requantizes: requant_bits,
            sets: cps,
        })
    }
}
