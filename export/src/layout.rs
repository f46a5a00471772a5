//! Where each array sits in the payload. The payload is a flat run of little-endian f32s whose
//! order follows from the header alone, so the file stores no offsets.

use core::ops::Range;

use crate::{Error, Head, Header, LayerSpec, MAX_LAYERS, Result};

/// Ranges (in f32 units) of one weight set's arrays inside the payload: a dense layer, or one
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

/// Ranges (in f32 units) of every array in the payload.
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
    /// Total f32s in the payload.
    pub len: usize,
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
    /// The layout a (validated) header implies.
    pub fn of(header: &Header<'_>) -> Result<Self> {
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
        Ok(Layout {
            observation_mean,
            observation_std,
            action_low,
            action_high,
            layers,
            len: at.0,
        })
    }
}
