//! `phaserl import-onnx`: a feed-forward ONNX graph as a plain MLP policy.
//!
//! The graph must be one chain from its single input to its single output: optional `Sub` and
//! `Div` of the input by constants (the normalisation), then layers of `Gemm`, or `MatMul`
//! followed by `Add`, each optionally followed by `Relu`, `Tanh` or `Sigmoid`. `Identity` and
//! `Flatten` of a `[batch, n]` value are passed through. Weights come from initializers or
//! `Constant` nodes, as float32. The batch dimension may be symbolic (it is what torch's
//! `dynamic_axes` makes); every other dimension must be fixed. Anything else is refused with
//! one line naming the node and its operator.

use std::collections::HashMap;
use std::path::Path;

use phaserl_export::{Activation, Head};
use prost::Message;

use super::{ActionBounds, ImportedLayer, ImportedMlp, refuse};
use crate::nn::ObsNorm;
use crate::{Error, Result};

/// The head to import as: `None` takes an actor if the graph ends in `tanh` and a Q head
/// otherwise.
pub fn from_onnx(
    path: &Path,
    head: Option<Head>,
    action_low: &[f32],
    action_high: &[f32],
) -> Result<ImportedMlp> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    let model = proto::Model::decode(bytes.as_slice())
        .map_err(|e| refuse(path, format!("not an ONNX model ({e})")))?;
    let graph = model
        .graph
        .ok_or_else(|| refuse(path, "the model has no graph"))?;
    let chain = Chain::read(&graph).map_err(|what| refuse(path, what))?;
    let ends_in_tanh = chain.layers.last().map(|l| l.activation) == Some(Activation::Tanh);
    let head = head.unwrap_or(if ends_in_tanh {
        Head::Actor
    } else {
        Head::QValues
    });
    let outputs = chain.layers.last().map_or(0, |l| l.outputs);
    let bounds = match head {
        Head::Actor if !ends_in_tanh => {
            return Err(refuse(
                path,
                "an actor head needs a graph that ends in Tanh (the runtime maps [-1, 1] onto \
                 the action bounds)",
            ));
        }
        Head::Actor => Some(ActionBounds::from_values(action_low, action_high, outputs)?),
        Head::QValues if !(action_low.is_empty() && action_high.is_empty()) => {
            return Err(Error::Usage(
                "--action-low and --action-high are an actor's (add --head actor)".into(),
            ));
        }
        Head::QValues => None,
    };
    Ok(ImportedMlp {
        norm: chain.norm(),
        layers: chain.layers,
        head,
        bounds,
        source: "onnx",
    })
}

/// A float32 constant of the graph, with its dimensions.
struct Constant {
    dims: Vec<usize>,
    values: Vec<f32>,
}

/// The graph walked along its one chain of values.
struct Chain {
    /// The input's width.
    width: usize,
    mean: Option<Vec<f32>>,
    std: Option<Vec<f32>>,
    layers: Vec<ImportedLayer>,
    /// The last layer came from a `MatMul` and still waits for its `Add`.
    wants_bias: bool,
}

const SUPPORTED: &str = "phaserl imports chains of Gemm, MatMul + Add, Relu, Tanh, Sigmoid and \
                         Identity, with Sub/Div of the input";

impl Chain {
    fn read(graph: &proto::Graph) -> std::result::Result<Chain, String> {
        // Decoded where a node takes them, so that a refusal names that node.
        let mut constants: HashMap<&str, &proto::Tensor> = HashMap::new();
        for t in &graph.initializer {
            constants.insert(&t.name, t);
        }
        let inputs: Vec<&proto::ValueInfo> = graph
            .input
            .iter()
            .filter(|i| !constants.contains_key(i.name.as_str()))
            .collect();
        let [input] = inputs[..] else {
            return Err(format!(
                "the graph has {} inputs besides its weights; a policy takes one observation",
                inputs.len()
            ));
        };
        let [output] = &graph.output[..] else {
            return Err(format!(
                "the graph has {} outputs; a policy has one",
                graph.output.len()
            ));
        };
        let width = input_width(input)?;
        let mut chain = Chain {
            width,
            mean: None,
            std: None,
            layers: Vec::new(),
            wants_bias: false,
        };
        let mut current = input.name.as_str();
        for node in &graph.node {
            let label = format!("node '{}' ({})", node.name, node.op_type);
            if !node.domain.is_empty() && node.domain != "ai.onnx" {
                return Err(format!(
                    "{label}: operator domain '{}' is not ONNX's",
                    node.domain
                ));
            }
            if node.op_type == "Constant" {
                let [name] = &node.output[..] else {
                    return Err(format!("{label}: a Constant has one output"));
                };
                let value = node
                    .attribute
                    .iter()
                    .find(|a| a.name == "value")
                    .and_then(|a| a.t.as_ref())
                    .ok_or_else(|| format!("{label}: only a tensor 'value' is supported"))?;
                constants.insert(name, value);
                continue;
            }
            let [out] = &node.output[..] else {
                return Err(format!(
                    "{label}: {} outputs; the chain needs one",
                    node.output.len()
                ));
            };
            let operands: Vec<&str> = node.input.iter().map(String::as_str).collect();
            if !operands.contains(&current) {
                return Err(format!(
                    "{label}: does not take '{current}', the chain's value so far; {SUPPORTED}"
                ));
            }
            let others: Vec<Constant> = operands
                .iter()
                .filter(|&&o| o != current && !o.is_empty())
                .map(|o| match constants.get(o) {
                    Some(t) => tensor(t, &label),
                    None => Err(format!("{label}: its input '{o}' is not a constant")),
                })
                .collect::<std::result::Result<_, _>>()?;
            let others: Vec<&Constant> = others.iter().collect();
            if chain.wants_bias && node.op_type != "Add" {
                chain.wants_bias = false;
            }
            match node.op_type.as_str() {
                "Sub" | "Div" => chain.normalise(node, &label, &operands, current, &others)?,
                "Gemm" => chain.gemm(node, &label, &operands, current, &others)?,
                "MatMul" => chain.matmul(&label, &operands, current, &others)?,
                "Add" => chain.add_bias(&label, &others)?,
                "Relu" => chain.activate(&label, Activation::Relu)?,
                "Tanh" => chain.activate(&label, Activation::Tanh)?,
                "Sigmoid" => chain.activate(&label, Activation::Sigmoid)?,
                "Identity" => {}
                "Flatten" => {
                    let axis = int_attribute(node, "axis").unwrap_or(1);
                    if axis != 1 {
                        return Err(format!(
                            "{label}: only axis 1 of a [batch, n] value is supported"
                        ));
                    }
                }
                _ => return Err(format!("{label}: unsupported operator; {SUPPORTED}")),
            }
            current = out;
        }
        if current != output.name {
            return Err(format!(
                "the graph's output '{}' is not the end of its chain ('{current}')",
                output.name
            ));
        }
        if chain.layers.is_empty() {
            return Err("the graph has no Gemm or MatMul layer".into());
        }
        Ok(chain)
    }

    /// The width of the chain's value: the input's before any layer, else the last layer's.
    fn value_width(&self) -> usize {
        self.layers.last().map_or(self.width, |l| l.outputs)
    }

    fn normalise(
        &mut self,
        node: &proto::Node,
        label: &str,
        operands: &[&str],
        current: &str,
        others: &[&Constant],
    ) -> std::result::Result<(), String> {
        if !self.layers.is_empty() {
            return Err(format!(
                "{label}: Sub and Div are supported only on the input, before the first layer"
            ));
        }
        let ([first, _], [c]) = (operands, others) else {
            return Err(format!("{label}: needs the input and one constant"));
        };
        if *first != current {
            return Err(format!(
                "{label}: the input must come first (x {} c)",
                if node.op_type == "Sub" { "-" } else { "/" }
            ));
        }
        let values = broadcast(c, self.width, label)?;
        match node.op_type.as_str() {
            "Sub" if self.mean.is_none() && self.std.is_none() => self.mean = Some(values),
            "Div" if self.std.is_none() => {
                if values.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
                    return Err(format!("{label}: divisors must be positive and finite"));
                }
                self.std = Some(values);
            }
            _ => {
                return Err(format!(
                    "{label}: the input is normalised once, as (x - mean) / std"
                ));
            }
        }
        Ok(())
    }

    fn gemm(
        &mut self,
        node: &proto::Node,
        label: &str,
        operands: &[&str],
        current: &str,
        others: &[&Constant],
    ) -> std::result::Result<(), String> {
        let (Some(&a), [b, rest @ ..]) = (operands.first(), others) else {
            return Err(format!(
                "{label}: needs the chain's value and a weight matrix"
            ));
        };
        if a != current || int_attribute(node, "transA").unwrap_or(0) != 0 {
            return Err(format!(
                "{label}: the chain's value must be Gemm's first input, untransposed"
            ));
        }
        let alpha = float_attribute(node, "alpha").unwrap_or(1.0);
        let beta = float_attribute(node, "beta").unwrap_or(1.0);
        let trans_b = int_attribute(node, "transB").unwrap_or(0) != 0;
        let mut layer = dense(label, b, trans_b, self.value_width())?;
        if alpha != 1.0 {
            layer.weights.iter_mut().for_each(|w| *w *= alpha);
        }
        if let Some(c) = rest.first() {
            layer.bias = broadcast(c, layer.outputs, label)?
                .into_iter()
                .map(|b| b * beta)
                .collect();
        }
        self.layers.push(layer);
        Ok(())
    }

    fn matmul(
        &mut self,
        label: &str,
        operands: &[&str],
        current: &str,
        others: &[&Constant],
    ) -> std::result::Result<(), String> {
        let ([a, _], [w]) = (operands, others) else {
            return Err(format!(
                "{label}: needs the chain's value and one weight matrix"
            ));
        };
        if *a != current {
            return Err(format!("{label}: the chain's value must come first (x W)"));
        }
        let layer = dense(label, w, false, self.value_width())?;
        self.layers.push(layer);
        self.wants_bias = true;
        Ok(())
    }

    fn add_bias(&mut self, label: &str, others: &[&Constant]) -> std::result::Result<(), String> {
        let [b] = others else {
            return Err(format!("{label}: needs the chain's value and one constant"));
        };
        if !self.wants_bias {
            return Err(format!(
                "{label}: an Add is supported only as a MatMul's bias"
            ));
        }
        self.wants_bias = false;
        let layer = self.layers.last_mut().expect("a MatMul came first");
        layer.bias = broadcast(b, layer.outputs, label)?;
        Ok(())
    }

    fn activate(&mut self, label: &str, activation: Activation) -> std::result::Result<(), String> {
        match self.layers.last_mut() {
            Some(l) if l.activation == Activation::Linear => {
                l.activation = activation;
                Ok(())
            }
            Some(_) => Err(format!(
                "{label}: a second non-linearity on the same layer is not supported"
            )),
            None => Err(format!(
                "{label}: a non-linearity before the first layer is not supported"
            )),
        }
    }

    fn norm(&self) -> Option<ObsNorm> {
        if self.mean.is_none() && self.std.is_none() {
            return None;
        }
        Some(ObsNorm {
            mean: self.mean.clone().unwrap_or_else(|| vec![0.0; self.width]),
            std: self.std.clone().unwrap_or_else(|| vec![1.0; self.width]),
        })
    }
}

/// A dense layer from the weight matrix `w`: `[outputs, inputs]` when `transposed` (Gemm's
/// `transB = 1`, PyTorch's layout), `[inputs, outputs]` otherwise.
fn dense(
    label: &str,
    w: &Constant,
    transposed: bool,
    inputs: usize,
) -> std::result::Result<ImportedLayer, String> {
    let [r, c] = w.dims[..] else {
        return Err(format!(
            "{label}: the weights must be a matrix, not {:?}",
            w.dims
        ));
    };
    let (rows, cols) = if transposed { (c, r) } else { (r, c) };
    if rows != inputs {
        return Err(format!(
            "{label}: weights {:?} do not take the chain's {inputs}-wide value",
            w.dims
        ));
    }
    let outputs = cols;
    let weights = if transposed {
        w.values.clone()
    } else {
        let mut t = vec![0.0; w.values.len()];
        for i in 0..inputs {
            for o in 0..outputs {
                t[o * inputs + i] = w.values[i * outputs + o];
            }
        }
        t
    };
    Ok(ImportedLayer {
        inputs,
        outputs,
        weights,
        bias: vec![0.0; outputs],
        activation: Activation::Linear,
    })
}

/// `c` as `n` values: a scalar repeated, or `n` values in any shape of that many (`[n]`,
/// `[1, n]`).
fn broadcast(c: &Constant, n: usize, label: &str) -> std::result::Result<Vec<f32>, String> {
    match c.values.len() {
        1 => Ok(vec![c.values[0]; n]),
        len if len == n && c.dims.iter().filter(|&&d| d != 1).count() <= 1 => Ok(c.values.clone()),
        _ => Err(format!(
            "{label}: a constant of shape {:?} does not broadcast to {n} values",
            c.dims
        )),
    }
}

/// The observation width of the graph's input: float32 of shape `[n]` or `[batch, n]`, where
/// only the batch may be symbolic.
fn input_width(input: &proto::ValueInfo) -> std::result::Result<usize, String> {
    let label = format!("input '{}'", input.name);
    let tensor = match input.r#type.as_ref().and_then(|t| t.tensor_type.as_ref()) {
        Some(t) => t,
        None => return Err(format!("{label}: not a tensor")),
    };
    if tensor.elem_type != FLOAT {
        return Err(format!(
            "{label}: element type {}; phaserl imports float32 graphs",
            type_name(tensor.elem_type)
        ));
    }
    let dims = tensor
        .shape
        .as_ref()
        .map(|s| s.dim.as_slice())
        .unwrap_or_default();
    let feature = match dims {
        [f] | [_, f] => f,
        _ => {
            return Err(format!(
                "{label}: rank {}; a policy takes [batch, n]",
                dims.len()
            ));
        }
    };
    match (feature.dim_value, &feature.dim_param) {
        (Some(v), _) if v > 0 => Ok(v as usize),
        (_, Some(p)) => Err(format!(
            "{label}: dynamic shape (dimension '{p}'); the observation width must be fixed"
        )),
        _ => Err(format!("{label}: the observation width is not given")),
    }
}

fn int_attribute(node: &proto::Node, name: &str) -> Option<i64> {
    node.attribute.iter().find(|a| a.name == name).map(|a| a.i)
}

fn float_attribute(node: &proto::Node, name: &str) -> Option<f32> {
    node.attribute.iter().find(|a| a.name == name).map(|a| a.f)
}

/// ONNX's `TensorProto.DataType` for float32.
const FLOAT: i32 = 1;

fn type_name(t: i32) -> String {
    let name = match t {
        1 => "float32",
        2 => "uint8",
        3 => "int8",
        4 => "uint16",
        5 => "int16",
        6 => "int32",
        7 => "int64",
        8 => "string",
        9 => "bool",
        10 => "float16",
        11 => "float64",
        16 => "bfloat16",
        _ => return format!("#{t}"),
    };
    name.into()
}

/// A float32 tensor's values, from `float_data` or little-endian `raw_data`.
fn tensor(t: &proto::Tensor, label: &str) -> std::result::Result<Constant, String> {
    if t.data_type != FLOAT {
        return Err(format!(
            "{label}: tensor '{}' is {}; phaserl imports float32 graphs",
            t.name,
            type_name(t.data_type)
        ));
    }
    if t.data_location == 1 {
        return Err(format!(
            "{label}: tensor '{}' is stored outside the model file",
            t.name
        ));
    }
    let dims = t
        .dims
        .iter()
        .map(|&d| usize::try_from(d).map_err(|_| format!("{label}: dimension {d}")))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    let len = dims
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or_else(|| {
            format!(
                "{label}: tensor '{}' of shape {dims:?} is too large",
                t.name
            )
        })?;
    let values: Vec<f32> = if !t.raw_data.is_empty() {
        t.raw_data
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    } else {
        t.float_data.clone()
    };
    if values.len() != len {
        return Err(format!(
            "{label}: tensor '{}' of shape {dims:?} holds {} values",
            t.name,
            values.len()
        ));
    }
    Ok(Constant { dims, values })
}

/// The few messages of `onnx.proto` a feed-forward graph needs, with its field numbers. prost
/// skips every other field.
mod proto {
    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Model {
        #[prost(message, optional, tag = "7")]
        pub graph: Option<Graph>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Graph {
        #[prost(message, repeated, tag = "1")]
        pub node: Vec<Node>,
        #[prost(message, repeated, tag = "5")]
        pub initializer: Vec<Tensor>,
        #[prost(message, repeated, tag = "11")]
        pub input: Vec<ValueInfo>,
        #[prost(message, repeated, tag = "12")]
        pub output: Vec<ValueInfo>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Node {
        #[prost(string, repeated, tag = "1")]
        pub input: Vec<String>,
        #[prost(string, repeated, tag = "2")]
        pub output: Vec<String>,
        #[prost(string, tag = "3")]
        pub name: String,
        #[prost(string, tag = "4")]
        pub op_type: String,
        #[prost(message, repeated, tag = "5")]
        pub attribute: Vec<Attribute>,
        #[prost(string, tag = "7")]
        pub domain: String,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Attribute {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(float, tag = "2")]
        pub f: f32,
        #[prost(int64, tag = "3")]
        pub i: i64,
        #[prost(message, optional, tag = "5")]
        pub t: Option<Tensor>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Tensor {
        #[prost(int64, repeated, tag = "1")]
        pub dims: Vec<i64>,
        #[prost(int32, tag = "2")]
        pub data_type: i32,
        #[prost(float, repeated, tag = "4")]
        pub float_data: Vec<f32>,
        #[prost(string, tag = "8")]
        pub name: String,
        #[prost(bytes = "vec", tag = "9")]
        pub raw_data: Vec<u8>,
        #[prost(int32, tag = "14")]
        pub data_location: i32,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct ValueInfo {
        #[prost(string, tag = "1")]
        pub name: String,
        #[prost(message, optional, tag = "2")]
        pub r#type: Option<Type>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Type {
        #[prost(message, optional, tag = "1")]
        pub tensor_type: Option<TensorType>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct TensorType {
        #[prost(int32, tag = "1")]
        pub elem_type: i32,
        #[prost(message, optional, tag = "2")]
        pub shape: Option<Shape>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Shape {
        #[prost(message, repeated, tag = "1")]
        pub dim: Vec<Dimension>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    pub struct Dimension {
        #[prost(int64, optional, tag = "1")]
        pub dim_value: Option<i64>,
        #[prost(string, optional, tag = "2")]
        pub dim_param: Option<String>,
    }
}
