//! `phaserl import-sb3`: a Stable-Baselines3 model as a plain MLP policy.
//!
//! Reads the model's `.zip` as `model.save` writes it (the `policy.pth` state dict, a PyTorch
//! zip archive, and the `data` JSON whose pickled spaces give the observation width and the
//! action bounds), or a state dict saved as safetensors
//! (`safetensors.torch.save_file(model.policy.state_dict(), ...)`), whose bounds come from the
//! flags. Which network is the policy follows from the state dict's keys:
//!
//! - TD3 and DDPG (`actor.mu.*`): the actor, ending in its `tanh`;
//! - SAC (`actor.latent_pi.*`, `actor.mu.*`): the deterministic action, `tanh` of the mean;
//! - DQN (`q_net.q_net.*`): the Q-network, acting greedily.
//!
//! `VecNormalize` statistics (the pickle `VecNormalize.save` writes) become the input
//! normalisation `(x - mean) / sqrt(var + epsilon)`. SB3 also clips the normalised values at
//! `clip_obs`; the policy file has no clip, so the two agree while no entry of
//! `|x - mean| / std` reaches it.

use std::io::Read;
use std::path::{Path, PathBuf};

use phaserl_export::{Activation, Head};

use super::pickle::{Pickle, Value};
use super::{ActionBounds, ImportedLayer, ImportedMlp, refuse};
use crate::nn::ObsNorm;
use crate::{Error, Result};

/// What an SB3 import takes besides the model.
#[derive(Debug, Clone, Default)]
pub struct Sb3Options {
    /// A `VecNormalize.save` pickle whose observation statistics normalise the input.
    pub vecnormalize: Option<PathBuf>,
    /// Action bounds of an actor: one value, or one per dimension. From a `.zip` they default to
    /// its action space; a safetensors state dict needs them (or takes `[-1, 1]`).
    pub action_low: Vec<f32>,
    /// See `action_low`.
    pub action_high: Vec<f32>,
    /// The hidden layers' activation, for a state dict (which does not record it); a `.zip`
    /// says it in its `policy_kwargs` (SB3's default is ReLU).
    pub activation: Option<Activation>,
}

/// Which SB3 network a state dict holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Family {
    /// TD3 or DDPG: `actor.mu` ends in tanh.
    Td3,
    /// SAC: `actor.latent_pi`, then `actor.mu`, through tanh.
    Sac,
    /// DQN: `q_net.q_net`, greedy.
    Dqn,
}

/// A state dict: names to float32 tensors.
struct StateDict(Vec<(String, Tensor)>);

struct Tensor {
    shape: Vec<usize>,
    values: Vec<f32>,
}

/// What the `.zip`'s `data` says that the import needs.
#[derive(Default)]
struct ModelData {
    /// The observation space's shape.
    observation_shape: Option<Vec<usize>>,
    bounds: Option<ActionBounds>,
    activation: Option<Activation>,
}

/// Imports the model at `path` (`.zip` or `.safetensors`).
pub fn from_sb3(path: &Path, options: &Sb3Options) -> Result<ImportedMlp> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    let fail = |what: String| refuse(path, what);
    let (state, data) = if bytes.starts_with(b"PK") {
        read_zip(&bytes).map_err(fail)?
    } else {
        (
            read_safetensors(&bytes).map_err(fail)?,
            ModelData::default(),
        )
    };
    let family = family(&state).map_err(fail)?;
    let hidden = options
        .activation
        .or(data.activation)
        .unwrap_or(Activation::Relu);
    let layers = match family {
        Family::Td3 => {
            let mut l = sequential(&state, "actor.mu.", hidden).map_err(fail)?;
            set_last(&mut l, Activation::Tanh);
            l
        }
        Family::Sac => {
            let mut l = sequential(&state, "actor.latent_pi.", hidden).map_err(fail)?;
            l.iter_mut().for_each(|x| x.activation = hidden);
            l.push(linear(&state, "actor.mu.", Activation::Tanh).map_err(fail)?);
            l
        }
        Family::Dqn => sequential(&state, "q_net.q_net.", hidden).map_err(fail)?,
    };
    let inputs = layers[0].inputs;
    match data.observation_shape.as_deref() {
        Some([w]) if *w != inputs => {
            return Err(fail(format!(
                "the observation space has {w} entries but the first layer takes {inputs}"
            )));
        }
        Some(dims) if dims.len() != 1 => {
            return Err(fail(format!(
                "the observation space has shape {dims:?}; phaserl imports flat (1-D Box) \
                 observations"
            )));
        }
        _ => {}
    }
    let outputs = layers[layers.len() - 1].outputs;
    let (head, bounds) = match family {
        Family::Dqn => (Head::QValues, None),
        Family::Td3 | Family::Sac => {
            let flags = !(options.action_low.is_empty() && options.action_high.is_empty());
            let bounds = match data.bounds {
                Some(b) if !flags => b,
                _ => ActionBounds::from_values(&options.action_low, &options.action_high, outputs)?,
            };
            (Head::Actor, Some(bounds))
        }
    };
    if family == Family::Dqn && !(options.action_low.is_empty() && options.action_high.is_empty()) {
        return Err(Error::Usage(
            "--action-low and --action-high are an actor's; a DQN policy has none".into(),
        ));
    }
    let norm = match &options.vecnormalize {
        Some(p) => vecnormalize(p, inputs)?,
        None => None,
    };
    Ok(ImportedMlp {
        norm,
        layers,
        head,
        bounds,
        source: match family {
            Family::Td3 => "sb3-td3",
            Family::Sac => "sb3-sac",
            Family::Dqn => "sb3-dqn",
        },
    })
}

fn set_last(layers: &mut [ImportedLayer], a: Activation) {
    if let Some(l) = layers.last_mut() {
        l.activation = a;
    }
}

fn family(state: &StateDict) -> std::result::Result<Family, String> {
    let has = |prefix: &str| state.0.iter().any(|(k, _)| k.starts_with(prefix));
    if let Some((k, _)) = state
        .0
        .iter()
        .find(|(k, _)| k.contains("features_extractor.") && !k.contains("critic"))
    {
        let what = if k.contains(".cnn.") {
            "a CNN features extractor (CnnPolicy)"
        } else {
            "a learned features extractor"
        };
        return Err(format!(
            "'{k}': the policy has {what}; phaserl imports MlpPolicy networks"
        ));
    }
    if has("actor.latent_pi.") || has("actor.log_std") {
        if has("actor.mu.0.") {
            return Err(
                "'actor.mu.0.weight': a SAC actor with gSDE (use_sde) clips its mean with \
                 Hardtanh, which the runtime does not have"
                    .into(),
            );
        }
        Ok(Family::Sac)
    } else if has("actor.mu.") {
        Ok(Family::Td3)
    } else if has("q_net.q_net.") {
        Ok(Family::Dqn)
    } else {
        Err(
            "no actor.mu (TD3, DDPG), actor.latent_pi (SAC) or q_net.q_net (DQN) weights: not \
             a supported SB3 policy's state dict"
                .into(),
        )
    }
}

/// The `Linear` layers of the `nn.Sequential` under `prefix`, with `hidden` after every one
/// but the last (SB3's `create_mlp`: an activation module between each pair of layers).
fn sequential(
    state: &StateDict,
    prefix: &str,
    hidden: Activation,
) -> std::result::Result<Vec<ImportedLayer>, String> {
    let mut indices: Vec<usize> = state
        .0
        .iter()
        .filter_map(|(k, _)| {
            k.strip_prefix(prefix)?
                .strip_suffix(".weight")?
                .parse()
                .ok()
        })
        .collect();
    indices.sort_unstable();
    if indices.is_empty() && prefix != "actor.latent_pi." {
        return Err(format!("no '{prefix}N.weight' in the state dict"));
    }
    let mut layers = Vec::new();
    for (n, &i) in indices.iter().enumerate() {
        if let Some(&next) = indices.get(n + 1)
            && next != i.saturating_add(2)
        {
            return Err(format!(
                "'{prefix}{next}.weight': layers {i} and {next} of the network are not one \
                 activation apart, as SB3's MlpPolicy makes them"
            ));
        }
        let last = n + 1 == indices.len();
        let a = if last { Activation::Linear } else { hidden };
        layers.push(linear(state, &format!("{prefix}{i}."), a)?);
    }
    for pair in layers.windows(2) {
        if pair[0].outputs != pair[1].inputs {
            return Err(format!("'{prefix}': the layers' widths do not chain"));
        }
    }
    Ok(layers)
}

/// The `Linear` layer `{prefix}weight`, `{prefix}bias`.
fn linear(
    state: &StateDict,
    prefix: &str,
    activation: Activation,
) -> std::result::Result<ImportedLayer, String> {
    let get = |name: &str| {
        let key = format!("{prefix}{name}");
        state
            .0
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, t)| t)
            .ok_or_else(|| format!("'{key}' is missing"))
    };
    let (w, b) = (get("weight")?, get("bias")?);
    let [outputs, inputs] = w.shape[..] else {
        return Err(format!(
            "'{prefix}weight' has shape {:?}: not a Linear layer's",
            w.shape
        ));
    };
    if b.shape != [outputs] {
        return Err(format!(
            "'{prefix}bias' has shape {:?}, the weight {:?}",
            b.shape, w.shape
        ));
    }
    Ok(ImportedLayer {
        inputs,
        outputs,
        weights: w.values.clone(),
        bias: b.values.clone(),
        activation,
    })
}

/// The state dict and the model data of an SB3 `.zip`.
fn read_zip(bytes: &[u8]) -> std::result::Result<(StateDict, ModelData), String> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| format!("not a zip archive ({e})"))?;
    let policy = entry(&mut zip, "policy.pth")?;
    let state = torch_state_dict(&policy)?;
    let data = entry(&mut zip, "data")?;
    let data = model_data(&data)?;
    Ok((state, data))
}

fn entry<R: Read + std::io::Seek>(
    zip: &mut zip::ZipArchive<R>,
    name: &str,
) -> std::result::Result<Vec<u8>, String> {
    let mut f = zip
        .by_name(name)
        .map_err(|_| format!("no '{name}' in the archive: not a model that SB3's save wrote"))?;
    let mut out = Vec::new();
    f.read_to_end(&mut out)
        .map_err(|e| format!("'{name}': {e}"))?;
    Ok(out)
}

/// A state dict that `torch.save` wrote: a zip archive of `ARCHIVE/data.pkl`, whose tensors
/// refer to their storages by key, and `ARCHIVE/data/KEY`, each storage's raw little-endian
/// values.
fn torch_state_dict(bytes: &[u8]) -> std::result::Result<StateDict, String> {
    let mut zip = zip::ZipArchive::new(std::io::Cursor::new(bytes))
        .map_err(|e| format!("policy.pth: not a PyTorch zip archive ({e})"))?;
    let pkl = zip
        .file_names()
        .filter_map(|n| n.ok().map(|n| n.into_owned()))
        .find(|n| n.ends_with("/data.pkl") || n == "data.pkl")
        .ok_or("policy.pth: no data.pkl")?;
    let archive = pkl.trim_end_matches("data.pkl").to_owned();
    if let Ok(order) = entry(&mut zip, &format!("{archive}byteorder"))
        && order != b"little"
    {
        return Err("policy.pth: big-endian tensors".into());
    }
    let p = Pickle::decode(&entry(&mut zip, &pkl)?).map_err(|e| format!("policy.pth: {e}"))?;
    let dict = p.object(&p.root).ok_or("policy.pth: not a state dict")?;
    let mut tensors = Vec::new();
    for (k, v) in &dict.items {
        let Value::Str(name) = k else {
            return Err("policy.pth: a state dict key that is not a string".into());
        };
        let t = torch_tensor(&p, v, &mut zip, &archive).map_err(|e| format!("'{name}': {e}"))?;
        tensors.push((name.clone(), t));
    }
    Ok(StateDict(tensors))
}

fn torch_tensor<R: Read + std::io::Seek>(
    p: &Pickle,
    v: &Value,
    zip: &mut zip::ZipArchive<R>,
    archive: &str,
) -> std::result::Result<Tensor, String> {
    let mut v = v;
    if p.callable_name(v).as_deref() == Some("torch._utils._rebuild_parameter") {
        v = &p.object(v).expect("a call").args[0];
    }
    if p.callable_name(v).as_deref() != Some("torch._utils._rebuild_tensor_v2") {
        return Err("not a tensor".into());
    }
    let args = &p.object(v).expect("a call").args;
    let (Some(Value::Persistent(id)), Some(Value::Int(offset)), Some(Value::Tuple(size))) =
        (args.first(), args.get(1), args.get(2))
    else {
        return Err("a tensor record of an unknown form".into());
    };
    let Value::Tuple(id) = id.as_ref() else {
        return Err("a storage id of an unknown form".into());
    };
    let (Some(Value::Global(_, kind)), Some(Value::Str(key))) = (id.get(1), id.get(2)) else {
        return Err("a storage id of an unknown form".into());
    };
    if kind != "FloatStorage" {
        return Err(format!("{kind}: phaserl imports float32 weights"));
    }
    let shape = size
        .iter()
        .map(|d| match d {
            Value::Int(n) => usize::try_from(*n).map_err(|_| "a negative size".to_string()),
            _ => Err("a size that is not an integer".into()),
        })
        .collect::<std::result::Result<Vec<_>, _>>()?;
    if let Some(Value::Tuple(stride)) = args.get(3) {
        let mut expect = 1i64;
        for (d, s) in shape.iter().zip(stride.iter()).rev() {
            if *d > 1 && *s != Value::Int(expect) {
                return Err("a tensor that is not contiguous".into());
            }
            expect = expect.saturating_mul(i64::try_from(*d).unwrap_or(i64::MAX));
        }
    }
    let raw = entry(zip, &format!("{archive}data/{key}"))?;
    let len = shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .ok_or("a tensor too large")?;
    let start = usize::try_from(*offset).map_err(|_| "a negative offset".to_string())?;
    let end = start.checked_add(len).and_then(|e| e.checked_mul(4));
    let bytes = end
        .and_then(|end| raw.get(start.checked_mul(4)?..end))
        .ok_or("the storage is shorter than the tensor")?;
    Ok(Tensor {
        shape,
        values: f32s(bytes),
    })
}

fn f32s(bytes: &[u8]) -> Vec<f32> {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect()
}

fn read_safetensors(bytes: &[u8]) -> std::result::Result<StateDict, String> {
    let st = safetensors::SafeTensors::deserialize(bytes)
        .map_err(|e| format!("neither an SB3 .zip nor a safetensors state dict ({e})"))?;
    let mut names: Vec<String> = st.names().into_iter().map(str::to_owned).collect();
    names.sort();
    let mut tensors = Vec::new();
    for name in names {
        let t = st.tensor(&name).map_err(|e| format!("'{name}': {e}"))?;
        if t.dtype() != safetensors::Dtype::F32 {
            if name.ends_with(".weight") || name.ends_with(".bias") {
                return Err(format!(
                    "'{name}' is {:?}; phaserl imports float32 weights",
                    t.dtype()
                ));
            }
            continue;
        }
        tensors.push((
            name,
            Tensor {
                shape: t.shape().to_vec(),
                values: f32s(t.data()),
            },
        ));
    }
    Ok(StateDict(tensors))
}

/// The observation width, the action bounds and the hidden activation from the `data` JSON.
fn model_data(json: &[u8]) -> std::result::Result<ModelData, String> {
    let data: serde_json::Value =
        serde_json::from_slice(json).map_err(|e| format!("data: not JSON ({e})"))?;
    let mut out = ModelData::default();
    if let Some(space) = serialized(&data["observation_space"])? {
        let shape = box_field(&space, "_shape").or_else(|| box_field(&space, "shape"));
        if let Some(Value::Tuple(dims)) = shape {
            let dims = dims.iter().map(|d| match d {
                Value::Int(n) => usize::try_from(*n).ok(),
                _ => None,
            });
            out.observation_shape = dims.collect();
        }
    }
    if let Some(space) = serialized(&data["action_space"])? {
        let low = box_field(&space, "low").map(|v| ndarray(&space, v));
        let high = box_field(&space, "high").map(|v| ndarray(&space, v));
        if let (Some(low), Some(high)) = (low, high) {
            let to_f32 = |v: Vec<f64>| v.into_iter().map(|x| x as f32).collect();
            let bounds = ActionBounds {
                low: to_f32(low?),
                high: to_f32(high?),
            };
            bounds
                .check()
                .map_err(|e| format!("the action space: {e}"))?;
            out.bounds = Some(bounds);
        }
    }
    let kwargs = &data["policy_kwargs"];
    if let Some(p) = serialized(kwargs)? {
        if let Some(Value::Global(module, name)) = p.field(&p.root, "activation_fn") {
            out.activation = Some(activation(module, name)?);
        }
    } else if kwargs.get("activation_fn").is_some() {
        return Err("policy_kwargs: an activation_fn that is not pickled".into());
    }
    Ok(out)
}

fn activation(module: &str, name: &str) -> std::result::Result<Activation, String> {
    match (module, name) {
        ("torch.nn.modules.activation", "ReLU") => Ok(Activation::Relu),
        ("torch.nn.modules.activation", "Tanh") => Ok(Activation::Tanh),
        ("torch.nn.modules.activation", "Sigmoid") => Ok(Activation::Sigmoid),
        ("torch.nn.modules.linear", "Identity") => Ok(Activation::Linear),
        _ => Err(format!(
            "policy_kwargs: activation_fn {module}.{name}; the runtime has ReLU, Tanh, Sigmoid \
             and Identity"
        )),
    }
}

/// The pickle in an SB3 JSON entry's `:serialized:` field (base64), if it has one.
fn serialized(v: &serde_json::Value) -> std::result::Result<Option<Pickle>, String> {
    use base64::Engine;
    let Some(text) = v.get(":serialized:").and_then(|s| s.as_str()) else {
        return Ok(None);
    };
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(text.trim())
        .map_err(|e| format!("data: a :serialized: entry that is not base64 ({e})"))?;
    Pickle::decode(&bytes).map(Some)
}

fn box_field<'a>(space: &'a Pickle, name: &str) -> Option<&'a Value> {
    space.field(&space.root, name)
}

/// A NumPy array's values as f64, from either of the forms NumPy pickles them in:
/// `_reconstruct` then `__setstate__((version, shape, dtype, fortran, raw))` (protocols up to
/// 4), or `_frombuffer(raw, dtype, shape, order)` (protocol 5).
fn ndarray(p: &Pickle, v: &Value) -> std::result::Result<Vec<f64>, String> {
    let name = p.callable_name(v).unwrap_or_default();
    let o = p.object(v).ok_or("an array that is not an object")?;
    let (dtype, raw, fortran) = if name.ends_with("multiarray._reconstruct") {
        let Some(Value::Tuple(state)) = &o.state else {
            return Err("an array without its state".into());
        };
        let (Some(dtype), Some(Value::Bool(fortran)), Some(raw)) =
            (state.get(2), state.get(3), state.get(4))
        else {
            return Err("an array state of an unknown form".into());
        };
        (dtype, raw, *fortran)
    } else if name.ends_with("numeric._frombuffer") {
        let (Some(raw), Some(dtype)) = (o.args.first(), o.args.get(1)) else {
            return Err("an array buffer of an unknown form".into());
        };
        (dtype, raw, false)
    } else {
        return Err(format!("an array made by '{name}'"));
    };
    if fortran {
        return Err("a Fortran-ordered array".into());
    }
    let Value::Bytes(raw) = raw else {
        return Err("an array whose data is not bytes".into());
    };
    let raw: &[u8] = raw;
    let descr = match p.object(dtype).and_then(|d| d.args.first()) {
        Some(Value::Str(s)) => s.as_str(),
        _ => return Err("an array dtype of an unknown form".into()),
    };
    if let Some(Value::Tuple(state)) = p.object(dtype).and_then(|d| d.state.as_ref())
        && let Some(Value::Str(order)) = state.get(1)
        && order == ">"
    {
        return Err("a big-endian array".into());
    }
    match descr {
        "f8" => Ok(raw
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().expect("8 bytes")))
            .collect()),
        "f4" => Ok(f32s(raw).into_iter().map(f64::from).collect()),
        other => Err(format!(
            "an array of dtype {other}; expected float32 or float64"
        )),
    }
}

/// The input normalisation of a `VecNormalize.save` pickle, or `None` if it does not normalise
/// observations.
fn vecnormalize(path: &Path, width: usize) -> Result<Option<ObsNorm>> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })?;
    let fail = |what: String| refuse(path, what);
    let p = Pickle::decode(&bytes).map_err(fail)?;
    if p.field(&p.root, "norm_obs") == Some(&Value::Bool(false)) {
        return Ok(None);
    }
    let rms = p
        .field(&p.root, "obs_rms")
        .ok_or_else(|| fail("no obs_rms: not a VecNormalize".into()))?;
    let epsilon = match p.field(&p.root, "epsilon") {
        Some(Value::Float(e)) => *e,
        _ => return Err(fail("no epsilon: not a VecNormalize".into())),
    };
    let stat = |name: &str| -> Result<Vec<f64>> {
        let v = p
            .field(rms, name)
            .ok_or_else(|| fail(format!("obs_rms has no {name}")))?;
        ndarray(&p, v).map_err(|e| fail(format!("obs_rms.{name}: {e}")))
    };
    let (mean, var) = (stat("mean")?, stat("var")?);
    if mean.len() != width || var.len() != width {
        return Err(fail(format!(
            "statistics for {} observation entries, a policy taking {width}",
            mean.len()
        )));
    }
    Ok(Some(ObsNorm {
        mean: mean.iter().map(|&m| m as f32).collect(),
        std: var.iter().map(|&v| (v + epsilon).sqrt() as f32).collect(),
    }))
}
