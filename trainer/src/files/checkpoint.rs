//! Training checkpoints: the one file (`OUT/checkpoint.bin`) from which `train --resume` goes on
//! exactly where a run stopped, for every learner.
//!
//! The file is checked before anything in it is used:
//!
//! | bytes | what |
//! |---|---|
//! | 8 | magic `PHRLCKPT` |
//! | 4 | checkpoint format version, little-endian `u32` ([`VERSION`]) |
//! | 4 + n | the run's identity: length (`u32` LE), then UTF-8 |
//! | 8 + m | the training state: length (`u64` LE), then its postcard encoding |
//! | 4 | CRC-32 (IEEE) of every byte before it, `u32` LE |
//!
//! The identity is a canonical description of the flags that define the run (task, learner,
//! variant, seed, budgets, hyperparameters, evaluation schedule; not the thread count, which
//! changes no bit). A file whose checksum fails, or that another run wrote, is refused with one
//! line naming it; nothing is trained from it.

use std::path::{Path, PathBuf};

use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::files::policy_file;
use crate::{Error, Result};

/// A run folder's checkpoint file.
pub const FILE: &str = "checkpoint.bin";
/// The checkpoint format version this trainer writes and reads.
pub const VERSION: u32 = 1;
const MAGIC: &[u8; 8] = b"PHRLCKPT";

/// The checkpoint path in run folder `dir`.
pub fn path(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Writes `state` as `dir`'s checkpoint for the run `identity`, atomically.
pub fn save<T: Serialize>(dir: &Path, identity: &str, state: &T) -> Result<()> {
    let payload = postcard::to_allocvec(state)
        .map_err(|e| Error::Checkpoint(format!("{}: {e}", path(dir).display())))?;
    let mut bytes = Vec::with_capacity(payload.len() + identity.len() + 28);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&VERSION.to_le_bytes());
    bytes.extend_from_slice(&(identity.len() as u32).to_le_bytes());
    bytes.extend_from_slice(identity.as_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    policy_file::write_atomic(&path(dir), &bytes)
}

/// Reads `dir`'s checkpoint, refusing it unless its checksum holds and the run `identity`
/// wrote it.
pub fn load<T: DeserializeOwned>(dir: &Path, identity: &str) -> Result<T> {
    load_checked(dir, identity).map(|(state, _)| state)
}

/// [`load`], with the CRC-32 the file carries (what a branch records of its parent).
pub fn load_checked<T: DeserializeOwned>(dir: &Path, identity: &str) -> Result<(T, u32)> {
    let file = path(dir);
    let bytes = policy_file::read(&file)?;
    let payload = checked_payload(&bytes, identity)
        .map_err(|why| Error::Checkpoint(format!("{}: {why}", file.display())))?;
    let state = postcard::from_bytes(payload).map_err(|e| {
        Error::Checkpoint(format!(
            "{}: the training state does not decode ({e})",
            file.display()
        ))
    })?;
    // checked_payload found the trailing checksum.
    let crc = bytes[bytes.len() - 4..]
        .try_into()
        .map(u32::from_le_bytes)
        .map_err(|_| Error::Checkpoint(format!("{}: truncated", file.display())))?;
    Ok((state, crc))
}

/// The payload of a checkpoint file, or why it is refused.
fn checked_payload<'a>(bytes: &'a [u8], identity: &str) -> std::result::Result<&'a [u8], String> {
    const NOT: &str = "not a phaserl checkpoint (or one from before checkpoint version 1)";
    if bytes.len() < MAGIC.len() + 4 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(NOT.into());
    }
    let (body, crc) = bytes.split_at(bytes.len().saturating_sub(4));
    let version = u32::from_le_bytes(bytes[8..12].try_into().map_err(|_| NOT)?);
    if version != VERSION {
        return Err(format!(
            "checkpoint version {version}; this trainer reads version {VERSION} (start the run again)"
        ));
    }
    let stored = u32::from_le_bytes(crc.try_into().map_err(|_| NOT)?);
    if body.len() < 24 || crc32fast::hash(body) != stored {
        return Err(
            "corrupted: its checksum does not match (delete it to start the run again)".into(),
        );
    }
    let read_len = |at: usize, width: usize| -> std::result::Result<usize, String> {
        let end = at.checked_add(width).filter(|&e| e <= body.len());
        let raw = end.map(|e| &body[at..e]).ok_or("truncated")?;
        let mut le = [0u8; 8];
        le[..width].copy_from_slice(raw);
        usize::try_from(u64::from_le_bytes(le)).map_err(|_| "truncated".into())
    };
    let id_len = read_len(12, 4)?;
    let id_end = 16usize.checked_add(id_len).filter(|&e| e <= body.len());
    let id_end = id_end.ok_or("truncated")?;
    let saved = std::str::from_utf8(&body[16..id_end]).map_err(|_| NOT)?;
    if saved != identity {
        return Err(format!(
            "belongs to another run (it was written by `{saved}`, this is `{identity}`): give the \
             same flags as the run that wrote it, or another --out"
        ));
    }
    let payload_len = read_len(id_end, 8)?;
    let start = id_end + 8;
    if start.checked_add(payload_len) != Some(body.len()) {
        return Err("truncated".into());
    }
    Ok(&body[start..])
}

/// Removes the temporary files an interrupted atomic write of a checkpoint left in `dir`.
pub fn remove_stale_temporaries(dir: &Path) {
    let prefix = format!(".{FILE}.tmp");
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn folder(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("phaserl-ck-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn round_trips_and_refuses_every_flipped_byte_and_another_run() {
        let dir = folder("flip");
        let state: (u64, Vec<f32>) = (7, vec![1.5, -2.0, 3.25]);
        save(&dir, "run A", &state).unwrap();
        assert_eq!(load::<(u64, Vec<f32>)>(&dir, "run A").unwrap(), state);
        let other = load::<(u64, Vec<f32>)>(&dir, "run B")
            .unwrap_err()
            .to_string();
        assert!(other.contains("belongs to another run"), "{other}");
        assert!(other.contains(FILE), "{other}");
        let good = std::fs::read(path(&dir)).unwrap();
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            std::fs::write(path(&dir), &bad).unwrap();
            let e = load::<(u64, Vec<f32>)>(&dir, "run A")
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with("checkpoint: ") && !e.contains('\n'),
                "byte {i}: {e}"
            );
        }
        for cut in [0, 5, 12, good.len() - 1] {
            std::fs::write(path(&dir), &good[..cut]).unwrap();
            assert!(
                load::<(u64, Vec<f32>)>(&dir, "run A").is_err(),
                "cut at {cut}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
