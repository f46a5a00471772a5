//! Turning a trained network into policy-file bytes, and writing files atomically.

use std::io::Write;
use std::path::Path;

use phaserl_export::{
    DenseSpec, EstimatorSpec, GruSpec, Head, Header, LayerSpec, Provenance, WeightEncoding,
};

use crate::nn::{DenseShape, Mlp, ObsNorm, RecurrentNet};
use crate::{Error, Result};

/// The trainer version recorded in every file it writes.
pub const TRAINER_VERSION: &str = env!("CARGO_PKG_VERSION");

/// What a policy file says beyond the network itself.
#[derive(Debug, Clone)]
pub struct PolicyMeta<'a> {
    /// What the outputs mean.
    pub head: Head,
    /// Lower and upper action bounds, for an actor.
    pub action_bounds: Option<(&'a [f32], &'a [f32])>,
    /// The phase estimator, if the device computes the phase itself.
    pub estimator: Option<EstimatorSpec>,
    /// Where the weights came from.
    pub provenance: Provenance<'a>,
}

fn u32_of(v: usize, what: &str) -> Result<u32> {
    u32::try_from(v).map_err(|_| Error::Mismatch(format!("{what} {v} does not fit a policy file")))
}

fn dense_spec(l: &DenseShape) -> Result<LayerSpec> {
    Ok(LayerSpec::Dense(DenseSpec {
        inputs: u32_of(l.inputs, "layer width")?,
        outputs: u32_of(l.outputs, "layer width")?,
        activation: l.activation,
    }))
}

/// The policy-file bytes of `mlp`.
pub fn encode(mlp: &Mlp<f32>, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
    let layers = mlp
        .layers()
        .iter()
        .map(dense_spec)
        .collect::<Result<Vec<_>>>()?;
    let net = Network {
        variant: mlp.variant(),
        observation_dim: mlp.observation_dim(),
        norm: mlp.norm(),
        layers,
        params: mlp.params(),
    };
    encode_network(&net, meta)
}

/// The policy-file bytes of a recurrent network (its GRU first, then its dense layers).
pub fn encode_recurrent(net: &RecurrentNet<f32>, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
    let g = net.gru();
    let mut layers = vec![LayerSpec::Gru(GruSpec {
        inputs: u32_of(g.inputs, "layer width")?,
        hidden: u32_of(g.hidden, "layer width")?,
    })];
    for l in net.head() {
        layers.push(dense_spec(l)?);
    }
    let n = Network {
        variant: net.variant(),
        observation_dim: net.observation_dim(),
        norm: None,
        layers,
        params: net.params(),
    };
    encode_network(&n, meta)
}

/// What any network contributes to its file.
struct Network<'a> {
    variant: phaserl_export::Variant,
    observation_dim: usize,
    norm: Option<&'a ObsNorm>,
    layers: Vec<LayerSpec>,
    params: &'a [f32],
}

fn encode_network(net: &Network<'_>, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
    let too_many = || {
        Error::Mismatch(format!(
            "a policy file holds at most {} layers",
            phaserl_export::MAX_LAYERS
        ))
    };
    let layers = heapless::Vec::from_slice(&net.layers).map_err(|_| too_many())?;
    let header = Header {
        variant: net.variant,
        head: meta.head,
        observation_dim: u32_of(net.observation_dim, "observation width")?,
        observation_norm: net.norm.is_some(),
        layers,
        estimator: meta.estimator,
        provenance: meta.provenance,
    };
    let mut payload = Vec::with_capacity(net.params.len() + 4 * net.observation_dim);
    if let Some(n) = net.norm {
        payload.extend_from_slice(&n.mean);
        payload.extend_from_slice(&n.std);
    }
    match (meta.head, meta.action_bounds) {
        (Head::Actor, Some((low, high))) => {
            payload.extend_from_slice(low);
            payload.extend_from_slice(high);
        }
        (Head::Actor, None) => return Err(Error::Mismatch("an actor needs action bounds".into())),
        (Head::QValues, Some(_)) => {
            return Err(Error::Mismatch("a Q policy has no action bounds".into()));
        }
        (Head::QValues, None) => {}
    }
    payload.extend_from_slice(net.params);
    Ok(phaserl_export::encode_to_vec(&header, &payload)?)
}

/// The policy in `bytes` with its weights stored in `encoding` (see
/// [`phaserl_export::encode_with`]); everything else carries over unchanged. Re-encoding an
/// already quantized file starts from its decoded weights.
pub fn reencode(bytes: &[u8], encoding: WeightEncoding) -> Result<Vec<u8>> {
    let file = phaserl_export::PolicyFile::parse(bytes)?;
    let values: Vec<f32> = file.values().collect();
    Ok(phaserl_export::encode_to_vec_with(
        file.header(),
        &values,
        encoding,
    )?)
}

/// The policy in `bytes` with its dense layers running in integers as `mode` says (format
/// version 5, see [`phaserl_export::encode_integer`]), from its decoded f32 values.
pub fn reencode_integer(bytes: &[u8], mode: &phaserl_export::IntegerMode) -> Result<Vec<u8>> {
    let file = phaserl_export::PolicyFile::parse(bytes)?;
    let values: Vec<f32> = file.values().collect();
    Ok(phaserl_export::encode_integer_to_vec(
        file.header(),
        &values,
        mode,
    )?)
}

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed to disk,
/// then renamed over `path`. A reader never sees a half-written file, and a failure leaves any
/// previous file untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| Error::Usage(format!("{} is not a file path", path.display())))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        // The bytes reach the disk before the name does, and the rename itself (the folder's
        // entry) before this returns: after a power loss the file is the old one or the new
        // one, never a part of either.
        f.sync_all()?;
        std::fs::rename(&tmp, path)?;
        std::fs::File::open(dir)?.sync_all()
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Reads a policy file and checks it (magic, version, lengths, CRC-32, shapes, numbers); a bad
/// file is an error naming it.
pub fn read_policy(path: &Path) -> Result<Vec<u8>> {
    read_checked(path, |b| phaserl_export::PolicyFile::parse(b).map(drop))
}

/// Reads an episode log and checks its preamble and header; a bad log is an error naming it.
pub fn read_log(path: &Path) -> Result<Vec<u8>> {
    read_checked(path, |b| phaserl_export::log::Log::parse(b).map(drop))
}

fn read_checked(
    path: &Path,
    check: impl FnOnce(&[u8]) -> std::result::Result<(), phaserl_export::Error>,
) -> Result<Vec<u8>> {
    let bytes = read(path)?;
    check(&bytes).map_err(|source| Error::File {
        path: path.display().to_string(),
        source,
    })?;
    Ok(bytes)
}

/// Reads a whole file.
pub fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(Error::io(path))
}
