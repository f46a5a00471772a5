//! Episode logs: what a policy saw and did at every step, for bit-exact replay.
//!
//! A log is a 16-byte preamble (`PHRLLOG\0`, `u16` version, `u16` flags = 0, `u32` header
//! length, all little-endian), a postcard-encoded [`LogHeader`], then one postcard-encoded
//! [`LogStep`] per step until the end of the bytes. Every f32 is stored as its four
//! little-endian bytes, so a replay compares bit patterns, never rounded text. There is no
//! checksum on purpose: a corrupted step must show up as a mismatch at that step.
//! `FORMAT.md` documents the bytes field by field.

use serde::{Deserialize, Serialize};

use crate::view::F32s;
use crate::{Error, Result};

/// The eight bytes every log starts with.
pub const LOG_MAGIC: [u8; 8] = *b"PHRLLOG\0";
/// The log format version this crate writes and reads.
pub const LOG_VERSION: u16 = 1;
/// Bytes before the log header.
pub const LOG_PREAMBLE_LEN: usize = 16;

/// What every step's action is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ActionKind {
    /// An action index.
    Discrete,
    /// `dim` action values.
    Continuous {
        /// Values per action.
        dim: u32,
    },
}

/// Which policy and which episode source a log belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHeader<'a> {
    /// The CRC-32 of the policy file that acted (its stored checksum).
    pub policy_crc: u32,
    /// The environment, as the trainer names it (`freeway:8:8,pi:0`, `sequence`, ...).
    pub environment: &'a str,
    /// The environment's seed.
    pub seed: u64,
    /// Values per observation.
    pub observation_dim: u32,
    /// Values per network output.
    pub output_dim: u32,
    /// The action type.
    pub action: ActionKind,
}

/// A logged action.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LoggedAction<'a> {
    /// The index chosen.
    Discrete(u32),
    /// The values chosen, little-endian f32 bytes.
    Continuous(&'a [u8]),
}

/// One step: the policy's inputs and everything it answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogStep<'a> {
    /// The recurrent state was reset before this step (an episode's first step).
    pub reset: bool,
    /// The phase's f32 bits.
    pub phase: u32,
    /// The observation, little-endian f32 bytes.
    pub obs: &'a [u8],
    /// The network's outputs, little-endian f32 bytes.
    pub outputs: &'a [u8],
    /// The action.
    pub action: LoggedAction<'a>,
}

impl<'a> LogStep<'a> {
    /// The observation values.
    pub fn observation(&self) -> F32s<'a> {
        F32s::new(self.obs)
    }

    /// The output values.
    pub fn output_values(&self) -> F32s<'a> {
        F32s::new(self.outputs)
    }

    /// The phase.
    pub fn phase(&self) -> f32 {
        f32::from_bits(self.phase)
    }
}

/// A parsed log: its header and its steps, borrowed from the bytes.
#[derive(Debug, Clone, Copy)]
pub struct Log<'a> {
    header: LogHeader<'a>,
    steps: &'a [u8],
}

impl<'a> Log<'a> {
    /// Checks the preamble and decodes the header; steps are decoded as they are read.
    pub fn parse(bytes: &'a [u8]) -> Result<Self> {
        if bytes.len() < LOG_PREAMBLE_LEN {
            return Err(Error::Truncated {
                needed: LOG_PREAMBLE_LEN,
                got: bytes.len(),
            });
        }
        if bytes[..8] != LOG_MAGIC {
            return Err(if bytes[..4] == crate::MAGIC {
                Error::PolicyNotLog
            } else {
                Error::BadMagic
            });
        }
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        if version != LOG_VERSION {
            return Err(Error::UnsupportedLogVersion {
                found: version,
                supported: LOG_VERSION,
            });
        }
        if bytes[10..12] != [0, 0] {
            return Err(Error::Value("log flags must be zero"));
        }
        let len = u32::from_le_bytes([bytes[12], bytes[13], bytes[14], bytes[15]]) as usize;
        let end = LOG_PREAMBLE_LEN
            .checked_add(len)
            .filter(|&e| e <= bytes.len())
            .ok_or(Error::Truncated {
                needed: LOG_PREAMBLE_LEN.saturating_add(len),
                got: bytes.len(),
            })?;
        let header: LogHeader<'a> =
            postcard::from_bytes(&bytes[LOG_PREAMBLE_LEN..end]).map_err(|_| Error::HeaderDecode)?;
        Ok(Log {
            header,
            steps: &bytes[end..],
        })
    }

    /// The header.
    pub fn header(&self) -> &LogHeader<'a> {
        &self.header
    }

    /// The steps in order. Each is checked against the header's widths; after the first step
    /// that cannot be decoded the iterator ends.
    pub fn steps(&self) -> Steps<'a> {
        Steps {
            header: self.header,
            rest: self.steps,
            failed: false,
        }
    }
}

/// The steps of a [`Log`].
#[derive(Debug, Clone)]
pub struct Steps<'a> {
    header: LogHeader<'a>,
    rest: &'a [u8],
    failed: bool,
}

impl<'a> Iterator for Steps<'a> {
    type Item = Result<LogStep<'a>>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() || self.failed {
            return None;
        }
        let decoded = postcard::take_from_bytes::<LogStep<'a>>(self.rest)
            .map_err(|_| Error::Value("log step cannot be decoded"))
            .and_then(|(step, rest)| {
                let h = &self.header;
                let widths_fit = step.obs.len() == h.observation_dim as usize * 4
                    && step.outputs.len() == h.output_dim as usize * 4
                    && match (step.action, h.action) {
                        (LoggedAction::Discrete(_), ActionKind::Discrete) => true,
                        (LoggedAction::Continuous(a), ActionKind::Continuous { dim }) => {
                            a.len() == dim as usize * 4
                        }
                        _ => false,
                    };
                if widths_fit {
                    Ok((step, rest))
                } else {
                    Err(Error::Value("log step widths differ from the log header"))
                }
            });
        Some(match decoded {
            Ok((step, rest)) => {
                self.rest = rest;
                Ok(step)
            }
            Err(e) => {
                self.failed = true;
                Err(e)
            }
        })
    }
}

/// Builds a log in memory.
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
#[derive(Debug, Clone)]
pub struct LogWriter {
    bytes: std::vec::Vec<u8>,
}

#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
impl LogWriter {
    /// A log with `header` and no steps yet.
    pub fn new(header: &LogHeader<'_>) -> Result<Self> {
        let h = postcard::to_allocvec(header).map_err(|_| Error::Encode("log header"))?;
        let len = u32::try_from(h.len()).map_err(|_| Error::Length("log header too long"))?;
        let mut bytes = std::vec::Vec::with_capacity(LOG_PREAMBLE_LEN + h.len());
        bytes.extend_from_slice(&LOG_MAGIC);
        bytes.extend_from_slice(&LOG_VERSION.to_le_bytes());
        bytes.extend_from_slice(&0u16.to_le_bytes());
        bytes.extend_from_slice(&len.to_le_bytes());
        bytes.extend_from_slice(&h);
        Ok(LogWriter { bytes })
    }

    /// Appends a step.
    pub fn push(&mut self, step: &LogStep<'_>) -> Result<()> {
        let encoded = postcard::to_allocvec(step).map_err(|_| Error::Encode("log step"))?;
        self.bytes.extend_from_slice(&encoded);
        Ok(())
    }

    /// The log's bytes.
    pub fn into_bytes(self) -> std::vec::Vec<u8> {
        self.bytes
    }
}

/// The little-endian bytes of `values`, as [`LogStep`] stores them.
#[cfg(feature = "std")]
#[cfg_attr(docsrs, doc(cfg(feature = "std")))]
pub fn f32_bytes(values: &[f32]) -> std::vec::Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}
