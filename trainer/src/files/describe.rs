//! A policy file described as JSON: everything in it, weights included (i8 weights decoded).
//! What `phaserl inspect --json` prints and what the Python package's `Policy.info()` returns,
//! made in one place so the two cannot drift apart.

use phaserl_export::{Head, LayerSpec, PolicyFile};

use phaserl_export::layout::LayerLayout;
use serde::Serialize;

use crate::Result;

/// `weights[control point][out][in]` of one weight set.
type Weights = Vec<Vec<Vec<f32>>>;

#[derive(Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
enum LayerJson {
    Dense {
        #[serde(rename = "in")]
        inputs: u32,
        out: u32,
        activation: &'static str,
        weights: Weights,
        bias: Vec<Vec<f32>>,
    },
    /// Each `w*` is `[control point][hidden][hidden + in]`, acting on `[h, x]`.
    Gru {
        #[serde(rename = "in")]
        inputs: u32,
        hidden: u32,
        wz: Weights,
        wr: Weights,
        wh: Weights,
        bz: Vec<Vec<f32>>,
        br: Vec<Vec<f32>>,
        bh: Vec<Vec<f32>>,
    },
}

/// A layer's name in summaries and in `activations`: its activation, or `gru`.
pub fn layer_name(l: &LayerSpec) -> &'static str {
    match l {
        LayerSpec::Dense(d) => d.activation.name(),
        LayerSpec::Gru(_) => "gru",
    }
}

#[derive(Serialize)]
struct NormJson {
    mean: Vec<f32>,
    std: Vec<f32>,
}

#[derive(Serialize)]
struct BoundsJson {
    low: Vec<f32>,
    high: Vec<f32>,
}

#[derive(Serialize)]
struct EstimatorJson {
    height_index: u32,
    velocity_index: u32,
    phases: u32,
    low: f32,
    high: f32,
}

#[derive(Serialize)]
struct QuantizerJson {
    scale: f32,
    zero_point: i8,
}

#[derive(Serialize)]
struct ProvenanceJson<'a> {
    environment: &'a str,
    algorithm: &'a str,
    variant: &'static str,
    seed: u64,
    training_steps: u64,
    trainer_version: &'a str,
}

#[derive(Serialize)]
struct InspectJson<'a> {
    format_version: u16,
    /// How the weights are stored: `f32`, `f16` or `i8` (`i8` weights are shown decoded).
    weights: &'static str,
    variant: &'static str,
    k: usize,
    head: &'static str,
    observation_dim: u32,
    activations: Vec<&'static str>,
    layers: Vec<LayerJson>,
    obs_norm: Option<NormJson>,
    action_bounds: Option<BoundsJson>,
    estimator: Option<EstimatorJson>,
    /// Format version 5: per layer, the int8 quantizer of its input (`null` for a layer with
    /// f32 activations); absent for f32 activations. Weights and biases are shown decoded.
    #[serde(skip_serializing_if = "Option::is_none")]
    integer: Option<Vec<Option<QuantizerJson>>>,
    /// Format version 5: bits of the quantized f32 input of the first integer layer (8 or 16).
    #[serde(skip_serializing_if = "Option::is_none")]
    input_bits: Option<u8>,
    provenance: ProvenanceJson<'a>,
    crc32: u32,
    bytes: usize,
}

/// `q` or `actor`.
pub fn head_name(h: Head) -> &'static str {
    match h {
        Head::QValues => "q",
        Head::Actor => "actor",
    }
}

fn rows(v: impl Iterator<Item = f32>, width: usize) -> Vec<Vec<f32>> {
    v.collect::<Vec<_>>()
        .chunks(width.max(1))
        .map(<[f32]>::to_vec)
        .collect()
}

/// The JSON object describing the policy file `bytes` (which must parse).
pub fn json(bytes: &[u8]) -> Result<String> {
    let file = PolicyFile::parse(bytes)?;
    let h = file.header();
    let k = h.variant.control_points();
    let layout = file.layout();
    // Every value decoded to f32 in layout order (integer layers' weights and biases
    // dequantized), so that each array reads the same way whatever the encoding.
    let values: Vec<f32> = file.values().collect();
    let of = |r: &std::ops::Range<usize>| values[r.clone()].iter().copied();
    let layers = h
        .layers
        .iter()
        .zip(&layout.layers)
        .map(|(spec, l)| {
            let (inputs, outputs) = (spec.inputs(), spec.outputs());
            let weights = |g: &phaserl_export::layout::GateLayout, cols: usize| -> Weights {
                rows(of(&g.weights), outputs * cols)
                    .into_iter()
                    .map(|cp| cp.chunks(cols).map(<[f32]>::to_vec).collect())
                    .collect()
            };
            match (spec, l) {
                (LayerSpec::Gru(g), LayerLayout::Gru { z, r, h }) => {
                    let cols = outputs + inputs;
                    LayerJson::Gru {
                        inputs: g.inputs,
                        hidden: g.hidden,
                        wz: weights(z, cols),
                        wr: weights(r, cols),
                        wh: weights(h, cols),
                        bz: rows(of(&z.bias), outputs),
                        br: rows(of(&r.bias), outputs),
                        bh: rows(of(&h.bias), outputs),
                    }
                }
                (_, LayerLayout::Dense(g) | LayerLayout::Gru { z: g, .. }) => LayerJson::Dense {
                    inputs: inputs as u32,
                    out: outputs as u32,
                    activation: layer_name(spec),
                    weights: weights(g, inputs),
                    bias: rows(of(&g.bias), outputs),
                },
            }
        })
        .collect();
    let vec_of = |r: &Option<std::ops::Range<usize>>| {
        r.as_ref().map(|r| file.array(r).iter().collect::<Vec<_>>())
    };
    let out = InspectJson {
        format_version: file.version(),
        weights: file.encoding().name(),
        variant: h.variant.name(),
        k,
        head: head_name(h.head),
        observation_dim: h.observation_dim,
        activations: h.layers.iter().map(layer_name).collect(),
        layers,
        obs_norm: vec_of(&layout.observation_mean)
            .zip(vec_of(&layout.observation_std))
            .map(|(mean, std)| NormJson { mean, std }),
        action_bounds: vec_of(&layout.action_low)
            .zip(vec_of(&layout.action_high))
            .map(|(low, high)| BoundsJson { low, high }),
        integer: file.integer().map(|mode| {
            mode.inputs
                .iter()
                .map(|q| {
                    q.map(|q| QuantizerJson {
                        scale: q.scale,
                        zero_point: q.zero_point,
                    })
                })
                .collect()
        }),
        input_bits: file.integer().map(|m| m.input_bits),
        estimator: h.estimator.map(|e| EstimatorJson {
            height_index: e.height_index,
            velocity_index: e.velocity_index,
            phases: e.phases,
            low: e.low,
            high: e.high,
        }),
        provenance: ProvenanceJson {
            environment: h.provenance.environment,
            algorithm: h.provenance.algorithm,
            variant: h.variant.name(),
            seed: h.provenance.seed,
            training_steps: h.provenance.training_steps,
            trainer_version: h.provenance.trainer_version,
        },
        crc32: file.checksum(),
        bytes: bytes.len(),
    };
    Ok(serde_json::to_string(&out)?)
}
