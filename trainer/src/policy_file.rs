//! Turning a trained network into policy-file bytes, and writing files atomically.

use std::io::Write;
use std::path::Path;

use phaserl_export::{DenseSpec, EstimatorSpec, Head, Header, Provenance};

use crate::nn::Mlp;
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
    u32::try_from(v).map_err(|_| Error::Usage(format!("{what} {v} does not fit a policy file")))
}

/// The policy-file bytes of `mlp`.
pub fn encode(mlp: &Mlp<f32>, meta: &PolicyMeta<'_>) -> Result<Vec<u8>> {
    let mut layers = heapless::Vec::new();
    for l in mlp.layers() {
        let spec = DenseSpec {
            inputs: u32_of(l.inputs, "layer width")?,
            outputs: u32_of(l.outputs, "layer width")?,
            activation: l.activation,
        };
        layers.push(spec).map_err(|_| {
            Error::Usage(format!(
                "a policy file holds at most {} layers",
                phaserl_export::MAX_LAYERS
            ))
        })?;
    }
    let header = Header {
        variant: mlp.variant(),
        head: meta.head,
        observation_dim: u32_of(mlp.observation_dim(), "observation width")?,
        observation_norm: mlp.norm().is_some(),
        layers,
        estimator: meta.estimator,
        provenance: meta.provenance,
    };
    let mut payload = Vec::with_capacity(mlp.params().len() + 4 * mlp.observation_dim());
    if let Some(n) = mlp.norm() {
        payload.extend_from_slice(&n.mean);
        payload.extend_from_slice(&n.std);
    }
    match (meta.head, meta.action_bounds) {
        (Head::Actor, Some((low, high))) => {
            payload.extend_from_slice(low);
            payload.extend_from_slice(high);
        }
        (Head::Actor, None) => return Err(Error::Usage("an actor needs action bounds".into())),
        (Head::QValues, Some(_)) => {
            return Err(Error::Usage("a Q policy has no action bounds".into()));
        }
        (Head::QValues, None) => {}
    }
    payload.extend_from_slice(mlp.params());
    Ok(phaserl_export::encode_to_vec(&header, &payload)?)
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
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Reads a whole file.
pub fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })
}
